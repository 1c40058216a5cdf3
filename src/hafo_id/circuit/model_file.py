"""The identified lift model as a file: the ``model`` block of ``identified/transient.json``.

The diagnosis job writes (:func:`model_block`) the whole model it ended with: every
parameter of the rig's set (name -> SI value, the fitted ones at their fitted values)
and the final effects with all their values (fitted, set from the runs, defaults).
``hafo-id simulate --parameters identified/transient.json`` reads it back
(:func:`read_model`) and simulates the identified model with its effects.

The fit's ``sensor.*`` parameters (transducer gain errors) are nuisances of the
measurement, not of the model: they are listed apart (``nuisances``) and never
simulated.
"""

from __future__ import annotations

import json
from pathlib import Path

#: prefix of the fit's measurement nuisances (``identify.transient.SENSOR``)
NUISANCE_PREFIX = "sensor."


def model_block(params, final: dict, candidates: list[dict] | None = None) -> dict:
    """The ``model`` block: ``parameters`` (every name of ``hafo_id.parameters.NAMES``,
    SI, fitted ones at their fitted values), ``units``, ``effects`` (final effect ->
    every parameter value: fitted, else set from the runs by the accepted candidate,
    else the registry's default) and ``nuisances`` (the ``sensor.*`` values, not simulated).

    ``params`` is the rig's parameter set the diagnosis started from; ``final`` the
    diagnosis's ``final`` document (``effects``, ``parameters``); ``candidates`` its
    candidate list (the accepted ones hold the values set from the runs)."""
    from hafo_id.effects import get_effect
    from hafo_id.parameters import NAMES

    fitted = {k: v["value"] for k, v in (final.get("parameters") or {}).items()
              if isinstance(v, dict) and v.get("value") is not None}
    values = {n: float(fitted.get(n, getattr(params, n))) for n in NAMES}
    effects: dict[str, dict[str, float]] = {}
    for name in final.get("effects") or []:
        vals = dict(get_effect(name).defaults())
        for c in candidates or []:
            if c.get("effect") == name and c.get("accepted"):
                vals.update({k: float(p["value"]) for k, p in (c.get("parameters") or {}).items()
                             if isinstance(p, dict) and p.get("fixed") and p.get("value") is not None})
        vals.update({k.split(".", 1)[1]: float(v) for k, v in fitted.items() if k.startswith(f"{name}.")})
        effects[name] = vals
    return {
        "parameters": values,
        "units": {n: params.unit(n) for n in NAMES},
        "effects": effects,
        "nuisances": {k: float(v) for k, v in fitted.items() if k.startswith(NUISANCE_PREFIX)},
        "note": "the identified lift model: every parameter (SI) and the final effects with their values; "
                "nuisances are the transducers' calibration errors (measurement, not model) and are not "
                "simulated",
    }


def is_model_file(path: str | Path) -> bool:
    """Whether ``path`` is a JSON document with a ``model`` block (an identified transient.json)."""
    p = Path(path)
    if p.suffix.lower() != ".json" or not p.is_file():
        return False
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and (isinstance(doc.get("model"), dict) or doc.get("stage") == "transient")


def read_model(path: str | Path, overrides: dict | None = None):
    """``(Parameters, effects, nuisances)`` of the ``model`` block of ``path``.

    ``overrides`` (name -> SI value) replace parameters. A document without a ``model``
    block (a transient.json from before it was written) is refused with what to do."""
    from hafo_id.parameters import load_parameters

    doc = json.loads(Path(path).read_text())
    model = doc.get("model") if isinstance(doc, dict) else None
    if not isinstance(model, dict) or not isinstance(model.get("parameters"), dict):
        raise ValueError(f"{path}: no 'model' block (the full parameter set and effects); "
                         "re-run the diagnosis (rule diagnose_dataset) to write it")
    entries = {k: {"value": v, "source": f"{path} (identified)"} for k, v in model["parameters"].items()}
    params = load_parameters("prototype", {**entries, **(overrides or {})})
    effects = {k: dict(v) for k, v in (model.get("effects") or {}).items()}
    return params, effects, dict(model.get("nuisances") or {})
