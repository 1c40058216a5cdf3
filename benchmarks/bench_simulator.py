"""Benchmark of the lift-test simulator (issue 3): compiled RODAS4 vs scipy baselines.

Run: ``python benchmarks/bench_simulator.py [--repeats N]``.  Measures, in one run:
the median wall time per ``simulate`` call (5 s lift test, rtol 1e-6, 2501 samples);
the conversion of a result to a DataFrame (``.frame``: the derived signals' compiled
pass and the DataFrame, timed on fresh results, and ``simulate(...).frame`` as one
call);
the plain-scipy baseline (``solve_ivp`` Radau, plain-Python right-hand side, i.e. the
same source with ``NUMBA_DISABLE_JIT=1``, in a child process); LSODA and Radau with
the compiled right-hand side and Jacobian; the maximum relative error (max |error| /
max |reference|) of rod pressure and piston velocity against a tight Radau
reference (rtol 1e-10); and batch throughput on 1 and 2 threads.  Writes
``benchmarks/results/simulator.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hafo_id.circuit import LiftExperiment
from hafo_id.circuit.simulation import simulate, simulate_batch, simulate_scipy
from hafo_id.parameters import load_parameters

HERE = Path(__file__).resolve().parent
EXPERIMENT = dict(speed_rpm=2000.0, load_N=467.0, sample_rate_Hz=500.0, duration_s=5.0)
RTOL = 1e-6


def experiment() -> LiftExperiment:
    e = EXPERIMENT
    return LiftExperiment.from_rpm(e["speed_rpm"], e["load_N"], sample_rate_Hz=e["sample_rate_Hz"],
                                   duration_s=e["duration_s"])


LAST_TIMES: list[float] = []


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time of ``fn`` over ``repeats`` calls (all times kept in LAST_TIMES)."""
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    LAST_TIMES[:] = ts
    return float(np.median(ts)), out


def spread_ms(ts: list[float]) -> dict:
    """Spread of the timings: the machine is shared, so the median alone can mislead."""
    a = 1e3 * np.asarray(ts)
    return {"min_ms": float(a.min()), "p25_ms": float(np.percentile(a, 25)), "p75_ms": float(np.percentile(a, 75)),
            "max_ms": float(a.max())}


def child_plain_radau(repeats: int) -> None:
    """Runs in a child with NUMBA_DISABLE_JIT=1: prints the median time and the result."""
    p, exp = load_parameters(), experiment()
    t, r = timed(lambda: simulate_scipy(p, exp, method="Radau", rtol=RTOL, jacobian=False), repeats)
    np.save(os.environ["HAFO_BENCH_OUT"], r.states)
    print(json.dumps({"median_s": t, "steps": r.stats["steps"], "rhs_evaluations": r.stats["rhs_evaluations"]}))


