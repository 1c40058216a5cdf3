"""Benchmark: the closing-the-loop stage (every candidate, every step) on the
reference lift-test dataset, and a baseline fit alone for the ratio.

    python benchmarks/bench_closing_the_loop.py [--raw data/raw]

Target (issue 6): the whole stage within 2 minutes on a 2-core machine.  Reports
wall time, the number of lift-test simulations, and simulations per second; the
ratio is against one baseline fit measured in the same process.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import report  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--raw", default=str(ROOT / "data" / "raw"))
    ap.add_argument("--dataset", default="lift-hafo-bench")
    args = ap.parse_args()
    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
    from hafo_id.diagnose.selection import Settings, diagnose, plan_split
    from hafo_id.identify.transient import fit, prepare_runs
    from hafo_id.io.ingest import ingest

    with tempfile.TemporaryDirectory() as tmp:
        ds = ingest(Path(args.raw) / args.dataset, Path(tmp) / args.dataset)
    pump = {"parameters": {"eta_vol": {"value": 0.99}, "eta_mech": {"value": 0.66}}}
    runs = prepare_runs([ds])
    spec = baseline_spec(lift_parameters(ds.metadata_si, pump), None)
    train = plan_split(runs).selection
    fit(spec, train[:1], max_nfev=3)  # warm the compiled code (cache load)
    t0 = time.perf_counter()
    base = fit(spec, train)
    t_base = time.perf_counter() - t0
    n_base = base.n_simulations
    t0 = time.perf_counter()
    doc = diagnose(spec, runs, Settings())
    t_all = time.perf_counter() - t0
    result = {
        "dataset": args.dataset,
        "closing_the_loop_s": t_all,
        "simulations": doc["n_simulations"],
        "fits": doc["n_fits"],
        "simulations_per_s": doc["n_simulations"] / t_all,
        "baseline_fit_s": t_base,
        "baseline_fit_simulations": n_base,
        "ratio_to_one_baseline_fit": t_all / t_base,
        "selected_effects": doc["selected_effects"],
        "target_s": 45.0,  # issue #14 item 7: the whole stage, folds included, on 2 cores
        "meets_target": t_all <= 45.0,
        "test_runs": doc["split"]["test"],
        "folds": len(doc["split"]["folds"]),
        "baseline_success": base.success,
    }
    report("closing_the_loop", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
