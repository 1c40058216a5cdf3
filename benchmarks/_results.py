"""Shared by the benchmarks: write a result to benchmarks/results/<name>.json and print it."""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def report(name: str, result: dict) -> Path:
    out = RESULTS / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    for k, v in result.items():
        print(f"{k:28s} {v}")
    return out


def chain_rows(work_dir, one, *, keep=None, skip=(), rows_path=None) -> list[dict]:
    """One row per scenario folder of a Monte-Carlo work directory (``mc-NNN-<digest>/``):
    ``one(folder)``, or ``{"id", "error"}`` when it raises (the rest go on).  ``keep(folder,
    truth)`` selects the folders (default: every one with a ``truth.json``); ids in ``skip``
    are left out; each row is printed and, with ``rows_path``, appended to it (JSON lines)."""
    rows = []
    for d in sorted(Path(work_dir).glob("mc-*-*")):
        truth_file = d / "truth.json"
        sid = "-".join(d.name.split("-")[:2])
        if not truth_file.exists() or sid in skip:
            continue
        if keep is not None and not keep(d, json.loads(truth_file.read_text())):
            continue
        try:
            row = one(d)
        except Exception as exc:  # a scenario's failure is a row, the rest go on
            row = {"id": sid, "error": f"{type(exc).__name__}: {exc}"}
        rows.append(row)
        print(json.dumps(row, default=float), flush=True)
        if rows_path:
            with open(rows_path, "a") as fh:
                fh.write(json.dumps(row, default=float) + "\n")
    return rows


def chain_parser(description: str, out_name: str):
    """The command line of a benchmark over a Monte-Carlo work directory's chains:
    ``WORK_DIR``, ``--rows``, ``--summarise``, ``--out`` (default ``results/<out_name>``),
    ``--note``."""
    import argparse

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("work_dir", nargs="?")
    ap.add_argument("--rows", help="append each scenario's row (JSON lines) here")
    ap.add_argument("--summarise", help="only summarise the rows of this JSON-lines file")
    ap.add_argument("--out", default=str(RESULTS / out_name))
    ap.add_argument("--note", default="")
    return ap


def median_elapsed(rows: list[dict]) -> float | None:
    """The median ``elapsed_s`` of the rows without an error."""
    times = sorted(r["elapsed_s"] for r in rows if "error" not in r)
    return times[len(times) // 2] if times else None
