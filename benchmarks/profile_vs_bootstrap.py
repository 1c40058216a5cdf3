"""Cross-check of the diagnosis's profile-likelihood intervals on the reference data.

    python benchmarks/profile_vs_bootstrap.py [--raw data/raw] [--n-boot 40] [--n-jobs 1]

Runs the reference diagnosis (the bundled lift test, the component stages' documents
under data/processed/identified), records what the profile intervals of the final
model cost (objective evaluations, lift-test simulations, seconds, against the whole
diagnosis), then a block bootstrap over the final fit's runs
(``identify.profile.block_bootstrap``: runs resampled with replacement, refits,
percentile intervals) and writes both intervals side by side to
benchmarks/results/profile_intervals.json.  Costly (``n_boot`` refits): not part of the
pipeline, nor of the tests.
"""

from __future__ import annotations

import argparse
import json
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
    ap.add_argument("--identified", default=str(ROOT / "data" / "processed" / "identified"))
    ap.add_argument("--dataset", default="lift-hafo-bench")
    ap.add_argument("--n-boot", type=int, default=40)
    ap.add_argument("--n-jobs", type=int, default=1)
    args = ap.parse_args()
    import hafo_id.diagnose.selection as selection
    from hafo_id.diagnose.candidates import nuisance_priors
    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
    from hafo_id.identify.profile import block_bootstrap, converged_with_intervals
    from hafo_id.identify.transient import SimulationCounter, prepare_runs
    from hafo_id.io.ingest import ingest

    ident = Path(args.identified)

    def doc(name):
        p = ident / f"{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    with tempfile.TemporaryDirectory() as tmp:
        ds = ingest(Path(args.raw) / args.dataset, Path(tmp) / args.dataset)
    params = lift_parameters(ds.metadata_si, doc("pump"), doc("motor"))
    runs = prepare_runs([ds])
    captured: dict = {}

    def profiled(result, fit_runs, effects, refit, n_jobs=2, counter=None):
        n0 = counter.n if counter is not None else 0
        t0 = time.perf_counter()
        result, out = converged_with_intervals(result, fit_runs, effects, refit, n_jobs, counter)
        captured.update(result=result, runs=fit_runs, effects=list(effects), seconds=time.perf_counter() - t0,
                        simulations=(counter.n - n0) if counter is not None else None, doc=out)
        return result, out

    selection.converged_with_intervals = profiled
    t0 = time.perf_counter()
    diag = selection.diagnose(baseline_spec(params, doc("leakage")), runs,
                              selection.Settings(n_jobs=args.n_jobs),
                              priors=nuisance_priors(ds.metadata_si, params))
    t_all = time.perf_counter() - t0
    if "result" not in captured:
        raise RuntimeError("the diagnosis did not call converged_with_intervals: nothing to cross-check")
    res, fit_runs = captured["result"], captured["runs"]
    keys = [k for k, v in captured["doc"].items() if "interval95" in v]
    boot_counter = SimulationCounter()
    t0 = time.perf_counter()
    boot = block_bootstrap(res, fit_runs, keys, n_boot=args.n_boot, n_jobs=args.n_jobs, counter=boot_counter)
    t_boot = time.perf_counter() - t0
    table = {}
    for k in keys:
        p = captured["doc"][k]
        se = p.get("stderr")
        table[k] = {"value": p["value"], "unit": p["unit"], "stderr": se,
                    "wald95": [p["value"] - 1.96 * se, p["value"] + 1.96 * se] if se is not None else None,
                    "profile95": p["interval95"], "bootstrap95": boot[k]["interval95"],
                    "bootstrap_median": boot[k]["median"], "bootstrap_n": boot[k]["n"],
                    "on_bound": p.get("on_bound"), "interval_notes": p.get("interval_notes")}
    result = {
        "dataset": args.dataset,
        "selected_effects": diag["selected_effects"],
        "fit_runs": [r.name for r in fit_runs],
        "diagnosis_s": t_all,
        "diagnosis_simulations": diag["n_simulations"],
        "profile_s": captured["seconds"],
        "profile_simulations": captured["simulations"],
        "profile_share_of_simulations": captured["simulations"] / diag["n_simulations"],
        "bootstrap_s": t_boot,
        "bootstrap_simulations": boot_counter.n,
        "n_boot": args.n_boot,
        "bootstrap_failed": next(iter(boot.values()))["failed"] if boot else None,
        "tau_int": res.tau_int,
        "parameters": table,
    }
    report("profile_intervals", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
