"""Ingestion: a checked raw dataset -> SI frames -> ``<processed_dir>/<id>/``.

Per run, ``runs/<run>.parquet`` holds the calibrated time series with SI column names
(``time_s``, ``speed_rad_s``, ``torque_Nm``, ``position_m``, ``pressure_rod_Pa``,
``pressure_cap_Pa``, ``velocity_m_s`` ...); ``ingest.json`` lists the runs and the
channels each has, the raw files' sha256, the metadata, the warnings and the
``fallbacks`` (model values the dataset does not state).  Everything is written to a temporary folder beside
the target and moved into place, ``ingest.json`` last, so an interrupted run
never leaves a half-written dataset that looks complete.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from hafo_id import __version__
from hafo_id.io import contract
from hafo_id.io.dataset import Dataset, Run, metadata_to_si
from hafo_id.io.units import split_name
from hafo_id.io.validate import (
    Checked,
    Table,
    calibration_slope,
    check_dataset,
    dataset_kinds,
    resolve_characterization,
    sha256_of,
)
from hafo_id.io.yamlio import to_plain

#: default Savitzky-Golay window for the lift-test velocity (s) and polynomial order.
VELOCITY_WINDOW_S = 0.25
VELOCITY_POLYORDER = 2


def differentiate(t_s: np.ndarray, x: np.ndarray, window_s: float = VELOCITY_WINDOW_S,
                  polyorder: int = VELOCITY_POLYORDER) -> np.ndarray:
    """Noise-robust derivative dx/dt by a Savitzky-Golay filter (local polynomial fit).

    Finite differences of a quantised 100 Hz potentiometer signal amplify its noise
    (the thesis, §4.2.3); a local least-squares polynomial of order ``polyorder`` over
    ``window_s`` seconds differentiates while smoothing.  Assumes near-uniform
    sampling (the median step is used); the window is widened to an odd sample count.
    """
    n = t_s.size
    if n < polyorder + 2:
        return np.gradient(x, t_s) if n > 1 else np.zeros_like(x)
    dt = _median(np.diff(t_s))
    win = max(polyorder + 2, int(round(window_s / dt)))
    win += 1 - win % 2
    if win > n:
        win = n - (1 - n % 2)
    return _savgol_derivative_operator(n, win, polyorder, dt) @ np.asarray(x, dtype=float)


def derivative_operator(t_s: np.ndarray, window_s: float = VELOCITY_WINDOW_S,
                        polyorder: int = VELOCITY_POLYORDER) -> np.ndarray:
    """The matrix ``D`` with ``differentiate(t_s, x, window_s, polyorder) == D @ x``
    (which derived samples a given sample reaches: :mod:`hafo_id.io.censoring`)."""
    n = t_s.size
    if n < polyorder + 2:
        return np.eye(n)
    dt = _median(np.diff(t_s))
    win = max(polyorder + 2, int(round(window_s / dt)))
    win += 1 - win % 2
    if win > n:
        win = n - (1 - n % 2)
    return _savgol_derivative_operator(n, win, polyorder, dt)


def _median(d: np.ndarray) -> float:
    """``np.median`` of a 1-D array without its overhead (it is called per simulation)."""
    m = d.size
    k = m // 2
    if m % 2:
        return float(np.partition(d, k)[k])
    p = np.partition(d, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2.0)


@functools.lru_cache(maxsize=64)
def _savgol_derivative_operator(n: int, win: int, polyorder: int, dt: float) -> np.ndarray:
    """The ``n x n`` matrix of ``savgol_filter(x, win, polyorder, deriv=1, delta=dt,
    mode="interp")``: the filter is linear in ``x``, so its matrix (the filter applied
    to the identity) gives the same derivative as one product.  The transient fit
    differentiates every simulated position; building the filter's edge polynomials
    anew for each of tens of thousands of simulations cost more than integrating them."""
    op = savgol_filter(np.eye(n), win, polyorder, deriv=1, delta=dt, mode="interp", axis=0)
    op.setflags(write=False)
    return op


def _frame(checked: Checked, run: dict, table: Table, settings: dict) -> pd.DataFrame:
    meta = checked.metadata
    kind = meta["kind"]
    cols = checked.columns.get(table.file, {})
    data: dict[str, np.ndarray] = {}
    first = table.header[0]
    if first == "gait_percent":
        pct = table.column(first)
        meta_si = metadata_to_si(meta)
        stride = meta_si.get("stride_time_s")
        if stride is None:
            stride = 2.0 / meta_si["cadence_steps_s"]
        data["time_s"] = pct / 100.0 * stride
        data["gait_percent"] = pct
    lift_special = ({cols.get(q) for q in ("position", "pressure", "pressure_cap")} - {None}
                    if kind == "lift_test" else set())
    for name in table.header:
        if name in lift_special:
            continue
        parts = split_name(name)
        if parts is None:
            continue
        quantity, unit = parts
        si = f"{quantity}_{unit.si_suffix}"
        data[si] = table.column(name) * unit.factor
    if kind == "lift_test":
        cal = meta["calibration"]
        pv = table.column(cols["position"])
        pr = table.column(cols["pressure"])
        data["position_m"] = (pv - cal["position"]["volts_at_zero"]) * calibration_slope(
            cal["position"], "position"
        )
        data["pressure_rod_Pa"] = (pr - cal["pressure"]["volts_at_zero"]) * calibration_slope(
            cal["pressure"], "pressure"
        )
        if "pressure_cap" in cols:
            pc = table.column(cols["pressure_cap"])
            data["pressure_cap_Pa"] = (pc - cal["pressure_cap"]["volts_at_zero"]) * (
                calibration_slope(cal["pressure_cap"], "pressure"))
        data["position_V"] = pv
        data["pressure_V"] = pr
        if "pressure_cap" in cols:
            data["pressure_cap_V"] = pc
        data["velocity_m_s"] = differentiate(
            data["time_s"], data["position_m"], settings.get("velocity_window_s", VELOCITY_WINDOW_S)
        )
    if kind == "gait":
        if "angular_velocity_rad_s" not in data:
            data["angular_velocity_rad_s"] = np.gradient(data["angle_rad"], data["time_s"])
    frame = pd.DataFrame(data)
    return frame


def channels_of(kind: str, columns: dict[str, str]) -> list[str]:
    """The contract's channels a file has (``checked.columns[file]``), in the contract's order."""
    return [contract.channel_name(kind, spec.quantity) for spec in contract.COLUMNS.get(kind, ())
            if spec.quantity in columns]


def dataset_channels(dataset: Dataset) -> list[str]:
    """The channels any run of the dataset has, in the contract's order."""
    order = [contract.channel_name(dataset.kind, s.quantity)
             for s in contract.COLUMNS.get(dataset.kind, ())]
    present = {c for r in dataset.runs for c in r.channels}
    return [c for c in order if c in present]


