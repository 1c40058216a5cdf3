"""Rescore a committed benchmark results file from the cached per-scenario records,
without re-running any diagnosis.

    .venv/bin/python benchmarks/diagnosis_mc/scripts/rescore.py --size full \\
        --work benchmarks/diagnosis_mc/work/<plant hash[:12]> --diagnosed-at 9e6ebf9

Reads, per scenario of the size, ``<work>/<id>-<digest>/truth.json``, ``record.json``
and ``chain.json`` (whose ``diagnosis_json`` it reads: the records are only read) and
scores them with the current scorer (``benchmark_chain.scenario_entry``,
``benchmark.benchmark_document``; the residual tests' size from
``benchmarks/results/residual_tests.json``).  The results file keeps its ``date`` (when
the diagnoses ran) and gains ``rescored`` and a note saying so.  What the scorer
computed before must come out unchanged: the script compares the recall, false-claim,
coverage and error blocks with the file it replaces and refuses to write if they differ.
The confusion figure depends on none of the new fields and is not redrawn.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
#: summary blocks the rescoring must leave as they were
UNCHANGED = (
    "n",
    "completed",
    "failed_by_stage",
    "recall",
    "recall_with_rivals",
    "false_claim_rate",
    "false_claims_by_effect",
    "controls_any_claim",
    "outside_registry",
    "coverage95",
    "error",
)


def main() -> int:
    from hafo_id.bench.scenarios import scenario_ids
    from hafo_id.diagnose.benchmark import benchmark_document, whiteness_size_from
    from hafo_id.diagnose.benchmark_chain import scenario_entry
    from hafo_id.io.results import finite_json, write_json

    ap = argparse.ArgumentParser()
    ap.add_argument("--size", required=True, choices=("full", "quick", "test"))
    ap.add_argument(
        "--work",
        required=True,
        type=Path,
        help="the plant's cached records (<work_dir>/<hash[:12]>)",
    )
    ap.add_argument(
        "--diagnosed-at", required=True, help="the commit the cached diagnoses were run at"
    )
    ap.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args()
    stem = "diagnosis_mc" if args.size == "full" else f"diagnosis_mc_{args.size}"
    out = args.results / f"{stem}.json"
    old = json.loads(out.read_text())
    entries = []
    for sid in scenario_ids(args.size):
        dirs = sorted(args.work.glob(f"{sid}-*"))
        if len(dirs) != 1:
            raise SystemExit(
                f"{sid}: {len(dirs)} cached record directories under {args.work} (want one)"
            )
        d = dirs[0]
        truth = json.loads((d / "truth.json").read_text())
        if truth.get("plant_hash") != old["plant_hash"]:
            raise SystemExit(
                f"{d}: plant {truth.get('plant_hash')} is not the file's {old['plant_hash']}"
            )
        entries.append(
            scenario_entry(
                truth,
                json.loads((d / "record.json").read_text()),
                json.loads((d / "chain.json").read_text()),
            )
        )
    size_doc = whiteness_size_from(args.results / "residual_tests.json")
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    now = dt.datetime.now(tz=dt.UTC).replace(microsecond=0).isoformat()
    extra = {
        k: v
        for k, v in old.items()
        if k not in ("plant_hash", "size", "date", "notes", "scenarios", "summary")
    }
    extra["rescored"] = {
        "date": now,
        "scorer_commit": head,
        "diagnoses_commit": args.diagnosed_at,
        "from": "cached per-scenario records (truth.json, record.json, chain.json and its "
        "diagnosis.json); no diagnosis re-run",
    }
    doc = benchmark_document(
        entries, old["size"], old["plant_hash"], old["date"], extra, whiteness_size=size_doc
    )
    doc["notes"].append(
        f"Rescored on {now} (scorer at {head}) from the cached diagnoses of commit "
        f"{args.diagnosed_at}, without re-running them: the whiteness block and the per-scenario "
        "residual-test fields are new; every other number is as first scored."
    )
    w = doc["summary"]["whiteness"]
    ctl = w["final_rejected_on_controls"]
    if ctl["n"] and ctl["k"] == ctl["n"]:
        doc["notes"].append(
            "On these plant records the residual tests reject every model: the final model on "
            f"every control too ({ctl['k']}/{ctl['n']}), so a rejection does not single out a "
            "left-out mechanism; the power quoted is that of a test that rejects the plant "
            "whatever the model (the plant is never the model: residual_tests.json rejects the "
            "plant's registry description on every record too)."
        )
    doc = finite_json(doc)
    new_s, old_s = doc["summary"], old["summary"]
    differ = [
        k
        for k in UNCHANGED
        if json.dumps(new_s.get(k), sort_keys=True) != json.dumps(old_s.get(k), sort_keys=True)
    ]
    differ += [
        f"by_channels.{cs}.{k}"
        for cs in old_s.get("by_channels", {})
        for k in UNCHANGED
        if json.dumps(new_s["by_channels"][cs].get(k), sort_keys=True)
        != json.dumps(old_s["by_channels"][cs].get(k), sort_keys=True)
    ]
    if differ:
        raise SystemExit(f"rescoring changed what was scored before: {differ}; not written")
    write_json(out, doc)
    os.chmod(out, 0o644)
    w = new_s["whiteness"]

    def kn(block: dict | None) -> str:
        return f"{block['k']}/{block['n']}" if block else "none"

    print(
        f"{out}: size {kn(w['size_true_structure'])}; baseline power "
        f"{kn(w['power_baseline_mechanism_present'])}; final, omitted "
        f"{kn(w['power_final_mechanism_omitted'])}; final on controls "
        f"{kn(w['final_rejected_on_controls'])}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
