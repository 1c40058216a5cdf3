"""In-memory form of an ingested dataset: what the identification stages consume.

Ingestion (``hafo_id.io.ingest``) turns a raw dataset folder into this form and
writes it to ``<processed_dir>/<id>/`` (``runs/<run>.parquet`` per run plus ``ingest.json``);
``load_processed`` reads it back.  Identification code takes ``Dataset`` objects,
so tests can build them directly from frames without touching the disk.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from hafo_id.io.units import INCH_M, UNITS, split_name

#: units that appear only in metadata keys (``dataset.yaml``), beyond the CSV
#: column vocabulary: suffix -> (SI suffix, factor).
METADATA_UNITS: dict[str, tuple[str, float]] = {
    "m2": ("m2", 1.0),
    "mm2": ("m2", 1e-6),
    "in2": ("m2", INCH_M**2),
    "mL": ("m3", 1e-6),
    "cc": ("m3", 1e-6),
    "L": ("m3", 1e-3),
    "m3": ("m3", 1.0),
    "cc_rev": ("m3_rev", 1e-6),
    "m3_rev": ("m3_rev", 1.0),
    "kg_m3": ("kg_m3", 1.0),
    "cSt": ("m2_s", 1e-6),
    "m2_s": ("m2_s", 1.0),
    "Hz": ("Hz", 1.0),
    "kg": ("kg", 1.0),
    "g": ("kg", 1e-3),
    "ohm": ("ohm", 1.0),
    "mH": ("H", 1e-3),
    "H": ("H", 1.0),
    "Nm_A": ("Nm_A", 1.0),
    "mNm_A": ("Nm_A", 1e-3),
    "steps_min": ("steps_s", 1.0 / 60.0),
}

#: metadata keys that end like a unit but are not quantities (calibration slopes).
_NOT_QUANTITIES = {"volts_at_zero", "mm_per_volt", "psi_per_volt"}


def split_metadata_key(key: str) -> tuple[str, str, float] | None:
    """Split a metadata key into (quantity, SI suffix, factor), or ``None``.

    Knows the CSV vocabulary and ``METADATA_UNITS`` (``area_cap_m2``,
    ``dead_volume_mL``, ``displacement_cc_rev``, ``viscosity_cSt`` ...).
    """
    if key in _NOT_QUANTITIES:
        return None
    for suffix in sorted(METADATA_UNITS, key=lambda s: (-s.count("_"), -len(s))):
        tail = "_" + suffix
        if key.endswith(tail) and len(key) > len(tail):
            si, factor = METADATA_UNITS[suffix]
            return key[: -len(tail)], si, factor
    parts = split_name(key)
    if parts is None:
        return None
    quantity, unit = parts
    return quantity, unit.si_suffix, unit.factor


def metadata_to_si(value: Any) -> Any:
    """Copy of a metadata tree with every unit-suffixed number converted to SI.

    ``{"load_lbf": 105}`` -> ``{"load_N": 467.06}``; a unit-suffixed key whose
    value is a mapping (``dead_volume_mL: {cap: 100, rod: 100}``) converts every
    number below it (``dead_volume_m3: {cap: 1e-4, rod: 1e-4}``).  Keys without a
    unit are kept as they are.  Lists are converted element-wise.
    """
    return _to_si(value, None)


def _to_si(value: Any, factor: float | None) -> Any:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for key, sub in value.items():
            parts = split_metadata_key(str(key)) if isinstance(key, str) else None
            if parts is None:
                out[key] = _to_si(sub, factor)
            else:
                quantity, si, f = parts
                out[f"{quantity}_{si}"] = _to_si(sub, f)
        return out
    if isinstance(value, list):
        return [_to_si(v, factor) for v in value]
    if factor is not None and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value) * factor
    return value


@dataclass
class Run:
    """One run (one CSV file) of a dataset, in SI units.

    ``name`` is the file stem; ``meta`` the run's entry in ``dataset.yaml`` as
    written; ``meta_si`` the same converted by ``metadata_to_si``; ``frame`` the
    calibrated time series with SI column names (``time_s``, ``torque_Nm``, ...);
    ``channels`` the contract's channels (required and optional) the file has.
    """

    name: str
    file: str
    meta: dict[str, Any]
    frame: pd.DataFrame
    meta_si: dict[str, Any] = field(default_factory=dict)
    #: the contract's channels the record has (``position``, ``pressure_rod``, ...).
    channels: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.meta_si:
            self.meta_si = metadata_to_si(self.meta)


@dataclass
class Dataset:
    """An ingested dataset: its id, kind, metadata (as written and in SI) and runs."""

    id: str
    kind: str
    metadata: dict[str, Any]
    runs: list[Run]
    metadata_si: dict[str, Any] = field(default_factory=dict)
    raw_sha256: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: model parameters the dataset does not state: name -> {value, unit, source, key}
    fallbacks: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.metadata_si:
            self.metadata_si = metadata_to_si(self.metadata)

    def run(self, name: str) -> Run:
        for r in self.runs:
            if r.name == name:
                return r
        raise KeyError(f"dataset {self.id} has no run {name!r}")


def load_processed(dataset_dir: str | Path) -> Dataset:
    """Read ``<processed_dir>/<id>/`` (``ingest.json`` + parquet files) back into a Dataset."""
    dataset_dir = Path(dataset_dir)
    info = json.loads((dataset_dir / "ingest.json").read_text())
    runs = [
        Run(
            name=r["name"],
            file=r["file"],
            meta=r["meta"],
            frame=pd.read_parquet(dataset_dir / r["parquet"]),
            channels=list(r.get("channels", [])),
        )
        for r in info["runs"]
    ]
    return Dataset(
        id=info["dataset"],
        kind=info["kind"],
        metadata=info["metadata"],
        runs=runs,
        raw_sha256=info.get("raw_sha256", {}),
        warnings=info.get("warnings", []),
        fallbacks=info.get("fallbacks", {}),
    )


__all__ = ["Dataset", "Run", "load_processed", "metadata_to_si", "split_metadata_key", "UNITS"]
