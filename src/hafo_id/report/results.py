"""Results access: the documents and tables of the results contract (docs/outputs.md)
that the reports read, found by their paths, and the state of the checkout.

:class:`Results` notes every file it reads (the provenance section lists them);
a missing file reads as ``None`` and the section says the stage has not run.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import os
import subprocess
from pathlib import Path
from typing import Any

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


def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _read_csv(path: Path) -> list[dict[str, str]] | None:
    if not path.is_file():
        return None
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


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
            if (p.is_file() and p.suffix.lower() in (".png", ".svg", ".pdf")
                    and not p.name.startswith(".")):
                stem = str(p.relative_to(self.figures_dir).with_suffix(""))
                out.setdefault(stem, {})[p.suffix.lower()[1:]] = p
        return out
