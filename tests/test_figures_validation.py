"""Validation and diagnosis figures of a lift test (hafo_id.report.figures_validation),
drawn from a real (small) diagnosis run: a bench lift test of 2 speeds x 3 loads."""

from __future__ import annotations

import dataclasses
import json
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from hafo_id.report import figures_validation as fv  # noqa: E402
from hafo_id.report.build import figure_stage  # noqa: E402

pytestmark = pytest.mark.slow

DATASET = "lift-figs"
SPEEDS = (800, 2000)


def _no_simulation(*args, **kwargs):
    raise AssertionError("a figure function called the simulator")


@pytest.fixture(scope="module")
def diagnosed(tmp_path_factory):
    """The diagnosis stage's files of a small bench lift test (run once per module)."""
    from benchdata import ingest_record
    from model_bench import REFERENCE_LIFT_TRUTH, record_lift_test

    from hafo_id.diagnose.jobs import run_diagnosis_stage
    from hafo_id.io.ingest import write_processed

    root = tmp_path_factory.mktemp("figval")
    truth = dataclasses.replace(REFERENCE_LIFT_TRUTH, duration_s=2.0)
    record = record_lift_test(DATASET, truth, seed=2012, speeds_rpm=SPEEDS)
    ds = ingest_record(record, root / "raw")
    processed = write_processed(ds, root / "p" / DATASET)
    pump = root / "pump.json"
    pump.write_text(json.dumps({"parameters": {"eta_vol": {"value": 0.99}, "eta_mech": {"value": 0.66}}}))
    empty = root / "empty.json"
    empty.write_text("{}")
    tdir = root / "p" / "identified" / "transient"
    paths = {
        "traces": tdir / f"{DATASET}_traces.parquet",
        "metrics": tdir / f"{DATASET}_metrics.csv",
        "diagnosis": root / "r" / "diagnosis" / f"{DATASET}.json",
    }
    run_diagnosis_stage(processed, pump, empty, empty, tdir / f"{DATASET}.json", paths["diagnosis"],
                        paths["metrics"], {}, paths["traces"])
    return root, paths


@pytest.fixture(scope="module")
def figures(diagnosed):
    """All figures of the dataset, with the simulator patched to fail."""
    root, paths = diagnosed
    out = root / "r" / "figures"
    with pytest.MonkeyPatch.context() as mp:
        import hafo_id.circuit.simulation as simulation
        import hafo_id.identify.transient as transient

        mp.setattr(simulation, "simulate_batch", _no_simulation)
        mp.setattr(simulation, "simulate", _no_simulation)
        mp.setattr(transient, "simulate_runs", _no_simulation)
        mp.setattr(transient, "fit", _no_simulation)
        written = fv.save_lift_figures(paths["traces"], paths["metrics"], paths["diagnosis"], out)
    assert plt.get_fignums() == [], "figures are closed after saving"
    return out, written, json.loads(paths["diagnosis"].read_text())


