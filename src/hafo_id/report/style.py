"""House style for the project's figures (matplotlib, Agg backend).

Colours: ``DATA`` for measurements (markers), ``MODEL_BEFORE`` for a baseline /
nominal model (dashed), ``MODEL_AFTER`` for the identified / final model (solid);
``series_colors(n)`` for several series in one axes (e.g. one per speed).  Use
``apply()`` once before plotting (or the ``figure()`` helper) and ``save()`` to
write PDF and PNG side by side.

Print size: the reports place a figure at its own size, scaled down only when it is
wider than the text (``PRINT_WIDTH_IN``, the width of the Typst template's text
block).  ``fit_for_print`` (called by ``save``) makes every figure fit that width
and raises any text below ``MIN_PRINT_PT``, so figure text is at least 7 pt on the
printed page; the PNG records its smallest font (``MIN_FONT_KEY``) for the reports.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.text import Text  # noqa: E402

DATA = "#333333"
MODEL_BEFORE = "#d95f02"
MODEL_AFTER = "#1b9e77"
HIGHLIGHT = "#7570b3"
SERIES = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]

LINESTYLE_MODEL_BEFORE = "--"
LINESTYLE_MODEL_AFTER = "-"
MARKER_DATA = "o"

RCPARAMS = {
    "figure.figsize": (6.0, 4.0),
    "figure.dpi": 100,
    "savefig.dpi": 200,
    "savefig.bbox": "tight",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.4,
    "lines.markersize": 4.5,
    "pdf.fonttype": 42,
    "svg.hashsalt": "hafo-id",
}


#: width of the reports' text block (A4, 2.2 cm margins: 16.6 cm), inches
PRINT_WIDTH_IN = 16.6 / 2.54
#: the smallest figure text on the printed page, points
MIN_PRINT_PT = 7.0
#: PNG text chunk holding the smallest font of the saved figure (points, at its own size)
MIN_FONT_KEY = "hafo-id min font pt"
#: PNG resolution
PNG_DPI = 200


def _texts(fig) -> list[Text]:
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]


def smallest_font_pt(fig) -> float | None:
    """The smallest visible text of ``fig`` in points (tick labels included)."""
    fig.draw_without_rendering()
    sizes = [t.get_fontsize() for t in _texts(fig)]
    return min(sizes) if sizes else None


#: a figure is not shrunk below this fraction of its drawn width by ``fit_for_print``
MIN_SHRINK = 0.6


def fit_for_print(fig, width_in: float = PRINT_WIDTH_IN, min_pt: float = MIN_PRINT_PT):
    """Make ``fig`` print at its own size within ``width_in`` with no text below ``min_pt``:
    raise small text (tick labels through ``tick_params``), then shrink the figure (its
    fonts keep their size) until its tight bounding box fits the width.  A figure without
    a layout engine gets matplotlib's tight layout so that it is laid out again."""
    if fig.get_layout_engine() is None:
        fig.set_layout_engine("tight")
    fig.draw_without_rendering()
    for ax in fig.axes:
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            labels = [t for t in axis.get_ticklabels() if t.get_text()]
            if labels and min(t.get_fontsize() for t in labels) < min_pt:
                ax.tick_params(axis=which, labelsize=min_pt)
    for t in _texts(fig):
        if t.get_fontsize() < min_pt:
            t.set_fontsize(min_pt)
    w0 = fig.get_size_inches()[0]
    for _ in range(6):
        fig.draw_without_rendering()
        w, h = fig.get_size_inches()
        if w < MIN_SHRINK * w0:
            # text that does not shrink with the figure (a wide legend) keeps the box
            # wide: shrinking further would only squash the axes
            break
        # the width of the saved file: the tight box and its padding (savefig.bbox "tight"), else the figure
        pad = float(plt.rcParams["savefig.pad_inches"])
        saved = max(w, fig.get_tightbbox().width + 2 * pad)
        if saved <= width_in:
            break
        s = width_in / saved * 0.995
        fig.set_size_inches(w * s, h * s)
    return fig


def apply() -> None:
    """Set the house rcParams (idempotent)."""
    plt.rcParams.update(RCPARAMS)


def series_colors(n: int) -> list[str]:
    return [SERIES[i % len(SERIES)] for i in range(n)]


def figure(nrows: int = 1, ncols: int = 1, **kw):
    apply()
    return plt.subplots(nrows, ncols, **kw)


def png_metadata(fig, caption: str | None = None) -> dict:
    """PNG text chunks of a saved figure: its caption and smallest font."""
    meta = {"Software": None, MIN_FONT_KEY: f"{smallest_font_pt(fig):.2f}"}
    if caption:
        meta["Description"] = " ".join(caption.split())
    return meta


def save(fig, stem: str | Path, formats: tuple[str, ...] = ("pdf", "png"),
         caption: str | None = None) -> list[Path]:
    """Save ``fig`` as ``<stem>.pdf`` and ``<stem>.png`` (creates the folder), fitted
    for print (:func:`fit_for_print`); ``caption`` goes into the PNG's ``Description``
    (the reports' caption). Closes the figure."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    # shrinking a tall multi-panel figure to the print width can leave tight layout
    # no room: the figure is then kept as laid out and saved with its tight bounding box
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Tight layout not applied", category=UserWarning)
        return _fit_and_save(fig, stem, formats, caption)


def _fit_and_save(fig, stem: Path, formats: tuple[str, ...], caption: str | None) -> list[Path]:
    fit_for_print(fig)
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        meta = ({"CreationDate": None} if fmt == "pdf"
                else (png_metadata(fig, caption) if fmt == "png" else None))
        fig.savefig(path, format=fmt, metadata=meta, **({"dpi": PNG_DPI} if fmt == "png" else {}))
        paths.append(path)
    plt.close(fig)
    return paths
