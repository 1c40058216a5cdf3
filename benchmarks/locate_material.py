"""Benchmark: what the location's materiality rule (``diagnose.locate.material_share``)
changes on the Monte-Carlo benchmark's chains (issue #16: "a control -> nothing
located"; "how often the right balance is named").

    python benchmarks/locate_material.py WORK_DIR --rows rows.jsonl
        [--out benchmarks/results/locate_material.json]
    python benchmarks/locate_material.py --summarise rows.jsonl [--out ...]

``WORK_DIR`` is a Monte-Carlo benchmark's work directory (as ``benchmarks/diagnosis_mc``
leaves it); it is only read.  For every completed chain the final model of its
diagnosis is rebuilt (``bench_disturbance.final_fit``) and the location is run again
at the current code (``locate.locate_block``, one thread).  *Before* is every balance it
locates by the disturbance test alone (``located`` and ``below_bar`` together, in the
order ``ranked_order`` names them: the rule before 2026-12-25), *after* is ``located``
(the material ones).  Both come from the same run, so the rule is the only difference.

Scored against the plant's truth (``truth.json``, ``bench/plant_mapping.yaml``
``balance``): controls (no mechanism above its floor) with anything located;
outside-registry scenarios with their mechanism's balance named first and among the
located; registry-only scenarios with anything located.  Rates with 95 % Wilson
intervals, also by channel set.  One scenario takes 4-15 s on one core.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _results import chain_parser, chain_rows, median_elapsed  # noqa: E402
from bench_disturbance import _wilson, final_fit  # noqa: E402


def one(scenario_dir: Path) -> dict:
    """The location before and after the rule on one chain (a JSON-able row)."""
    from hafo_id.diagnose.locate import locate_block

    fit, runs, diag, truth = final_fit(scenario_dir)
    t0 = time.perf_counter()
    blk = locate_block((fit, runs), diag, fit.dataset, n_jobs=1)
    if blk.get("located") is None:
        raise RuntimeError(blk.get("locate_error") or "no location")
    every = sorted(blk["located"] + blk["below_bar"], key=lambda e: e["step"])
    from hafo_id.diagnose.locate import ranked_order

    before = [every[i] for i in ranked_order(every)]
    mech = truth["mechanisms"]

    def rows(entries):
        return [[e["balance"], e["explained_fraction"], e["explained_fraction_held_out"],
                 [t["key"] for t in e["terms"]]] for e in entries]

    return {"id": truth["id"], "channel_set": truth["channel_set"],
            "truth": sorted(m for m, v in mech.items() if v["status"] == "truth"),
            "outside": {m: v["balance"] for m, v in mech.items() if v["status"] == "outside_registry"},
            "selected": diag["selected_effects"], "n_runs": len(runs),
            "material_share": blk["material_share"],
            "before": rows(before), "after": rows(blk["located"]),
            "chain_located": [e["balance"] for e in (diag["unexplained"].get("located") or [])],
            "elapsed_s": time.perf_counter() - t0}


def _rate(pick: list[dict], hit) -> dict:
    k = sum(1 for r in pick if hit(r))
    return {"k": k, "n": len(pick), "value": k / len(pick) if pick else None, "wilson95": _wilson(k, len(pick))}


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    out: dict = {"n": len(rows), "errors": [r for r in rows if "error" in r]}
    groups = {"controls": [r for r in ok if not r["truth"] and not r["outside"]],
              "outside_registry": [r for r in ok if r["outside"]],
              "registry_only": [r for r in ok if r["truth"] and not r["outside"]]}
    for name, sub in groups.items():
        entry: dict = {}
        # "overall", then by channel set ("all": every channel, "thesis": the thesis's two)
        for label, pick in (("overall", sub), *((cs, [r for r in sub if r["channel_set"] == cs])
                                              for cs in sorted({r["channel_set"] for r in sub}))):
            e = {w: _rate(pick, lambda r, w=w: bool(r[w])) for w in ("before", "after")}
            e = {"located_any_" + k: v for k, v in e.items()}
            if name == "outside_registry":
                for w in ("before", "after"):
                    e[f"right_first_{w}"] = _rate(pick, lambda r, w=w: bool(r[w]) and all(
                        r[w][0][0] == b for b in r["outside"].values()))
                    e[f"right_among_{w}"] = _rate(pick, lambda r, w=w: all(
                        b in [x[0] for x in r[w]] for b in r["outside"].values()))
            entry[label] = e
        out[name] = entry
    out["chain_agrees"] = _rate(ok, lambda r: sorted(r["chain_located"]) == sorted(x[0] for x in r["before"]))
    out["elapsed_s_median"] = median_elapsed(ok)
    return out


def main(argv=None) -> int:
    ap = chain_parser(__doc__.splitlines()[0], "locate_material.json")
    args = ap.parse_args(argv)
    rows_path = Path(args.summarise or args.rows) if (args.summarise or args.rows) else None
    rows = ([json.loads(x) for x in rows_path.read_text().splitlines() if x.strip()]
            if rows_path and rows_path.exists() else [])
    if not args.summarise:
        if not args.work_dir:
            ap.error("WORK_DIR or --summarise")
        def completed(d, truth):
            chain = d / "chain.json"
            return chain.exists() and json.loads(chain.read_text())["completed"]

        rows += chain_rows(args.work_dir, one, keep=completed, skip={r["id"] for r in rows},
                           rows_path=rows_path)
    from hafo_id import __version__

    doc = {"package_version": __version__, "note": args.note, "summary": summarise(rows), "rows": rows}
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps(doc["summary"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
