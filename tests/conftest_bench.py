"""Helpers for tests that feed identification with bench records (no ingestion).

``bench_dataset`` returns the SI ``Dataset`` a reader of the bench's CSVs gets
(the record's in-memory CSV text parsed back), so these tests need neither the
disk nor the lead's ingestion.  Records are cached per arguments.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from hafo_id.bench import Effects, MotorTruth, PumpTruth, record_dynamometer, record_pump_stand

ROOT = Path(__file__).resolve().parents[1]
RAW = ROOT / "data" / "raw"
TRUTH = ROOT / "tests" / "truth"
DYNO_ID = "dyno-maxon-370426-bench"
PUMP_ID = "pump-tfh040-bench"

#: every instrument effect switched off (the physics and the protocol stay)
CLEAN = {k: False for k in ("noise", "quantisation", "offsets", "calibration_gain", "drift", "jitter", "sensor_lag")}


@lru_cache(maxsize=64)
def _dyno(seed: int, truth_items: tuple, effects_items: tuple):
    return record_dynamometer(MotorTruth(**dict(truth_items)), seed=seed, dataset_id=f"dyno-seed-{seed}",
                              effects=Effects(**dict(effects_items)))


@lru_cache(maxsize=64)
def _pump(seed: int, truth_items: tuple, effects_items: tuple):
    return record_pump_stand(PumpTruth(**dict(truth_items)), seed=seed, dataset_id=f"pump-seed-{seed}",
                             effects=Effects(**dict(effects_items)))


def bench_record(kind: str, seed: int = 0, truth: dict | None = None, effects: dict | None = None):
    t = tuple(sorted((truth or {}).items()))
    e = tuple(sorted((effects or {}).items()))
    return (_dyno if kind == "dynamometer" else _pump)(seed, t, e)


def bench_dataset(kind: str, seed: int = 0, truth: dict | None = None, effects: dict | None = None):
    """(Dataset in SI, truth document) of a bench record."""
    rec = bench_record(kind, seed, truth, effects)
    return rec.to_dataset(), rec.truth


def truth_value(doc: dict, name: str) -> float:
    if name in doc["parameters"]:
        return float(doc["parameters"][name]["value"])
    return float(doc["derived"][name]["value"])
