"""The identification jobs of the workflow (rules ``identify_*``): per dataset, then combined.

Each stage first runs once per dataset (``<processed_dir>/identified/<stage>/<id>.json``
and its points table), so adding a dataset re-runs only that dataset's job; a cheap
combining step then writes the results contract's ``identified/<stage>.json`` and
``<reports_dir>/tables/<stage>_points.csv``.

The combined document's ``parameters`` are those of the *primary* dataset — the
one the lift tests were characterised with (``characterization`` in their
metadata), or the only/first dataset of the kind — and ``by_dataset`` holds every
dataset's own document.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import pandas as pd

from hafo_id import __version__
from hafo_id.io.dataset import load_processed
from hafo_id.io.results import finite_json, provenance, write_csv, write_json

log = logging.getLogger(__name__)


def run_component_stage(stage: str, processed_dataset_dir: str | Path, out_json: str | Path,
                        out_points: str | Path, config: dict | None = None) -> dict:
    """Identify one dataset for ``stage`` ('motor' or 'pump')."""
    from hafo_id.identify.motor import identify_motor
    from hafo_id.identify.pump import identify_pump

    func = {"motor": identify_motor, "pump": identify_pump}[stage]
    ds = load_processed(processed_dataset_dir)
    t0 = time.perf_counter()
    doc, points = func([ds])
    doc = finite_json(doc)
    doc["provenance"] = provenance([ds], config)
    doc["elapsed_s"] = time.perf_counter() - t0
    log.info("%s stage on %s: %.2f s", stage, ds.id, doc["elapsed_s"])
    write_csv(out_points, points)
    write_json(out_json, doc)
    return doc


def run_leakage_stage(processed_dataset_dir: str | Path, pump_json: str | Path,
                      out_json: str | Path, out_runs: str | Path, out_by_speed: str | Path,
                      config: dict | None = None) -> dict:
    """Leakage areas of one lift-test dataset, with the pump that characterised it."""
    from hafo_id.identify.leakage import identify_leakage

    ds = load_processed(processed_dataset_dir)
    pump_doc = json.loads(Path(pump_json).read_text())
    cfg = config or {}
    t0 = time.perf_counter()
    doc, runs, by_speed = identify_leakage(
        [ds], {ds.id: pump_doc}, c_d=cfg.get("discharge_coefficient", 0.7),
        calibration_rel=cfg.get("calibration_uncertainty_rel", 0.005))
    doc = finite_json(doc)
    doc["pump_dataset"] = pump_doc.get("datasets")
    doc["provenance"] = provenance([ds], config)
    doc["elapsed_s"] = time.perf_counter() - t0
    write_csv(out_runs, runs)
    write_csv(out_by_speed, by_speed)
    write_json(out_json, doc)
    return doc


def combine(stage: str, docs: list[str | Path], primary: str | None, out_json: str | Path,
            tables: dict[str | Path, list[str | Path]] | None = None) -> dict:
    """Combine per-dataset documents into ``identified/<stage>.json`` (and tables).

    ``tables`` maps an output CSV to the per-dataset CSVs it concatenates.
    """
    loaded = [json.loads(Path(p).read_text()) for p in docs]
    by_id = {d["datasets"][0]: d for d in loaded}
    if not by_id:
        raise ValueError(f"no {stage} results to combine")
    main_id = primary if primary in by_id else sorted(by_id)[0]
    main = by_id[main_id]
    out = {
        "stage": stage,
        "datasets": sorted(by_id),
        "primary_dataset": main_id,
        "parameters": main["parameters"],
        "fit": main["fit"],
        "flags": [f for d in loaded for f in d.get("flags", [])],
        "provenance": {
            "raw_sha256": {k: v for d in loaded for k, v in d["provenance"]["raw_sha256"].items()},
            "package_version": __version__,
            "config": main["provenance"].get("config", {}),
        },
        "by_dataset": by_id,
    }
    for key, value in main.items():  # everything else the primary's document holds
        out.setdefault(key, value)
    for target, parts in (tables or {}).items():
        frames = [pd.read_csv(p) for p in parts]
        write_csv(target, pd.concat(frames, ignore_index=True) if frames else pd.DataFrame())
    write_json(out_json, out)
    return out


def combine_leakage(docs: list[str | Path], run_tables: list[str | Path], primary: str | None,
                    out_json: str | Path, out_runs: str | Path, out_by_speed: str | Path) -> dict:
    """Combine lift-test datasets: every run in ``leakage_areas.csv``; every dataset's
    per-speed means (Table 2.4's "simulation area") in ``leakage_areas_by_speed.csv``,
    each under its dataset (rigs of different hardware are never averaged together);
    the parameters are the primary lift-test dataset's (the prototype's)."""
    out = combine("leakage", docs, primary, out_json, {out_runs: run_tables})
    frames = []
    for runs_csv in map(Path, run_tables):
        ds_id = runs_csv.name.removesuffix("_areas.csv")
        frame = pd.read_csv(runs_csv.with_name(f"{ds_id}_areas_by_speed.csv"))
        if "dataset" not in frame.columns:  # written before the table named its dataset
            frame.insert(0, "dataset", ds_id)
        frames.append(frame)
    write_csv(out_by_speed, pd.concat(frames, ignore_index=True))
    return out
