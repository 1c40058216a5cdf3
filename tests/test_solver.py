"""The integrator, the Jacobian, the API and its refusals."""

import json

import numpy as np
import pytest

from hafo_id.circuit import LiftExperiment
from hafo_id.circuit import layout as L
from hafo_id.circuit.linalg import JACOBIAN_PATTERN, factor, solve
from hafo_id.circuit.packing import pack
from hafo_id.circuit.rhs import evaluate
from hafo_id.circuit.simulation import (
    STATE_SCALE,
    SimulationError,
    simulate,
    simulate_batch,
    simulate_scipy,
)
from hafo_id.effects import EFFECTS
from hafo_id.parameters import Parameters, load_parameters, save_parameters
from hafo_id.solvers import dense_factor, dense_solve

P = load_parameters()
EXP = LiftExperiment.from_test_point(1400, 80)
#: every effect on (entrained_air_by_load excludes entrained_air: both set the gas content)
ALL_ON = {name: {} for name in EFFECTS if name != "entrained_air_by_load"}
ALL_ON["seal_friction"] = {"pressure_coefficient_m2": 2e-6}  # the sealed-pressure term's derivatives too
STATES = [np.array([3.0, 150.0, 5.0, 1.5e6, 0.8e6, 0.05, 0.01]),
          np.array([-1.0, 20.0, -2.0, 2e4, -5e3, -2e-6, -1e-3]),       # on the end stop, suction below tank
          np.array([30.0, 10.0, 30.0, 9e5, 8.7e5, 0.2032 + 3e-7, 0.02]),  # saturated drive, top stop
          np.array([5.0, 200.0, 10.0, 3e6, 8.62e5 + 2e3, 0.1, 0.0])]      # valve corner, v = 0


#: a characterised shaft load: the pump stage's torque law (Coulomb and viscous drag,
#: pressure friction rising towards low speed) and the motor's viscous drag
P_DRAG = P.replace(pump_torque_coulomb_Nm=0.008, pump_torque_viscous_Nm_s_rad=5e-5,
                   pump_pressure_friction_stribeck=0.63, pump_friction_stribeck_speed_rad_s=77.0,
                   motor_friction_viscous_Nm_s_rad=5e-6)
#: the cascaded (current-mode) drive, with the characterised load
P_CASCADE = P_DRAG.replace(drive_current_mode=1.0)


@pytest.mark.parametrize("relief", ["check_valve", "tank", "blocked"])
@pytest.mark.parametrize("effects", [None, ALL_ON])
@pytest.mark.parametrize("params", [P, P_DRAG, P_CASCADE], ids=["eq2.16", "characterised", "cascaded-drive"])
def test_analytic_jacobian_matches_finite_differences(relief, effects, params):
    p = pack(params, EXP.replace(cap_relief=relief), effects)
    dy, d1, d2 = np.empty(7), np.empty(7), np.empty(7)
    jac = np.empty((7, 7))
    for y in STATES:
        evaluate(0.7, 0.7, y, p, dy, jac, None)
        num = np.empty((7, 7))
        for k in range(7):
            h = 1e-7 * STATE_SCALE[k]
            yp, ym = y.copy(), y.copy()
            yp[k] += h
            ym[k] -= h
            evaluate(0.7, 0.7, yp, p, d1, None, None)
            evaluate(0.7, 0.7, ym, p, d2, None, None)
            num[:, k] = (d1 - d2) / (2 * h)
        scale = np.abs(num).max(axis=1, keepdims=True) + 1e-30
        assert np.max(np.abs(jac - num) / scale) < 1e-5
        # the structured solver relies on the pattern: nothing outside it, neither in
        # the analytic Jacobian nor in the right-hand side's actual dependence
        outside = np.ones((7, 7), dtype=bool)
        for r, c in JACOBIAN_PATTERN:
            outside[r, c] = False
        assert np.all(jac[outside] == 0.0)
        assert np.all(num[outside] == 0.0)


@pytest.mark.parametrize("effects", [None, ALL_ON])
def test_structured_iteration_matrix_solve_equals_dense_lu(effects):
    """linalg.factor/solve on E = I/(h gamma) - J gives numpy's dense solution, for
    the circuit's Jacobians at the test states and step sizes from 1e-9 s to 10 s."""
    p = pack(P, EXP, effects)
    dy, jac = np.empty(7), np.empty((7, 7))
    rng = np.random.default_rng(3)
    for y in STATES:
        evaluate(0.7, 0.7, y, p, dy, jac, None)
        for h in (1e-9, 1e-6, 1e-4, 1e-2, 1.0, 10.0):
            e = np.eye(7) / (0.25 * h) - jac
            b = rng.normal(size=7) * STATE_SCALE
            ref = np.linalg.solve(e, b)
            fac, piv, work = e.copy(), np.empty(7, dtype=np.int64), np.empty((7, 7))
            assert factor(fac, piv, work)
            x = b.copy()
            solve(fac, piv, work, x)
            # the generic dense LU (the default of make_rodas4) agrees as well
            dfac, dx = e.copy(), b.copy()
            assert dense_factor(dfac, piv, work)
            dense_solve(dfac, piv, work, dx)
            assert np.allclose(dx, ref, rtol=1e-9, atol=0.0)
            # componentwise: the unscaled matrix's condition number (up to 1e19) says
            # nothing about the states' own scales; measured agreement is <= 2e-11
            assert np.allclose(x, ref, rtol=1e-9, atol=0.0), (h, x, ref)


