"""Typeset PDF validation reports from the files the pipeline wrote.

``build_validation_report`` (the whole prototype, ``<reports_dir>/validation-report.pdf``)
and ``build_dataset_report`` (one dataset, ``<reports_dir>/datasets/<id>.pdf``) read
the results contract (docs/outputs.md) -- ``<processed_dir>/<id>/ingest.json`` and its
parquet runs, ``<processed_dir>/identified/<stage>.json``, ``<reports_dir>/tables/*.csv``,
``<reports_dir>/diagnosis.json`` and the figures -- and never refit or recompute a
result.  They gather what they read into one JSON data file; the Typst template
(``templates/report.typ``) reads that file with Typst's ``json()``, so every number
in the text is the pipeline's number, formatted once, here, by :func:`fmt`
(3 significant digits; scientific outside [1e-3, 1e3)).  The PDF is compiled by the
Typst engine (the ``typst`` Python package, offline, with its bundled fonts only so
the output does not depend on the machine) as PDF/A-2b for archiving.

Where a results file is missing, the report says in one line that the stage has
not run; it never fills in a number.

The data-overview figure of each dataset (``figures/data-<id>.png``) is made by
:mod:`hafo_id.report.figures_data` (the workflow has a rule for it); when it is
missing the builders draw it.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import logging
import math
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hafo_id import __version__

log = logging.getLogger(__name__)

#: identification stages in pipeline order: title, dataset kind, thesis sections, tables.
STAGES: dict[str, dict[str, Any]] = {
    "motor": {
        "title": "Motor and speed controller",
        "kind": "dynamometer",
        "thesis": "§2.4.1, §3.3.2",
        "tables": ["motor_points.csv"],
    },
    "pump": {
        "title": "Axial piston pump",
        "kind": "pump_stand",
        "thesis": "§2.4.2, §3.3.1",
        "tables": ["pump_points.csv"],
    },
    "leakage": {
        "title": "Cylinder leakage (Table 2.4)",
        "kind": "lift_test",
        "thesis": "§2.4.3, §3.3.3",
        "tables": ["leakage_areas.csv", "leakage_areas_by_speed.csv"],
    },
    "transient": {
        "title": "Transient lift-test model",
        "kind": "lift_test",
        "thesis": "§2.6, §3.4",
        "tables": ["validation_metrics.csv"],
    },
}

#: thesis figure numbers (figN_M in a file name) -> stage.
THESIS_FIGURE_STAGE = {
    "3_11": "pump", "3_12": "pump", "3_13": "pump", "3_14": "motor",
    "3_15": "leakage", "3_16": "leakage", "3_17": "leakage",
    "3_18": "transient", "3_19": "transient", "3_20": "transient",
}
#: words in a figure's file name that tie it to a stage (besides the stage names).
FIGURE_WORDS = {"validation": "transient", "lift": "transient", "residual": "diagnosis",
                "diagnosis": "diagnosis", "effects": "diagnosis"}

#: metric column -> (label, unit) of validation_metrics.csv.
METRICS = {
    "velocity_nrmse": ("velocity NRMSE", ""),
    "pressure_nrmse": ("pressure NRMSE", ""),
    "velocity_ss_error_rel": ("velocity steady-state error (rel.)", ""),
    "pressure_ss_error_rel": ("pressure steady-state error (rel.)", ""),
    "pressure_rise_time_error_s": ("pressure rise-time error", "s"),
}
#: short column headings of the metrics tables.
METRIC_SHORT = {
    "velocity_nrmse": "v NRMSE", "pressure_nrmse": "p NRMSE", "velocity_ss_error_rel": "v steady err.",
    "pressure_ss_error_rel": "p steady err.", "pressure_rise_time_error_s": "p rise-time err.",
}

LIMITATIONS_FIXED = [
    "The bundled dynamometer, pump-stand and lift-test records are emulated by the project's "
    "virtual test bench (hafo_id.bench), not measured on the thesis's hardware, whose raw "
    "records are not public. Agreement shown here is agreement with the bench's physics, "
    "including effects the bench adds on purpose; it validates the identification and "
    "diagnosis method, not the prototype itself. Only the gait dataset is real measured data.",
    "The transient model is lumped: one pressure per cylinder chamber, isothermal oil with "
    "constant density and viscosity, orifice leakage with the discharge coefficient 0.7 of "
    "eq. 2.24, tubing as a lumped resistance. The identified parameters are those of this "
    "model structure; outside the tested speeds and loads they are extrapolations.",
    "Uncertainties are standard errors from the fits' covariance (scaled by the reduced "
    "chi-square): they cover measurement noise under the model, not model-structure error. "
    "'not estimated' means the fit could not give one; no value is substituted.",
    "Pass or fail compares run-level metrics against the thresholds of the configuration "
    "(report.thresholds); the thresholds are a project choice, not a standard.",
]

DEFAULT_THRESHOLDS: dict[str, float] = {}

_UNIT_MAP = [
    (re.compile(r"\bohm\b"), "Ω"),
    (re.compile(r"\bdegC\b"), "°C"),
]
_SUPERS = str.maketrans("0123456789-.", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻·")


# ---------------------------------------------------------------- formatting
def fmt(x: Any, sig: int = 3) -> str | None:
    """A number as the reports print it: ``sig`` significant digits, fixed-point for
    1e-3 <= |x| < 1e3, else scientific as ``"1.39e-7"`` (no '+', no leading zeros);
    ``None`` for a missing or non-finite value (printed as an em dash)."""
    if x is None or isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(v):
        return None
    if v == 0:
        return "0"
    mant, exp_s = f"{v:.{sig - 1}e}".split("e")  # correctly rounded decimal mantissa
    exp = int(exp_s)
    if -3 <= exp < 3:
        return f"{v:.{max(sig - 1 - exp, 0)}f}"
    return f"{mant}e{exp}"


def fmt_int(x: Any) -> str | None:
    """An integer count or a commanded set-point (rpm, lbf) as written, no rounding."""
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(v):
        return None
    return str(int(v)) if v == int(v) else fmt(v)


def fmt_text(s: str | None) -> str:
    """What a :func:`fmt` string reads as in the PDF's text layer (true minus sign,
    ``x 10`` and the exponent digits): for tests that look numbers up in the PDF.
    Compare with whitespace removed."""
    if s is None:
        return "—"
    s = s.replace("-", "−")
    if "e" in s:
        m, e = s.split("e")
        return f"{m}×10{e}"
    return s


def unit_text(u: str | None) -> str:
    """A contract unit string (``"m3/s"``, ``"N m/A"``, ``"ohm"``) typeset in Unicode:
    ``m³/s``, ``N·m/A``, ``Ω``; ``"1"`` (dimensionless) becomes empty."""
    if u is None or u in ("", "1", "-"):
        return ""
    out = str(u)
    for pat, rep in _UNIT_MAP:
        out = pat.sub(rep, out)
    out = re.sub(r"(?<=[A-Za-zΩ])\^?(-?\d+(?:\.\d+)?)", lambda m: m.group(1).translate(_SUPERS), out)
    out = re.sub(r"(?<=\S) (?=\S)", "·", out)
    return out


def _n(x: Any, unit: str | None = None, pm: Any = None) -> dict:
    cell: dict[str, Any] = {"num": fmt(x)}
    if pm is not None:
        cell["pm"] = fmt(pm)
    if unit:
        cell["unit"] = unit_text(unit)
    return cell


def _code(s: str) -> dict:
    return {"code": str(s)}


# ---------------------------------------------------------------- reading
def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _read_csv(path: Path) -> list[dict[str, str]] | None:
    if not path.is_file():
        return None
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _float(s: Any) -> float | None:
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def git_state(where: str | Path | None = None) -> tuple[str, bool]:
    """``(commit, dirty)`` of the git work tree at ``where`` (cwd by default), or
    ``("not a git checkout", False)``.  Read-only: takes no index lock."""
    cwd = str(where or Path.cwd())
    try:
        inside = subprocess.run(["git", "rev-parse", "--is-inside-work-tree"], cwd=cwd,
                                capture_output=True, text=True, timeout=10)
        if inside.returncode != 0 or inside.stdout.strip() != "true":
            return "not a git checkout", False
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return "not a git checkout", False
        status = subprocess.run(["git", "--no-optional-locks", "status", "--porcelain",
                                 "--untracked-files=no"], cwd=cwd, capture_output=True,
                                text=True, timeout=30)
        return head.stdout.strip(), bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout", False


def _build_time() -> _dt.datetime:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch and epoch.isdigit():
        return _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    return _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)


class Results:
    """Everything a report reads, found by the paths of the results contract."""

    def __init__(self, processed_dir: str | Path, reports_dir: str | Path):
        self.processed = Path(processed_dir)
        self.reports = Path(reports_dir)
        self.figures_dir = self.reports / "figures"
        self.read: list[str] = []

    def ingest(self, dataset_id: str) -> dict:
        path = self.processed / dataset_id / "ingest.json"
        info = _read_json(path)
        if info is None:
            raise FileNotFoundError(f"dataset {dataset_id}: {path} does not exist; ingest it first")
        self._note(path)
        return info

    def dataset_ids(self) -> list[str]:
        return sorted(p.parent.name for p in self.processed.glob("*/ingest.json"))

    def stage(self, name: str, dataset: str | None = None) -> dict | None:
        """``identified/<name>.json``; for one dataset its own document
        ``identified/<name>/<dataset>.json`` when the stage wrote one."""
        if dataset is not None:
            path = self.processed / "identified" / name / f"{dataset}.json"
            doc = _read_json(path)
            if doc is not None:
                doc.setdefault("datasets", [dataset])
                self._note(path)
                return doc
        path = self.processed / "identified" / f"{name}.json"
        doc = _read_json(path)
        if doc is not None:
            self._note(path)
        return doc

    def table(self, name: str) -> list[dict[str, str]] | None:
        path = self.reports / "tables" / name
        rows = _read_csv(path)
        if rows is not None:
            self._note(path)
        return rows

    def design_summary(self) -> dict | None:
        path = self.reports / "tables" / "design_optimisation_summary.json"
        doc = _read_json(path)
        if doc is not None:
            self._note(path)
        return doc

    def diagnosis(self, dataset: str | None = None) -> dict | None:
        """``diagnosis.json`` (the primary lift test's); for one dataset its own
        ``diagnosis/<dataset>.json`` when the pipeline wrote one, else ``diagnosis.json``
        (whose ``dataset`` key says whose it is)."""
        paths = [self.reports / "diagnosis.json"]
        if dataset is not None:
            paths.insert(0, self.reports / "diagnosis" / f"{dataset}.json")
        for path in paths:
            doc = _read_json(path)
            if doc is not None:
                self._note(path)
                doc["_file"] = str(path.relative_to(self.reports))
                return doc
        return None

    def _note(self, path: Path) -> None:
        for base, label in ((self.processed, "processed"), (self.reports, "reports")):
            try:
                rel = f"{label}/{path.relative_to(base)}"
                break
            except ValueError:
                continue
        else:
            rel = str(path)
        if rel not in self.read:
            self.read.append(rel)

    def figure_stems(self) -> dict[str, dict[str, Path]]:
        """stem -> {extension: path} of every figure file under figures/."""
        out: dict[str, dict[str, Path]] = {}
        if not self.figures_dir.is_dir():
            return out
        for p in sorted(self.figures_dir.rglob("*")):
            if p.is_file() and p.suffix.lower() in (".png", ".svg", ".pdf") and not p.name.startswith("."):
                stem = str(p.relative_to(self.figures_dir).with_suffix(""))
                out.setdefault(stem, {})[p.suffix.lower()[1:]] = p
        return out


# ---------------------------------------------------------------- figures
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
        return f"Comparison as in Fig. {m.group(1)}.{m.group(2)} of the reference thesis: {m.group(3)}."
    return f"Figure {Path(stem).name} (no caption recorded; the file name is all that says what it shows)."


def _known_caption(name: str) -> str | None:
    """The caption the figure's writer defines for a file name (component and design
    figures), for a figure file drawn before its writer recorded captions."""
    from hafo_id.report.figures_components import CAPTIONS
    from hafo_id.report.figures_design import THESIS_FIGURES

    if name in CAPTIONS:
        return CAPTIONS[name]
    if name in THESIS_FIGURES:
        return THESIS_FIGURES[name][2] + ", over the gait cycle of the gait dataset (design study)."
    return {"design_pareto": "Battery power against mass of the sampled designs (feasible and not), the "
                             "Pareto front and the optima (design optimisation).",
            "design_exploration": "Model exploration of the design space: requirement traces and peak "
                                  "values across the explored designs."}.get(name)


# ---------------------------------------------------------------- sections
def _provenance(res: Results, ids: list[str], infos: dict[str, dict], config: dict,
                stages: dict[str, dict | None], built: _dt.datetime) -> dict:
    commit, dirty = git_state()
    raw = []
    for ds in ids:
        for f, h in sorted(infos[ds].get("raw_sha256", {}).items()):
            raw.append({"dataset": ds, "file": f, "sha256": h})
    current = {r["sha256"] for r in raw}
    checks: list[list] = []
    for name, doc in stages.items():
        if doc is None:
            continue
        prov = doc.get("provenance") or {}
        hashes = set(_flatten_hashes(prov.get("raw_sha256") or {}))
        covered = [d for d in doc.get("datasets", []) if d in infos]
        mine = {infos[d]["raw_sha256"][f] for d in covered for f in infos[d].get("raw_sha256", {})}
        version = prov.get("package_version", "unknown")
        if not hashes:
            verdict = "records no raw-file hashes"
        elif mine and not mine <= hashes:
            verdict = "was computed from raw files that differ from the ingested ones (stale result)"
        elif hashes - current and set(doc.get("datasets", [])) <= set(ids):
            verdict = "was computed from raw files that differ from the ingested ones (stale result)"
        else:
            verdict = "was computed from exactly the ingested raw files listed above"
        checks.append([{"b": f"identified/{name}.json"}, f" (package {version}) {verdict}."])
    plain = json.loads(json.dumps(config, default=str))
    return {
        "datasets": ids,
        "raw_files": raw,
        "package_version": __version__,
        "git_commit": commit,
        "git_short": commit[:10] if re.fullmatch(r"[0-9a-f]{40}", commit) else commit,
        "git_dirty": dirty,
        "build_date": built.strftime("%Y-%m-%d %H:%M UTC"),
        "config_yaml": yaml.safe_dump(plain, sort_keys=False, default_flow_style=False).strip()
        or "(empty)",
        "results_read": [],  # filled at the end, once every file has been read
        "stage_checks": checks,
    }


def _flatten_hashes(obj: Any) -> Iterable[str]:
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _flatten_hashes(v)
    elif isinstance(obj, str):
        yield obj


def _dataset_section(res: Results, ds: str, info: dict, build_dir: Path) -> dict:
    import pandas as pd

    from hafo_id.report.figures_data import main_channels

    folder = res.processed / ds
    frames = []
    run_rows = []
    durations: list[float] = []
    for r in info.get("runs", []):
        pq = folder / r["parquet"]
        frame = pd.read_parquet(pq) if pq.is_file() else None
        frames.append(frame)
        dur = None
        if frame is not None and "time_s" in frame and len(frame) > 1:
            dur = float(frame["time_s"].iloc[-1] - frame["time_s"].iloc[0])
            durations.append(dur)
        meta = r.get("meta") or {}
        setpoints = ", ".join(f"{k} {v}" for k, v in meta.items()
                              if k != "file" and isinstance(v, str | int | float) and not isinstance(v, bool))
        run_rows.append([r["name"], fmt_int(r.get("n_samples")), _n(dur, "s"), setpoints or "—"])
    columns = sorted({c for r in info.get("runs", []) for c in r.get("columns", [])})
    chan_rows = []
    for col, label, _factor in main_channels(info["kind"], columns):
        vals = [f[col] for f in frames if f is not None and col in f]
        if not vals:
            continue
        lo = min(float(v.min()) for v in vals)
        hi = max(float(v.max()) for v in vals)
        unit = _column_unit(col)
        chan_rows.append([label.split(" (")[0], _code(col), _n(lo, unit), _n(hi, unit)])
    n_samples = sum(int(r.get("n_samples", 0)) for r in info.get("runs", []))
    total = sum(durations)
    meta = info.get("metadata") or {}
    summary: list = [
        {"b": info["kind"]}, f" dataset, {len(run_rows)} run(s), ",
        {"num": fmt_int(n_samples)}, " samples, ", _n(total, "s"), " recorded in total",
    ]
    if meta.get("date"):
        summary.append(f"; recorded {meta['date']}")
    if meta.get("description"):
        summary.append(f". {meta['description']}")
    summary.append(".")
    char = info.get("characterization")
    if char:
        summary.append(" Characterized by motor dataset " + str(char.get("motor")) + " and pump dataset "
                       + str(char.get("pump")) + ".")
    png = res.figures_dir / f"data-{ds}.png"
    if not png.is_file():
        from hafo_id.report.figures_data import save_data_overview

        save_data_overview(folder, res.figures_dir)
    figure = _stage_figure(png, build_dir, _overview_caption(info, res, ds))
    return {
        "id": ds,
        "summary": summary,
        "runs_table": {"header": ["run", "samples", "duration", "set-points (dataset.yaml)"],
                       "rows": run_rows, "align": ["left", "right", "right", "left"],
                       "caption": f"Runs of {ds}."},
        "channels_table": {"header": ["channel", "column", "minimum", "maximum"], "rows": chan_rows,
                           "caption": f"Ranges of the main channels of {ds} over all runs (SI)."},
        "warnings": [str(w) for w in info.get("warnings", [])],
        "fallbacks_table": _fallbacks_table(info, ds),
        "figure": figure,
        "figure_note": "No overview figure.",
    }


def _fallbacks_table(info: dict, ds: str) -> dict | None:
    """The table "Values not stated by the dataset" from ingest.json ``fallbacks`` (None if empty)."""
    fallbacks = info.get("fallbacks") or {}
    rows = [[_code(name), _n(f.get("value"), f.get("unit") if f.get("unit") != "1" else None),
             str(f.get("source", "")) + (f"; dataset.yaml key {f['key']} states it"
                                         if f.get("key") and f["key"] != name else "")]
            for name, f in fallbacks.items() if isinstance(f, dict)]
    if not rows:
        return None
    return {"header": ["parameter", "value used", "source"], "rows": rows,
            "align": ["left", "right", "left"],
            "caption": f"Values not stated by the dataset {ds}: the pipeline used these prototype "
                       "or instrument-class values (ingest.json fallbacks)."}


def _overview_caption(info: dict, res: Results, ds: str) -> str:
    files = {"png": res.figures_dir / f"data-{ds}.png"}
    cap = figure_caption(f"data-{ds}", files)
    return cap


#: SI unit symbols a column name may end in (``<quantity>_<unit>``, ``velocity_m_s``:
#: the first symbol over the rest, ``m/s``); ``Nm`` is the contract's N m.
_SI_SYMBOLS = {"m", "m2", "m3", "s", "s2", "rad", "kg", "N", "Nm", "Pa", "V", "A", "W", "Hz", "J",
               "K", "degC", "ohm", "rev", "percent"}


def _column_unit(col: str) -> str:
    """The SI unit of a column ``<quantity>_<unit>`` as a contract unit string
    (``velocity_m_s`` -> ``m/s``, ``flow_m3_s`` -> ``m3/s``, ``torque_Nm`` -> ``N m``):
    the longest run of unit symbols at the end of the name, the first over the rest."""
    tokens = col.split("_")
    k = len(tokens)
    while k > 1 and tokens[k - 1] in _SI_SYMBOLS:
        k -= 1
    units = [{"Nm": "N m", "percent": "%"}.get(t, t) for t in tokens[k:]]
    if not units:
        return ""
    return units[0] + "".join(f"/{u}" for u in units[1:])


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


def _param_rows(doc: dict) -> list[list]:
    flags = [str(f) for f in doc.get("flags") or []]
    rows = []
    for name, p in (doc.get("parameters") or {}).items():
        if not isinstance(p, dict):
            continue
        value, stderr, unit = p.get("value"), p.get("stderr"), p.get("unit")
        if p.get("fixed"):
            note = f"fixed ({p['fixed']}), not estimated"
        elif stderr is None:
            note = "not estimated"
        else:
            note = ""
        mine = [f for f in flags if re.search(rf"\b{re.escape(name)}\b", f)]
        flag = {"flag": "FLAG"} if mine or p.get("clipped") else ""
        if p.get("clipped"):
            note = f"{_clipped_note(p)}; {note}" if note else _clipped_note(p)
        if p.get("description"):
            note = f"{note}; {p['description']}" if note else str(p["description"])
        rows.append([_code(name), _n(_start(p)), _bounds_text(p), _n(value, pm=stderr),
                     _n(_rel_error(value, stderr), "%"), unit_text(unit) or "—", note, flag])
    return rows


def _start(p: dict) -> Any:
    """A parameter's starting value as its stage recorded it (``init``/``start``), else None."""
    for key in ("init", "init_value", "start"):
        if p.get(key) is not None:
            return p[key]
    return None


