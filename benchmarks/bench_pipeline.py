"""Benchmark: ``reproduce_all`` on the bundled data from a clean state, then the
incremental run after adding one lift-test dataset.

    python benchmarks/bench_pipeline.py [--cores 2]

Targets (issue 7, 2-core machine): cold run under 5 minutes after installation,
incremental run under 1 minute.  The processed and reports directories are
temporary, the raw directory a temporary copy of data/raw (so the repository is
not touched).  As an in-process baseline the script also times a Snakemake dry run
of the same DAG, so the ratios say how much of the time is the work itself.
Note: the numba cache (~/.cache/hafo-id) is kept between runs, as after
installation; delete it to include the one-off compilation.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import report  # noqa: E402


def snakemake(cores, raw, processed, reports, *extra, log: Path | None = None) -> float:
    cmd = [sys.executable, "-m", "snakemake", "--cores", str(cores), "--snakefile",
           str(ROOT / "Snakefile"), "--directory", str(ROOT), "reproduce_all", *extra,
           "--config", f"raw_dir={raw}", f"processed_dir={processed}", f"reports_dir={reports}"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    dt = time.perf_counter() - t0
    if log is not None:
        log.write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise SystemExit(proc.stdout[-3000:] + proc.stderr[-3000:])
    return dt


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cores", default="2")
    args = ap.parse_args()
    from hafo_id.bench.lift_rig import Hardware
    from hafo_id.bench.lift_test import record_lift_test

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        raw = tmp / "raw"
        shutil.copytree(ROOT / "data" / "raw", raw)
        dry = snakemake(args.cores, raw, tmp / "p", tmp / "r", "--dry-run")
        cold = snakemake(args.cores, raw, tmp / "p", tmp / "r")
        rec = record_lift_test("lift-hafo-bench-2", Hardware(), seed=77, characterization={
            "motor": "dyno-maxon-370426-bench", "pump": "pump-tfh040-bench"})
        rec.write(raw)
        incremental = snakemake(args.cores, raw, tmp / "p", tmp / "r",
                                log=ROOT / "benchmarks" / "results" / "pipeline_incremental.log")
        nothing = snakemake(args.cores, raw, tmp / "p", tmp / "r")
    result = {"cores": args.cores, "dry_run_s": dry, "cold_s": cold, "incremental_s": incremental,
              "nothing_to_do_s": nothing, "cold_target_s": 300, "incremental_target_s": 60,
              "cold_meets_target": cold <= 300, "incremental_meets_target": incremental <= 60,
              "cold_to_dry_run_ratio": cold / dry, "incremental_to_dry_run_ratio": incremental / dry}
    report("pipeline", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
