"""Benchmark: power and size of the selection's held-out tests, from one Monte-Carlo run.

    python benchmarks/held_out_tests.py RESULTS.json PLANT_DIR [--alpha 0.01 0.05]

``RESULTS.json`` is the scored quick (or full) benchmark (``diagnosis_mc_quick.json``),
``PLANT_DIR`` its work directory of one plant hash (``work/<hash[:12]>``), whose
scenarios hold their ``reports/diagnosis/*.json``.  Every candidate row there carries
both paired p-values (``paired_p`` over the folds, ``paired_run_p`` over the selection
runs, ``hafo_id.diagnose.selection``), whichever decided.

Each candidate of each step is classed by the scenario's scoring: ``truth`` (a registry
effect of a mechanism drawn above its floor), ``neutral`` (an effect whose claim is not
scored: a background mechanism's) or ``other`` (a claim of it would be a false claim).
For each test and level the table gives the fraction of candidates that would pass the
held-out criterion (ΔBIC <= -10, held-out error lower, p <= alpha):

* ``truth`` rows at step 1: the power against the baseline (the same candidate fits for
  every test: exact);
* ``other`` rows at any step: the rate of would-be false entries (the steps after the
  first follow the path the run's own test took, so this is conditional on it).

Counts carry 95 % Wilson intervals.  No simulation: it reads what the run recorded.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from hafo_id.diagnose.benchmark import proportion  # noqa: E402

MAX_DELTA_BIC = -10.0


def _passes(c: dict, key: str, alpha: float) -> bool | None:
    p = c.get(key)
    if p is None or c.get("delta_bic") is None:
        return None
    return c["delta_bic"] <= MAX_DELTA_BIC and (c.get("validation_improvement") or 0.0) > 0.0 and p <= alpha


def rows(results: dict, plant_dir: Path) -> list[dict]:
    out = []
    for e in results["scenarios"]:
        found = sorted(plant_dir.glob(f"{e['id']}-*/reports/diagnosis/*.json"))
        if not found or not e.get("completed"):
            continue
        doc = json.loads(found[0].read_text())
        truth, neutral = set(e.get("truth_effects") or ()), set(e.get("neutral") or ())
        for st in doc.get("steps", []):
            for c in st.get("candidates", []):
                if "error" in c:
                    continue
                cls = "truth" if c["effect"] in truth else "neutral" if c["effect"] in neutral else "other"
                out.append({"scenario": e["id"], "channels": e.get("channel_set"), "step": st["step"],
                            "effect": c["effect"], "class": cls, "delta_bic": c.get("delta_bic"),
                            "validation_improvement": c.get("validation_improvement"),
                            "paired_p": c.get("paired_p"), "paired_run_p": c.get("paired_run_p"),
                            "passed": c.get("passes")})
    return out


def table(rs: list[dict], alphas: list[float]) -> list[dict]:
    out = []
    for cls, first_only in (("truth", True), ("truth", False), ("other", True), ("other", False)):
        sub = [r for r in rs if r["class"] == cls and (r["step"] == 1 or not first_only)]
        for key in ("paired_p", "paired_run_p"):
            for a in alphas:
                got = [x for x in (_passes(r, key, a) for r in sub) if x is not None]
                out.append({"class": cls, "steps": "1" if first_only else "all", "test": key, "alpha": a,
                            **proportion(sum(got), len(got))})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("plant_dir", type=Path)
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.01, 0.05])
    ap.add_argument("--out", type=Path, default=None, help="write the rows and the table as JSON here")
    a = ap.parse_args(argv)
    rs = rows(json.loads(a.results.read_text()), a.plant_dir)
    if not rs:
        raise SystemExit(f"no candidate rows: no scored scenario of {a.results} has a diagnosis under {a.plant_dir}")
    if not any(r["paired_run_p"] is not None for r in rs):
        raise SystemExit("the diagnoses carry no paired_run_p: they predate the per-run test (63d092f)")
    tab = table(rs, a.alpha)
    print(f"{len(rs)} candidate rows from {len({r['scenario'] for r in rs})} scenarios")
    print(f"{'class':6s} {'steps':5s} {'test':13s} {'alpha':>6s} {'k/n':>9s} {'rate':>6s}  Wilson 95 %")
    for t in tab:
        lo, hi = t["wilson95"] if t["n"] else (float("nan"), float("nan"))
        rate = "-" if t["value"] is None else f"{t['value']:.3f}"
        print(f"{t['class']:6s} {t['steps']:5s} {t['test']:13s} {t['alpha']:6.3f} {t['k']:>4d}/{t['n']:<4d} "
              f"{rate:>6s}  [{lo:.2f}, {hi:.2f}]")
    if a.out:
        a.out.write_text(json.dumps({"rows": rs, "table": tab}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
