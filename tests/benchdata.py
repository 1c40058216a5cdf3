"""Bench datasets for tests: record on the virtual rig, write, ingest (as the pipeline does)."""

from __future__ import annotations

from pathlib import Path

from pytest import approx

from hafo_id.io.ingest import build_dataset
from hafo_id.io.validate import check_dataset


def ingest_record(record, raw_dir: Path, known: dict[str, str] | None = None):
    """Write a BenchRecord under ``raw_dir`` and ingest it in memory (SI Dataset)."""
    folder = record.write(raw_dir)
    known = known or {record.id: record.kind}
    checked = check_dataset(folder, known)
    if record.kind == "lift_test" and "characterization" not in record.metadata:
        # a lone lift test in a temp dir has no motor/pump datasets beside it
        checked.problems = [p for p in checked.problems if "characterization" not in p.message]
    return build_dataset(checked)


def assert_same_truth(a, b, where="truth"):
    """A regenerated truth document equals the stored one: the same keys, lists and
    strings, and floats to 1e-9 relative (their last digits follow the numerical
    libraries' summation order: numpy 2.4 against 2.3)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            assert_same_truth(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_truth(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert b == approx(a, rel=1e-9, abs=1e-300), where
    else:
        assert a == b, where
