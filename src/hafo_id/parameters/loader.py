"""Parameter sets: the frozen :class:`Parameters` and :func:`load_parameters`."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hafo_id.parameters.spec import (
    NAMES,
    SPEC_BY_NAME,
    check_value,
    clip_message,
    clip_to_range,
    outside_message,
)

_PACKAGE_SETS = {"prototype": "prototype.yaml"}


def _post_init(self) -> None:
    for name in NAMES:
        check_value(name, getattr(self, name))
    if self.cylinder_area_rod_m2 > self.cylinder_area_cap_m2:
        raise ValueError(
            f"non-physical cylinder: rod-side area {self.cylinder_area_rod_m2} m2 exceeds "
            f"cap-side area {self.cylinder_area_cap_m2} m2")
    if self.pump_total_efficiency > self.pump_volumetric_efficiency:
        raise ValueError(
            "non-physical pump: total efficiency exceeds volumetric efficiency "
            f"({self.pump_total_efficiency!r} > {self.pump_volumetric_efficiency!r}: mechanical "
            "efficiency eta_total/eta_vol would exceed 1, eqs 2.15-2.16)")
    if self.pipe_reynolds_turbulent <= self.pipe_reynolds_laminar:
        raise ValueError("pipe_reynolds_turbulent must exceed pipe_reynolds_laminar")


def _replace(self, **changes: float) -> Parameters:
    """A copy with some values changed (validated); unknown names are refused."""
    unknown = sorted(set(changes) - set(NAMES))
    if unknown:
        raise KeyError(f"unknown parameter(s) {unknown}; known: {list(NAMES)}")
    new_sources = dict(self.sources)
    for k in changes:
        new_sources[k] = "override"
    # a flag about a value that is replaced no longer applies
    flags = tuple(f for f in self.flags if not any(k in f for k in changes))
    return dataclasses.replace(self, **{k: float(v) for k, v in changes.items()}, sources=new_sources,
                               flags=flags)


def _to_dict(self) -> dict[str, float]:
    """Name -> SI value."""
    return {n: getattr(self, n) for n in NAMES}


def _unit(self, name: str) -> str:
    return SPEC_BY_NAME[name].unit


Parameters = dataclasses.make_dataclass(
    "Parameters",
    [(n, float) for n in NAMES]
    + [("sources", dict, dataclasses.field(default_factory=dict, compare=False, repr=False, hash=False)),
       ("flags", tuple, dataclasses.field(default=(), compare=False, repr=False, hash=False))],
    frozen=True,
    namespace={
        "__post_init__": _post_init,
        "replace": _replace,
        "to_dict": _to_dict,
        "unit": _unit,
        "__doc__": (
            "A validated, immutable set of the model's SI parameters (names in "
            ":data:`hafo_id.parameters.spec.NAMES`, each carrying its unit).  ``sources`` "
            "maps a name to where its value comes from; ``flags`` holds what loading "
            "flagged (an estimate clipped to its physical range).  Use :meth:`replace` to vary."
        ),
    },
)
Parameters.__module__ = __name__


def _read_file(path: Path) -> dict[str, Any]:
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        return json.loads(text)
    return yaml.safe_load(text)


def _read(path_or_name: str | Path) -> dict[str, Any]:
    if isinstance(path_or_name, str) and path_or_name in _PACKAGE_SETS:
        text = resources.files("hafo_id.parameters").joinpath(_PACKAGE_SETS[path_or_name]).read_text("utf-8")
        return yaml.safe_load(text)
    path = Path(path_or_name)
    if not path.exists():
        raise FileNotFoundError(
            f"parameter set {str(path_or_name)!r}: no such file and not one of {sorted(_PACKAGE_SETS)}")
    return _read_file(path)


#: an entry's value, source, and what noise can explain: (stderr, allowance, flags)
_Entry = tuple[float, str, tuple[float | None, float, tuple[str, ...]]]


def _entries(doc: Mapping[str, Any], origin: str) -> dict[str, _Entry]:
    if not isinstance(doc, Mapping):
        raise ValueError(f"{origin}: a parameter file must be a mapping")
    block = doc.get("parameters", doc if "base" not in doc else {})
    if not isinstance(block, Mapping):
        raise ValueError(f"{origin}: 'parameters' must be a mapping")
    out: dict[str, _Entry] = {}
    for key, entry in block.items():
        if key in ("name", "description", "base", "ratings"):
            continue
        if key not in SPEC_BY_NAME:
            raise KeyError(f"{origin}: unknown parameter {key!r}")
        if isinstance(entry, Mapping):
            if "value" not in entry:
                raise ValueError(f"{origin}: parameter {key} has no 'value'")
            unit = str(entry.get("unit", SPEC_BY_NAME[key].unit))
            if unit != SPEC_BY_NAME[key].unit:
                raise ValueError(
                    f"{origin}: parameter {key} is given in {unit!r}; it must be SI "
                    f"({SPEC_BY_NAME[key].unit!r})")
            se = entry.get("stderr")
            noise = (float(se) if se is not None else None, float(entry.get("allowance") or 0.0),
                     tuple(str(f) for f in entry.get("flags") or ()))
            out[key] = (float(entry["value"]), str(entry.get("source", origin)), noise)
        else:
            out[key] = (float(entry), origin, (None, 0.0, ()))
    return out


def _judge(values: dict[str, _Entry]) -> tuple[dict[str, _Entry], list[str]]:
    """Clip estimates outside their physical range when their noise explains it.

    An entry that states its uncertainty (``stderr``, and ``allowance``: how far its
    instruments' calibration can move it) and lies outside its range by no more than
    ``max(3 stderr, allowance)`` is clipped to the bound and flagged; the pump's
    total efficiency above its volumetric efficiency (eqs 2.15-2.16) likewise.
    Anything farther out raises ``ValueError`` naming the value's source.
    """
    out, flags = dict(values), []
    for name, (v, src, (se, allow, fl)) in values.items():
        flags += [f"{name} (from {src}): {f}" for f in fl]
        c = clip_to_range(name, v, se, allow)
        if not c.explained:
            if se is None and not allow:
                check_value(name, v)  # the plain message: nothing said what noise allows
            note = "calibration allowance" if allow else ""
            raise ValueError(f"non-physical parameter {outside_message(name, name, c, se, note)}; "
                             f"it comes from {src}")
        if c.clipped:
            out[name] = (c.value, src, (se, allow, fl))
            note = "calibration allowance" if allow else ""
            flags.append(f"{clip_message(name, name, c, se, note)}; it comes from {src}")
    vol, tot = "pump_volumetric_efficiency", "pump_total_efficiency"
    if vol in out and tot in out and out[tot][0] > out[vol][0]:
        (v_v, _, (se_v, al_v, _)), (v_t, src_t, (se_t, al_t, fl_t)) = out[vol], out[tot]
        se = math.hypot(se_v, se_t) if se_v is not None and se_t is not None else (se_v if se_t is None else se_t)
        excess, tol = v_t - v_v, max(3.0 * se if se is not None else 0.0, al_v + al_t)
        if excess <= tol and (se is not None or al_v + al_t > 0):
            out[tot] = (v_v, src_t, (se_t, al_t, fl_t))
            pm = f" ± {se:.2g}" if se is not None else ""
            flags.append(f"parameter {tot} clipped to {vol} (eqs 2.15-2.16: the mechanical efficiency "
                         f"cannot exceed 1): raw {v_t:.6g} exceeds {v_v:.6g} by {excess:.2g}{pm}; used "
                         f"{v_v:.6g} (within what noise can produce: {tol:.2g}); it comes from {src_t}")
    return out, flags


def load_parameters(path_or_name: str | Path = "prototype",
                    overrides: Mapping[str, Any] | None = None) -> Parameters:
    """Load a parameter set and apply ``overrides`` (name -> SI value or {value, unit}).

    ``path_or_name`` is ``"prototype"`` (the package's Table 2.3 set) or a YAML/JSON
    file.  A file either lists every parameter (``parameters: {name: {value, unit,
    source}}``) or names a ``base`` set and overrides some (``base: prototype``,
    ``parameters: {name: value}``).  An entry may state what noise explains
    (``{value, stderr, allowance, flags, source}``; ``allowance`` in the value's unit,
    from the instruments' calibration accuracy): outside its physical range by no
    more than ``max(3 stderr, allowance)`` it is clipped to the bound and flagged in
    ``Parameters.flags``.  Other non-physical values are refused with a message.

    Parameters
    ----------
    path_or_name : str or Path
        ``"prototype"`` (or another set bundled with the package) or a YAML/JSON file.
    overrides : mapping, optional
        ``name -> value`` (SI) or ``name -> {"value", "unit", ...}``; applied after the
        file, their source recorded as ``"override"``.

    Returns
    -------
    Parameters
        Every model parameter in SI, with ``sources`` (where each value comes from)
        and ``flags`` (what loading clipped).

    Raises
    ------
    FileNotFoundError
        ``path_or_name`` is neither a file nor a bundled set.
    KeyError
        A parameter name the model does not know, or a set that lacks some.
    ValueError
        A value not in SI (its ``unit`` is not the parameter's), an entry without a
        value, or a non-physical value that noise does not explain.

    Examples
    --------
    >>> p = load_parameters("prototype", {"cylinder_leak_area_m2": 8e-8})
    >>> p.cylinder_leak_area_m2, p.unit("cylinder_leak_area_m2"), p.sources["cylinder_leak_area_m2"]
    (8e-08, 'm2', 'override')
    >>> p.fluid_bulk_modulus_Pa, p.sources["fluid_bulk_modulus_Pa"]
    (1800000000.0, 'Table 2.3 bulk modulus 1.8e9 Pa')
    >>> load_parameters("prototype", {"cylinder_leak_area_m2": {"value": 80.0, "unit": "mm2"}})
    Traceback (most recent call last):
    ...
    ValueError: override: parameter cylinder_leak_area_m2 is given in 'mm2'; it must be SI ('m2')
    """
    doc = _read(path_or_name)
    origin = str(path_or_name)
    values: dict[str, _Entry] = {}
    base = doc.get("base") if isinstance(doc, Mapping) else None
    base_flags: tuple[str, ...] = ()
    if base is not None:
        base_set = load_parameters(base)
        values = {n: (getattr(base_set, n), base_set.sources.get(n, str(base)), (None, 0.0, ())) for n in NAMES}
        base_flags = base_set.flags
    values.update(_entries(doc, origin))
    if overrides:
        values.update(_entries({"parameters": dict(overrides)}, "override"))
    missing = [n for n in NAMES if n not in values]
    if missing:
        raise KeyError(f"{origin}: parameter set lacks {missing} (give them or use 'base: prototype')")
    values, flags = _judge(values)
    return Parameters(**{n: values[n][0] for n in NAMES}, sources={n: values[n][1] for n in NAMES},
                      flags=base_flags + tuple(flags))


def load_ratings() -> dict[str, float]:
    """Datasheet ratings of the prototype (Appendix C), SI, for plausibility checks."""
    doc = _read("prototype")
    return {k: float(v["value"]) for k, v in doc.get("ratings", {}).items()}


def save_parameters(params: Parameters, path: str | Path) -> None:
    """Write a full parameter file (YAML, or JSON by suffix) that :func:`load_parameters` reads."""
    path = Path(path)
    doc = {"name": path.stem, "parameters": {
        n: {"value": getattr(params, n), "unit": SPEC_BY_NAME[n].unit,
            "source": params.sources.get(n, "")} for n in NAMES}}
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    else:
        path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True), encoding="utf-8")
