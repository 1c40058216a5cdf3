"""The transient fit's optional outputs (issue #14 item 1): the drive's supply current
and the cap-side pressure as outputs, each weighed by its own uncertainty; the oil's
recorded temperature setting each run's viscosity; ``channels_used`` saying what was
used and the notes what is missing or unused.  Records with only position and rod
pressure are fitted exactly as before."""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hafo_id.circuit import LiftExperiment, simulate
from hafo_id.components.fluid import viscosity_at_temperature_m2_s
from hafo_id.diagnose.jobs import baseline_spec, channels_report, lift_parameters
from hafo_id.identify.transient import (
    BASELINE_FREE,
    CurrentOutput,
    ModelSpec,
    fit,
    pooled_tau,
    prepare_runs,
    residual_vector,
    simulate_runs,
)
from hafo_id.io.dataset import Dataset, Run
from hafo_id.io.ingest import differentiate
from hafo_id.parameters import load_parameters

RAW = Path(__file__).resolve().parents[1] / "data" / "raw"

#: the lift model that makes the synthetic records (the "right model" of the fit)
#: a characterised drive and pump (the lift model's shaft load: the pump stage's torque
#: law with eta_mech = 1/(1 + f_inf), the motor's viscous drag)
TRUTH = load_parameters("prototype", {"cylinder_leak_area_m2": 5e-8, "fluid_bulk_modulus_Pa": 1.3e9,
                                      "controller_kp_V_s_rad": 0.4, "controller_ki_V_rad": 4.0,
                                      "pump_torque_coulomb_Nm": 0.008, "pump_torque_viscous_Nm_s_rad": 5e-5,
                                      "pump_total_efficiency": 0.99 / 1.27, "pump_pressure_friction_stribeck": 0.63,
                                      "pump_friction_stribeck_speed_rad_s": 77.0,
                                      "motor_friction_viscous_Nm_s_rad": 5e-6})
#: the current's output equation: the drive's quiescent current and the stages' uncertainty
OUTPUT = CurrentOutput(quiescent_current_A=0.06, quiescent_current_sd_A=0.003,
                       torque_rel_sd=0.002, drag_coulomb_sd_Nm=5e-4, drag_viscous_sd_Nm_s_rad=1e-6)
#: the instruments' white noise (the plant's lift-rig classes, docs/bench.md)
NOISE = {"position_m": 2e-6, "pressure_rod_Pa": 1500.0, "pressure_cap_Pa": 1500.0, "current_A": 0.008,
         "temperature_degC": 0.05}
FLUID = {"viscosity_cSt": 40, "reference_temperature_degC": 40, "viscosity_temperature_coeff_per_K": 0.03}
POINTS = ((800, 55, 28.0), (1400, 80, 33.0), (2000, 105, 38.0))


def synthetic_dataset(channels=("pressure_cap", "current", "temperature"), seed=0) -> Dataset:
    """Lift runs simulated by the lift model (``TRUTH``) with the current's output
    equation ``OUTPUT``, at the oil temperatures of ``POINTS``, plus white noise."""
    rng = np.random.default_rng(seed)
    runs = []
    for rpm, lbf, temp in POINTS:
        nu = viscosity_at_temperature_m2_s(temp, TRUTH.fluid_viscosity_m2_s)
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=2.5, fluid_viscosity_m2_s=nu)
        res = simulate(TRUTH, exp)
        t = exp.sample_times_s()
        sig = {"position_m": res["position_m"], "pressure_rod_Pa": res["pressure_rod_Pa"],
               "pressure_cap_Pa": res["pressure_cap_Pa"],
               "current_A": OUTPUT.supply_current_A(res),
               "temperature_degC": np.full(res.time_s.size, temp)}
        frame = {"time_s": t}
        for k, y in sig.items():
            frame[k] = np.interp(t, res.time_s, y) + NOISE[k] * rng.standard_normal(t.size)
        frame["velocity_m_s"] = differentiate(t, frame["position_m"], 0.25)
        keep = {"pressure_cap": "pressure_cap_Pa", "current": "current_A", "temperature": "temperature_degC"}
        for ch, col in keep.items():
            if ch not in channels:
                frame.pop(col)
        runs.append(Run(f"s{rpm:04d}_l{lbf:03d}", f"s{rpm:04d}_l{lbf:03d}.csv",
                        {"speed_command_rpm": rpm, "load_lbf": lbf, "command_start_s": 0.5},
                        pd.DataFrame(frame), channels=["position", "pressure_rod", *channels]))
    meta = {"id": "lift-synthetic", "kind": "lift_test", "fluid": FLUID, "motor": {"supply_voltage_V": 23},
            "calibration": {"current": {"accuracy_rel": 0.01}, "pressure_cap": {"accuracy_rel": 0.005}}}
    return Dataset("lift-synthetic", "lift_test", meta, runs)


@lru_cache(maxsize=1)
def _synthetic_fit():
    runs = prepare_runs([synthetic_dataset()], 0.25, current_output=OUTPUT)
    res = fit(ModelSpec(TRUTH, {}, BASELINE_FREE), runs, max_nfev=40, n_jobs=1)
    return runs, res


