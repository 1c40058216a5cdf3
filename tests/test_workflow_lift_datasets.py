"""Two lift-test datasets of different hardware through the workflow (issue #17, item 3):
each gets its own diagnosis in its own PDF, the validation report covers both under
their names, diagnosis.json is the configured primary, and the per-speed leakage
means are never averaged across rigs."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pypdf
import pytest

from hafo_id.report.build import fmt, fmt_text

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.workflow, pytest.mark.slow]
BUNDLED = ("dyno-maxon-370426-bench", "pump-tfh040-bench", "lift-hafo-bench")
OTHER = "lift-other"


def _text(pdf: Path) -> str:
    return re.sub(r"\s+", "", "\n".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from hafo_id.bench.lift_rig import Hardware, LiftRigTruth
    from hafo_id.bench.lift_test import LiftProtocol, record_lift_test

    tmp = tmp_path_factory.mktemp("two-lifts")
    raw = tmp / "raw"
    for ds in BUNDLED:  # no gait dataset: the design study is not part of this test
        shutil.copytree(ROOT / "data" / "raw" / ds, raw / ds)
    rec = record_lift_test(
        OTHER, Hardware(rig=LiftRigTruth(line_length_m=1.0, dead_volume_cap_m3=60e-6)), seed=5,
        # three loads: the diagnosis holds the middle one out (diagnosis.split = load)
        protocol=LiftProtocol(speeds_rpm=(800, 2000), loads_lbf=(55, 80, 105), duration_s=2.5),
        characterization={"motor": BUNDLED[0], "pump": BUNDLED[1]})
    rec.write(raw)
    reports = tmp / "r"
    targets = [reports / "validation-report.pdf"] + [reports / "datasets" / f"{ds}.pdf"
                                                     for ds in ("lift-hafo-bench", OTHER)]
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2", "--snakefile", str(ROOT / "Snakefile"),
           "--directory", str(ROOT), *map(str, targets), "--config", f"raw_dir={raw}",
           f"processed_dir={tmp / 'p'}", f"reports_dir={reports}", f"primary_lift_test={OTHER}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return tmp


def _diagnosis(run, ds):
    return json.loads((run / "r" / "diagnosis" / f"{ds}.json").read_text())


def _rows(path: Path) -> list[dict]:
    return list(csv.DictReader(path.read_text().splitlines()))


def _numbers(doc) -> set[str]:
    """The held-out metrics of a diagnosis as the reports print them."""
    return {fmt_text(fmt(doc[part]["metrics"][m])) for part in ("baseline", "final")
            for m in ("velocity_nrmse", "pressure_nrmse")}


def _before_after(doc) -> list[str]:
    """The diagnosis's sentences "Velocity NRMSE from <before> before to <after> after" (squashed)."""
    out = []
    for m, words in (("velocity_nrmse", "VelocityNRMSE"), ("pressure_nrmse", "PressureNRMSE")):
        b, f = (fmt_text(fmt(doc[part]["metrics"][m])) for part in ("baseline", "final"))
        out.append(f"{words}from{b}beforeto{f}after")
    return out


def test_primary_is_the_configured_one_and_says_so(run):
    primary = json.loads((run / "r" / "diagnosis.json").read_text())
    assert primary["dataset"] == OTHER
    assert primary["final"] == _diagnosis(run, OTHER)["final"]
    for ds in ("lift-hafo-bench", OTHER):
        assert _diagnosis(run, ds)["dataset"] == ds
        transient = json.loads((run / "p" / "identified" / "transient" / f"{ds}.json").read_text())
        assert transient["datasets"] == [ds]
    assert json.loads((run / "p" / "identified" / "transient.json").read_text())["datasets"] == [OTHER]


def test_each_dataset_pdf_shows_its_own_diagnosis(run):
    own = {ds: _before_after(_diagnosis(run, ds)) for ds in ("lift-hafo-bench", OTHER)}
    assert not set(own["lift-hafo-bench"]) & set(own[OTHER])
    for ds, other in (("lift-hafo-bench", OTHER), (OTHER, "lift-hafo-bench")):
        text = _text(run / "r" / "datasets" / f"{ds}.pdf")
        assert all(s in text for s in own[ds]), (ds, own[ds])
        assert not any(s in text for s in own[other]), (ds, own[other])


def test_validation_report_covers_every_lift_dataset_under_its_name(run):
    text = _text(run / "r" / "validation-report.pdf")
    for ds in ("lift-hafo-bench", OTHER):
        assert f"Diagnosisof{ds}" in text
        assert all(n in text for n in _numbers(_diagnosis(run, ds)))
        assert all(s in text for s in _before_after(_diagnosis(run, ds)))
    # the per-run metrics table names each row's dataset: a run is listed once per dataset and model
    rows = _rows(run / "r" / "tables" / "validation_metrics.csv")
    assert {r["dataset"] for r in rows} == {"lift-hafo-bench", OTHER}
    for r in rows:
        assert f"{r['dataset']}{r['run']}{r['model']}{r['split']}" in text, r


def test_leakage_means_per_speed_are_per_dataset(run):
    rows = _rows(run / "r" / "tables" / "leakage_areas_by_speed.csv")
    assert list(rows[0])[:4] == ["dataset", "speed_command_rpm", "orifice_area_m2", "n_runs"]
    assert {(r["dataset"], r["speed_command_rpm"]) for r in rows if r["dataset"] == OTHER} == {
        (OTHER, "800.0"), (OTHER, "2000.0")}
    assert {r["n_runs"] for r in rows if r["dataset"] == OTHER} == {"3"}
    assert {r["dataset"] for r in rows} == {"lift-hafo-bench", OTHER}