#: where a fallback value of ``LIFT_OPTIONAL`` comes from.
INSTRUMENT_CLASS_SOURCE = "hafo-id's instrument-class default (docs/raw-data-format.md)"


def _yaml_key(section: str, si_key: str) -> str:
    """``("pipe", "length_m")`` -> ``pipe.length_<unit>``: the dataset.yaml key that states it."""
    from hafo_id.io.dataset import split_metadata_key

    def unitless(key):
        parts = split_metadata_key(key)
        return f"{parts[0]}_<unit>" if parts else key

    return f"{unitless(section)}.{unitless(si_key)}"


def lift_fallbacks(metadata: dict, channels: list[str]) -> dict[str, dict]:
    """Every value a lift test's model uses that ``dataset.yaml`` does not state.

    The model parameters of ``contract.LIFT_PARAMETERS`` (the same table the transient
    stage reads the metadata through) that the dataset leaves out keep their prototype
    value; the optional instrument values of ``contract.LIFT_OPTIONAL`` take their
    documented default (those of a channel only when a run has that channel).
    Returns ``{name: {"value", "unit", "source", "key"}}``; empty when nothing is missing.
    """
    from hafo_id.parameters import load_parameters

    meta_si = metadata_to_si(metadata)
    prototype = load_parameters("prototype")
    out: dict[str, dict] = {}
    for section, key, name, _factor in contract.LIFT_PARAMETERS:
        node = meta_si.get(section)
        if isinstance(node, dict) and key in node:
            continue
        out[name] = {"value": float(getattr(prototype, name)), "unit": prototype.unit(name),
                     "source": "prototype parameter set (hafo_id/parameters/prototype.yaml): "
                               + str(prototype.sources.get(name, "prototype")),
                     "key": _yaml_key(section, key)}
    for spec in contract.LIFT_OPTIONAL:
        if spec.channel is not None and spec.channel not in channels:
            continue
        node = metadata
        for part in spec.path:
            node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            out[spec.key] = {"value": spec.default, "unit": spec.unit,
                             "source": INSTRUMENT_CLASS_SOURCE, "key": spec.key}
    return out


