"""The design jobs of the workflow (rules ``design_*`` in ``workflow/rules/design.smk``).

Each job computes and writes its tables and returns what its figure is drawn from;
the figures are drawn by ``hafo_id.report.figures_design``, called by the job's
script in ``workflow/scripts/design_*.py``.  The dependency runs one way: ``report``
reads what ``design`` computes, ``design`` never imports ``report``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hafo_id.design.explore import run_study_point
from hafo_id.design.inverse import comparison_peak_table, thesis_comparisons, write_peak_table_csv
from hafo_id.design.optimise import (
    OBJECTIVES,
    PROTOTYPE,
    THESIS_RECOMMENDATION,
    DesignSpace,
    GaitDemand,
    Limits,
    LossModel,
    compare_with_recommendation,
    demand_from_gait,
    evaluate,
    feasible_region_summary,
    minimise,
    nondominated,
    pareto_front,
    row_dict,
    sweep_point,
    sweep_table,
    thesis_constrained_space,
)
from hafo_id.io.units import PSI_PA

#: the columns of an exploration point's trace CSV.
TRACE_COLUMNS = ["time_s", "pressure_rod_Pa", "pressure_cap_Pa", "velocity_m_s",
                 "pump_flow_m3_s", "flow_check_cap_m3_s", "motor_torque_Nm", "motor_speed_rad_s"]


def load_gait_demand(processed_dataset_dir) -> tuple[pd.DataFrame, GaitDemand]:
    """The first run of an ingested ``gait`` dataset: its SI frame and its demand."""
    from hafo_id.io.dataset import load_processed

    ds = load_processed(processed_dataset_dir)
    if ds.kind != "gait":
        raise ValueError(f"dataset {ds.id} is of kind {ds.kind!r}, the design rules need a gait")
    frame = ds.runs[0].frame
    return frame, demand_from_gait(frame, label=ds.id)


def settings_objects(settings: Mapping[str, Any]) -> tuple[Limits, LossModel]:
    """``Limits`` and ``LossModel`` from the workflow's ``design:`` settings."""
    limits = Limits(
        pressure_rating_Pa=float(settings.get("pressure_rating_psi", 2000.0)) * PSI_PA,
        supply_voltage_V=float(settings.get("supply_voltage_V", 24.0)),
    )
    losses = LossModel(include_inertia=bool(settings.get("include_rotor_inertia", False)))
    return limits, losses


def _grid(spec: Mapping[str, Any], factor: float = 1.0, log: bool = False) -> np.ndarray:
    lo, hi, n = float(spec["min"]) * factor, float(spec["max"]) * factor, int(spec["n"])
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


def run_requirements(processed_dataset_dir, out_csv) -> dict[str, dict[str, pd.DataFrame]]:
    """Job ``design_requirements``: the peak table; returns the thesis's comparisons
    (``inverse.thesis_comparisons``), which Figs 3.2-3.7 draw."""
    frame, _ = load_gait_demand(processed_dataset_dir)
    comparisons = thesis_comparisons(frame)
    write_peak_table_csv(comparison_peak_table(comparisons), out_csv)
    return comparisons


def run_sweep_point(processed_dataset_dir, params: Mapping[str, Any], settings, out_json):
    """Job ``design_sweep_point``: ``optimise.sweep_point`` for one Paramspace row."""
    t0 = time.perf_counter()
    _, demand = load_gait_demand(processed_dataset_dir)
    limits, losses = settings_objects(settings)
    result = sweep_point(
        params,
        demand,
        _grid(settings["moment_arm_cm"], 0.01),
        _grid(settings["motor_torque_Nm"], log=True),
        limits,
        losses,
    )
    result["elapsed_s"] = time.perf_counter() - t0
    Path(out_json).parent.mkdir(parents=True, exist_ok=True)
    Path(out_json).write_text(json.dumps(result, indent=1, sort_keys=True))
    return result


def run_sweep_collect(json_paths: Sequence[str], out_csv) -> pd.DataFrame:
    """Job ``design_sweep_collect``: one CSV of every sweep point's designs."""
    table = sweep_table([json.loads(Path(p).read_text()) for p in json_paths])
    Path(out_csv).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out_csv, index=False, float_format="%.6g", lineterminator="\n")
    return table