def _bounds_text(p: dict) -> str:
    """``[lower, upper]`` as the stage recorded them; "—" where it did not."""
    b = p.get("bounds")
    lo = p.get("lower", p.get("min", b[0] if isinstance(b, list | tuple) and len(b) == 2 else None))
    hi = p.get("upper", p.get("max", b[1] if isinstance(b, list | tuple) and len(b) == 2 else None))
    if lo is None and hi is None:
        return "—"
    return f"[{fmt_text(fmt(lo))}, {fmt_text(fmt(hi))}]"


def _rel_error(value: Any, stderr: Any) -> float | None:
    v, e = _float(value), _float(stderr)
    if v is None or e is None or v == 0:
        return None
    return 100.0 * abs(e / v)


def _correlations(doc: dict) -> list[tuple[str, str, float]]:
    """Correlations between fitted parameters: the fit block's ``correlations``
    (``{"a~b": c}``, :func:`hafo_id.identify.correlation_key`), largest first."""
    from hafo_id.identify import split_correlation_key

    raw = (doc.get("fit") or {}).get("correlations") or {}
    out = [(*split_correlation_key(str(k)), float(v)) for k, v in raw.items() if _float(v) is not None]
    return sorted(out, key=lambda r: -abs(r[2]))


def _fit_statistics(doc: dict) -> dict:
    """The fit statistics of a stage in the manner of lmfit's fit report; "—" for what
    the stage did not record."""
    fit = doc.get("fit") or {}
    params = [p for p in (doc.get("parameters") or {}).values() if isinstance(p, dict)]
    n_varys = fit.get("n_varys")
    if n_varys is None and params:  # a stage that did not count them: its non-fixed entries
        n_varys = sum(1 for p in params if not p.get("fixed"))
    rows = [["fitting method", fit.get("method") or "—"],
            ["converged", "—" if fit.get("success") is None else ("yes" if fit.get("success") else "NO")],
            ["function evaluations", fmt_int(fit.get("nfev"))],
            ["data points (n_data)", fmt_int(fit.get("n_data"))],
            ["effective data points (n_eff)", _n(fit.get("n_eff"))],
            ["variables", fmt_int(n_varys)],
            ["χ²", _n(fit.get("chisqr"))], ["reduced χ²", _n(fit.get("redchi"))],
            ["AIC", _n(fit.get("aic"))], ["BIC", _n(fit.get("bic"))]]
    return {"header": ["fit statistic", "value"], "rows": rows, "align": ["left", "left"],
            "caption": "Fit statistics as the stage recorded them (— where it did not)."}


