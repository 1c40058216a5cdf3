"""Virtual test benches: emulate the reference thesis's rigs and instruments and write
datasets in the raw-data contract (``docs/bench.md``).

- ``record_dynamometer`` - motor + speed controller on a dynamometer (thesis 2.4.1)
- ``record_pump_stand`` - pump on a VFD-driven stand with a needle valve (2.4.2)
- ``record_lift_test`` - the assembled transmission lifting weights (2.5), on the
  plant ``lift_rig`` (written apart from the model: it imports none of it)
- ``write_reference`` - the bundled datasets ``dyno-maxon-370426-bench``,
  ``pump-tfh040-bench`` and ``lift-hafo-bench`` with their truth documents

Every record is deterministic given its seed (byte-identical files).  The truth
(mechanisms, parameter values, instrument specs) is returned with the record and
written to ``tests/truth/<dataset-id>.json``; the pipeline never reads it.
"""

from __future__ import annotations

from pathlib import Path

from hafo_id.bench.dynamometer import DynoProtocol, record_dynamometer
from hafo_id.bench.pump_stand import PumpProtocol, record_pump_stand
from hafo_id.bench.truth import ChannelSpec, Effects, MotorTruth, PumpTruth, load_truth, write_truth
from hafo_id.bench.writer import BenchRecord, BenchRun

#: the bundled datasets: id -> (kind, seed)
REFERENCE = {
    "dyno-maxon-370426-bench": ("dynamometer", 370426),
    "pump-tfh040-bench": ("pump_stand", 2012),
    "lift-hafo-bench": ("lift_test", 2013),
}


def reference_records() -> list[BenchRecord]:
    """The bundled reference datasets, as records (with their truth)."""
    out = []
    for dataset_id, (kind, seed) in REFERENCE.items():
        if kind == "dynamometer":
            out.append(record_dynamometer(seed=seed, dataset_id=dataset_id))
        elif kind == "pump_stand":
            out.append(record_pump_stand(seed=seed, dataset_id=dataset_id))
        else:
            from hafo_id.bench.lift_rig import Hardware
            from hafo_id.bench.lift_test import record_lift_test

            out.append(record_lift_test(dataset_id, Hardware(), seed=seed, characterization={
                "motor": "dyno-maxon-370426-bench", "pump": "pump-tfh040-bench"}))
    return out


def write_reference(raw_dir: str | Path = "data/raw", truth_dir: str | Path | None = "tests/truth") -> list[Path]:
    """Write the bundled datasets to ``raw_dir`` and their truth to ``truth_dir``."""
    folders = []
    for rec in reference_records():
        folders.append(rec.write(raw_dir))
        if truth_dir is not None:
            write_truth(rec.truth, Path(truth_dir) / f"{rec.id}.json")
    return folders


__all__ = [
    "REFERENCE",
    "BenchRecord",
    "BenchRun",
    "ChannelSpec",
    "DynoProtocol",
    "Effects",
    "MotorTruth",
    "PumpProtocol",
    "PumpTruth",
    "load_truth",
    "record_dynamometer",
    "record_pump_stand",
    "reference_records",
    "write_reference",
    "write_truth",
]