def run_pareto(processed_dataset_dir, sweep_csv, settings, out_csv, out_summary) -> dict[str, Any]:
    """Job ``design_pareto``: the continuous Pareto front (LHS + epsilon constraint)
    merged with the sweep, the thesis-constrained optima and the feasible region
    summary (JSON).

    Returns what the Pareto figure (``figures_design.pareto_figure``) draws:
    ``summary``, ``sample``, ``sweep``, ``front``, ``optima`` and ``prototype``.
    """
    t0 = time.perf_counter()
    _, demand = load_gait_demand(processed_dataset_dir)
    limits, losses = settings_objects(settings)
    space = DesignSpace(limits=limits, losses=losses)
    pcfg = settings.get("pareto", {})
    sample, front = pareto_front(
        space, demand, n_samples=int(pcfg.get("n_samples", 20000)),
        n_levels=int(pcfg.get("n_levels", 10)), seed=int(pcfg.get("seed", 0)),
    )
    t_front = time.perf_counter() - t0
    sweep = pd.read_csv(sweep_csv)
    sweep_feas = sweep[sweep["feasible"].astype(bool)].copy()
    sweep_feas["source"] = "sweep"
    merged = pd.concat([front, sweep_feas[front.columns.intersection(sweep_feas.columns)]],
                       ignore_index=True)
    merged = merged[nondominated(merged[list(OBJECTIVES)].to_numpy())].sort_values("mass_kg")
    tspace = replace(thesis_constrained_space(), limits=replace(
        limits, pressure_rating_Pa=2000.0 * PSI_PA), losses=losses)
    optima = {
        obj: minimise(tspace, demand, objective=obj, seed=int(pcfg.get("seed", 0)))
        for obj in OBJECTIVES
    }
    prototype = evaluate(PROTOTYPE, demand, limits, losses).iloc[0]
    recommendation = evaluate(THESIS_RECOMMENDATION, demand, limits, losses).iloc[0]
    summary = {
        "gait": demand.label,
        "objectives": {"power": "cycle-average battery power (W), no regeneration credited",
                       "mass": "mass proxy (kg): motor + pump + cylinder scaling laws"},
        "feasible_region": feasible_region_summary(sample),
        "pareto_points": int(len(merged)),
        "pareto_sources": {k: int(v) for k, v in merged["source"].value_counts().items()},
        "thesis_constrained": {
            obj: {"design": row_dict(row), "vs_section_4_5": compare_with_recommendation(row)}
            for obj, row in optima.items()
        },
        "prototype": row_dict(prototype),
        "thesis_recommendation_evaluated": row_dict(recommendation),
        "sweep_points": int(sweep[[c for c in sweep.columns if c.startswith("sweep_")
                                   and c not in ("sweep_n_feasible", "sweep_n_evaluated")]]
                            .drop_duplicates().shape[0]),
        "sweep_feasible_designs": int(len(sweep_feas)),
        "elapsed_front_s": t_front,
        "elapsed_total_s": time.perf_counter() - t0,
    }
    Path(out_csv).parent.mkdir(parents=True, exist_ok=True)
    merged.to_csv(out_csv, index=False, float_format="%.6g", lineterminator="\n")
    Path(out_summary).parent.mkdir(parents=True, exist_ok=True)
    Path(out_summary).write_text(json.dumps(summary, indent=1, sort_keys=True))
    return {"summary": summary, "sample": sample, "sweep": sweep, "front": merged,
            "optima": optima, "prototype": prototype}


def run_explore_point(study: str, value: float, out_json, trace_csv=None) -> dict:
    """Job ``design_explore_point``: one study point to JSON (+ trace CSV)."""
    summary, res = run_study_point(study, value)
    Path(out_json).parent.mkdir(parents=True, exist_ok=True)
    Path(out_json).write_text(json.dumps(summary, indent=1, sort_keys=True))
    if trace_csv is not None:
        frame = pd.DataFrame({c: res[c] for c in TRACE_COLUMNS})
        frame.to_csv(trace_csv, index=False, float_format="%.6g", lineterminator="\n")
    return summary


def run_explore_collect(json_paths, trace_paths, out_csv):
    """Job ``design_explore_collect``: the exploration table; returns it and the traces
    by (study, value), which the Figs 3.21-3.26 panel
    (``figures_design.exploration_figure``) draws."""
    rows = [json.loads(Path(p).read_text()) for p in json_paths]
    table = pd.DataFrame(rows).sort_values(["study", "value"]).reset_index(drop=True)
    traces = {}
    for row, p in zip(rows, trace_paths, strict=True):
        traces[(row["study"], row["value"])] = pd.read_csv(p)
    Path(out_csv).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out_csv, index=False, float_format="%.6g", lineterminator="\n")
    return table, traces


__all__ = [
    "TRACE_COLUMNS",
    "load_gait_demand",
    "run_explore_collect",
    "run_explore_point",
    "run_pareto",
    "run_requirements",
    "run_sweep_collect",
    "run_sweep_point",
    "settings_objects",
]