def _clipped_note(p: dict) -> str:
    """The note of a value a stage clipped to its physical range (raw estimate kept)."""
    return (f"clipped to its physical range: raw estimate {fmt(p.get('raw_value'))}, "
            f"value used {fmt(p.get('value'))} (noise explains the difference)")


def _input_rows(doc: dict) -> list[list]:
    """Rows for the model inputs a stage took from earlier stages and loading flagged
    (``inputs`` of identified/transient.json: a pump efficiency clipped to its range)."""
    rows = []
    for name, p in (doc.get("inputs") or {}).items():
        if not isinstance(p, dict):
            continue
        note = "input from an earlier stage" + (", clipped to its physical range: " if p.get("clipped") else ": ")
        note += "; ".join(str(f) for f in p.get("flags") or [])
        rows.append([_code(name), "—", "—", _n(p.get("value")), "—", unit_text(p.get("unit")) or "—", note,
                     {"flag": "FLAG"}])
    return rows


def _stage_tables(res: Results, name: str, ds_filter: str | None) -> list[dict]:
    out = []
    if name == "leakage":
        rows = res.table("leakage_areas.csv")
        by_speed = res.table("leakage_areas_by_speed.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            # the mean of the run's own dataset (a table from before it named its dataset: by speed)
            mean = {(r.get("dataset"), _float(r["speed_command_rpm"])): r for r in (by_speed or [])}
            body = []
            for r in sorted(sel, key=lambda r: (r.get("dataset", ""), -(_float(r["speed_command_rpm"]) or 0),
                                                -(_float(r["load_lbf"]) or 0))):
                sp = _float(r["speed_command_rpm"])
                m = mean.get((r.get("dataset"), sp)) or mean.get((None, sp))
                body.append([r.get("dataset", ""), fmt_int(sp), fmt_int(r["load_lbf"]), r.get("run", ""),
                             _n(_float(r["orifice_area_m2"]), "m2"),
                             _n(_float(m["orifice_area_m2"]), "m2") if m else "—"])
            out.append({"header": ["dataset", "speed (rpm)", "load (lbf)", "run", "orifice area",
                                   "simulation area"],
                        "rows": body, "align": ["left", "right", "right", "left", "right", "right"],
                        "caption": "Table 2.4 reproduced: leakage orifice area per lift run (eq. 2.24) and "
                                   "the mean over loads at each commanded speed used by the simulation "
                                   "(tables/leakage_areas.csv, tables/leakage_areas_by_speed.csv)."})
        elif by_speed is not None:
            sel = [r for r in by_speed if ds_filter is None or r.get("dataset") in (None, ds_filter)]
            out.append({"header": ["dataset", "speed (rpm)", "simulation area", "runs"],
                        "rows": [[r.get("dataset", ""), fmt_int(r["speed_command_rpm"]),
                                  _n(_float(r["orifice_area_m2"]), "m2"), fmt_int(r["n_runs"])] for r in sel],
                        "caption": "Mean leakage orifice area by commanded speed (Table 2.4)."})
    elif name == "pump":
        rows = res.table("pump_points.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            body = [[r.get("run", ""), _n(_float(r["speed_rpm"])), _n(_float(r["pressure_Pa"])),
                     _n(_float(r["flow_m3_s"])), _n(_float(r["torque_Nm"])), _n(_float(r["eta_vol"])),
                     _n(_float(r["eta_mech"])), _n(_float(r["eta_total"]))] for r in sel]
            out.append({"header": ["run", "speed (rpm)", "pressure (Pa)", "flow (m³/s)", "torque (N·m)",
                                   "η vol", "η mech", "η total"], "rows": body,
                        "caption": f"Steady pressure plateaus ({len(body)}; tables/pump_points.csv)."})
    elif name == "motor":
        rows = res.table("motor_points.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            body = [[r.get("run", ""), r.get("direction", ""), fmt_int(r["speed_command_rpm"]),
                     _n(_float(r["speed_rpm"])), _n(_float(r["torque_Nm"])), _n(_float(r["voltage_V"])),
                     _n(_float(r["current_A"])), _n(_float(r["efficiency"]))] for r in sel]
            out.append({"header": ["run", "dir.", "command (rpm)", "speed (rpm)", "torque (N·m)", "voltage (V)",
                                   "current (A)", "efficiency"], "rows": body,
                        "caption": f"Steady torque plateaus ({len(body)}; tables/motor_points.csv)."})
    return out


