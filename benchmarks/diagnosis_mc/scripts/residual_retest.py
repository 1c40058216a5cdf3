"""Make a benchmark results file's residual tests again on its cached records, at the
current code, without re-running any diagnosis.

    .venv/bin/python benchmarks/diagnosis_mc/scripts/residual_retest.py --size quick \\
        --work benchmarks/diagnosis_mc/work/<plant hash[:12]>

Per completed scenario of the results file (``benchmarks/results/diagnosis_mc[_<size>].json``):
the thesis model at the diagnosis's baseline values and the final model at its final
values, rebuilt from ``<work>/<id>-<digest>/`` (``benchmark_chain.residual_tests_of_chain``;
nothing is refitted), are tested on every run, once as the diagnosis tested them
(``adjust_for_fit=False``, which must give the diagnosis's own decisions: the script
refuses to write otherwise) and once with the fit's estimation error taken out
(``residual_tests.fit_adjustment``).  The benchmark's whiteness block
(``benchmark._whiteness``) is computed from each and written with the per-scenario
decisions to ``<stem>_residual_retest.json`` beside the results file.  The results file
itself is not touched.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def main() -> int:
    from hafo_id.diagnose.benchmark import _whiteness, whiteness_size_from
    from hafo_id.diagnose.benchmark_advice import _diagnosis_path
    from hafo_id.diagnose.benchmark_chain import residual_tests_of_chain
    from hafo_id.io.results import finite_json, write_json

    ap = argparse.ArgumentParser()
    ap.add_argument("--size", required=True, choices=("full", "quick", "test"))
    ap.add_argument("--work", required=True, type=Path, help="the plant's cached records (<work_dir>/<hash[:12]>)")
    ap.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args()
    stem = "diagnosis_mc" if args.size == "full" else f"diagnosis_mc_{args.size}"
    doc = json.loads((args.results / f"{stem}.json").read_text())
    t0 = time.process_time()
    rows, before, after, mismatch = {}, [], [], []
    for e in doc["scenarios"]:
        if not e["completed"]:
            continue
        dirs = sorted(args.work.glob(f"{e['id']}-*"))
        if len(dirs) != 1:
            raise SystemExit(f"{e['id']}: {len(dirs)} cached record directories under {args.work} (want one)")
        d = dirs[0]
        chain = json.loads((d / "chain.json").read_text())
        dp = _diagnosis_path(chain, d)
        lift = chain["datasets"]["lift"]
        plain = residual_tests_of_chain(d, lift, dp, adjust_for_fit=False)
        adj = residual_tests_of_chain(d, lift, dp, adjust_for_fit=True)
        was = (e.get("baseline_structure_remains"), e.get("final_structure_remains"))
        redo = (plain["baseline"]["structure_remains"], plain["final"]["structure_remains"])
        if redo != was:
            mismatch.append(f"{e['id']}: scored {was}, tested again {redo}")
        now = (adj["baseline"]["structure_remains"], adj["final"]["structure_remains"])
        rows[e["id"]] = {
            "baseline": {"before": was[0], "after": now[0], "n_rejected": [plain["baseline"]["n_rejected"],
                                                                          adj["baseline"]["n_rejected"]],
                         "n_tests": adj["baseline"]["n_tests"]},
            "final": {"before": was[1], "after": now[1], "n_rejected": [plain["final"]["n_rejected"],
                                                                       adj["final"]["n_rejected"]],
                      "n_tests": adj["final"]["n_tests"]},
        }
        before.append(e)
        after.append({**e, "baseline_structure_remains": now[0], "final_structure_remains": now[1]})
        print(e["id"], rows[e["id"]]["baseline"]["n_rejected"], rows[e["id"]]["final"]["n_rejected"], flush=True)
    if mismatch:
        raise SystemExit("the rebuilt models' tests differ from the diagnoses' own: " + "; ".join(mismatch))
    size = whiteness_size_from(args.results / "residual_tests.json")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=ROOT).stdout.strip()
    out = {
        "results_file": f"{stem}.json",
        "results_date": doc.get("date"),
        "retested": dt.datetime.now(tz=dt.UTC).replace(microsecond=0).isoformat(),
        "code_commit": head,
        "method": "each completed scenario's baseline and final models rebuilt from the cached records at "
                  "the diagnosis's values (no refit) and tested on every run, as the diagnosis tested them "
                  "(before) and with the fit's estimation error taken out (after: residual_tests.fit_adjustment)",
        "whiteness_before": _whiteness(before, size),
        "whiteness_after": _whiteness(after, size),
        "scenarios": rows,
        "cpu_s": time.process_time() - t0,
    }
    write_json(args.results / f"{stem}_residual_retest.json", finite_json(out))
    for key in ("power_baseline_mechanism_present", "power_final_mechanism_omitted", "final_rejected_on_controls",
                "baseline_rejected_on_controls"):
        b, a = out["whiteness_before"][key], out["whiteness_after"][key]
        print(f"{key}: {b['k']}/{b['n']} -> {a['k']}/{a['n']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