def test_prepared_runs_carry_the_optional_outputs_and_the_runs_oil():
    ds = synthetic_dataset()
    runs = prepare_runs([ds], 0.25, current_output=OUTPUT)
    for r, (_, _, temp) in zip(runs, POINTS, strict=True):
        assert r.outputs == ("velocity", "pressure_rod", "current", "pressure_cap")
        assert r.n_residuals == 4 * r.t_s.size
        assert r.temperature_degC == pytest.approx(temp, abs=0.01)
        assert r.experiment.fluid_viscosity_m2_s == pytest.approx(
            40e-6 * math.exp(-0.03 * (r.temperature_degC - 40.0)), rel=1e-12)
        # the current's uncertainty: at least its white noise and its 1 % calibration
        assert np.all(r.current_sigma_A >= np.hypot(0.0075, 0.01 * r.current_A) - 1e-12)
        assert r.pressure_noise_Pa == pytest.approx(NOISE["pressure_rod_Pa"], rel=0.15)
    # without the characterised parts the current is not an output; the cap pressure is
    bare = prepare_runs([ds], 0.25)
    assert all(r.outputs == ("velocity", "pressure_rod", "pressure_cap") for r in bare)
    report = channels_report(ds, bare)
    assert report["channels_used"] == ["position", "pressure_rod", "temperature", "pressure_cap"]
    assert "current recorded but not used" in report["channels_note"]
    assert report["channels_missing"] == ["motor_speed not recorded"]


def test_the_right_model_fits_the_current_at_its_noise():
    """On records of the lift model itself the fit with current and cap pressure
    finds the parameters that made them and leaves the current's residual at the
    current sensor's white noise (8 mA)."""
    runs, res = _synthetic_fit()
    truth = {fp.key: getattr(TRUTH, fp.name, 0.0) if fp.effect is None else 0.0 for fp in BASELINE_FREE}
    for key in ("cylinder_leak_area_m2", "fluid_bulk_modulus_Pa", "controller_kp_V_s_rad", "controller_ki_V_rad"):
        assert res.values[key] == pytest.approx(truth[key], rel=0.05), key
    sims = simulate_runs(res.spec, [res.spec.u0()], runs, n_jobs=1)[0]
    for sim, r in zip(sims, runs, strict=True):
        e_i = sim.extra["current_A"] - r.current_A
        e_c = sim.extra["pressure_cap_Pa"] - r.pressure_cap_Pa
        assert np.sqrt(np.mean(e_i**2)) / NOISE["current_A"] == pytest.approx(1.0, abs=0.2), r.name
        assert np.sqrt(np.mean(e_c**2)) / NOISE["pressure_cap_Pa"] == pytest.approx(1.0, abs=0.25), r.name
    r_vec = residual_vector(sims, runs)
    assert r_vec.size == sum(r.n_residuals for r in runs) == res.n_data
    assert pooled_tau(r_vec, runs) >= 1.0


def test_the_current_is_weighed_by_its_uncertainty():
    """A current residual at its stated uncertainty weighs as much as a rod-pressure
    residual at the pressure's white noise; a larger model error (a 1 % uncertain
    eta_mech instead of 0.2 %) lowers its weight rather than dominating the fit."""
    ds = synthetic_dataset()
    runs = prepare_runs([ds], 0.25, current_output=OUTPUT)
    loose = prepare_runs([ds], 0.25, current_output=CurrentOutput(**{**OUTPUT.__dict__, "torque_rel_sd": 0.01}))
    sims = simulate_runs(ModelSpec(TRUTH, {}, BASELINE_FREE), [ModelSpec(TRUTH, {}, BASELINE_FREE).u0()],
                         runs, n_jobs=1)[0]
    for r, rl, sim in zip(runs, loose, sims, strict=True):
        n = r.t_s.size
        block = residual_vector([sim], [r])[2 * n:3 * n]
        w = r.extra_weight
        assert w == pytest.approx(r.pressure_noise_Pa / r.p_scale)
        assert np.allclose(block, (sim.extra["current_A"] - r.current_A) / r.current_sigma_A * w)
        loaded = r.current_A > 0.3
        assert np.all(rl.current_sigma_A[loaded] > r.current_sigma_A[loaded])
        block_l = residual_vector([sim], [rl])[2 * n:3 * n]
        assert np.sum(block_l**2) < np.sum(block**2)


def test_two_channel_records_are_fitted_as_before():
    """Position and rod pressure only: two blocks per run, each signal over its spread."""
    ds = synthetic_dataset(channels=())
    runs = prepare_runs([ds], 0.25, current_output=OUTPUT)
    spec = ModelSpec(TRUTH, {}, BASELINE_FREE)
    sims = simulate_runs(spec, [spec.u0()], runs, n_jobs=1)[0]
    old = np.concatenate([x for s, r in zip(sims, runs, strict=True)
                          for x in ((s[0] - r.velocity_m_s) / r.v_scale, (s[1] - r.pressure_Pa) / r.p_scale)])
    assert np.array_equal(residual_vector(sims, runs), old)
    assert all(r.outputs == ("velocity", "pressure_rod") and r.experiment.fluid_viscosity_m2_s is None
               for r in runs)
    report = channels_report(ds, runs)
    assert report["channels_used"] == ["position", "pressure_rod"]
    missing = report["channels_missing"]
    assert [m.split(" ")[0] for m in missing] == ["pressure_cap", "motor_speed", "current", "temperature"]
    assert any("rod pressure alone" in m for m in missing)
    assert "channels_note" not in report