def _stage_sections(res: Results, name: str, doc: dict | None, ds_filter: str | None,
                    build_dir: Path, stems: dict[str, dict[str, Path]], known_ids: list[str]) -> list[dict]:
    """The sections of a stage: one, or in the validation report one per dataset when
    the stage ran on several (its combined document holds only the primary's
    parameters; every dataset's own document is under ``by_dataset``)."""
    per_dataset = sorted((doc or {}).get("by_dataset") or {})
    if ds_filter is not None or len(per_dataset) < 2:
        return [_stage_section(res, name, doc, ds_filter, build_dir, stems, known_ids)]
    out = []
    for ds in per_dataset:
        own = res.stage(name, ds)
        if own is None or own.get("datasets") != [ds]:
            own = dict(doc["by_dataset"][ds])
        out.append(_stage_section(res, name, own, ds, build_dir, stems, known_ids,
                                  f"{STAGES[name]['title']} of {ds} — identified/{name}/{ds}.json"))
    return out


def _stage_section(res: Results, name: str, doc: dict | None, ds_filter: str | None,
                   build_dir: Path, stems: dict[str, dict[str, Path]], known_ids: list[str],
                   title: str | None = None) -> dict:
    spec = STAGES[name]
    title = title or f"{spec['title']} — identified/{name}.json"
    base = {"name": name, "title": title, "ran": doc is not None, "figures": [],
            "figures_not_embedded": [], "flags": [], "tables": []}
    if doc is None:
        base["not_run"] = [f"The {name} stage has not run: identified/{name}.json does not exist, "
                           "so this report shows no result of it."]
        return base
    covered = [str(d) for d in doc.get("datasets", [])]
    if ds_filter is not None and ds_filter not in covered:
        base["ran"] = False
        base["not_run"] = [f"The {name} stage has run on {', '.join(covered) or 'no dataset'}, "
                           f"but not on {ds_filter}."]
        return base
    fit = doc.get("fit") or {}
    flags = [str(f) for f in doc.get("flags") or []]
    if fit and fit.get("success") is False and not any("converge" in f for f in flags):
        flags.insert(0, "fit reported success = false")
    summary: list = [f"Fitted on {', '.join(covered)} ({spec['thesis']} of the reference thesis). "]
    if fit:
        summary += [f"Method: {fit.get('method', 'not recorded')}. Converged: ",
                    {"b": "yes" if fit.get("success") else "NO"}, "; ",
                    {"num": fmt_int(fit.get("nfev"))}, " function evaluations; χ² = ", _n(fit.get("chisqr")),
                    ", reduced χ² = ", _n(fit.get("redchi")), ", AIC = ", _n(fit.get("aic")),
                    ", BIC = ", _n(fit.get("bic"))]
        if fit.get("n_data") is not None:
            summary += [", ", {"num": fmt_int(fit.get("n_data"))}, " data points"]
        summary.append(".")
    base["summary"] = summary
    base["flags"] = flags
    base["parameters_table"] = {
        "header": ["parameter", "start", "bounds", "value ± std. error", "rel. error", "unit", "note",
                   "FLAG"],
        "rows": _param_rows(doc) + _input_rows(doc),
        "align": ["left", "right", "right", "right", "right", "left", "left", "center"],
        "caption": f"Parameters of the {name} stage (identified/{name}.json), as in lmfit's fit report: "
                   "start and bounds where the stage recorded them (— where it did not), value and "
                   "standard error, relative error |σ/value|; FLAG marks a parameter named in a flag of "
                   "the fit or clipped to its physical range (the note gives the raw estimate and the "
                   "value used).",
    }
    base["fit_table"] = _fit_statistics(doc)
    corr = _correlations(doc)
    base["correlations_table"] = ({
        "header": ["parameters", "correlation"],
        "rows": [[f"{a} – {b}", _n(c)] for a, b, c in corr], "align": ["left", "right"],
        "caption": "Correlations between fitted parameters that the stage recorded."} if corr else None)
    base["tables"] = _stage_tables(res, name, ds_filter)
    figs, missing = _figures_for(name, stems, ds_filter, known_ids, build_dir)
    base["figures"], base["figures_not_embedded"] = figs, missing
    return base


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
            missing.append(f"figures/{stem}.pdf exists only as PDF and cannot be embedded; see the file.")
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


def _thresholds(config: dict) -> dict[str, float]:
    th = ((config or {}).get("report") or {}).get("thresholds") or {}
    return {k: float(v) for k, v in th.items() if _float(v) is not None}


def _pass(value: float | None, limit: float | None) -> str | None:
    if value is None or limit is None:
        return None
    return "pass" if abs(value) <= limit else "FAIL"


def _checked(value: float | None, unit: str, limit: float | None) -> dict:
    """A metric cell: the value and, when a threshold is set, pass or FAIL."""
    cell = _n(value, unit)
    status = _pass(value, limit)
    if status:
        cell["status"] = status
    return cell


#: what the metrics section says when tables/validation_metrics.csv does not exist.
METRICS_NOT_RUN = ("The transient validation has not run: tables/validation_metrics.csv "
                   "does not exist, so there are no metrics to check.")


def _mean_abs(rows: list[dict[str, str]], metric: str) -> float | None:
    vals = [abs(v) for v in (_float(r.get(metric)) for r in rows) if v is not None]
    return sum(vals) / len(vals) if vals else None


def metrics_verdict(rows: list[dict[str, str]], thresholds: dict[str, float]) -> list:
    """The verdict sentence of the validation metrics, as rich text (strings and
    ``{"b": ...}``): how many of the final model's mean metrics on the held-out
    (validation) runs are within their thresholds.  ``rows`` are those of
    ``tables/validation_metrics.csv``; the validation report prints this sentence
    and :mod:`hafo_id.report.summary` repeats it (:func:`plain_text`)."""
    held_out = [r for r in rows if (r.get("model", ""), r.get("split", "")) == ("final", "validation")]
    if not held_out:
        return ["No validation-split rows of the final model in tables/validation_metrics.csv."]
    passed = total = 0
    for m in METRICS:
        if m not in rows[0] or m not in thresholds:
            continue
        mean = _mean_abs(held_out, m)
        if mean is not None:
            total += 1
            passed += mean <= thresholds[m]
    if not total:
        return ["No threshold is set in the configuration (report.thresholds), so no pass or fail is given."]
    return ["Final model on the held-out (validation) runs: ", {"b": f"{passed} of {total}"},
            " mean metrics within their thresholds."]


