"""Benchmark: does the disturbance estimation name the balance of a mechanism outside
the registry (issue #16 item 4, ``hafo_id.diagnose.disturbance``)?

    python benchmarks/bench_disturbance.py WORK_DIR [--ids mc-001 mc-002 ...]
        [--rows rows.jsonl] [--out benchmarks/results/disturbance_outside_registry.json]
    python benchmarks/bench_disturbance.py --summarise rows.jsonl [--out ...]

``WORK_DIR`` is a Monte-Carlo benchmark's work directory (``<id>-<digest>/`` per
scenario, as ``benchmarks/diagnosis_mc`` leaves it: ``truth.json``, ``processed/``,
``reports/diagnosis/*.json``); it is only read.  For each scenario with a mechanism
outside the registry (``truth.json`` status ``outside_registry``; default: all of them
in the directory) the final model of its diagnosis is rebuilt from the documents (the
stage's baseline spec, the selected effects -- the drive's limit left out when the
recorded speed is the input -- at their final values), and on the selection runs:

* step 1 (:func:`~hafo_id.diagnose.disturbance.estimate_disturbances` and
  :func:`~hafo_id.diagnose.disturbance.best_balance`): the balance named;
* sequential (:func:`~hafo_id.diagnose.disturbance.locate_sequentially`): the balances
  located, in order.

Scored against ``bench/plant_mapping.yaml``'s ``balance`` of the mechanism: named
first, and named among the located.  Rates with 95 % Wilson intervals, by mechanism
and channel set.  One scenario takes 5-20 s on 2 cores.
"""

from __future__ import annotations

import glob
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _results import chain_parser, chain_rows, median_elapsed  # noqa: E402


def _wilson(k: int, n: int) -> list[float] | None:
    if n == 0:
        return None
    z = 1.959964
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return [max(0.0, c - h), min(1.0, c + h)]


def final_fit(scenario_dir: Path):
    """(fit-result-like, selection runs, diagnosis doc, truth doc) of one scenario."""
    from hafo_id.diagnose.benchmark_chain import final_fit_of_chain

    truth = json.loads((scenario_dir / "truth.json").read_text())
    diagnosis = glob.glob(str(scenario_dir / "reports" / "diagnosis" / "*.json"))[0]
    return (*final_fit_of_chain(scenario_dir, truth["lift_dataset"], diagnosis), truth)


def one(scenario_dir: Path) -> dict:
    """Step 1 and the sequential location of one scenario (a JSON-able row)."""
    from hafo_id.diagnose import disturbance as D

    result, runs, diag, truth = final_fit(scenario_dir)
    t0 = time.perf_counter()
    located = D.locate_sequentially(result, runs, n_jobs=2)
    step1 = located.steps[0]
    best = D.best_balance(step1)
    return {"id": truth["id"], "channel_set": truth["channel_set"],
            "outside": {m: v["balance"] for m, v in truth["mechanisms"].items()
                        if v["status"] == "outside_registry"},
            "present": {m: v["balance"] for m, v in truth["mechanisms"].items()
                        if v["status"] not in ("absent", "neutral")},
            "final_effects": diag["final"]["effects"], "n_runs": len(runs),
            "step1_best": best.balance if best else None,
            "step1": [[f.balance, f.loglik_gain, f.p_value, f.explained_fraction] for f in step1],
            "located": [[f.balance, f.loglik_gain, f.p_value, f.explained_fraction] for f in located],
            "skipped": [s.balance for s in located.skipped], "elapsed_s": time.perf_counter() - t0}


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    out: dict = {"n": len(rows), "errors": [r for r in rows if "error" in r], "by_mechanism": {}}
    mechanisms = sorted({m for r in ok for m in r["outside"]})
    for mech in mechanisms:
        sub = [r for r in ok if mech in r["outside"]]
        entry = {}
        # "overall", then by channel set (whose "all" is every channel: the overall
        # label was "all" too before 2026-12-25, and the channel set's overwrote it)
        for label, pick in (("overall", sub), *((cs, [r for r in sub if r["channel_set"] == cs])
                                              for cs in sorted({r["channel_set"] for r in sub}))):
            k1 = sum(r["step1_best"] == r["outside"][mech] for r in pick)
            ks = sum(r["outside"][mech] in [b for b, *_ in r["located"]] for r in pick)
            k_first = sum(bool(r["located"]) and r["located"][0][0] == r["outside"][mech] for r in pick)
            named: dict = {}
            for r in pick:
                named[str(r["step1_best"])] = named.get(str(r["step1_best"]), 0) + 1
            entry[label] = {"n": len(pick),
                            "step1_named": {"k": k1, "value": k1 / len(pick) if pick else None,
                                            "wilson95": _wilson(k1, len(pick))},
                            "sequential_first": {"k": k_first, "wilson95": _wilson(k_first, len(pick))},
                            "sequential_among_located": {"k": ks, "value": ks / len(pick) if pick else None,
                                                         "wilson95": _wilson(ks, len(pick))},
                            "step1_balances_named": named}
        out["by_mechanism"][mech] = entry
    out["elapsed_s_median"] = median_elapsed(ok)
    return out


def main(argv=None) -> int:
    ap = chain_parser(__doc__.splitlines()[0], "disturbance_outside_registry.json")
    ap.add_argument("--ids", nargs="*")
    args = ap.parse_args(argv)
    if args.summarise:
        rows = [json.loads(line) for line in Path(args.summarise).read_text().splitlines() if line.strip()]
    else:
        if not args.work_dir:
            ap.error("WORK_DIR or --summarise")
        def outside(d, truth):
            sid = "-".join(d.name.split("-")[:2])
            return (not args.ids or sid in args.ids) and any(
                v["status"] == "outside_registry" for v in truth["mechanisms"].values())

        rows = chain_rows(args.work_dir, one, keep=outside, rows_path=args.rows)
    from hafo_id import __version__

    doc = {"what": "disturbance estimation on the benchmark's outside-registry scenarios (issue #16)",
           "package_version": __version__, "note": args.note, "summary": summarise(rows), "rows": rows}
    Path(args.out).write_text(json.dumps(doc, indent=1, default=float))
    print(json.dumps(doc["summary"], indent=1, default=float), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
