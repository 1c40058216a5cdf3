"""Benchmark: size and power of the diagnosis's residual tests (issue #15 item 1).

    python benchmarks/bench_residual_tests.py [--size 40] [--size-fitted 20]
        [--power-bench 20] [--power-plant 20]

What is measured (a family rejects when a Holm-adjusted p of
``hafo_id.diagnose.residual_tests`` is below 0.01: "structure remains"):

* **Size, exact model, true parameters** (``whiteness_rejection_rate_true_structure``):
  records the model makes itself (``tests/model_bench.py``, the thesis's model with
  the bench pump, no effect; 2 speeds x 3 loads, 2.3 s), tested against the same
  model at the truth's parameters and calibration gains.  No fit: this is the size of
  the tests alone.
* **Size, exact model, fitted**: the same kind of records, the exact structure (the
  baseline's free parameters: leakage orifice, bulk modulus, controller gains,
  calibration gains) fitted from the default start.
* **Power, one mechanism left out, model bench**: records with seal friction 40 N,
  the model without it, its baseline parameters refitted.
* **Power, plant** (``hafo_id.bench.lift_test.record_lift_test``, its default
  hardware, seeds varying): the plant's mechanisms above their floors
  (``bench.mapping.classify``) described by their registry effects at the mapped
  values, the baseline's parameters fitted (``registry model``); then each mechanism
  left out in turn (refitted), and the thesis's model (every one left out).  The
  registry model's own rejection rate is not a size (the registry is not the plant):
  it says how far the plant is from its registry description.

Rates carry 95 % Wilson intervals.  The JSON goes to
``benchmarks/results/residual_tests.json``.  Runs on one core in a few minutes.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))

from _results import report  # noqa: E402

SPEEDS_RPM = (800, 2000)
DURATION_S = 2.3


def wilson(k: int, n: int, z: float = 1.959964) -> list[float] | None:
    """95 % Wilson score interval of a rate ``k / n``."""
    if n == 0:
        return None
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return [max(0.0, centre - half), min(1.0, centre + half)]


def rate(flags: list[bool]) -> dict:
    k, n = int(sum(flags)), len(flags)
    return {"rate": k / n if n else None, "rejected": k, "n": n, "wilson_95": wilson(k, n)}


def _test_rates(blocks: list[dict]) -> dict:
    """Unadjusted per-test rejection rates at 1 % and 5 % by channel, phase, test."""
    by: dict[str, list[float]] = {}
    for b in blocks:
        for t in b["tests"]:
            if "p" in t:
                by.setdefault(f"{t['channel']}/{t['phase']}/{t['test']}", []).append(t["p"])
    return {k: {"n": len(v), "rate_1pct": float(np.mean(np.asarray(v) < 0.01)),
                "rate_5pct": float(np.mean(np.asarray(v) < 0.05))} for k, v in sorted(by.items())}


def _bench_runs(truth, seed: int, tmp: Path):
    from benchdata import ingest_record
    from model_bench import record_lift_test

    from hafo_id.identify.transient import prepare_runs

    rec = record_lift_test(f"lift-rt{seed}", truth, seed=seed, speeds_rpm=SPEEDS_RPM)
    return rec, prepare_runs([ingest_record(rec, tmp / f"b{seed}")])


def _sensors(rec):
    from hafo_id.identify.transient import BASELINE_FREE

    gains = {"position_gain_error": rec.truth["instruments"]["position"]["gain_error"],
             "pressure_gain_error": rec.truth["instruments"]["pressure"]["gain_error"]}
    return tuple(dataclasses.replace(fp, value=gains[fp.name]) for fp in BASELINE_FREE if fp.effect == "sensor")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=40, help="model-bench records, true parameters")
    ap.add_argument("--size-fitted", type=int, default=20, help="model-bench records, exact structure fitted")
    ap.add_argument("--power-bench", type=int, default=20, help="model-bench records with friction left out")
    ap.add_argument("--power-plant", type=int, default=20, help="plant records")
    ap.add_argument("--max-nfev", type=int, default=40)
    ap.add_argument("--name", default="residual_tests")
    ap.add_argument("--commit", default=None, help="the commit measured (default: git HEAD)")
    args = ap.parse_args()
    from model_bench import LiftTruth

    from hafo_id.diagnose.residual_tests import ALPHA, residual_tests
    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec, fit

    t_start = time.perf_counter()
    out: dict = {"alpha_family": ALPHA, "protocol": {"speeds_rpm": list(SPEEDS_RPM), "loads_lbf": [55, 80, 105],
                                                    "duration_s": DURATION_S}}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        # ------------------------------------------------ size, true parameters
        clean = LiftTruth(duration_s=DURATION_S)
        flags, blocks = [], []
        for k in range(args.size):
            rec, runs = _bench_runs(clean, 1000 + k, tmp)
            b = residual_tests(ModelSpec(clean.parameter_set(), {}, _sensors(rec)), runs, n_jobs=1)
            flags.append(b["structure_remains"])
            blocks.append(b)
        out["whiteness_rejection_rate_true_structure"] = rate(flags)["rate"]
        out["size_true_parameters"] = {**rate(flags),
                                       "tests_per_family": float(np.mean([b["n_tests"] for b in blocks])),
                                       "per_test": _test_rates(blocks)}
        print(f"size (true parameters): {out['size_true_parameters']['rejected']}/{args.size}", flush=True)
        # ------------------------------------------------ size, exact structure fitted
        flags, blocks, gains = [], [], []
        for k in range(args.size_fitted):
            rec, runs = _bench_runs(clean, 2000 + k, tmp)
            res = fit(ModelSpec(clean.parameter_set(), {}, BASELINE_FREE), runs, args.max_nfev, n_jobs=1)
            b = residual_tests(res.spec, runs, n_jobs=1)
            flags.append(b["structure_remains"])
            blocks.append(b)
            gains.append(res.values["sensor.pressure_gain_error"]
                         - rec.truth["instruments"]["pressure"]["gain_error"])
        out["size_fitted"] = {**rate(flags), "per_test": _test_rates(blocks),
                              "pressure_gain_error_minus_truth_sd": float(np.std(gains)) if gains else None}
        print(f"size (fitted): {out['size_fitted']['rejected']}/{args.size_fitted}", flush=True)
        # ------------------------------------------------ power, model bench, friction left out
        friction = LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0}}, duration_s=DURATION_S)
        flags, blocks = [], []
        for k in range(args.power_bench):
            rec, runs = _bench_runs(friction, 3000 + k, tmp)
            res = fit(ModelSpec(friction.parameter_set(), {}, BASELINE_FREE), runs, args.max_nfev, n_jobs=1)
            b = residual_tests(res.spec, runs, n_jobs=1)
            flags.append(b["structure_remains"])
            blocks.append(b)
        out["power_model_bench_seal_friction_40N_left_out"] = {**rate(flags), "per_test": _test_rates(blocks)}
        print(f"power (bench, friction): {sum(flags)}/{args.power_bench}", flush=True)
        # ------------------------------------------------ power, plant
        out["whiteness_power_omitted_mechanism"] = _plant(args, tmp)
    out["elapsed_s"] = time.perf_counter() - t_start
    out["commit"] = args.commit or subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                                  text=True, cwd=ROOT).stdout.strip()
    report(args.name, out)
    return 0


def _plant(args, tmp: Path) -> dict:
    from benchdata import ingest_record

    from hafo_id.bench.lift_test import LiftProtocol, record_lift_test
    from hafo_id.bench.mapping import classify
    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
    from hafo_id.diagnose.residual_tests import residual_tests
    from hafo_id.identify.transient import ModelSpec, fit, prepare_runs

    protocol = LiftProtocol(speeds_rpm=SPEEDS_RPM, duration_s=DURATION_S)
    models: dict[str, list[bool]] = {}
    counts: dict[str, list[int]] = {}
    magnitudes: dict[str, list[float]] = {}
    for k in range(args.power_plant):
        rec = record_lift_test(f"lift-pl{k}", seed=4000 + k, protocol=protocol)
        runs = prepare_runs([ingest_record(rec, tmp / f"p{k}")])
        base = baseline_spec(lift_parameters(ingest_record(rec, tmp / f"q{k}").metadata_si), None)
        truth = {name: row for name, row in classify(rec.truth).items() if row["status"] == "truth"}
        effects = {}
        for name, row in truth.items():
            magnitudes.setdefault(name, []).append(float(row["magnitude"]))
            eff = row["registry"][0]
            effects[eff] = {key.split(".", 1)[1]: float(v) for key, v in row["parameters"].items()}
        variants = {"registry model (every mechanism above its floor)": effects,
                    "thesis model (every mechanism left out)": {}}
        for name, row in truth.items():
            variants[f"{name} left out"] = {e: v for e, v in effects.items() if e != row["registry"][0]}
        for label, eff in variants.items():
            spec = ModelSpec(base.base, eff, base.free)
            try:
                res = fit(spec, runs, args.max_nfev, n_jobs=1)
                b = residual_tests(res.spec, runs, n_jobs=1)
                models.setdefault(label, []).append(bool(b["structure_remains"]))
                counts.setdefault(label, []).append(int(b["n_rejected"]))
            except Exception as exc:  # a fit that fails is counted as not tested, and said
                models.setdefault(label + " (failed)", []).append(True)
                print(f"plant record {k}, {label}: {exc}", file=sys.stderr)
        print(f"plant record {k}: " + ", ".join(f"{lb}: {v[-1]}" for lb, v in models.items()), flush=True)
    return {"records": args.power_plant,
            "mechanisms_above_floor": {k: {"n_records": len(v), "magnitude_mean": float(np.mean(v))}
                                       for k, v in magnitudes.items()},
            "by_model": {label: {**rate(v), "mean_tests_rejected": float(np.mean(counts[label]))
                                 if counts.get(label) else None} for label, v in models.items()}}


if __name__ == "__main__":
    raise SystemExit(main())