def validation_verdict(reports_dir: str | Path, config: dict) -> list:
    """The verdict line of the validation report (``<reports_dir>/validation-report.pdf``)
    from the table it is built from: :func:`metrics_verdict` of
    ``tables/validation_metrics.csv`` against ``report.thresholds`` of ``config``, or
    the report's one line saying the validation has not run."""
    rows = _read_csv(Path(reports_dir) / "tables" / "validation_metrics.csv")
    if rows is None:
        return [METRICS_NOT_RUN]
    return metrics_verdict(rows, _thresholds(config))


def plain_text(segments: Iterable[Any]) -> str:
    """Rich text as the reports' data files hold it (strings, ``{"b"}``, ``{"em"}``,
    ``{"code"}`` and number cells) as one plain string."""
    out = []
    for s in segments:
        if isinstance(s, str):
            out.append(s)
        elif isinstance(s, dict):
            for key in ("b", "em", "code"):
                if key in s:
                    out.append(str(s[key]))
                    break
            else:
                cell = s.get("num") or "—"
                if s.get("pm"):
                    cell += f" ± {s['pm']}"
                if s.get("unit"):
                    cell += f" {s['unit']}"
                out.append(cell)
        elif s is not None:
            out.append(str(s))
    return "".join(out)


def _metrics_section(res: Results, config: dict, ds_filter: str | None) -> dict:
    rows = res.table("validation_metrics.csv")
    th = _thresholds(config)
    if rows is None:
        return {"ran": False, "not_run": [METRICS_NOT_RUN]}
    if ds_filter is not None:
        rows = [r for r in rows if r.get("dataset") == ds_filter]
        if not rows:
            return {"ran": False, "not_run": [f"tables/validation_metrics.csv holds no run of {ds_filter}."]}
    metrics = [m for m in METRICS if m in rows[0]]
    th_rows = [[METRICS[m][0], _code(m), _n(th.get(m), METRICS[m][1]) if m in th else {"em": "no threshold set"}]
               for m in metrics]
    # means per dataset: rigs of different hardware are never averaged together
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r.get("dataset", ""), r.get("model", ""), r.get("split", "")), []).append(r)
    order = sorted(groups, key=lambda k: (k[0], k[1] != "baseline", k[1], k[2] != "train", k[2]))
    summary = []
    for key in order:
        cells: list = [key[0], key[1], key[2], fmt_int(len(groups[key]))]
        for m in metrics:
            cells.append(_checked(_mean_abs(groups[key], m), METRICS[m][1], th.get(m)))
        summary.append(cells)
    hdr = ["dataset", "model", "split", "runs"] + [METRIC_SHORT.get(m, m) for m in metrics]
    run_rows = []
    for r in sorted(rows, key=lambda r: (r.get("dataset", ""), r.get("run", ""),
                                         r.get("model", "") != "baseline")):
        cells = [r.get("dataset", ""), r.get("run", ""), r.get("model", ""), r.get("split", "")]
        for m in metrics:
            v = _float(r.get(m))
            cells.append(_checked(v, METRICS[m][1], th.get(m)))
        run_rows.append(cells)
    rhdr = ["dataset", "run", "model", "split"] + [METRIC_SHORT.get(m, m) for m in metrics]
    verdict = metrics_verdict(rows, th)
    return {
        "ran": True,
        "intro": ["Metrics of every lift run and model from tables/validation_metrics.csv. NRMSE is "
                  "‖y − ŷ‖₂ / ‖y − mean(y)‖₂ over a run (0 is perfect). A value passes when its magnitude "
                  "is at most the threshold of the configuration."],
        "thresholds_table": {"header": ["metric", "column", "threshold"], "rows": th_rows,
                             "align": ["left", "left", "right"],
                             "caption": "Thresholds (configuration key report.thresholds)."},
        "summary_table": {"header": hdr, "rows": summary,
                          "align": ["left", "left", "left"] + ["right"] * (len(hdr) - 3),
                          "caption": "Mean magnitude of each metric per dataset, model and split, against "
                                     "the thresholds."},
        "runs_table": {"header": rhdr, "rows": run_rows,
                       "align": ["left", "left", "left", "left"] + ["right"] * (len(rhdr) - 4),
                       "caption": "Every run (tables/validation_metrics.csv)."},
        "verdict": verdict,
    }


def _effect_summary(name: str) -> str | None:
    try:
        from hafo_id.effects import get_effect

        return get_effect(name).summary
    except Exception:  # noqa: BLE001 - the library may not know a name; the report still builds
        return None


def _metric_words(m: str) -> str:
    return METRICS.get(m, (m.replace("_", " "), ""))[0]


def _diagnosis_section(res: Results, ds_kind: str | None, ds_filter: str | None) -> dict:
    if ds_kind is not None and ds_kind != "lift_test":
        return {"ran": False, "not_run": ["The diagnosis concerns the transient lift-test model; it does not "
                                          f"apply to a {ds_kind} dataset."]}
    doc = res.diagnosis(ds_filter)
    if doc is None:
        return {"ran": False, "not_run": ["The diagnosis has not run: diagnosis.json does not exist, so "
                                          "nothing is said here about residuals or effects."]}
    whose = doc.get("dataset") or (ds_filter if doc["_file"] == f"diagnosis/{ds_filter}.json" else None)
    if ds_filter is not None and whose != ds_filter:
        return {"ran": False, "not_run": [
            f"There is no diagnosis of {ds_filter}: diagnosis/{ds_filter}.json does not exist, and "
            f"diagnosis.json is the diagnosis of {whose or 'a dataset it does not name'}."]}
    base = doc.get("baseline") or {}
    final = doc.get("final") or {}
    bm, fm = base.get("metrics") or {}, final.get("metrics") or {}
    residual: list[list] = []
    s: list = ["The baseline model — the thesis's model with the identified component parameters"]
    if base.get("effects"):
        s.append(" and the effects " + ", ".join(base["effects"]))
    else:
        s.append(" and no added effect")
    s.append(" — left, as means over the held-out runs, ")
    parts = [[f"a {_metric_words(m)} of ", _n(v)] for m, v in bm.items()]
    for i, p in enumerate(parts):
        s += p
        s.append(", " if i < len(parts) - 2 else (" and " if i == len(parts) - 2 else ""))
    s.append(".")
    residual.append(s)
    rt = doc.get("residual_tests") or {}
    if rt:
        s2: list = []
        if rt.get("whiteness_p") is not None:
            p = _float(rt["whiteness_p"])
            s2 += ["The whiteness test of the baseline residual gave p = ", _n(p),
                   " (the residual still has structure)." if p is not None and p < 0.05
                   else " (no structure detected at the 5 % level)."]
        sig = rt.get("signatures") or {}
        if sig:
            ranked = sorted(sig.items(), key=lambda kv: -abs(_float(kv[1]) or 0))
            s2.append(" The residual's signatures, strongest first: ")
            for i, (k, v) in enumerate(ranked):
                s2 += [f"{k.replace('_', ' ')} ", _n(v)]
                s2.append("; " if i < len(ranked) - 1 else ".")
        if s2:
            residual.append(s2)
    cands = doc.get("candidates") or []
    crow = []
    for c in cands:
        params = c.get("parameters") or {}
        ptxt = []
        for k, p in params.items():
            if isinstance(p, dict):
                ptxt.append(f"{k} = {fmt_text(fmt(p.get('value')))}"
                            + (f" ± {fmt_text(fmt(p.get('stderr')))}" if p.get("stderr") is not None else ""))
        cm = c.get("metrics") or {}
        crow.append([str(c.get("step", "—")), _code(c.get("effect", "?")),
                     _n(_pct(c.get("validation_improvement")), "%"),
                     _n(c.get("delta_bic")),
                     _n(cm.get("velocity_nrmse")), _n(cm.get("pressure_nrmse")),
                     "yes" if c.get("accepted") else "no",
                     "; ".join(ptxt) or "—"])
    selected = [str(e) for e in doc.get("selected_effects") or []]
    sel: list[list] = []
    if selected:
        words = []
        for e in selected:
            summ = _effect_summary(e)
            words.append(f"{e}: {summ}" if summ else e)
        sel.append(["Selected effects: ", {"b": ", ".join(selected)}, " — ", "; ".join(words) + "."])
        for c in cands:
            if c.get("effect") in selected and c.get("accepted"):
                sel.append([{"code": c["effect"]}, ": held-out improvement ",
                            _n(_pct(c.get("validation_improvement")), "%"), ", ΔBIC ", _n(c.get("delta_bic")), "."])
        for e, words in (doc.get("final") or {}).get("effect_notes", {}).items():
            sel.append([{"code": e}, ": ", _sentence(words)])
    else:
        sel.append(["No candidate effect improved the held-out error significantly, so none was added: "
                    "the final model is the baseline."])
    for m in bm:
        if m in fm:
            b, f = _float(bm[m]), _float(fm[m])
            words = _metric_words(m)
            line = [f"{words[:1].upper()}{words[1:]} from ", _n(b), " before to ", _n(f), " after"]
            if b and f is not None:
                line += [" (", _n(_difference_pct((f - b) / b), "%"), ")"]
            line.append(".")
            sel.append(line)
    ba_rows = [[_metric_words(m), _n(_float(bm.get(m))), _n(_float(fm.get(m))),
                _n(_difference_pct((_float(fm[m]) - _float(bm[m])) / _float(bm[m])), "%")
                if _float(bm.get(m)) and _float(fm.get(m)) is not None else "—"]
               for m in dict.fromkeys([*bm, *fm])]
    un = doc.get("unexplained") or {}
    if un.get("remaining"):
        unexplained = [["Something stays unexplained: ", _sentence(un.get("description") or "no description recorded")]]
    elif un:
        unexplained = [["No systematic remainder was detected. ", _sentence(un.get("description") or "")]]
    else:
        unexplained = [["diagnosis.json records nothing on what stays unexplained."]]
    return {
        "ran": True,
        "dataset": whose or "",
        "file": doc["_file"],
        "residual": residual,
        "candidates_intro": ["Each candidate effect of the library was added to the baseline and fitted on the "
                             "training runs; it is judged on the held-out runs (relative improvement of the "
                             "error) and by ΔBIC (negative favours the effect)."],
        "candidates_table": {"header": ["step", "effect", "held-out improvement", "ΔBIC", "velocity NRMSE",
                                        "pressure NRMSE", "accepted", "parameters"],
                             "rows": crow,
                             "align": ["center", "left", "right", "right", "right", "right", "center", "left"],
                             "caption": "Candidate effects (diagnosis.json)."},
        "selected": sel,
        "before_after_table": {"header": ["metric (held-out mean)", "before (baseline)", "after (final)", "change"],
                               "rows": ba_rows, "caption": "Error before and after the selected effects."},
        "unexplained": unexplained,
        "selected_effects": selected,
        "steps_table": _steps_table(doc),
        "answer": _answer(doc, whose, selected, ba_rows, unexplained),
    }


