"""Data-overview figures for the reports: the ingested channels of a dataset against time.

This is a picture of the data as ingested (``<processed_dir>/<id>/runs/<run>.parquet``,
SI units), not of any result: nothing is fitted or recomputed here, long records
are only thinned for drawing.  One panel per main channel of the dataset's kind,
every run overlaid.  ``save_data_overview`` writes the PDF + PNG pair the results
contract asks for (``<reports_dir>/figures/data-<dataset-id>.{pdf,png}``).

Figures are ``matplotlib.figure.Figure`` objects made without pyplot (no global
state, no display needed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hafo_id.io.dataset import Dataset, load_processed

#: kind -> main channels (column, axis label, factor from SI to the axis unit).
CHANNELS: dict[str, list[tuple[str, str, float]]] = {
    "dynamometer": [
        ("speed_rad_s", "shaft speed (rad/s)", 1.0),
        ("torque_Nm", "torque (N·m)", 1.0),
        ("voltage_V", "supply voltage (V)", 1.0),
        ("current_A", "supply current (A)", 1.0),
    ],
    "pump_stand": [
        ("speed_rad_s", "shaft speed (rad/s)", 1.0),
        ("torque_Nm", "shaft torque (N·m)", 1.0),
        ("flow_m3_s", "flow rate (m³/s)", 1.0),
        ("pressure_Pa", "pressure (Pa)", 1.0),
    ],
    "lift_test": [
        ("position_m", "piston position (m)", 1.0),
        ("velocity_m_s", "piston velocity (m/s)", 1.0),
        ("pressure_rod_Pa", "rod-side pressure (Pa)", 1.0),
        ("motor_speed_rad_s", "motor speed (rad/s)", 1.0),
        ("current_A", "motor current (A)", 1.0),
    ],
    "gait": [
        ("angle_rad", "ankle angle (rad)", 1.0),
        ("torque_Nm", "ankle torque (N·m)", 1.0),
        ("angular_velocity_rad_s", "angular velocity (rad/s)", 1.0),
    ],
}

#: most points drawn per run and channel (longer records are thinned by striding).
MAX_POINTS = 4000


def main_channels(kind: str, columns: list[str]) -> list[tuple[str, str, float]]:
    """The main channels of ``kind`` present in ``columns`` (all numeric columns but
    time for a kind the table does not know)."""
    known = [c for c in CHANNELS.get(kind, []) if c[0] in columns]
    if known:
        return known
    return [(c, c, 1.0) for c in columns if c not in ("time_s", "gait_percent")][:4]


def _apply_style(fig: Figure) -> None:
    """Use the house style module when it is there; keep matplotlib's defaults otherwise."""
    try:
        from hafo_id.report import style  # optional: the house style, written elsewhere
    except ImportError:
        return
    for name in ("apply", "apply_style", "style_figure"):
        func = getattr(style, name, None)
        if callable(func):
            try:
                func(fig)
            except TypeError:
                pass
            return


def data_overview(dataset: Dataset) -> Figure:
    """Raw (ingested, SI) channels of every run against time, one panel per channel."""
    columns = sorted({c for r in dataset.runs for c in r.frame.columns})
    chans = main_channels(dataset.kind, columns)
    n = max(len(chans), 1)
    ncols = 2 if n > 2 else 1
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(7.0, 1.9 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    xcol = "gait_percent" if dataset.kind == "gait" else "time_s"
    xlabel = "gait cycle (%)" if xcol == "gait_percent" else "time (s)"
    colors = _colors(len(dataset.runs))
    for i, (col, label, factor) in enumerate(chans):
        ax = axes[i // ncols][i % ncols]
        for run, color in zip(dataset.runs, colors, strict=True):
            f = run.frame
            if col not in f.columns or xcol not in f.columns:
                continue
            step = max(1, len(f) // MAX_POINTS)
            x = f[xcol].to_numpy()[::step]
            y = f[col].to_numpy()[::step] * factor
            ax.plot(x, y, lw=0.8, color=color, label=run.name)
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3, alpha=0.5)
    for j in range(len(chans), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    if len(dataset.runs) <= 8:
        axes[0][0].legend(fontsize=7, loc="best", frameon=False)
    else:
        fig.suptitle(f"{len(dataset.runs)} runs overlaid (colour: run order)", fontsize=8)
    _apply_style(fig)
    return fig


def _colors(n: int) -> list:
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["viridis"](v) for v in np.linspace(0, 0.95, n)]


def save_data_overview(processed_dataset_dir: str | Path, figures_dir: str | Path) -> list[Path]:
    """Draw the overview of ``<processed_dir>/<id>/`` and save
    ``figures_dir/data-<id>.pdf`` and ``.png``; return the two paths."""
    dataset = load_processed(processed_dataset_dir)
    fig = data_overview(dataset)
    from hafo_id.report import style

    style.fit_for_print(fig)
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for ext, kw in (("pdf", {}), ("png", {"dpi": 200})):
        path = figures_dir / f"data-{dataset.id}.{ext}"
        tmp = path.with_name(f".{path.name}.tmp")
        fig.savefig(tmp, format=ext, metadata=_metadata(dataset, ext, fig), **kw)
        tmp.replace(path)
        out.append(path)
    return out


def _metadata(dataset: Dataset, ext: str, fig: Figure) -> dict:
    title = f"Data overview: {dataset.id}"
    if ext == "png":
        from hafo_id.report import style

        return {"Title": title, "Description": overview_caption(dataset),
                style.MIN_FONT_KEY: f"{style.smallest_font_pt(fig):.2f}"}
    return {"Title": title, "Subject": overview_caption(dataset), "CreationDate": None}


def overview_caption(dataset: Dataset) -> str:
    """The figure's caption (also used by the reports)."""
    runs = len(dataset.runs)
    return (f"Ingested channels of {dataset.id} ({dataset.kind}, {runs} run{'s' if runs != 1 else ''}) "
            "against time, in SI units after calibration; no model involved.")
