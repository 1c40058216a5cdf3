"""Report sections of the data: provenance (raw-file hashes, package and git state,
configuration, the staleness of each stage's result) and one overview per dataset
(runs, samples, channel ranges, the values the dataset did not state, the figure).
"""

from __future__ import annotations

import datetime as _dt
import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from hafo_id import __version__
from hafo_id.report.figure_files import _stage_figure, figure_caption
from hafo_id.report.formatting import (
    _code,
    _column_unit,
    _n,
    fmt_int,
)
from hafo_id.report.results import Results, git_state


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
        elif (mine and not mine <= hashes) or (hashes - current
                                                and set(doc.get("datasets", [])) <= set(ids)):
            verdict = ("was computed from raw files that differ from the ingested ones "
                       "(stale result)")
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
                              if k != "file" and isinstance(v, str | int | float)
                              and not isinstance(v, bool))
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
        summary.append(f" Characterized by motor dataset {char.get('motor')} and pump dataset "
                       f"{char.get('pump')}.")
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
    """The table "Values not stated by the dataset" from ingest.json ``fallbacks`` (None if
    empty)."""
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
