"""``hafo-id new-dataset --kind KIND DIR``: a dataset folder to fill in.

Writes ``DIR/dataset.yaml`` with every key the raw-data contract allows for the kind,
each with a comment, and ``DIR/run_01.csv``, a header-only example of a run file.
Everything comes from the contract's tables (``hafo_id.io.contract``: ``SCHEMA``,
``COLUMNS``, ``RUN_KEYS``, ``LIFT_OPTIONAL``), so the template cannot drift from what
``hafo-id validate`` checks.  The keys a valid dataset must state are written with an
example value to replace; every optional key is written commented out, with its unit
choices and, where the pipeline has one, the default it uses when the key is left out.
Fill the CSV with samples, replace the example values, and ``hafo-id validate DIR``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hafo_id.io.contract import (
    COLUMNS,
    COMMON_KEYS,
    KINDS,
    LIFT_OPTIONAL_BY_KEY,
    RUN_KEYS,
    SCHEMA,
    SlopeKey,
    UnitKey,
)
from hafo_id.io.units import UNITS

RUN_FILE = "run_01.csv"
#: SI units of dataset.yaml keys that are not column units (``io.dataset.METADATA_UNITS``)
_SI_METADATA_UNITS = ("m2", "m3", "kg", "kg_m3", "m2_s", "m3_rev", "Hz", "steps_s")

#: what a common key means (the rest is said by the key's unit and place)
_MEANING = {"id": "the dataset id: the folder's name (lower case, digits, - and _)",
            "kind": "the kind of record", "description": "what was recorded, in words",
            "date": "the date of the record (YYYY-MM-DD)", "source": "where the record comes from",
            "generator": "the program that wrote the record, if one did", "file": "the run's CSV file",
            "direction": "rotation direction: cw or ccw", "runs": "one entry per run file",
            "characterization": "the ids of the motor and pump datasets of this rig"}


def _si_unit(category: str) -> str:
    """The unit suffix written in the template for a category: SI where the contract has it."""
    units = [u for u in UNITS.values() if u.quantity == category]
    si = [u.suffix for u in units if u.factor == 1.0]
    return (si or [u.suffix for u in units])[0]


def _required(kind: str) -> set[str]:
    """Dotted keys a valid dataset of ``kind`` must state, from the contract: the common
    keys, the run keys, and for every required voltage channel its calibration."""
    req = {k for k in COMMON_KEYS if k != "runs"}
    for spec in COLUMNS[kind]:
        if spec.required and spec.categories == ("voltage",):
            req |= {f"calibration.{spec.quantity}.volts_at_zero", f"calibration.{spec.quantity}.slope"}
    return req


def _yaml_number(v: float) -> str:
    """A number YAML reads as a number (``4.0e-07``: YAML 1.1 wants a point in the mantissa)."""
    text = f"{v:.6g}"
    mant, e, exp = text.partition("e")
    return f"{mant if '.' in mant else mant + '.0'}e{exp}" if e else text


def _prototype_examples(kind: str) -> dict[str, str]:
    """Example values of the rig keys the lift-test model reads (``contract.LIFT_PARAMETERS``:
    dataset.yaml key -> model parameter): the prototype's values (Table 2.3), SI."""
    if kind not in ("lift_test", "pump_stand"):
        return {}
    from hafo_id.io.contract import LIFT_PARAMETERS
    from hafo_id.parameters import load_parameters

    proto = load_parameters("prototype")
    out = {}
    for section, key, param, factor in LIFT_PARAMETERS:
        if kind == "pump_stand" and section != "pump":
            continue
        out[f"{section}.{key}"] = (f"{_yaml_number(getattr(proto, param) / factor)}  # replace: the prototype's value "
                       f"(Table 2.3, parameter {param})")
    return out


def _example(kind: str, dotted: str, dataset_id: str) -> str | None:
    """The value written for a key a valid dataset must state; None for an optional key."""
    proto = _prototype_examples(kind)
    if dotted in proto:
        return proto[dotted]
    if dotted == "subject.mass_kg" and kind == "gait":
        return "1.0  # replace: the subject's mass"
    if dotted not in _required(kind):
        return None
    if dotted == "id":
        return dataset_id
    if dotted == "kind":
        return kind
    if dotted == "description":
        return '"replace: what was recorded"'
    if dotted == "date":
        return "2000-01-01  # replace: the date of the record (YYYY-MM-DD)"
    if dotted.endswith(".volts_at_zero"):
        return "0.0  # replace: the sensor's output at zero"
    return "1.0  # replace: the calibration slope"