def _answer(doc: dict, whose: str | None, selected: list[str], ba_rows: list, unexplained: list) -> dict:
    """What the first page says of one diagnosis: whether to trust it, the error before and
    after, the selected effects with their intervals, what stays unexplained and what to
    record next -- every number from the diagnosis document."""
    trust = doc.get("trust")
    if not isinstance(trust, dict):
        trust_s = [["diagnosis.json records no trust judgement (", {"code": "trust"}, ")."]]
    elif trust.get("trusted"):
        trust_s = [[{"b": "The diagnosis trusts its conclusion"},
                    ": no nuisance parameter is on its bound or far from what the lab states."]]
    else:
        trust_s = [[{"b": "Do not trust the selection yet: "}, _sentence(r)] for r in trust.get("reasons") or []]
        trust_s = trust_s or [[{"b": "The diagnosis does not trust its conclusion"}, " (no reason recorded)."]]
    final_params = (doc.get("final") or {}).get("parameters") or {}
    accepted = {c.get("effect"): c for c in doc.get("candidates") or [] if c.get("accepted")}
    rows = []
    for e in selected:
        mine = {k.split(".", 1)[1]: v for k, v in final_params.items()
                if k.startswith(f"{e}.") and isinstance(v, dict)}
        for k, v in ((accepted.get(e) or {}).get("parameters") or {}).items():
            if isinstance(v, dict) and (k not in mine or v.get("fixed")):
                mine.setdefault(k, v)
        if not mine:
            rows.append([_code(e), "—", "—", "—", "—"])
        for k, v in mine.items():
            val, se = _float(v.get("value")), _float(v.get("stderr"))
            if v.get("fixed"):
                interval = "fixed (set from the runs)"
            elif val is not None and se is not None:
                interval = f"[{fmt_text(fmt(val - 1.96 * se))}, {fmt_text(fmt(val + 1.96 * se))}]"
            else:
                interval = "—"
            rows.append([_code(e), _code(k), _n(val, pm=None if v.get("fixed") else se), interval,
                         unit_text(v.get("unit")) or "—"])
    effects_table = ({"header": ["effect", "parameter", "value ± std. error", "95 % interval (± 1.96 σ)", "unit"],
                      "rows": rows, "align": ["left", "left", "right", "right", "left"],
                      "caption": "Selected effects with their fitted parameters (final model of the diagnosis)."}
                     if rows else None)
    rivals = [[_sentence(f"{' or '.join(r.get('effects') or [])}: {r.get('reason') or 'no reason recorded'}")]
              for r in doc.get("rivals") or [] if isinstance(r, dict)]
    return {"dataset": whose or "", "trust": trust_s, "before_after_table": {
                "header": ["metric (held-out mean)", "before (baseline)", "after (final)", "change"],
                "rows": ba_rows, "caption": "Error before and after the selected effects."},
            "selected": (["Selected effects: ", {"b": ", ".join(selected)}, "."] if selected else
                         ["No effect was selected: the final model is the baseline."]),
            "effects_table": effects_table, "unexplained": unexplained, "rivals": rivals,
            "next": _record_next(doc)}


def _record_next(doc: dict) -> list[list]:
    """What to record next: the diagnosis's ``advice`` when it gives one, else what its
    ``rivals`` and ``channels_note`` say, in words (no number is made up)."""
    advice = doc.get("advice")
    if advice:
        items = advice if isinstance(advice, list) else [advice]
        out = []
        for a in items:
            if isinstance(a, dict):
                out.append([_sentence(a.get("text") or a.get("advice") or a.get("record")
                                      or json.dumps(a, ensure_ascii=False))])
            else:
                out.append([_sentence(a)])
        return out
    out = []
    for r in doc.get("rivals") or []:
        if isinstance(r, dict) and len(r.get("effects") or []) == 2:
            a, b = r["effects"]
            out.append(["Record what tells ", {"code": a}, " from ", {"code": b},
                        " apart: the recorded channels cannot separate them (a channel or an operating "
                        "point where the two predict different signals)."])
    if doc.get("channels_note"):
        out.append(["Use what is already recorded: ", _sentence(doc["channels_note"])])
    if not out:
        out.append(["diagnosis.json names nothing further to record (no advice, no rivals, no unused "
                    "channels)."])
    return out


def _steps_table(doc: dict) -> dict | None:
    """Per-run error (velocity / pressure NRMSE) of the baseline and after every step."""
    steps = [st for st in doc.get("steps") or [] if st.get("per_run_after")]
    base = {r["run"]: r for r in (doc.get("baseline") or {}).get("per_run") or []}
    if not steps or not base:
        return None
    cols = [{r["run"]: r for r in st["per_run_after"]} for st in steps]
    rows = []
    for st_row in steps[0]["per_run_after"]:
        run = st_row["run"]
        b = base.get(run, {})
        def pair(r: dict) -> str:
            return f"{fmt_text(fmt(r.get('velocity_nrmse')))} / {fmt_text(fmt(r.get('pressure_nrmse')))}"

        rows.append([_code(run), st_row["split"], pair(b), *[pair(col.get(run, {})) for col in cols]])
    header = ["run", "split", "baseline", *[f"+ {st['added']} (step {st['step']})" for st in steps]]
    return {"header": header, "rows": rows, "align": ["left", "center", *["right"] * (len(steps) + 1)],
            "caption": "Per-run error (velocity NRMSE / pressure NRMSE) before and after every step "
                       "of the forward selection; validation runs were held out of every fit."}


def _sentence(s: Any) -> str:
    s = str(s).strip()
    return s if not s or s[-1] in ".!?" else s + "."


def _pct(x: Any) -> float | None:
    v = _float(x)
    return None if v is None else 100.0 * v


def _limitations(stages: dict[str, dict | None], stage_sections: list[dict], metrics: dict,
                 diagnoses: list[dict], infos: dict[str, dict]) -> dict:
    run: list[list] = []
    for s in stage_sections:
        if not s["ran"]:
            run.append(s["not_run"])
        elif s["flags"]:
            run.append([f"The {s['name']} fit carries {len(s['flags'])} flag(s); its parameters marked FLAG "
                        "should not be used without review."])
    if not metrics.get("ran"):
        run.append(metrics["not_run"])
    for diagnosis in diagnoses:
        of = f" of {diagnosis['dataset']}" if len(diagnoses) > 1 and diagnosis.get("dataset") else ""
        if not diagnosis.get("ran"):
            run.append(diagnosis["not_run"])
        elif diagnosis.get("unexplained") and diagnosis["unexplained"][0][0].startswith("Something"):
            run.append([f"The final model{of} leaves a systematic remainder (see the diagnosis); its "
                        "predictions carry that error."])
    n_warn = sum(len(i.get("warnings", [])) for i in infos.values())
    if n_warn:
        run.append([f"Ingestion raised {n_warn} warning(s) on the raw data (listed in the data overview)."])
    return {"fixed": [[t] for t in LIMITATIONS_FIXED], "run": run}