def test_every_figure_is_written_as_pdf_png_and_caption(figures):
    out, written, _ = figures
    stems = fv.figure_stems(DATASET, SPEEDS)
    assert len(stems) == 2 * len(SPEEDS) + 3
    assert "validation-velocity-lift-figs-800rpm" in stems and "diagnosis-before-after-lift-figs" in stems
    expected = {out / f"{s}{suf}" for s in stems for suf in (".pdf", ".png", ".caption.txt")}
    assert set(written) == expected
    for path in expected:
        assert path.is_file() and path.stat().st_size > 0, path
    for stem in stems:
        assert (out / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
        img = mpimg.imread(out / f"{stem}.png")
        h, w = img.shape[:2]
        assert 400 <= h <= 4000 and 600 <= w <= 4000, (stem, img.shape)
        assert img.std() > 0.01, f"{stem} is blank"
        caption = (out / f"{stem}.caption.txt").read_text()
        assert "\n" not in caption.strip() and len(caption) > 200


def test_report_builder_files_them_under_their_stages(figures):
    _, _, _ = figures
    for s in SPEEDS:
        for q in ("velocity", "pressure"):
            assert figure_stage(fv.validation_stem(q, DATASET, s)) == "transient"
    for f in fv.DIAGNOSIS_FIGURES:
        assert figure_stage(fv.diagnosis_stem(f, DATASET)) == "diagnosis"


def test_overlay_captions_quote_the_diagnosis_numbers(figures):
    out, _, doc = figures
    held = list(doc["split"]["test"])  # the run in no choice (the folds hold out the others in turn)
    assert held, "the split holds a test run out"
    for q, col in (("velocity", "velocity_nrmse"), ("pressure", "pressure_nrmse")):
        base, final = fv.pct(doc["baseline"]["metrics"][col]), fv.pct(doc["final"]["metrics"][col])
        for s in SPEEDS:
            cap = (out / f"{fv.validation_stem(q, DATASET, s)}.caption.txt").read_text()
            assert f"{base} % baseline, {final} % final" in cap
            assert "held out" in cap.lower()
            assert f"{s} rpm" in cap
            assert "55 lbf" in cap and "80 lbf" in cap and "105 lbf" in cap


def test_before_after_caption_and_bars_follow_the_selection(figures):
    out, _, doc = figures
    cap = (out / f"diagnosis-before-after-{DATASET}.caption.txt").read_text()
    bars = fv.selection_bars(doc)
    assert bars[0]["label"] == "baseline"
    assert [b["label"].split("+ ")[-1] for b in bars if b["kind"] == "accepted"] == [
        e.replace("_", " ") for e in doc["selected_effects"]]
    for key in ("velocity_nrmse", "pressure_nrmse"):
        assert f"{fv.pct(doc['baseline']['metrics'][key])} %" in cap
        assert f"{fv.pct(doc['final']['metrics'][key])} %" in cap
        assert f"{fv.pct(doc['noise_floor']['metrics'][key])} %" in cap


def test_acf_reproduces_the_stored_baseline_and_quotes_the_band(diagnosed, figures):
    _, paths = diagnosed
    out, _, doc = figures
    traces, _, _ = fv.read_inputs(paths["traces"], paths["metrics"], paths["diagnosis"])
    base, sizes = fv._pooled_acf(traces, "baseline")
    assert base == pytest.approx(doc["residual_tests"]["acf_mean"], abs=1e-9)
    final, _ = fv._pooled_acf(traces, "final")
    assert final is not None and final[0] == pytest.approx(1.0)
    cap = (out / f"diagnosis-acf-{DATASET}.caption.txt").read_text()
    assert "±2.58/√N" in cap
    assert f"{fv.pct(doc['residual_tests']['fraction_outside_band'])} % baseline" in cap
    assert re.search(r"N = \d+ samples per run", cap)


def test_features_caption_states_the_two_thesis_patterns(figures):
    out, _, doc = figures
    cap = (out / f"diagnosis-features-{DATASET}.caption.txt").read_text()
    detail = doc["residual_tests"]["signature_detail"]
    assert "apparent leakage grows with speed" in cap and "light loads rise later" in cap
    assert f"r = {detail['velocity_ss_error_rel~speed']:+.2f}" in cap
    assert f"r = {detail['pressure_rise_time_error_s~load']:+.2f}" in cap


def test_a_speed_without_runs_still_gets_its_figure(diagnosed, tmp_path):
    _, paths = diagnosed
    written = fv.save_lift_figures(paths["traces"], paths["metrics"], paths["diagnosis"], tmp_path,
                                   speeds=[1400], figures=["velocity"])
    assert {p.name for p in written} == {f"validation-velocity-{DATASET}-1400rpm{s}"
                                         for s in (".pdf", ".png", ".caption.txt")}
    with pytest.raises(ValueError, match="unknown figure kinds"):
        fv.save_lift_figures(paths["traces"], paths["metrics"], paths["diagnosis"], tmp_path,
                             figures=["bode"])


def test_overlay_shades_the_prediction_band_and_quotes_its_held_out_fraction(diagnosed, figures):
    """The band columns are in the traces; the velocity figure at a speed with a
    held-out run quotes the fraction of that run's samples inside the band, as the
    traces give it, and the dataset's pooled held-out fraction of diagnosis.json."""
    import numpy as np
    import pandas as pd

    _, paths = diagnosed
    out, _, diag = figures
    traces = pd.read_parquet(paths["traces"])
    lo, hi = fv.BAND_COLUMNS["velocity"]
    assert np.all(traces[lo] <= traces["velocity_final_m_s"] + 1e-12)
    assert np.all(traces["velocity_final_m_s"] <= traces[hi] + 1e-12)
    held = traces[traces["split"].isin(fv.HELD_OUT)]
    assert not held.empty
    speed = float(held["speed_command_rpm"].iloc[0])
    at = held[np.isclose(held["speed_command_rpm"].astype(float), speed)]
    inside = float(np.mean((at["velocity_m_s"] >= at[lo]) & (at["velocity_m_s"] <= at[hi])))
    caption = (out / f"{fv.validation_stem('velocity', DATASET, speed)}.caption.txt").read_text()
    assert f"{fv.pct(inside)} % of the held-out samples in this figure ({len(at)})" in caption
    pooled = diag["final"]["prediction_band"]["held_out_fraction"]["velocity"]
    assert f"{fv.pct(pooled)} % of the held-out samples of the dataset" in caption