def _lines(kind: str, schema: dict, prefix: str, indent: int, dataset_id: str) -> list[str]:
    out: list[str] = []
    pad = "  " * indent
    for key, sub in schema.items():
        if key == "runs":
            continue
        if isinstance(key, UnitKey | SlopeKey):
            names = key.names()
            cat = key.units
            proto = _prototype_examples(kind)
            si = [n for n, u in zip(names, key.units, strict=True)
                  if (u in UNITS and UNITS[u].factor == 1.0) or u in _SI_METADATA_UNITS]
            known = [n for n in names if any(k == f"{prefix}{n}" or k.startswith(f"{prefix}{n}.")
                                             for k in proto)]
            name = (known or si or names)[0]
            dotted = f"{prefix}{'slope' if isinstance(key, SlopeKey) else name}"
            note = f"unit: one of {', '.join(cat)} ({key.text()})"
        else:
            name = str(key)
            dotted = f"{prefix}{name}"
            note = _MEANING.get(name, "")
        opt = LIFT_OPTIONAL_BY_KEY.get(f"{prefix}{name}") if kind == "lift_test" else None
        if opt is not None:
            unit = "" if opt.unit == "1" else f" {opt.unit}"
            note = f"{opt.description}; {opt.range_text()}; default {opt.default:g}{unit} when left out"
        if isinstance(sub, dict):
            inner = _lines(kind, sub, f"{prefix}{name}.", indent + 1, dataset_id)
            active = any(not ln.lstrip().startswith("#") for ln in inner)
            head = f"{pad}{name}:" + (f"  # {note}" if note else "")
            out.append(head if active else f"{pad}# {name}:" + (f"  # {note}" if note else ""))
            out += inner
        elif _example(kind, dotted, dataset_id) is not None:
            value = _example(kind, dotted, dataset_id)
            sep = "; " if "#" in value else "  # "
            out.append(f"{pad}{name}: {value}" + (f"{sep}{note}" if note and note not in value else ""))
        else:
            out.append(f"{pad}# {name}:" + (f"  # optional: {note}" if note else "  # optional"))
    return out


def _run_lines(kind: str) -> list[str]:
    out = ["runs:  # one entry per run file", f"  - file: {RUN_FILE}  # the run's CSV file"]
    run_schema = SCHEMA[kind]["runs"][0]
    required = {p for p, _cat in RUN_KEYS[kind]}
    for key in run_schema:
        if key == "file":
            continue
        if isinstance(key, UnitKey):
            note = f"unit: one of {', '.join(key.units)} ({key.text()})"
            if key.prefix in required:
                out.append(f"    {key.names()[0]}: 1  # replace; {note}")
            else:
                out.append(f"    # {key.names()[0]}:  # optional; {note}")
        elif kind == "dynamometer" and key == "direction":
            out.append("    direction: cw  # replace: cw or ccw, the rotation direction")
        else:
            out.append(f"    # {key}:  # optional: {_MEANING.get(str(key), '')}".rstrip())
    return out


def dataset_yaml(kind: str, dataset_id: str) -> str:
    """The commented ``dataset.yaml`` template of ``kind`` (from ``contract.SCHEMA``)."""
    head = [f"# dataset.yaml of a {kind} dataset, written by `hafo-id new-dataset` from the raw-data",
            "# contract (docs/raw-data-format.md). Replace every example value marked 'replace';",
            "# uncomment an optional key to state it. Then: hafo-id validate <this folder>"]
    body = _lines(kind, SCHEMA[kind], "", 0, dataset_id)
    return "\n".join(head + body + _run_lines(kind)) + "\n"


def csv_header(kind: str) -> str:
    """The header of a run file: time, then the required columns (``contract.COLUMNS``)."""
    cols = ["time_s"] + [f"{c.quantity}_{_si_unit(c.categories[0])}" for c in COLUMNS[kind] if c.required]
    return ",".join(cols) + "\n"


def add_arguments(parser) -> None:
    parser.add_argument("directory", type=Path,
                        help="the dataset folder to create; its name is the dataset id")
    parser.add_argument("--kind", choices=KINDS, required=True, help="the kind of record")
    parser.add_argument("--force", action="store_true", help="overwrite an existing dataset.yaml")


def run(args) -> int:
    folder: Path = args.directory
    target = folder / "dataset.yaml"
    if target.exists() and not args.force:
        print(f"hafo-id new-dataset: {target} already exists (give --force to overwrite it)",
              file=sys.stderr)
        return 1
    folder.mkdir(parents=True, exist_ok=True)
    target.write_text(dataset_yaml(args.kind, folder.resolve().name))
    (folder / RUN_FILE).write_text(csv_header(args.kind))
    print(f"wrote {target} and {folder / RUN_FILE} (header only): fill in the samples and the "
          f"values marked 'replace', then run: hafo-id validate {folder}")
    return 0
