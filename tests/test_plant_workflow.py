"""A raw directory the plant writes, for drawn hardware, runs through ``reproduce_all``
(ingestion, motor, pump, leakage, diagnosis, figures, reports) without a stage raising.

The benchmark's chain runs the stages in-process on every scenario
(tests/test_diagnosis_benchmark.py); this test goes through the workflow a user
runs, figures and PDF reports included, on a scenario with only the thesis's two
channels (whose pump-stand record of a drawn pump may give eta_vol at or above 1)."""

from __future__ import annotations

import json

import pytest
from test_workflow import snakemake

from hafo_id.bench.scenarios import draw_scenario, write_scenario

pytestmark = [pytest.mark.workflow, pytest.mark.slow]


def test_drawn_hardware_runs_through_reproduce_all(tmp_path):
    sc = draw_scenario("mc-004")
    assert sc.channel_set == "thesis"
    truth = write_scenario(sc, tmp_path / "raw")
    snakemake(tmp_path, "reproduce_all")
    lift = truth["lift_dataset"]
    diag = json.loads((tmp_path / "r" / "diagnosis" / f"{lift}.json").read_text())
    assert diag["dataset"] == lift
    assert (tmp_path / "r" / "validation-report.pdf").stat().st_size > 10_000
    for ds in (f"dyno-{sc.id}", f"pump-{sc.id}", lift):
        assert (tmp_path / "r" / "datasets" / f"{ds}.pdf").is_file()
    pump = json.loads((tmp_path / "p" / "identified" / "pump.json").read_text())
    assert 0 < pump["parameters"]["eta_vol"]["value"] <= 1.0
