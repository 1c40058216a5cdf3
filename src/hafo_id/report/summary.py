"""The summary of a ``reproduce-all`` run: the small text file the workflow writes last.

``snakemake reproduce-all`` builds everything ``reproduce_all`` builds and then the
file ``reproduce-all`` in the working directory, which says when the run finished,
which datasets it covered, the verdict line of the validation report and where the
reports are.  Everything in it is read from the files the run wrote (each
dataset's ``ingest.json``, ``tables/validation_metrics.csv``) or is a path the
workflow passed; the verdict is the validation report's own sentence
(:func:`hafo_id.report.build.validation_verdict`), never re-derived here.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
from collections.abc import Iterable
from pathlib import Path

from hafo_id.io.atomic import atomic_path
from hafo_id.report.build import plain_text, validation_verdict

log = logging.getLogger(__name__)


def _datasets(ingest_files: Iterable[str | Path]) -> list[dict]:
    out = []
    for f in ingest_files:
        info = json.loads(Path(f).read_text())
        out.append({"id": info.get("dataset", Path(f).parent.name), "kind": info.get("kind", "?"),
                    "runs": len(info.get("runs", []))})
    return out


#: the validation report's name in the reports directory (docs/outputs.md).
VALIDATION_REPORT = "validation-report.pdf"


def summary_text(*, ingest_files: Iterable[str | Path], reports: Iterable[str | Path],
                 raw_dir: str | Path, logs_dir: str | Path, config: dict,
                 finished: _dt.datetime | None = None) -> str:
    """The text of the summary.

    ``ingest_files`` are the ``<processed_dir>/<id>/ingest.json`` of the run's datasets,
    ``reports`` the report PDFs it built (``<reports_dir>/validation-report.pdf`` and
    ``<reports_dir>/datasets/<id>.pdf``), ``logs_dir`` the folder of the job logs;
    ``config`` is the workflow's configuration, whose ``report.thresholds`` decide
    the verdict as in the validation report.
    """
    finished = finished or _dt.datetime.now().astimezone().replace(microsecond=0)
    datasets = _datasets(ingest_files)
    reports = [Path(p) for p in reports]
    validation = next((p for p in reports if p.name == VALIDATION_REPORT), None)
    lines = [f"hafo-id reproduce-all: finished {finished.isoformat()}", ""]
    if datasets:
        lines.append(f"Datasets ({len(datasets)}, from {raw_dir}):")
        width = max(len(d["id"]) for d in datasets)
        for d in datasets:
            lines.append(f"  {d['id']:<{width}}  {d['kind']}, {d['runs']} run{'s' * (d['runs'] != 1)}")
    else:
        lines.append(f"Datasets: none found in {raw_dir}.")
    lines += ["", "Verdict (validation report):"]
    if validation is None:
        lines += ["  none: no validation report was built.", "", "Reports: none."]
    else:
        reports_dir = validation.parent
        lines += [f"  {plain_text(validation_verdict(reports_dir, config))}", "",
                  f"Reports (in {reports_dir.resolve()}):"]
        lines += [f"  {p}" for p in reports]
        lines += [f"  tables:  {reports_dir / 'tables'}", f"  figures: {reports_dir / 'figures'}"]
    lines += [f"  job logs: {Path(logs_dir)}",
              "  a browsable record of the run: snakemake --report report.html"]
    return "\n".join(lines) + "\n"


def write_summary(out: str | Path, **kwargs) -> str:
    """Write :func:`summary_text` to ``out`` atomically, log it and print it; return it."""
    text = summary_text(**kwargs)
    with atomic_path(out) as tmp:
        tmp.write_text(text)
    log.info("wrote %s:\n%s", out, text.rstrip())
    print(text, end="", flush=True)
    return text
