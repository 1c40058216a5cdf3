"""Cylinder leakage stage (eq 2.24, Table 2.4) on lift tests from the virtual rig."""

from __future__ import annotations

import numpy as np
import pytest
from benchdata import ingest_record
from model_bench import BENCH_PUMP, LiftTruth, record_lift_test

from hafo_id.identify import IdentificationError
from hafo_id.identify.leakage import identify_leakage

#: the bench pump's leakage coefficient (eq 2.15 at 2000 rpm, 2000 psi, its eta_vol)
K_LEAK = (1 - BENCH_PUMP["pump_volumetric_efficiency"]) * 0.4e-6 / 60 * 2000 / (2000 * 6894.757293168361)


def _pump_doc(k_leak=K_LEAK):
    return {"parameters": {"k_leak_m3_s_Pa": {"value": k_leak, "stderr": None}}}


@pytest.mark.slow
def test_orifice_area_recovered_within_stated_uncertainty(tmp_path):
    """With the thesis's model as the truth (constant orifice 1e-7 m2), the analysis
    recovers the area within its stated standard error (noise, calibration): over
    20 seeds, at least 90 % of the runs within two standard errors."""
    z = []
    for seed in range(20):
        rec = record_lift_test(f"lift-{seed}", LiftTruth(), seed=seed, speeds_rpm=(800, 2000),
                               loads_lbf=(55, 105))
        ds = ingest_record(rec, tmp_path / f"raw{seed}")
        _, runs, by_speed = identify_leakage([ds], {ds.id: _pump_doc()})
        z += list((runs["orifice_area_m2"] - 1e-7) / runs["orifice_area_stderr_m2"])
        # the per-speed means too, within three of their own standard errors
        z_speed = (by_speed["orifice_area_m2"] - 1e-7) / by_speed["orifice_area_stderr_m2"]
        assert np.all(np.abs(z_speed) < 3), z_speed
    z = np.asarray(z)
    assert np.mean(np.abs(z) < 2) >= 0.9, z
    assert np.all(np.abs(z) < 4), z


def test_tables_follow_the_contract(tmp_path):
    rec = record_lift_test("lift-c", LiftTruth(), seed=7, speeds_rpm=(800, 2000), loads_lbf=(55, 105))
    ds = ingest_record(rec, tmp_path)
    doc, runs, by_speed = identify_leakage([ds], {ds.id: _pump_doc()})
    assert list(runs.columns[:5]) == ["dataset", "run", "speed_command_rpm", "load_lbf", "orifice_area_m2"]
    assert list(by_speed.columns[:4]) == ["dataset", "speed_command_rpm", "orifice_area_m2", "n_runs"]
    assert by_speed["n_runs"].tolist() == [2, 2]
    assert set(doc["parameters"]) >= {"orifice_area_0800rpm_m2", "orifice_area_2000rpm_m2"}
    entry = doc["parameters"]["orifice_area_0800rpm_m2"]
    assert entry["unit"] == "m2" and entry["stderr"] > 0
    # steady window lies after the command and before the end of the record
    assert (runs["window_start_s"] > 0.5).all() and (runs["window_end_s"] <= 2.8).all()


def test_run_without_steady_window_is_refused_with_reason(tmp_path):
    short = LiftTruth(duration_s=0.9)
    rec = record_lift_test("lift-short", short, seed=1, speeds_rpm=(800,), loads_lbf=(105,))
    ds = ingest_record(rec, tmp_path)
    with pytest.raises(IdentificationError) as err:
        identify_leakage([ds], {ds.id: _pump_doc()})
    assert "no steady window while the piston moves" in str(err.value)
    assert "s0800_l105" in str(err.value)