def build_dataset(checked: Checked, settings: dict | None = None) -> Dataset:
    """Turn a checked (problem-free) dataset into SI frames in memory."""
    checked.raise_if_bad()
    settings = settings or {}
    meta = checked.metadata
    runs = []
    for run in meta["runs"]:
        table = checked.tables[run["file"]]
        runs.append(
            Run(
                name=Path(run["file"]).stem,
                file=run["file"],
                meta=to_plain(run),
                frame=_frame(checked, run, table, settings),
                channels=channels_of(meta["kind"], checked.columns.get(run["file"], {})),
            )
        )
    folder = checked.folder
    hashes = {"dataset.yaml": sha256_of(folder / "dataset.yaml")}
    for run in meta["runs"]:
        hashes[run["file"]] = sha256_of(folder / run["file"])
    channels = list(dict.fromkeys(c for r in runs for c in r.channels))
    plain = to_plain(meta)
    return Dataset(
        id=meta["id"],
        kind=meta["kind"],
        metadata=plain,
        runs=runs,
        raw_sha256=hashes,
        warnings=list(checked.warnings),
        fallbacks=lift_fallbacks(plain, channels) if meta["kind"] == "lift_test" else {},
    )


#: the folder of a processed dataset that holds one parquet file per run.
RUNS_DIR = "runs"


def write_processed(dataset: Dataset, out_dir: str | Path, extra: dict | None = None) -> Path:
    """Write the dataset to ``out_dir`` (``<processed_dir>/<id>``: ``ingest.json`` and
    ``runs/<run>.parquet``) atomically."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        runs = []
        (tmp / RUNS_DIR).mkdir()
        for run in dataset.runs:
            parquet = f"{RUNS_DIR}/{run.name}.parquet"
            run.frame.to_parquet(tmp / parquet, index=False)
            runs.append(
                {
                    "name": run.name,
                    "file": run.file,
                    "parquet": parquet,
                    "n_samples": len(run.frame),
                    "columns": list(run.frame.columns),
                    "channels": list(run.channels),
                    "meta": run.meta,
                }
            )
        info = {
            "dataset": dataset.id,
            "kind": dataset.kind,
            "runs": runs,
            "raw_sha256": dataset.raw_sha256,
            "warnings": dataset.warnings,
            "channels": dataset_channels(dataset),
            "fallbacks": dataset.fallbacks,
            "metadata": dataset.metadata,
            "package_version": __version__,
        }
        if extra:
            info.update(extra)
        (tmp / "ingest.json").write_text(json.dumps(info, indent=2, sort_keys=False) + "\n")
        out_dir.mkdir(exist_ok=True)
        # stale runs: the runs folder, and run files of the layout before it
        for stale in out_dir.iterdir():
            if stale.is_file() and stale.suffix == ".parquet":
                stale.unlink()
        shutil.rmtree(out_dir / RUNS_DIR, ignore_errors=True)
        for f in sorted(tmp.iterdir(), key=lambda p: p.name == "ingest.json"):
            os.replace(f, out_dir / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out_dir


def ingest(
    dataset_dir: str | Path,
    out_dir: str | Path,
    max_file_mb: float = contract.DEFAULT_MAX_FILE_MB,
    settings: dict | None = None,
) -> Dataset:
    """Check, convert and write one dataset; raise ``DatasetError`` listing every problem."""
    dataset_dir = Path(dataset_dir)
    known = dataset_kinds(dataset_dir.parent)
    checked = check_dataset(dataset_dir, known, max_file_mb)
    dataset = build_dataset(checked, settings)
    extra = {}
    if dataset.kind == "lift_test":
        extra["characterization"] = resolve_characterization(checked.metadata, known)
    write_processed(dataset, out_dir, extra)
    return dataset