# ---------------------------------------------------------------- compile
def _template() -> str:
    return resources.files("hafo_id.report").joinpath("templates", "report.typ").read_text()


def compile_report(data: dict, build_dir: Path, out_pdf: str | Path, built: _dt.datetime) -> Path:
    """Write ``data`` as data.json beside the template in ``build_dir`` and compile it
    with Typst into ``out_pdf`` (written atomically)."""
    import typst

    build_dir = Path(build_dir)
    (build_dir / "data.json").write_text(json.dumps(data, indent=1, ensure_ascii=False))
    (build_dir / "report.typ").write_text(_template())
    out_pdf = Path(out_pdf)
    out_pdf.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_pdf.with_name(f".{out_pdf.name}.tmp")
    typst.compile(str(build_dir / "report.typ"), output=str(tmp), root=str(build_dir),
                  ignore_system_fonts=True, sys_inputs={"data": "data.json"},
                  pdf_standards="a-2b", timestamp=int(built.timestamp()))
    tmp.replace(out_pdf)
    return out_pdf


def _assemble(res: Results, ids: list[str], config: dict, title: str, subtitle: str,
              ds_filter: str | None, build_dir: Path, built: _dt.datetime) -> dict:
    infos = {ds: res.ingest(ds) for ds in ids}
    kinds = {infos[ds]["kind"] for ds in ids}
    if ds_filter is None:
        stage_names = list(STAGES)
    else:
        stage_names = [n for n, s in STAGES.items() if s["kind"] in kinds]
    stages = {n: res.stage(n, ds_filter) for n in stage_names}
    stems = res.figure_stems()
    known_ids = res.dataset_ids() or ids
    stage_sections = [sec for n in stage_names
                      for sec in _stage_sections(res, n, stages[n], ds_filter, build_dir, stems, known_ids)]
    ds_kind = infos[ds_filter]["kind"] if ds_filter else None
    metrics = (_metrics_section(res, config, ds_filter) if ds_kind in (None, "lift_test")
               else {"ran": False, "not_run": [f"Validation metrics concern the lift tests; a {ds_kind} "
                                               "dataset has none."]})
    if ds_filter is None:  # every lift test's own diagnosis, else the primary's diagnosis.json
        lifts = [ds for ds in ids if infos[ds]["kind"] == "lift_test"
                 and (res.reports / "diagnosis" / f"{ds}.json").is_file()]
        diagnoses = [_diagnosis_section(res, None, ds) for ds in lifts] or [_diagnosis_section(res, None, None)]
    else:
        diagnoses = [_diagnosis_section(res, ds_kind, ds_filter)]
    diag_figs, diag_missing = _figures_for("diagnosis", stems, ds_filter, known_ids, build_dir)
    if any(g["ran"] for g in diagnoses):
        stage_sections.append({"name": "diagnosis", "title": "Diagnosis — diagnosis.json", "ran": True,
                               "figures": diag_figs, "figures_not_embedded": diag_missing, "flags": [],
                               "tables": [], "figure_only": True})
    provenance = _provenance(res, ids, infos, config, stages, built)
    datasets = [_dataset_section(res, ds, infos[ds], build_dir) for ds in ids]
    provenance["results_read"] = list(res.read)
    if not stage_names:
        params_intro = [f"No identification stage applies to a {ds_kind} dataset."]
    else:
        params_intro = ["Parameters as the identification stages wrote them: value ± standard error, "
                        "3 significant digits, SI units. 'not estimated' marks a standard error the fit "
                        "could not give; FLAG marks a fit that failed, a parameter at a bound, or an "
                        "estimate clipped to its physical range (within what noise explains)."]
    data = {
        "title": title,
        "subtitle": subtitle,
        "answer": {"verdict": metrics.get("verdict") if metrics.get("ran") else metrics.get("not_run"),
                   "diagnoses": [{**g["answer"], "many": len(diagnoses) > 1} if g.get("ran")
                                 else {"not_run": g["not_run"]} for g in diagnoses]},
        "provenance": provenance,
        "data_intro": ["The ingested data: runs, samples and the range of each main channel after "
                       "calibration to SI (processed/<id>/ingest.json and the run parquet files). The "
                       "figures show the channels against time; they involve no model."],
        "datasets": datasets,
        "parameters_intro": params_intro,
        "stages": [s for s in stage_sections if not s.get("figure_only")] ,
        "figures_intro": ["Every figure of the figures folder that belongs to a stage that applies here, with "
                          "its caption; they compare model and measurement as in §3.3–3.4 of the reference thesis."],
        "metrics": metrics,
        "diagnoses": diagnoses,
        "limitations": _limitations(stages, stage_sections, metrics, diagnoses, infos),
        # the benchmark of the diagnosis belongs to the validation report only
        "benchmark": _benchmark_section(config, build_dir) if ds_filter is None else None,
        "design": (_design_section(res, build_dir, stems, ds_filter, known_ids)
                   if ds_filter is None or ds_kind == "gait"
                   else {"ran": False, "not_run": ["The design study concerns the gait dataset."]}),
    }
    # the figures section lists the diagnosis figures after the stages'
    data["figure_stages"] = stage_sections
    return data


_DESIGN_QUANTITIES = {
    "moment_arm_m": ("moment arm", "m"), "bore_diameter_m": ("bore diameter", "m"),
    "displacement_m3_rev": ("pump displacement", "m3/rev"),
    "motor_max_speed_rpm": ("motor speed rating", "rpm"), "peak_motor_torque_Nm": ("peak motor torque", "N m"),
    "motor_max_torque_Nm": ("motor torque rating", "N m"), "peak_pressure_psi": ("peak pressure", "psi"),
    "peak_motor_speed_rpm": ("peak motor speed", "rpm"),
}


#: where the validation report looks for the committed benchmark of the diagnosis
#: (config key ``benchmark_results``; docs/benchmark-diagnosis.md)
BENCHMARK_RESULTS = "benchmarks/results/diagnosis_mc.json"


def _rate_cell(r: dict | None) -> str | None:
    """``0.93 [0.78, 0.98] (n=28)`` from a benchmark proportion; None when there is none."""
    if not r or r.get("value") is None:
        return None
    ci = r.get("wilson95") or [None, None]
    return f"{fmt(r['value'], 2)} [{fmt(ci[0], 2)}, {fmt(ci[1], 2)}] (n={r.get('n')})"


def _benchmark_section(config: dict, build_dir: Path) -> dict:
    """The Monte-Carlo benchmark of the diagnosis, from its committed results file
    (``benchmark_results``, default benchmarks/results/diagnosis_mc.json): its date,
    plant hash, recall per mechanism, false-claim rate, coverage, error before and
    after, by channel set, and the confusion figure.  Nothing is recomputed."""
    path = Path(config.get("benchmark_results") or BENCHMARK_RESULTS)
    doc = _read_json(path)
    if doc is None:
        return {"ran": False, "not_run": [
            "The Monte-Carlo benchmark of the diagnosis has not been run (no ", _code(str(path)),
            "; docs/benchmark-diagnosis.md says how to run it)."]}
    s = doc.get("summary") or {}
    by = s.get("by_channels") or {}
    intro = ["Results file ", _code(str(path)), " dated ", str(doc.get("date") or "unknown"), ", plant hash ",
             _code(str(doc.get("plant_hash") or "unknown")[:16]), ", size ", str(doc.get("size")), ": ",
             fmt_int(s.get("completed")) or "0", " of ", fmt_int(s.get("n")) or "0",
             " scenarios completed the whole chain; ", _n(s.get("core_seconds_per_scenario"), "s"),
             " of CPU per scenario. Scored by the plant's mapping table only; rates with their Wilson 95 % "
             "intervals."]
    mechs = sorted(set(s.get("recall") or {}) | {m for b in by.values() for m in (b.get("recall") or {})})
    rows = []
    for m in mechs:
        rows.append([m.replace("_", " "), _rate_cell((s.get("recall") or {}).get(m)),
                     _rate_cell((s.get("recall_with_rivals") or {}).get(m)),
                     _rate_cell(((by.get("thesis") or {}).get("recall") or {}).get(m)),
                     _rate_cell(((by.get("all") or {}).get("recall") or {}).get(m))])
    recall_table = {"header": ["mechanism", "recall", "with rivals", "thesis channels", "all channels"],
                    "rows": rows, "align": ["left", "right", "right", "right", "right"],
                    "caption": "Recall per truth mechanism: an effect that names it selected (with rivals: "
                               "or named by an honest rival report)."}

    def cov(b):
        c = (b or {}).get("coverage95") or {}
        if c.get("value") is None:
            return None
        return f"{_rate_cell(c)}, median width {fmt(c.get('median_width_rel'), 2)}×truth"

    def err(b, key):
        return fmt((((b or {}).get("error") or {}).get(key) or {}).get("median"), 3)

    blocks = [s, by.get("thesis"), by.get("all")]
    summary_table = {
        "header": ["", "all scenarios", "thesis channels", "all channels"],
        "rows": [["false-claim rate"] + [_rate_cell((b or {}).get("false_claim_rate")) for b in blocks],
                 ["coverage of 95 % intervals"] + [cov(b) for b in blocks],
                 ["held-out NRMSE before (median)"] + [err(b, "before") for b in blocks],
                 ["held-out NRMSE after (median)"] + [err(b, "after") for b in blocks]],
        "align": ["left", "right", "right", "right"],
        "caption": "False claims (an effect neither in the truth nor neutral), interval coverage, and the "
                   "mean held-out velocity and pressure NRMSE of the thesis's model and the final model.",
    }
    fig = _stage_figure(path.with_name(f"{path.stem}_confusion.png"), build_dir,
                        "Truth mechanism (rows) against selected effect (columns): the fraction of the row's "
                        "scenarios in which the effect was selected; recall and coverage annotated.")
    return {"ran": True, "intro": intro, "recall_table": recall_table, "summary_table": summary_table,
            "notes": [[str(n)] for n in doc.get("notes") or []], "figure": fig}