@pytest.fixture(scope="module")
def plant():
    """A plant record with every channel the contract allows, its motor and pump
    characterised by the bundled dynamometer and pump-stand records."""
    from hafo_id.bench.lift_rig import Hardware
    from hafo_id.bench.lift_test import CHANNEL_SETS, LiftProtocol, record_lift_test
    from hafo_id.bench.writer import read_dataset_folder
    from hafo_id.identify.motor import identify_motor
    from hafo_id.identify.pump import identify_pump

    motor, _ = identify_motor([read_dataset_folder(RAW / "dyno-maxon-370426-bench")])
    pump, _ = identify_pump([read_dataset_folder(RAW / "pump-tfh040-bench")])
    motor, pump = json.loads(json.dumps(motor)), json.loads(json.dumps(pump))
    names = {"motor": "dyno-maxon-370426-bench", "pump": "pump-tfh040-bench"}
    rec = record_lift_test("lift-all", Hardware(), seed=5, characterization=names, protocol=LiftProtocol(
        channels=CHANNEL_SETS["all"], speeds_rpm=(800, 1400), loads_lbf=(55, 80)))
    return rec, pump, motor, names


def test_plant_record_with_every_channel(plant, tmp_path):
    """The fit on a plant record runs with current and cap pressure; once fitted, the
    current's residual scatters at the sensor's noise about an offset of a few per
    per cent (the baseline is not the plant: its seals, gas and stick-slip are missing;
    the pump stage's Coulomb drag is 2.7 mN m low), where the thesis's lossless drive
    without the characterised drag and quiescent current is off by 25-40 %."""
    from hafo_id.io.ingest import build_dataset
    from hafo_id.io.validate import check_dataset

    rec, pump, motor, names = plant
    rec.write(tmp_path)
    ds = build_dataset(check_dataset(tmp_path / "lift-all", {**{v: k for k, v in (
        ("dynamometer", names["motor"]), ("pump_stand", names["pump"]))}, "lift-all": "lift_test"}))
    params = lift_parameters(ds.metadata_si, pump, motor)
    output = CurrentOutput.from_stages(pump, motor)
    assert params.pump_torque_coulomb_Nm > 0 and output.quiescent_current_A > 0
    runs = prepare_runs([ds], 0.25, current_output=output)
    report = channels_report(ds, runs)
    assert report["channels_used"] == ["position", "pressure_rod", "temperature", "pressure_cap", "current"]
    assert "motor_speed recorded but not used" in report["channels_note"]
    for r in runs:
        assert r.outputs == ("velocity", "pressure_rod", "current", "pressure_cap")
        assert 20.0 < r.temperature_degC < 40.0 and r.experiment.fluid_viscosity_m2_s > 40e-6
    res = fit(baseline_spec(params, None), runs, max_nfev=40, n_jobs=1)
    assert res.n_data == sum(4 * r.t_s.size for r in runs)
    sims = simulate_runs(res.spec, [res.spec.u0()], runs, n_jobs=1)[0]
    spec_params, effects = res.spec.realise(res.spec.u0())
    from hafo_id.circuit.simulation import simulate_batch

    bare = CurrentOutput()
    # the thesis's lossless drive: eq. 2.16 with the stage's nominal eta_mech, no drag terms
    eta_nom = pump["parameters"]["eta_mech_nominal"]["value"]
    thesis_params = spec_params.replace(pump_torque_coulomb_Nm=0.0, pump_torque_viscous_Nm_s_rad=0.0,
                                        pump_pressure_friction_stribeck=0.0, motor_friction_viscous_Nm_s_rad=0.0,
                                        pump_total_efficiency=spec_params.pump_volumetric_efficiency * eta_nom)
    for sim, r in zip(sims, runs, strict=True):
        tail = r.t_s > r.t_s[-1] - 0.6
        e = (sim.extra["current_A"] - r.current_A)[tail]
        white = np.median(np.abs(np.diff(r.current_A)[tail[1:]])) * 1.4826 / math.sqrt(2.0)
        assert np.std(e) == pytest.approx(white, rel=0.5), r.name
        assert abs(np.mean(e)) < 0.05, r.name  # measured: 35-44 mA of 0.6-1.1 A
        res_b = simulate_batch([thesis_params], [r.experiment], [effects or None], n_jobs=1)[0]
        thesis = np.interp(r.t_s, res_b.time_s, bare.supply_current_A(res_b))
        off = abs(np.mean((thesis - r.current_A)[tail]))
        assert off > 0.2 * np.mean(r.current_A[tail]) and abs(np.mean(e)) < 0.25 * off, r.name
