"""The diagnosis jobs of the workflow (rules ``diagnose_*``): transient validation and
closing the loop.

Per lift-test dataset: build the baseline model from the dataset's metadata (the
rig's geometry, fluid, valves), the identified pump and motor, and the leakage
stage's orifice area as the starting value; run ``selection.diagnose``; write
``identified/transient/<id>.json``, ``diagnosis/<id>.json`` and the per-run
metrics.  The combining step copies the primary dataset's documents to the
results contract's ``identified/transient.json`` and ``diagnosis.json`` and
concatenates ``validation_metrics.csv``.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

import pandas as pd

from hafo_id import __version__
from hafo_id.io.atomic import atomic_path
from hafo_id.io.contract import LIFT_PARAMETERS
from hafo_id.io.dataset import load_processed
from hafo_id.io.results import finite_json, provenance, write_csv, write_json

log = logging.getLogger(__name__)

METRIC_COLUMNS = ["dataset", "run", "model", "split", "velocity_nrmse", "pressure_nrmse",
                  "velocity_ss_error_rel", "pressure_ss_error_rel", "pressure_rise_time_error_s"]


def lift_parameters(meta_si: dict, pump_doc: dict | None = None, motor_doc: dict | None = None):
    """The prototype parameter set specialised to a lift rig and its identified parts.

    Geometry, fluid and valves come from the lift test's ``dataset.yaml``; the pump's
    volumetric and mechanical efficiencies from the pump stage (eqs 2.13-2.16); the
    rest from the datasheets (Table 2.3, Appendix C).
    """
    from hafo_id.parameters import load_parameters

    o: dict[str, float] = {}
    for section, key, dst, factor in LIFT_PARAMETERS:  # ingest.json "fallbacks" lists the rest
        if key in meta_si.get(section, {}):
            o[dst] = meta_si[section][key] * factor
    o.update(_pump_efficiencies(pump_doc))
    return load_parameters("prototype", o)


def _pump_efficiencies(pump_doc: dict | None) -> dict[str, dict]:
    """The lift model's pump efficiencies from the pump stage, as loader entries that
    say what noise explains (stderr; allowance from the stand's calibration accuracy)
    and carry the pump stage's flags (a value it clipped to its physical range)."""
    params = (pump_doc or {}).get("parameters", {})
    vol, mech = params.get("eta_vol"), params.get("eta_mech")
    if not isinstance(vol, dict) or vol.get("value") is None:
        return {}
    from hafo_id.identify import DEFAULT_GAIN_ACCURACY

    # the pump stage records its instruments' accuracy; an older document does not
    acc = (pump_doc or {}).get("instrument_accuracy_rel") or {}
    acc = {k: acc.get(k, DEFAULT_GAIN_ACCURACY) for k in ("eta_vol", "eta_total")}
    src = f"the pump stage (dataset {', '.join(pump_doc.get('datasets') or []) or 'unknown'})"

    def entry(value, stderr, rel, flags):
        return {"value": value, "stderr": stderr, "allowance": abs(value) * float(rel),
                "flags": list(flags or []), "source": src}

    out = {"pump_volumetric_efficiency": entry(vol["value"], vol.get("stderr"), acc.get("eta_vol"),
                                               vol.get("flags"))}
    if isinstance(mech, dict) and mech.get("value") is not None:
        v, m = vol["value"], mech["value"]
        se_v, se_m = vol.get("stderr"), mech.get("stderr")
        se = (abs(v * m) * math.hypot(se_v / v, se_m / m)
              if se_v is not None and se_m is not None and v and m else None)
        out["pump_total_efficiency"] = entry(v * m, se, acc.get("eta_total"), mech.get("flags"))
    return out


def flagged_inputs(params) -> dict[str, dict]:
    """The lift model's parameters that loading flagged (clipped to their physical
    range): the value the model used, its source and the flags, for the reports."""
    from hafo_id.parameters import NAMES

    out = {}
    for name in NAMES:
        mine = [f for f in params.flags if f.startswith((f"{name} (from ", f"parameter {name} "))]
        if mine:
            out[name] = {"value": getattr(params, name), "unit": params.unit(name),
                         "source": params.sources.get(name, ""), "clipped": any("clipped" in f for f in mine),
                         "flags": mine}
    return out


def baseline_spec(params, leakage_doc: dict | None):
    """Baseline free parameters (a ``ModelSpec``), starting from the leakage stage's
    mean orifice area."""
    from hafo_id.identify.transient import BASELINE_FREE, FreeParameter, ModelSpec

    free = list(BASELINE_FREE)
    areas = [v["value"] for k, v in (leakage_doc or {}).get("parameters", {}).items()
             if k.startswith("orifice_area_") and k.endswith("rpm_m2") and v.get("value")]
    if areas:
        # a starting value: inside the fit's bounds (an area the leakage stage clipped to 0 is no start)
        a0 = min(max(sum(areas) / len(areas), free[0].lower), free[0].upper)
        free[0] = FreeParameter(free[0].name, a0, free[0].lower, free[0].upper, free[0].unit)
    bulk = params.fluid_bulk_modulus_Pa
    free[1] = FreeParameter(free[1].name, min(bulk, free[1].upper), free[1].lower, free[1].upper, free[1].unit)
    return ModelSpec(params, {}, tuple(free))


#: the channels the diagnosis compares the model with (``diagnosis.json`` ``channels_used``)
CHANNELS_USED = ("position", "pressure_rod")


def run_diagnosis_stage(processed_dataset_dir, pump_json, motor_json, leakage_json, out_transient,
                        out_diagnosis, out_metrics, config: dict | None = None,
                        out_traces=None) -> dict:
    from hafo_id.diagnose.selection import Settings, diagnose
    from hafo_id.identify.transient import prepare_runs

    cfg = dict(config or {})
    ds = load_processed(processed_dataset_dir)
    pump_doc = json.loads(Path(pump_json).read_text()) if pump_json else None
    motor_doc = json.loads(Path(motor_json).read_text()) if motor_json else None
    leak_doc = json.loads(Path(leakage_json).read_text()) if leakage_json else None
    params = lift_parameters(ds.metadata_si, pump_doc, motor_doc)
    runs = prepare_runs([ds], cfg.get("velocity_window_s", 0.25))
    settings = Settings.from_config(cfg)
    t0 = time.perf_counter()

    def progress(msg):
        print(f"[diagnosis {ds.id}] {msg} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    from hafo_id.diagnose.candidates import nuisance_priors

    doc = diagnose(baseline_spec(params, leak_doc), runs, settings, progress,
                   priors=nuisance_priors(ds.metadata_si, params))
    recorded = sorted({c for r in ds.runs for c in (getattr(r, "channels", None) or [])})
    doc["channels_used"] = list(CHANNELS_USED)
    doc["channels_recorded"] = recorded
    unused = [c for c in recorded if c not in CHANNELS_USED]
    if unused:
        doc["channels_note"] = (f"recorded but not used by the diagnosis yet: {', '.join(unused)} "
                                "(the model is driven by the commanded speed and compared on position "
                                "and rod pressure only)")
    per_run = pd.DataFrame(doc.pop("per_run"))
    traces = doc.pop("traces")
    metrics = per_run.reindex(columns=METRIC_COLUMNS + [c for c in per_run.columns if c not in METRIC_COLUMNS])
    prov = provenance([ds], cfg)
    diagnosis = {"dataset": ds.id, **doc, "input_flags": list(params.flags), "provenance": prov}
    from hafo_id.circuit.model_file import (
        model_block,  # the model for `hafo-id simulate --parameters`
    )

    transient = {
        "stage": "transient",
        "datasets": [ds.id],
        "model": model_block(params, doc["final"], doc.get("candidates")),
        "effects": doc["final"]["effects"],
        "parameters": doc["final"]["parameters"],
        "fit": doc["final"]["fit"],
        "flags": list(doc["final"]["flags"]) + [f"lift model input: {f}" for f in params.flags],
        "inputs": flagged_inputs(params),
        "baseline": {"parameters": doc["baseline"]["parameters"], "fit": doc["baseline"]["fit"]},
        "split": doc["split"],
        "provenance": prov,
        "package_version": __version__,
    }
    write_csv(out_metrics, metrics)
    if out_traces:
        write_traces(out_traces, traces)
    write_json(out_diagnosis, finite_json(diagnosis))
    write_json(out_transient, finite_json(transient))
    return diagnosis


def combine_diagnosis(transients: list, diagnoses: list, metrics: list, primary: str | None,
                      out_transient, out_diagnosis, out_metrics) -> None:
    """Copy the primary lift dataset's documents into the results contract's places."""
    by_id = {Path(p).stem: p for p in diagnoses}
    main = primary if primary in by_id else sorted(by_id)[0]
    diag = json.loads(Path(by_id[main]).read_text())
    diag["all_datasets"] = sorted(by_id)
    write_json(out_diagnosis, diag)
    tr_by_id = {Path(p).stem: p for p in transients}
    tr = json.loads(Path(tr_by_id[main]).read_text())
    tr["by_dataset"] = {k: json.loads(Path(v).read_text()) for k, v in tr_by_id.items()}
    write_json(out_transient, tr)
    frames = [pd.read_csv(p) for p in metrics]
    write_csv(out_metrics, pd.concat(frames, ignore_index=True))


def write_traces(path, traces: list[dict]) -> None:
    """Measured and simulated (baseline, final) signals of every run, long format."""
    import numpy as np

    frames = []
    for tr in traces:
        n = len(tr["time_s"])
        frames.append(pd.DataFrame({k: (np.asarray(v) if np.ndim(v) else np.repeat(v, n))
                                    for k, v in tr.items()}))
    with atomic_path(path) as tmp:
        pd.concat(frames, ignore_index=True).to_parquet(tmp, index=False)
