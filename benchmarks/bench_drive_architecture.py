"""Benchmark: the drive's current limit read in one architecture or in two, or under
two load laws.

    python benchmarks/bench_drive_architecture.py WORK_DIR [--limit N] [--compare load]

``WORK_DIR`` is a Monte-Carlo benchmark's work directory (``benchmarks/diagnosis_mc``,
``work_dir``): one folder per scenario with the plant's ``truth.json``, the processed
lift dataset and the diagnosis's ``transient.json``.  For every scenario whose lift
runs carry the speed monitor, the drive is identified again
(``hafo_id.identify.drive.identify_drive``) against the recorded speed, loaded by the
pump pressure difference of the identified hydraulic model (read back from its
``transient.json``), twice in the same process:

* ``voltage``: the thesis's drive only (the pipeline before the cascade was added);
* ``both``: the thesis's drive and the cascaded (current-mode) one, the lower BIC kept.

Scored against the plant's mapping (``truth.json``, ``registry_terms``): whether the
limit is named where the plant's is above its floor (``truth``) and not where it is
``absent``; the fitted limit over the plant's (``motor_current_limit_A``); whether
the 95 % interval covers the plant's value; the architecture chosen; seconds per
identification.  The hydraulic model is the diagnosis's as it stands in ``WORK_DIR``
(the drive's inputs are the same for both readings: a paired comparison).  The JSON
goes to ``benchmarks/results/drive_architecture.json``.

``--compare load``: both architectures each time, the load read two ways
(``benchmarks/results/drive_load.json``):

* ``nominal``: eq. (2.16) with the nominal mechanical efficiency (before 2026-12-24);
* ``characterised``: the pump stage's torque law at the run's oil, the motor stage's
  viscous drag added (``hafo_id.identify.drive.load_torque_terms``).
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import report  # noqa: E402

from hafo_id.circuit.model_file import read_model  # noqa: E402
from hafo_id.diagnose.benchmark import wilson95  # noqa: E402
from hafo_id.diagnose.jobs import PUMP_TORQUE_PARTS, characterised_parts  # noqa: E402
from hafo_id.identify.drive import drive_runs_for, identify_drive, reported_limit  # noqa: E402
from hafo_id.identify.transient import CurrentOutput, prepare_runs  # noqa: E402
from hafo_id.io.dataset import load_processed  # noqa: E402

KEY = "motor_torque_limit.current_limit_A"
#: the lift model's drag-law parameters (``diagnose.jobs.PUMP_TORQUE_PARTS`` and the motor's viscous drag)
LAW = (*(name for _, name in PUMP_TORQUE_PARTS), "motor_friction_viscous_Nm_s_rad")


def scenario_inputs(folder: Path):
    """``(truth_term, params, effects, speed_gain, lift runs)`` or None without a speed channel."""
    truth = json.loads((folder / "truth.json").read_text())
    lift = next(iter(glob.glob(str(folder / "processed" / "lift-*"))), None)
    model = next(iter(glob.glob(str(folder / "processed" / "identified" / "transient" / "lift-*.json"))), None)
    if lift is None or model is None:
        return None
    ds = load_processed(lift)
    pump = next(iter(glob.glob(str(folder / "processed" / "identified" / "pump" / "*.json"))), None)
    motor = next(iter(glob.glob(str(folder / "processed" / "identified" / "motor" / "*.json"))), None)
    pump_doc = json.loads(Path(pump).read_text()) if pump else None
    motor_doc = json.loads(Path(motor).read_text()) if motor else None
    current = CurrentOutput.from_stages(pump_doc, motor_doc)
    runs = prepare_runs([ds], 0.25, current_output=current, speed_input=True)
    if not runs or any(r.experiment.speed_input is None for r in runs):
        return None
    # the characterised shaft load (pump torque law, motor viscous drag) the lift model
    # takes from the stages; a chain diagnosed before the lift model carried it has
    # none in its model block, so it is taken from the stage documents
    parts = characterised_parts(pump_doc, motor_doc)["parameters"]
    law = {k: {f: parts[k][f] for f in ("value", "stderr", "allowance", "flags", "source")}
           for k in (*LAW, "pump_total_efficiency") if k in parts}
    params, effects, nuisances = read_model(model)
    if not any(getattr(params, k) for k in LAW):
        params, effects, nuisances = read_model(model, law)
    effects.pop("motor_torque_limit", None)  # the hydraulic fit is driven by the speed: no drive in it
    split = json.loads(Path(model).read_text()).get("split") or {}
    test = set(split.get("test") or [])
    runs = [r for r in runs if r.name not in test]  # the selection runs, as in the diagnosis
    term = truth["lift_truth"]["registry_terms"]["drive_current_limit"]
    return term, params, effects, 1.0 + float(nuisances.get("sensor.speed_gain_error", 0.0)), runs, current


def score(doc: dict, term: dict) -> dict:
    named = doc["selected"] == ["motor_torque_limit"]
    entry = reported_limit(doc)  # as diagnosis.json reports it (a rival architecture widens it)
    out = {"named": named, "architecture": doc.get("architecture", "voltage"),
           "delta_bic": doc["delta_bic"], "limit_A": entry["value"], "interval95": entry["interval95"],
           "rival": (doc.get("rival") or {}).get("architecture"),
           "architecture_delta_bic": doc.get("architecture_delta_bic"),
           "architectures": doc.get("architectures")}
    truth_value = (term.get("parameters") or {}).get(KEY)
    if truth_value:
        out["ratio"] = out["limit_A"] / truth_value
        iv = out["interval95"]
        out["covered"] = None if iv is None else bool(
            (iv[0] is None or iv[0] <= truth_value) and (iv[1] is None or truth_value <= iv[1]))
    return out


def summarise(rows: list[dict], reading: str) -> dict:
    truth = [r for r in rows if r["status"] == "truth"]
    absent = [r for r in rows if r["status"] == "absent"]
    named = sum(r[reading]["named"] for r in truth)
    false = sum(r[reading]["named"] for r in absent)
    ratios = [r[reading]["ratio"] for r in truth if r[reading]["named"]]
    cov = [r[reading]["covered"] for r in truth if r[reading]["named"] and r[reading].get("covered") is not None]
    every = [r[reading]["limit_A"] / r["truth_A"] for r in rows
             if r[reading]["named"] and r.get("truth_A") and r[reading].get("limit_A")]
    return {
        "recall": f"{named}/{len(truth)}", "recall_wilson95": wilson95(named, len(truth)),
        "false_named": f"{false}/{len(absent)}", "false_wilson95": wilson95(false, len(absent)),
        "limit_ratio_median": float(np.median(ratios)) if ratios else None,
        "limit_ratio_range": [float(min(ratios)), float(max(ratios))] if ratios else None,
        "coverage95": f"{sum(cov)}/{len(cov)}", "coverage_wilson95": wilson95(sum(cov), len(cov)),
        # every scenario with a plant limit (the nominal clamp of the neutral ones too)
        "limit_ratio_all_median": float(np.median(every)) if every else None,
        "limit_ratio_all_range": [float(min(every)), float(max(every))] if every else None,
        "n_all": len(every),
        "architectures": {a: sum(r[reading]["architecture"] == a for r in rows) for a in ("voltage", "current")},
        "seconds_mean": float(np.mean([r[reading]["seconds"] for r in rows])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work_dir", type=Path)
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--compare", choices=("architecture", "load"), default="architecture")
    a = ap.parse_args()
    if a.compare == "load":
        readings = (("nominal", ("voltage", "current"), False), ("characterised", ("voltage", "current"), True))
    else:
        readings = (("voltage", ("voltage",), False), ("both", ("voltage", "current"), False))
    folders = sorted(p for p in a.work_dir.glob("*/mc-*") if p.is_dir())
    if a.limit:
        folders = folders[: a.limit]
    rows = []
    for folder in folders:
        got = scenario_inputs(folder)
        if got is None:
            continue
        term, params, effects, gain, runs, current = got
        druns = {law: drive_runs_for(params, effects, gain, runs, law) for law in (False, True)}
        row = {"scenario": folder.name.split("-")[0] + "-" + folder.name.split("-")[1], "status": term["status"],
               "truth_A": (term.get("parameters") or {}).get(KEY)}
        for reading, archs, law in readings:
            t0 = time.perf_counter()
            doc = identify_drive(params, druns[law], architectures=archs)
            row[reading] = {**score(doc, term), "seconds": time.perf_counter() - t0}
        rows.append(row)
        print(json.dumps(row), flush=True)
    result = {"work_dir": str(a.work_dir), "n_scenarios": len(rows),
              **{r[0]: summarise(rows, r[0]) for r in readings}, "rows": rows}
    report("drive_architecture" if a.compare == "architecture" else "drive_load", result)


if __name__ == "__main__":
    main()