def test_tolerance_convergence_and_stats():
    errs = []
    ref = simulate(P, EXP, rtol=1e-11)
    for rtol in (1e-4, 1e-6, 1e-8):
        r = simulate(P, EXP, rtol=rtol)
        errs.append(np.max(np.abs(r["pressure_rod_Pa"] - ref["pressure_rod_Pa"])) / ref["pressure_rod_Pa"].max())
        # six evaluations per step, less the Jacobian's evaluation a rejected step's retry
        # reuses (it starts from the same point)
        st = r.stats
        assert st["accepted"] > 0 and st["rejected"] > 0
        assert st["rhs_evaluations"] == 6 * st["steps"] - st["rejected"]
    assert errs[0] > errs[1] > errs[2] and errs[1] < 1e-5


def test_compiled_and_scipy_reference_agree():
    a = simulate(P, EXP, rtol=1e-8)
    b = simulate_scipy(P, EXP, method="BDF", rtol=1e-8)
    for name in ("pressure_rod_Pa", "velocity_m_s", "motor_speed_rad_s"):
        assert np.max(np.abs(a[name] - b[name])) < 1e-4 * np.max(np.abs(b[name]))


def test_ramp_command_and_output_columns():
    exp = EXP.replace(command_ramp_rate_rad_s2=600.0)
    r = simulate(P, exp)
    assert np.allclose(r["motor_speed_command_rad_s"], exp.speed_command_at(r["time_s"]))
    frame = r.frame
    for col in ("time_s", "motor_speed_command_rad_s", "motor_speed_rad_s", "motor_current_A", "motor_voltage_V",
                "pump_flow_m3_s", "pressure_rod_Pa", "pressure_cap_Pa", "position_m", "velocity_m_s",
                "flow_check_cap_m3_s", "flow_leak_m3_s", "power_electrical_W", "power_pump_loss_W"):
        assert col in frame.columns
    assert len(frame) == exp.sample_times_s().size
    assert list(frame.columns) == r.columns and r.frame is frame
    for col in ("pressure_rod_Pa", "pump_flow_m3_s", "time_s"):
        assert np.array_equal(frame[col].to_numpy(), r[col])
    # the step response lags the ramp's
    step = simulate(P, EXP)
    k = np.searchsorted(r["time_s"], 0.6)
    assert r["motor_speed_rad_s"][k] < step["motor_speed_rad_s"][k]


def test_batch_matches_single_runs_and_uses_threads():
    sets = [P.replace(cylinder_leak_area_m2=a) for a in (6e-8, 1e-7, 1.39e-7)]
    exps = [LiftExperiment.from_test_point(s, 105) for s in (800, 1400, 2000)]
    batch = simulate_batch(sets, exps, effects=None, n_jobs=2)
    for prm, exp, b in zip(sets, exps, batch, strict=True):
        single = simulate(prm, exp)
        assert np.array_equal(single.states, b.states)
    faster = simulate_batch(sets, exps[0])
    assert faster[0].experiment == exps[0]


def test_failure_raises_with_time_state_parameters():
    with pytest.raises(SimulationError) as info:
        simulate(P, EXP, max_steps=20)
    err = info.value
    assert 0.0 <= err.time_s < EXP.duration_s and err.state.shape == (7,) and np.all(np.isfinite(err.state))
    assert err.parameters["cylinder_area_rod_m2"] == P.cylinder_area_rod_m2
    assert "pressure_rod_Pa=" in str(err)
    res = simulate_batch([P, P], EXP, max_steps=20, raise_on_error=False)
    assert all(isinstance(r, SimulationError) for r in res)


def test_non_physical_parameters_are_refused(tmp_path):
    for name, value in (("cylinder_area_cap_m2", -1e-4), ("cylinder_dead_volume_rod_m3", 0.0),
                        ("fluid_bulk_modulus_Pa", 0.0), ("pump_volumetric_efficiency", 1.5),
                        ("cylinder_area_rod_m2", 1e-3)):
        with pytest.raises(ValueError, match=name.split("_")[0]):
            load_parameters(overrides={name: value})
    with pytest.raises(KeyError):
        load_parameters(overrides={"no_such_parameter": 1.0})
    with pytest.raises(ValueError, match="SI"):
        load_parameters(overrides={"pipe_length_m": {"value": 2.0, "unit": "ft"}})
    with pytest.raises(ValueError):
        LiftExperiment(speed_command_rad_s=100.0, load_N=-5.0)


def test_parameter_files_round_trip(tmp_path):
    q = P.replace(cylinder_leak_area_m2=1.39e-7)
    for suffix in (".yaml", ".json"):
        path = tmp_path / f"set{suffix}"
        save_parameters(q, path)
        assert load_parameters(path) == q
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"base": "prototype", "parameters": {"piston_mass_kg": 0.1}}))
    r = load_parameters(partial)
    assert isinstance(r, Parameters) and r.piston_mass_kg == 0.1 and r.pipe_length_m == P.pipe_length_m
    assert "Table 2.3" in P.sources["cylinder_area_cap_m2"]


def test_state_layout_is_consistent():
    assert len(L.SLOTS) == L.N_PARAMS == len(set(L.SLOTS))
    for k, name in enumerate(L.SLOTS):
        assert getattr(L, "P_" + name.upper()) == k
    for k, name in enumerate(L.AUX_NAMES):
        assert getattr(L, "A_" + name.upper()) == k
