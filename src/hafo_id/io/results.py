"""Writing the results contract's documents: atomic JSON and CSV, JSON-safe values
and the provenance block every stage's document carries.

Shared by every stage (identification, diagnosis, the diagnosis benchmark); it
sits in ``io`` beside :mod:`hafo_id.io.atomic` so that no stage borrows another's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from hafo_id import __version__
from hafo_id.io.atomic import atomic_path


def write_json(path: str | Path, doc: dict) -> None:
    """Write JSON atomically (temporary file in the same folder, then rename)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2, allow_nan=False, default=_json_default) + "\n")


def write_csv(path: str | Path, frame: pd.DataFrame) -> None:
    """Write a CSV table atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def provenance(datasets, config: dict | None) -> dict:
    """The raw files' SHA-256 (``<dataset>/<file>``), the package version and the
    stage's configuration."""
    hashes = {}
    for ds in datasets:
        for f, h in ds.raw_sha256.items():
            hashes[f"{ds.id}/{f}"] = h
    return {"raw_sha256": hashes, "package_version": __version__, "config": config or {}}


def finite_json(doc):
    """A copy of ``doc`` safe for JSON: NaN/inf floats become None ("null when
    unknown"), numpy scalars plain Python numbers, tuples lists."""
    if isinstance(doc, dict):
        return {k: finite_json(v) for k, v in doc.items()}
    if isinstance(doc, list | tuple):
        return [finite_json(v) for v in doc]
    if hasattr(doc, "item") and not isinstance(doc, str):
        doc = doc.item()
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    return doc


__all__ = ["finite_json", "provenance", "write_csv", "write_json"]