#: a relative difference below this is rounding in the stored numbers, printed as 0
DIFFERENCE_NOISE = 1e-9


def _difference_pct(rel: Any) -> float | None:
    """A relative difference in percent; 0 when it is floating-point noise (|rel| < 1e-9:
    two stored values that are the same number up to their last bits)."""
    v = _float(rel)
    if v is None:
        return None
    return 0.0 if abs(v) < DIFFERENCE_NOISE else 100.0 * v


def _design_section(res: Results, build_dir: Path | None = None, stems: dict | None = None,
                    ds_filter: str | None = None, known_ids: list[str] | None = None) -> dict:
    """The design study (issue: inverse method, optimisation), from its tables, with the
    design figures (figures/design/: Figs 3.2-3.7 of the reference thesis, Pareto front)."""
    peaks = res.table("design_peak_requirements.csv")
    summary = res.design_summary()
    figs: tuple[list, list] = ([], [])
    if build_dir is not None and stems is not None:
        figs = _figures_for("design", stems, ds_filter, known_ids or [], build_dir)
    if peaks is None and summary is None and not any(figs):
        return {"ran": False, "not_run": ["The design stage has not run (no design tables)."]}
    out: dict[str, Any] = {"ran": True, "paragraphs": [], "tables": [], "figures": figs[0],
                           "figures_not_embedded": figs[1]}
    if peaks is None and summary is None:
        out["paragraphs"].append(["The design tables (tables/design_peak_requirements.csv, "
                                  "design_optimisation_summary.json) do not exist; only the design "
                                  "figures are shown."])
    if peaks is not None:
        rows = [[r["comparison"].replace("_", " "), r["configuration"], r["quantity"].replace("_", " "),
                 _n(_float(r["peak_value"]), r["unit"]), fmt_int(r["gait_percent_at_peak"])]
                for r in peaks if r["comparison"] == "moment_arm"]
        out["tables"].append({"header": ["comparison", "configuration", "quantity", "peak", "gait %"],
                              "rows": rows, "align": ["left", "left", "left", "right", "right"],
                              "caption": "Peak requirements of the inverse method (eqs 2.1-2.8) on the gait "
                                         "dataset, moment arm 14 cm against 10 cm "
                                         "(tables/design_peak_requirements.csv)."})
    if summary is not None:
        fr = summary.get("feasible_region", {})
        out["paragraphs"].append([
            "Optimisation over moment arm, bore, pump displacement, motor speed and torque ratings "
            "and cracking pressure together, on the gait dataset ", {"code": str(summary.get("gait"))},
            ": objectives ", summary.get("objectives", {}).get("power", ""), " and ",
            summary.get("objectives", {}).get("mass", ""), ". Of ", _n(fr.get("n_samples")),
            " sampled designs ", fmt_int(fr.get("n_feasible")), " are feasible; the Pareto front has ",
            fmt_int(summary.get("pareto_points")), " points (tables/design_pareto.csv)."])
        tc = summary.get("thesis_constrained", {}).get("avg_battery_power_W", {})
        vs = tc.get("vs_section_4_5", {})
        if vs:
            rows = []
            for key, v in vs.items():
                label, unit = _DESIGN_QUANTITIES.get(key, (key.replace("_", " "), ""))
                rows.append([label, _n(v.get("value"), unit), _n(v.get("thesis"), unit),
                             _n(_difference_pct(v["relative_difference"]), "%")
                             if v.get("relative_difference") is not None else "—"])
            out["tables"].append({"header": ["quantity", "optimum found", "thesis §4.5", "difference"],
                                  "rows": rows, "align": ["left", "right", "right", "right"],
                                  "caption": "Constrained as the thesis was (0.5 in bore, 0.4 cc/rev, 6000 rpm, "
                                             "2000 psi), the minimum-power design against the §4.5 "
                                             "recommendations."})
        rec = summary.get("thesis_recommendation_evaluated")
        if rec:
            words = ["The §4.5 recommendation evaluated on this gait ("]
            words += [_n(rec.get("moment_arm_m"), "m"), " arm, ", _n(rec.get("bore_diameter_m"), "m"),
                      " bore) needs a peak pressure of ", _n(rec.get("peak_pressure_psi"), "psi"),
                      " and a peak motor torque of ", _n(rec.get("peak_motor_torque_Nm"), "N m"), "; it is ",
                      {"b": "feasible" if rec.get("feasible") else "not feasible"}]
            if not rec.get("feasible"):
                names = {"g_pressure": "the pressure rating", "g_torque": "the motor torque rating",
                         "g_speed": "the motor speed rating", "g_voltage": "the supply voltage",
                         "g_cracking": "the cracking pressure needed to extend the cylinder"}
                broken = [names[k] for k in names if (rec.get(k) or 0) > 0]
                words.append(": it exceeds " + " and ".join(broken) + " by "
                             + ", ".join(f"{100 * rec[k]:.0f} %" for k in names if (rec.get(k) or 0) > 0)
                             + " on this subject's gait, which is why the optimum moves to a longer arm "
                             "and a lower torque (docs/design-optimisation.md).")
            else:
                words.append(".")
            out["paragraphs"].append(words)
    return out


def _build(processed_dir, reports_dir, config, out_pdf, ids, title, subtitle, ds_filter,
           keep_data: Path | None = None) -> Path:
    res = Results(processed_dir, reports_dir)
    built = _build_time()
    out_pdf = Path(out_pdf)
    with tempfile.TemporaryDirectory(prefix=".report-", dir=out_pdf.parent if out_pdf.parent.is_dir() else None) as tmp:
        build_dir = Path(tmp)
        data = _assemble(res, ids, config or {}, title, subtitle, ds_filter, build_dir, built)
        compile_report(data, build_dir, out_pdf, built)
        if keep_data is not None:
            shutil.copyfile(build_dir / "data.json", keep_data)
    log.info("wrote %s (%d results files read)", out_pdf, len(res.read))
    return out_pdf


def build_dataset_report(processed_dir: str | Path, reports_dir: str | Path, dataset_id: str,
                         config: dict, out_pdf: str | Path) -> Path:
    """Typeset the report of one dataset into ``out_pdf`` (``<reports_dir>/datasets/<id>.pdf``)."""
    Path(out_pdf).parent.mkdir(parents=True, exist_ok=True)
    return _build(processed_dir, reports_dir, config, out_pdf, [dataset_id],
                  f"Dataset report: {dataset_id}", "hafo-id — HAFO power transmission", dataset_id)


def build_validation_report(processed_dir: str | Path, reports_dir: str | Path, config: dict,
                            out_pdf: str | Path) -> Path:
    """Typeset the validation report of the whole prototype into ``out_pdf``
    (``<reports_dir>/validation-report.pdf``), over every ingested dataset."""
    res = Results(processed_dir, reports_dir)
    ids = res.dataset_ids()
    if not ids:
        raise FileNotFoundError(f"no ingested dataset under {processed_dir} (no */ingest.json)")
    Path(out_pdf).parent.mkdir(parents=True, exist_ok=True)
    return _build(processed_dir, reports_dir, config, out_pdf, ids,
                  "Validation report: HAFO hydraulic power transmission",
                  "hafo-id — identification and model validation", None)
