"""Benchmark: the diagnosis stage as the workflow runs it (``rule diagnose_dataset``:
recorded speed as the input, supply current as an output, folds, drive, intervals,
locating) on the reference lift test, and the cost of one evaluation of the model on
its runs, the unit every fit and fold is made of.

    python benchmarks/bench_diagnosis_stage.py [--processed data/processed] [--dataset lift-hafo-bench]

Needs the upstream stages' results (``snakemake --cores all reproduce_all`` once).

The evaluation is timed two ways in this process (the ratio is the figure):

* ``baseline``: the model's output on a uniform grid ten times finer than the record
  (interpolated to the record's instants) and the derived signals (the supply current)
  computed one result at a time in this thread, as before the change that made the
  second way;
* ``current``: output at the record's own instants (the integrator's dense output)
  and the derived signals computed in the batch's threads (``simulate_batch(signals=True)``).

Target (issue #14 item 7): the whole stage, folds included, within 45 s on 2 cores.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import report  # noqa: E402


def _evaluation_s(spec, runs, n_jobs: int, old_way: bool, repeat: int) -> float:
    """Mean wall time of one residual evaluation of ``runs`` at ``spec``'s start."""
    import numpy as np

    from hafo_id.circuit.simulation import simulate_batch
    from hafo_id.identify.transient import (
        SimulatedRun,
        _extra_outputs,
        _speed_read_with_gain,
        differentiate,
        residual_vector,
        simulate_runs,
    )

    u = spec.u0()
    if not old_way:
        simulate_runs(spec, [u], runs, n_jobs)  # warm
        t0 = time.perf_counter()
        for _ in range(repeat):
            residual_vector(simulate_runs(spec, [u], runs, n_jobs)[0], runs)
        return (time.perf_counter() - t0) / repeat
    params, effects = spec.realise(u)
    gain = 1.0 + spec.sensor(u)["speed_gain_error"]
    # the former grid: ten times the record's rate, from 0, interpolated to its instants
    exps = [r.experiment.replace(output_times_s=None, sample_rate_Hz=10.0 * r.experiment.sample_rate_Hz)
            for r in runs]

    def once():
        xs = [_speed_read_with_gain(e, gain) for e in exps]
        res = simulate_batch([params] * len(runs), xs, [effects or None] * len(runs), n_jobs=n_jobs,
                             raise_on_error=False)
        row = []
        for sim, r in zip(res, runs, strict=True):
            tf = r.t_full_s
            x = np.interp(tf, sim.time_s, sim.states[:, 5])
            v = differentiate(tf, x, r.velocity_window_s)[tf.size - r.t_s.size:]
            p = np.interp(r.t_s, sim.time_s, sim.states[:, 3])
            row.append(SimulatedRun(v, p, _extra_outputs(sim, r)))
        return residual_vector(row, runs)

    once()
    t0 = time.perf_counter()
    for _ in range(repeat):
        once()
    return (time.perf_counter() - t0) / repeat


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--processed", default=str(ROOT / "data" / "processed"))
    ap.add_argument("--dataset", default="lift-hafo-bench")
    ap.add_argument("--config", default=str(ROOT / "config" / "config.yaml"))
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    import yaml

    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters, run_diagnosis_stage
    from hafo_id.identify.transient import CurrentOutput, prepare_runs
    from hafo_id.io.dataset import load_processed

    proc = Path(args.processed)
    docs = {"pump": proc / "identified" / "pump", "motor": proc / "identified" / "motor"}
    pump_json = next(iter(sorted(docs["pump"].glob("*.json"))), None)
    motor_json = next(iter(sorted(docs["motor"].glob("*.json"))), None)
    leak_json = proc / "identified" / "leakage" / f"{args.dataset}.json"
    if not (proc / args.dataset).is_dir() or pump_json is None or motor_json is None or not leak_json.is_file():
        print(f"needs the upstream stages' results under {proc} (run the workflow once)", file=sys.stderr)
        return 2
    cfg = yaml.safe_load(Path(args.config).read_text())
    dcfg = {**cfg["diagnosis"], "velocity_window_s": cfg["ingest"]["velocity_window_s"]}
    n_jobs = int(dcfg.get("n_jobs", 2))

    ds = load_processed(proc / args.dataset)
    pump, motor = json.loads(pump_json.read_text()), json.loads(motor_json.read_text())
    params = lift_parameters(ds.metadata_si, pump, motor)
    runs = prepare_runs([ds], dcfg["velocity_window_s"], current_output=CurrentOutput.from_stages(pump, motor),
                        speed_input=bool(dcfg.get("speed_input", True)))
    spec = baseline_spec(params, json.loads(leak_json.read_text()),
                         speed_input=all(r.experiment.speed_input is not None for r in runs))
    old = _evaluation_s(spec, runs, n_jobs, old_way=True, repeat=args.repeat)
    new = _evaluation_s(spec, runs, n_jobs, old_way=False, repeat=args.repeat)

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        doc = run_diagnosis_stage(proc / args.dataset, pump_json, motor_json, leak_json, out / "t.json",
                                  out / "d.json", out / "m.csv", copy.deepcopy(dcfg), out / "traces.parquet")
        t_stage = time.perf_counter() - t0
    result = {
        "dataset": args.dataset,
        "cores": os.cpu_count(),
        "n_jobs": n_jobs,
        "runs": len(runs),
        "evaluation_baseline_ms": 1e3 * old,
        "evaluation_current_ms": 1e3 * new,
        "evaluation_speedup": old / new,
        "stage_s": t_stage,
        "stage_in_evaluations": t_stage / new,
        "diagnosis_elapsed_s": doc["elapsed_s"],
        "fits": doc["n_fits"],
        "simulations": doc["n_simulations"],
        "selected_effects": doc["selected_effects"],
        "drive": doc.get("drive", {}).get("summary"),
        "target_s": 45.0,
        "meets_target": t_stage <= 45.0,
    }
    report("diagnosis_stage", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
