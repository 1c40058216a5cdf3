"""The thesis's checks of the lift-test circuit (§3.2, Figs 3.8-3.10) and balances."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hafo_id.circuit import LiftExperiment
from hafo_id.circuit.simulation import simulate, simulate_scipy
from hafo_id.parameters import load_parameters

P = load_parameters()
AR, AC = P.cylinder_area_rod_m2, P.cylinder_area_cap_m2
LOAD = 467.0  # N, the heaviest experimental load (§3.2)
EXP = LiftExperiment.from_rpm(2000, LOAD)


@pytest.fixture(scope="module")
def lift():
    return simulate(P, EXP.replace(sample_rate_Hz=1000.0))


def test_fig_3_8_lifting_pressure_then_check_valve_plateau(lift):
    t, pr, pc, v = lift["time_s"], lift["pressure_rod_Pa"], lift["pressure_cap_Pa"], lift["velocity_m_s"]
    moving = np.argmax(v > 1e-3 * v[-1] + 5e-3)  # piston leaves the end stop
    # point A: the pressure that lifts the load, F / A_R (cap side at tank pressure then)
    assert pr[moving] == pytest.approx(LOAD / AR, rel=0.03)
    assert abs(pc[moving]) < 0.02 * pr[moving]
    # point B: cap side at the cracking pressure, rod side from eq. (2.9) at steady state
    assert pc[-1] == pytest.approx(P.check_valve_cap_cracking_Pa, rel=0.01)
    b = (LOAD + pc[-1] * AC + P.cylinder_damping_N_s_m * v[-1]) / AR
    assert pr[-1] == pytest.approx(b, rel=1e-6)
    assert pr[-1] > 1.9 * 1e6 and pr[-1] > 1.5 * pr[moving]
    # and the plateau is steady
    assert np.ptp(pr[t > 3.0]) < 1e-4 * pr[-1]


def test_fig_3_9_tank_on_cap_side_gives_load_over_area():
    r = simulate(P, EXP.replace(cap_relief="tank"))
    v = r["velocity_m_s"][-1]
    assert abs(r["pressure_cap_Pa"][-1]) < 1e3
    assert r["pressure_rod_Pa"][-1] == pytest.approx((LOAD + P.cylinder_damping_N_s_m * v) / AR, rel=2e-3)
    assert r["pressure_rod_Pa"][-1] == pytest.approx(LOAD / AR, rel=0.01)


def test_fig_3_10_no_relief_pressure_keeps_rising(lift):
    r = simulate(P, EXP.replace(cap_relief="blocked"))
    t, pr, pc = r["time_s"], r["pressure_rod_Pa"], r["pressure_cap_Pa"]
    late = t > 1.0
    assert np.all(np.diff(pr[late]) > 0) and np.all(np.diff(pc[late]) > 0)
    assert pr[-1] > 3 * lift["pressure_rod_Pa"][-1]
    v = r["velocity_m_s"]
    assert v[-1] < v[np.argmax(late)] < lift["velocity_m_s"][-1]  # the trapped cap volume slows the piston


@pytest.mark.slow
def test_section_3_2_dynamic_equations_agree_with_component_model():
    """Integrate (2.10) for both chambers and (2.9) for the piston separately, driven by
    the simulated flows and pressures, and compare with the component model."""
    r = simulate(P, EXP.replace(sample_rate_Hz=20000.0, duration_s=0.8))
    t = r["time_s"]
    q_r = r["pump_flow_m3_s"] - r["flow_leak_m3_s"]               # net flow into the rod side
    q_c = r["flow_leak_m3_s"] - r["pump_flow_m3_s"] - r["flow_check_cap_m3_s"] + r["flow_check_rod_m3_s"]
    v, x = r["velocity_m_s"], r["position_m"]
    e = P.fluid_bulk_modulus_Pa

    def pressures(tt, p):
        vv, xx = np.interp(tt, t, v), np.interp(tt, t, x)
        return [e / (P.cylinder_dead_volume_rod_m3 + AR * xx) * (np.interp(tt, t, q_r) - AR * vv),
                e / (P.cylinder_dead_volume_cap_m3 + AC * (P.cylinder_stroke_m - xx))
                * (np.interp(tt, t, q_c) + AC * vv)]

    sol = solve_ivp(pressures, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1.0, max_step=1e-4)
    scale = r["pressure_rod_Pa"].max()
    assert np.max(np.abs(sol.y[0] - r["pressure_rod_Pa"])) < 2e-3 * scale
    assert np.max(np.abs(sol.y[1] - r["pressure_cap_Pa"])) < 2e-3 * scale

    pr, pc, fs = r["pressure_rod_Pa"], r["pressure_cap_Pa"], r["end_stop_force_N"]

    def piston(tt, s):
        f = np.interp(tt, t, pr) * AR - np.interp(tt, t, pc) * AC - LOAD - P.cylinder_damping_N_s_m * s[0]
        return [(f + np.interp(tt, t, fs)) / P.piston_mass_kg]

    moving = t > 0.6
    sol = solve_ivp(piston, (0.6, t[-1]), [v[moving][0]], t_eval=t[moving], rtol=1e-9, atol=1e-9, method="Radau")
    assert np.max(np.abs(sol.y[0] - v[moving])) < 1e-3 * v.max()


def _trapz(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@pytest.mark.parametrize("params", [P, P.replace(
    pump_torque_coulomb_Nm=0.008, pump_torque_viscous_Nm_s_rad=5e-5, pump_pressure_friction_stribeck=0.63,
    pump_friction_stribeck_speed_rad_s=77.0, motor_friction_viscous_Nm_s_rad=5e-6), P.replace(drive_current_mode=1.0)],
    ids=["eq2.16", "characterised-shaft-load", "cascaded-drive"])
def test_mass_and_energy_balance(params):
    r = simulate(params, EXP.replace(sample_rate_Hz=20000.0, duration_s=2.0), rtol=1e-8)
    t = r["time_s"]
    e = P.fluid_bulk_modulus_Pa
    # volume: flow in = piston displacement + compression, each chamber
    for q_in, vol, p, area_sign in (
            (r["pump_flow_m3_s"] - r["flow_leak_m3_s"], r["volume_rod_m3"], r["pressure_rod_Pa"], AR),
            (r["flow_leak_m3_s"] - r["pump_flow_m3_s"] - r["flow_check_cap_m3_s"] + r["flow_check_rod_m3_s"],
             r["volume_cap_m3"], r["pressure_cap_Pa"], -AC)):
        lhs = _trapz(q_in, t)
        displaced = area_sign * (r["position_m"][-1] - r["position_m"][0])
        compressed = float(np.sum(0.5 * (vol[1:] + vol[:-1]) / e * np.diff(p)))
        total = _trapz(np.abs(r["pump_flow_m3_s"]), t)
        assert abs(lhs - displaced - compressed) < 1e-6 * total
    # energy: electrical in = stored + dissipated + lifted
    stored = (0.5 * P.motor_inductance_H * r["motor_current_A"] ** 2
              + 0.5 * P.motor_inertia_kg_m2 * r["motor_speed_rad_s"] ** 2
              + 0.5 * P.piston_mass_kg * r["velocity_m_s"] ** 2)
    losses = sum(r[k] for k in ("power_motor_copper_W", "power_motor_conversion_W", "power_motor_friction_W",
                                "power_pump_loss_W", "power_pipe_loss_W", "power_leak_loss_W",
                                "power_check_valve_loss_W", "power_tank_W", "power_damping_W",
                                "power_friction_W", "power_end_stop_W", "power_compression_W"))
    e_in = _trapz(r["power_electrical_W"], t)
    e_out = stored[-1] - stored[0] + _trapz(losses, t) + LOAD * (r["position_m"][-1] - r["position_m"][0])
    assert e_out == pytest.approx(e_in, rel=1e-5)
    # instantaneous balance per component (algebraic identities of the model)
    assert np.allclose(r["power_pump_shaft_W"], r["power_pump_hydraulic_W"] + r["power_pump_loss_W"])
    inst = (r["power_motor_copper_W"] + r["power_motor_inductance_W"] + r["power_motor_conversion_W"]
            + r["power_motor_kinetic_W"] + r["power_motor_friction_W"] + r["power_pump_shaft_W"])
    assert np.allclose(inst, r["power_electrical_W"], rtol=1e-9, atol=1e-9 * np.abs(r["power_electrical_W"]).max())
    mech = (r["power_piston_kinetic_W"] + r["power_load_W"] + r["power_damping_W"] + r["power_friction_W"]
            + r["power_end_stop_W"])
    hyd = (r["power_cylinder_input_W"] - r["power_leak_loss_W"] - r["power_compression_W"]
           - r["power_check_valve_loss_W"] - r["power_tank_W"])
    assert np.allclose(hyd, mech, rtol=1e-8, atol=1e-8 * np.abs(mech).max())


def test_accuracy_against_tight_reference():
    exp = EXP.replace(sample_rate_Hz=500.0)
    fast = simulate(P, exp, rtol=1e-6)
    tight = simulate(P, exp, rtol=1e-11)
    for name in ("pressure_rod_Pa", "velocity_m_s"):
        err = np.max(np.abs(fast[name] - tight[name])) / np.max(np.abs(tight[name]))
        assert err < 1e-4, name


@pytest.mark.slow
def test_accuracy_against_independent_radau_reference():
    exp = EXP.replace(sample_rate_Hz=500.0)
    fast = simulate(P, exp, rtol=1e-6)
    ref = simulate_scipy(P, exp, method="Radau", rtol=1e-10)
    for name in ("pressure_rod_Pa", "velocity_m_s"):
        err = np.max(np.abs(fast[name] - ref[name])) / np.max(np.abs(ref[name]))
        assert err < 1e-4, name


def test_output_at_given_instants_is_the_solution_there_not_an_interpolation():
    # a record's jittered instants: the dense output at them equals a fine-grid solution
    # at them (to the integrator's tolerance), and differs from interpolating the record's
    # own 100 Hz grid where the pressure rises fast
    rng = np.random.default_rng(3)
    t_rec = np.arange(0.0, 1.5, 0.01) + rng.uniform(0.0, 0.0006, 150)
    exp = EXP.replace(duration_s=1.51, command_start_s=0.1)
    at = simulate(P, exp.replace(output_times_s=t_rec))
    assert np.array_equal(at.time_s, t_rec)
    fine = simulate(P, exp.replace(sample_rate_Hz=20_000.0))
    p_fine = np.interp(t_rec, fine.time_s, fine["pressure_rod_Pa"])
    coarse = simulate(P, exp.replace(sample_rate_Hz=100.0))
    p_coarse = np.interp(t_rec, coarse.time_s, coarse["pressure_rod_Pa"])
    err_at = np.max(np.abs(at["pressure_rod_Pa"] - p_fine))
    err_coarse = np.max(np.abs(p_coarse - p_fine))
    assert err_at < 50.0  # Pa (3 Pa here): the fine grid's own interpolation error and the tolerance
    assert err_coarse > 100 * err_at  # 25 kPa here


def test_output_instants_are_checked():
    with pytest.raises(ValueError, match="increase strictly"):
        EXP.replace(output_times_s=np.array([0.0, 0.2, 0.1]))
    with pytest.raises(ValueError, match="increase strictly"):
        EXP.replace(output_times_s=np.array([0.0, EXP.duration_s + 1.0]))


def test_batched_signal_pass_equals_the_pass_on_request():
    from hafo_id.circuit.simulation import simulate_batch

    exps = [EXP.replace(duration_s=1.0, sample_rate_Hz=500.0), EXP.replace(load_N=200.0, duration_s=0.8)]
    batched = simulate_batch([P, P], exps, n_jobs=2, signals=True)
    lazy = simulate_batch([P, P], exps, n_jobs=2)
    for a, b in zip(batched, lazy, strict=True):
        assert a._table is not None and b._table is None
        np.testing.assert_array_equal(a.frame.to_numpy(), b.frame.to_numpy())


def test_the_shaft_load_is_eq_2_16_or_the_characterised_law_in_closed_form():
    """The pump's torque in the circuit: ``D_p dp / eta_mech`` (eq. 2.16) with the
    thesis's set; with the pump stage's drag terms ``T_c tanh(w/w_0) + b_p (nu/nu_nom) w
    + D_p dp (1/eta_mech + f_s exp(-w/w_s))``, the viscous drag at the run's oil; the
    motor's drag ``T_f tanh(w/w_0) + b_m w``."""
    exp = LiftExperiment.from_test_point(800, 55, duration_s=1.0, fluid_viscosity_m2_s=60e-6)
    eta = P.pump_total_efficiency / P.pump_volumetric_efficiency
    r = simulate(P, exp)
    w, dp = r["motor_speed_rad_s"], r["pump_pressure_difference_Pa"]
    assert np.allclose(r["pump_torque_Nm"], P.pump_displacement_m3_rad * dp / eta, rtol=1e-12, atol=1e-15)
    q = P.replace(pump_torque_coulomb_Nm=0.008, pump_torque_viscous_Nm_s_rad=5e-5,
                  pump_pressure_friction_stribeck=0.63, pump_friction_stribeck_speed_rad_s=77.0,
                  motor_friction_viscous_Nm_s_rad=5e-6)
    r = simulate(q, exp.replace(sample_rate_Hz=20000.0))
    w, dp = r["motor_speed_rad_s"], r["pump_pressure_difference_Pa"]
    w0 = q.motor_friction_speed_scale_rad_s
    law = (0.008 * np.tanh(w / w0) + 5e-5 * 60e-6 / q.pump_nominal_viscosity_m2_s * w
           + q.pump_displacement_m3_rad * dp * (1.0 / eta + 0.63 * np.exp(-np.abs(w) / 77.0)))
    assert np.allclose(r["pump_torque_Nm"], law, rtol=1e-12, atol=1e-12)
    motor = q.motor_friction_torque_Nm * np.tanh(w / w0) + 5e-6 * w
    assert np.allclose(r["motor_friction_torque_Nm"], motor, rtol=1e-12, atol=1e-15)
    # the motor current carries the whole shaft load (eq. 2.12: K_t i = J dw/dt + T_f + T_p)
    tail = r.time_s > 0.6
    acc = np.gradient(w, r.time_s)
    i_shaft = (q.motor_inertia_kg_m2 * acc + law + motor)[tail] / q.motor_torque_constant_Nm_A
    assert np.allclose(r["motor_current_A"][tail], i_shaft, rtol=1e-3)