def code_commit() -> str | None:
    """The commit of the code measured: ``HAFO_BENCH_COMMIT`` (a run from an exported
    tree), else ``git rev-parse HEAD`` of this checkout (None outside git)."""
    if os.environ.get("HAFO_BENCH_COMMIT"):
        return os.environ["HAFO_BENCH_COMMIT"]
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True)
    except OSError:
        return None
    return out.stdout.strip() or None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=500)
    ap.add_argument("--baseline-repeats", type=int, default=3)
    ap.add_argument("--batch", type=int, default=200)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child_plain_radau(args.baseline_repeats)
        return 0

    p, exp = load_parameters(), experiment()
    simulate(p, exp)  # load / compile
    simulate_batch([p, p], exp)
    n_samples = exp.sample_times_s().size

    load_before = os.getloadavg()
    t_sim, r = timed(lambda: simulate(p, exp, rtol=RTOL), args.repeats)
    sim_spread = spread_ms(LAST_TIMES)
    t_full, _ = timed(lambda: simulate(p, exp, rtol=RTOL).frame, max(5, args.repeats // 5))
    # .frame alone: each result is simulated untimed, converted, then dropped (as a caller
    # that reads one run and moves on; results all kept alive would each take fresh pages
    # from the system, about 0.4 ms of page faults per MB block on this machine)
    frame_ts = []
    for _ in range(max(5, args.repeats // 2)):
        fresh = simulate(p, exp, rtol=RTOL)
        t0 = time.perf_counter()
        _ = fresh.frame
        frame_ts.append(time.perf_counter() - t0)
        del fresh
    t_frame = float(np.median(frame_ts))
    frame_spread = spread_ms(frame_ts)

    out_path = HERE / "results" / "_plain_radau_states.npy"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", HAFO_BENCH_OUT=str(out_path))
    proc = subprocess.run([sys.executable, __file__, "--child", "--baseline-repeats", str(args.baseline_repeats)],
                          env=env, capture_output=True, text=True, check=True)
    plain = json.loads(proc.stdout.strip().splitlines()[-1])
    plain_states = np.load(out_path)
    out_path.unlink()

    t_lsoda, r_lsoda = timed(lambda: simulate_scipy(p, exp, method="LSODA", rtol=RTOL), 3)
    t_radau_jit, r_radau = timed(lambda: simulate_scipy(p, exp, method="Radau", rtol=RTOL), 3)
    ref = simulate_scipy(p, exp, method="Radau", rtol=1e-10)

    def err(states, k):
        return float(np.max(np.abs(states[:, k] - ref.states[:, k])) / np.max(np.abs(ref.states[:, k])))

    errors = {name: {"rodas4": err(r.states, k), "scipy_radau_plain": err(plain_states, k),
                     "scipy_lsoda_numba": err(r_lsoda.states, k)}
              for name, k in (("pressure_rod_Pa", 3), ("velocity_m_s", 6))}

    rng = np.random.default_rng(1)
    sets = [p.replace(cylinder_leak_area_m2=float(a), fluid_bulk_modulus_Pa=float(e))
            for a, e in zip(rng.uniform(6e-8, 1.4e-7, args.batch), rng.uniform(1.0e9, 1.8e9, args.batch), strict=True)]
    batch = {}
    for jobs in (1, 2):
        t0 = time.perf_counter()
        simulate_batch(sets, exp, rtol=RTOL, n_jobs=jobs)
        dt = time.perf_counter() - t0
        batch[f"{jobs}_threads"] = {"simulations_per_s": args.batch / dt, "ms_per_simulation": 1e3 * dt / args.batch}

    res = {
        "commit": code_commit(), "experiment": EXPERIMENT, "rtol": RTOL, "samples": int(n_samples),
        "repeats": args.repeats,
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count(), "load_average_1min_before": load_before[0],
                    "load_average_1min_after": os.getloadavg()[0]},
        "rodas4": {"median_ms": 1e3 * t_sim, **sim_spread, "median_ms_with_dataframe": 1e3 * t_full,
                   "frame_median_ms": 1e3 * t_frame, "frame_min_ms": frame_spread["min_ms"],
                   "frame_p75_ms": frame_spread["p75_ms"], **r.stats},
        "scipy_radau_plain_python": {"median_ms": 1e3 * plain["median_s"], "steps": plain["steps"],
                                     "rhs_evaluations": plain["rhs_evaluations"]},
        "scipy_radau_numba_rhs_jac": {"median_ms": 1e3 * t_radau_jit, **r_radau.stats},
        "scipy_lsoda_numba_rhs_jac": {"median_ms": 1e3 * t_lsoda, **r_lsoda.stats},
        "speedup_vs_plain_radau": plain["median_s"] / t_sim,
        "max_relative_error_vs_radau_1e-10": errors,
        "batch": batch,
        # issue 18 item 3 (the issue-3 targets were 1 ms and 50x)
        "targets": {"median_ms<=0.5": 1e3 * t_sim <= 0.5, "speedup>=300": plain["median_s"] / t_sim >= 300,
                    "frame_median_ms<=0.2": 1e3 * t_frame <= 0.2,
                    "error<=1e-4": max(v["rodas4"] for v in errors.values()) <= 1e-4},
    }
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "simulator.json").write_text(json.dumps(res, indent=2))

    rows = [("RODAS4 compiled (simulate)", res["rodas4"]["median_ms"], r.stats["steps"]),
            ("  + full DataFrame of outputs", res["rodas4"]["median_ms_with_dataframe"], r.stats["steps"]),
            ("  .frame of a fresh result alone", res["rodas4"]["frame_median_ms"], r.stats["steps"]),
            ("scipy Radau, plain-Python RHS", res["scipy_radau_plain_python"]["median_ms"], plain["steps"]),
            ("scipy Radau, numba RHS + Jacobian", res["scipy_radau_numba_rhs_jac"]["median_ms"],
             r_radau.stats["steps"]),
            ("scipy LSODA, numba RHS + Jacobian", res["scipy_lsoda_numba_rhs_jac"]["median_ms"],
             r_lsoda.stats["steps"])]
    print(f"lift test 2000 rpm, 467 N, 5 s, rtol {RTOL:g}, {n_samples} samples")
    print(f"{'solver':40s} {'median ms':>10s} {'steps':>7s}")
    for name, ms, steps in rows:
        print(f"{name:40s} {ms:10.3f} {steps:7d}")
    print(f"RODAS4 spread: min {sim_spread['min_ms']:.3f}  p25 {sim_spread['p25_ms']:.3f}  "
          f"p75 {sim_spread['p75_ms']:.3f} ms; load average {load_before[0]:.2f} before")
    print(f"speed-up vs plain Radau: {res['speedup_vs_plain_radau']:.1f}x")
    for name, e in errors.items():
        print(f"max rel error {name:16s} RODAS4 {e['rodas4']:.2e}  plain Radau {e['scipy_radau_plain']:.2e}  "
              f"LSODA {e['scipy_lsoda_numba']:.2e}")
    for k, v in batch.items():
        print(f"batch {k}: {v['simulations_per_s']:.0f} simulations/s ({v['ms_per_simulation']:.3f} ms each)")
    print("targets:", res["targets"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
