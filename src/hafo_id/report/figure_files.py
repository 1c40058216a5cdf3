"""The pipeline's figure files in a report: which stage a figure belongs to (from its
file name), its caption (sidecar, PNG text chunk or the writer's known caption), and
its placement at print size in the build folder.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from hafo_id.report.formatting import _float
from hafo_id.report.results import STAGES

#: thesis figure numbers (figN_M in a file name) -> stage.
THESIS_FIGURE_STAGE = {
    "3_11": "pump", "3_12": "pump", "3_13": "pump", "3_14": "motor",
    "3_15": "leakage", "3_16": "leakage", "3_17": "leakage",
    "3_18": "transient", "3_19": "transient", "3_20": "transient",
}


#: words in a figure's file name that tie it to a stage (besides the stage names).
FIGURE_WORDS = {"validation": "transient", "lift": "transient", "residual": "diagnosis",
                "diagnosis": "diagnosis", "effects": "diagnosis"}


def figure_stage(stem: str) -> str | None:
    """The stage a figure belongs to, from its file name (``pump_efficiency``,
    ``fig3_15_leakage_velocity_800rpm``, ``diagnosis-residuals`` ...), or None."""
    name = Path(stem).name.lower()
    tokens = re.split(r"[-_.\s/]+", str(stem).lower())
    if "design" in tokens:  # figures/design/: the design study (Figs 3.2-3.7, optimisation)
        return "design"
    m = re.match(r"fig(?:ure)?_?(\d+)[_.](\d+)", name)
    if m and f"{m.group(1)}_{m.group(2)}" in THESIS_FIGURE_STAGE:
        return THESIS_FIGURE_STAGE[f"{m.group(1)}_{m.group(2)}"]
    for t in tokens:
        if t in STAGES:
            return t
    for t in tokens:
        if t in FIGURE_WORDS:
            return FIGURE_WORDS[t]
    return None


def figure_caption(stem: str, files: dict[str, Path]) -> str:
    """A figure's caption: the sidecar ``<stem>.caption.txt`` when there is one, else
    the PNG's ``Description``/``Title`` text chunk, else words from the file name."""
    base = next(iter(files.values()))
    side = base.with_name(Path(stem).name + ".caption.txt")
    if side.is_file():
        return side.read_text().strip()
    png = files.get("png")
    if png is not None:
        try:
            from PIL import Image

            with Image.open(png) as im:
                text = getattr(im, "text", {}) or {}
            for key in ("Description", "Caption", "Title"):
                if text.get(key):
                    return str(text[key]).strip()
        except Exception:  # noqa: BLE001 - a caption is never worth failing a report
            pass
    known = _known_caption(Path(stem).name)
    if known:
        return known
    words = re.sub(r"[-_]+", " ", Path(stem).name)
    m = re.match(r"fig\s?(\d+) (\d+)\s*(.*)", words)
    if m:
        return (f"Comparison as in Fig. {m.group(1)}.{m.group(2)} of the reference thesis: "
                f"{m.group(3)}.")
    return (f"Figure {Path(stem).name} (no caption recorded; the file name is all that says what "
            "it shows).")


def _known_caption(name: str) -> str | None:
    """The caption the figure's writer defines for a file name (component and design
    figures), for a figure file drawn before its writer recorded captions."""
    from hafo_id.report.figures_components import CAPTIONS
    from hafo_id.report.figures_design import THESIS_FIGURES

    if name in CAPTIONS:
        return CAPTIONS[name]
    if name in THESIS_FIGURES:
        return THESIS_FIGURES[name][2] + ", over the gait cycle of the gait dataset (design study)."
    return {"design_pareto": "Battery power against mass of the sampled designs (feasible and "
                             "not), the Pareto front and the optima (design optimisation).",
            "design_exploration": "Model exploration of the design space: requirement traces and "
                                  "peak values across the explored designs."}.get(name)


def _print_size(path: Path) -> tuple[float | None, float | None]:
    """``(width_in, smallest_font_pt)`` of a PNG at its own size (pixels over its dpi;
    the font its writer recorded, ``style.MIN_FONT_KEY``), None where unknown."""
    if path.suffix.lower() != ".png":
        return None, None
    try:
        from PIL import Image

        with Image.open(path) as im:
            dpi = (im.info.get("dpi") or (None,))[0]
            width = im.size[0] / float(dpi) if dpi else None
            font = _float((getattr(im, "text", {}) or {}).get(_style_key()))
    except Exception:  # noqa: BLE001 - an unreadable PNG is embedded at the text width
        return None, None
    return width, font


def _style_key() -> str:
    from hafo_id.report.style import MIN_FONT_KEY

    return MIN_FONT_KEY


def _stage_figure(path: Path, build_dir: Path, caption: str) -> dict | None:
    """A figure as the template places it: at its own size, scaled down only to the
    text width; ``print_min_font_pt`` is its smallest text on the page (None: unknown)."""
    from hafo_id.report.style import PRINT_WIDTH_IN

    if not path.is_file():
        return None
    figs = build_dir / "figs"
    figs.mkdir(exist_ok=True)
    target = figs / f"{len(list(figs.iterdir())):03d}-{path.name}"
    shutil.copyfile(path, target)
    width, font = _print_size(path)
    scale = min(1.0, PRINT_WIDTH_IN / width) if width else None
    return {"path": str(target.relative_to(build_dir)), "caption": caption,
            "width_frac": round(width / PRINT_WIDTH_IN, 4) if scale == 1.0 else 1.0,
            "print_scale": scale, "print_min_font_pt": font * scale if font and scale else None}


def _figures_for(stage: str, stems: dict[str, dict[str, Path]], ds_filter: str | None,
                 known_ids: list[str], build_dir: Path) -> tuple[list[dict], list[str]]:
    figs, missing = [], []
    for stem, files in sorted(stems.items(), key=lambda kv: _natural_key(kv[0])):
        if Path(stem).name.startswith("data-") or figure_stage(stem) != stage:
            continue
        named = _named_ids(stem, known_ids)
        if ds_filter is not None and named and ds_filter not in named:
            continue
        src = files.get("png") or files.get("svg")
        if src is None:
            missing.append(f"figures/{stem}.pdf exists only as PDF and cannot be embedded; "
                           "see the file.")
            continue
        figs.append(_stage_figure(src, build_dir, figure_caption(stem, files)))
    return figs, missing


def _natural_key(stem: str) -> list:
    """Sort key of a file name with its numbers as numbers (800 rpm before 1400 rpm)."""
    return [(0, float(t), "") if re.fullmatch(r"\d+(?:\.\d+)?", t) else (1, 0.0, t)
            for t in re.split(r"(\d+(?:\.\d+)?)", stem) if t]


def _named_ids(stem: str, known_ids: list[str]) -> list[str]:
    """The dataset ids a figure's file name holds (``lift-a`` is not named by a
    stem of ``lift-a-2``)."""
    named = [d for d in known_ids if d in stem]
    return [d for d in named if not any(d != o and d in o for o in named)]