def test_the_cascaded_drive_holds_its_current_limit_and_settles_on_the_command():
    """The cascaded (current-mode) drive, ``drive_current_mode`` 1 (components/motor.py):
    its PI commands a clamped current the winding follows with L/R.

    Without a limit the integral action brings the speed to the command and the
    current to what the shaft needs (eq. 2.12 at dw/dt = 0: ``K_t i = T_f + T_p``).
    With the limit ``i_max`` (effect ``motor_torque_limit``) below that need at the
    check-valve plateau the current settles at ``i_max`` (within the clamp's corner)
    and the speed below the command, where ``K_t i_max = T_f(w) + T_p(w, dp)``."""
    cascade = P.replace(drive_current_mode=1.0)
    exp = LiftExperiment.from_rpm(1400, 300.0, duration_s=3.0)
    r = simulate(cascade, exp)
    tail = r.time_s > 2.5
    wc = exp.speed_command_rad_s
    assert np.max(np.abs(r["motor_speed_rad_s"][tail] - wc)) < 1e-3 * wc
    need = (r["motor_friction_torque_Nm"] + r["pump_torque_Nm"]) / P.motor_torque_constant_Nm_A
    assert np.allclose(r["motor_current_A"][tail], need[tail], rtol=1e-4)
    peak = float(np.max(r["motor_current_A"][tail]))
    i_max = 0.8 * peak
    lim = simulate(cascade, exp, effects={"motor_torque_limit": {"current_limit_A": i_max}})
    i, w = lim["motor_current_A"], lim["motor_speed_rad_s"]
    width = 0.05  # the effect's corner
    assert np.max(i) <= i_max + width
    assert np.all(np.abs(i[tail] - i_max) < width)
    assert np.all(w[tail] < 0.99 * wc)
    shaft = (lim["motor_friction_torque_Nm"] + lim["pump_torque_Nm"])[tail]
    assert np.allclose(P.motor_torque_constant_Nm_A * i[tail], shaft, rtol=1e-3)
    # the voltage-mode drive of the thesis with the same limit lets the current sit
    # above i_max by (u - V_needed) / K_lim: the two architectures differ at the limit
    volt = simulate(P, exp, effects={"motor_torque_limit": {"current_limit_A": i_max}})
    assert not np.allclose(volt["motor_speed_rad_s"][tail], w[tail], rtol=1e-2)
