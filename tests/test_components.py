"""Component equations against their closed forms (thesis §2.2)."""

import math

import numpy as np
import pytest

from hafo_id.components import cylinder, fluid, motor, pipe, pump, smoothing, valves
from hafo_id.parameters import load_parameters

P = load_parameters()
RHO = P.fluid_density_kg_m3
NU = P.fluid_viscosity_m2_s


def fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


def test_orifice_is_the_square_root_law_away_from_zero():
    for dp in (1e5, 1e6, 3e6):
        q, dq, _ = valves.orifice_flow_m3_s(dp, 1e-7, 0.7, RHO, 1000.0)
        exact = 0.7 * 1e-7 * math.sqrt(2 * dp / RHO)
        bound = 0.25 * (1000.0 / dp) ** 2  # documented deviation of the regularisation
        assert abs(q / exact - 1) <= 1.01 * bound
        assert dq == pytest.approx(exact / (2 * dp), rel=4 * bound)
    q_neg, _, _ = valves.orifice_flow_m3_s(-1e6, 1e-7, 0.7, RHO, 1000.0)
    assert q_neg == pytest.approx(-valves.orifice_flow_m3_s(1e6, 1e-7, 0.7, RHO, 1000.0)[0])


def test_orifice_slope_is_finite_and_matches_fd_at_zero():
    _, dq, _ = valves.orifice_flow_m3_s(0.0, 1e-7, 0.7, RHO, 1000.0)
    assert np.isfinite(dq) and dq > 0
    num = fd(lambda x: valves.orifice_flow_m3_s(x, 1e-7, 0.7, RHO, 1000.0)[0], 0.0, 1.0)
    assert dq == pytest.approx(num, rel=1e-6)


def test_check_valve_closed_below_cracking_open_above():
    args = (P.check_valve_cap_cracking_Pa, P.check_valve_cap_range_Pa, P.check_valve_cap_area_max_m2, 1e-12, 0.7, RHO,
            1000.0, 0.05)
    q_closed, _ = valves.check_valve_flow_m3_s(0.9 * P.check_valve_cap_cracking_Pa, *args)
    leak_only = valves.orifice_flow_m3_s(0.9 * P.check_valve_cap_cracking_Pa, 1e-12, 0.7, RHO, 1000.0)[0]
    assert q_closed == pytest.approx(leak_only)
    q_open, _ = valves.check_valve_flow_m3_s(P.check_valve_cap_cracking_Pa + 2 * P.check_valve_cap_range_Pa, *args)
    full = valves.orifice_flow_m3_s(P.check_valve_cap_cracking_Pa + 2 * P.check_valve_cap_range_Pa,
                                    P.check_valve_cap_area_max_m2, 0.7, RHO, 1000.0)[0]
    assert q_open == pytest.approx(full, rel=1e-12)
    grid = np.linspace(0.5, 2.0, 301) * P.check_valve_cap_cracking_Pa
    flows = [valves.check_valve_flow_m3_s(x, *args)[0] for x in grid]
    assert np.all(np.diff(flows) >= 0)
    for x in (P.check_valve_cap_cracking_Pa + 3e3, P.check_valve_cap_cracking_Pa + 1e5):
        assert valves.check_valve_flow_m3_s(x, *args)[1] == pytest.approx(
            fd(lambda y: valves.check_valve_flow_m3_s(y, *args)[0], x, 10.0), rel=1e-4)


def test_pipe_laminar_is_hagen_poiseuille():
    q = 1.33e-5
    dp, ddp = pipe.pipe_pressure_drop_Pa(q, 2.4e-3, 2.0, RHO, NU, 2000.0, 4000.0)
    hp = 128 * NU * RHO * 2.0 * q / (math.pi * 2.4e-3**4)
    assert dp == pytest.approx(hp, rel=1e-12)
    assert ddp == pytest.approx(hp / q, rel=1e-12)
    assert pipe.reynolds_number(q, 2.4e-3, NU) < 2000


def test_pipe_turbulent_is_blasius_and_blend_is_c1():
    d, ln, nu = 2.4e-3, 2.0, 1e-6
    area = math.pi * d * d / 4
    q = 6000 * nu / d * area  # Re = 6000
    dp, _ = pipe.pipe_pressure_drop_Pa(q, d, ln, RHO, nu, 2000.0, 4000.0)
    w = q / area
    assert dp == pytest.approx(0.3164 * 6000**-0.25 * ln / d * RHO * w * w / 2, rel=1e-12)
    for re in (2500.0, 3000.0, 3900.0, 6000.0):
        qq = re * nu / d * area
        _, ddp = pipe.pipe_pressure_drop_Pa(qq, d, ln, RHO, nu, 2000.0, 4000.0)
        num = fd(lambda x: pipe.pipe_pressure_drop_Pa(x, d, ln, RHO, nu, 2000.0, 4000.0)[0], qq, qq * 1e-6)
        assert ddp == pytest.approx(num, rel=1e-5)
    assert pipe.friction_factor(1000.0, 2000.0, 4000.0) == pytest.approx(0.064)


def test_bulk_modulus_eq_2_22():
    assert fluid.effective_bulk_modulus(1e6, 1.8e9, 0.0, 1.4, 101325.0) == (1.8e9, 0.0)
    e0, _ = fluid.effective_bulk_modulus(0.0, 1.8e9, 0.01, 1.4, 101325.0)
    e1, de1 = fluid.effective_bulk_modulus(2e6, 1.8e9, 0.01, 1.4, 101325.0)
    assert e0 < e1 < 1.8e9
    assert e0 < 0.01 * 1.8e9  # 1 % air at atmospheric pressure: gas dominated
    assert de1 == pytest.approx(fd(lambda p: fluid.effective_bulk_modulus(p, 1.8e9, 0.01, 1.4, 101325.0)[0],
                                   2e6, 10.0), rel=1e-5)


def test_pump_leakage_reproduces_the_nominal_volumetric_efficiency():
    k_hp = pump.hagen_poiseuille_coefficient(P.pump_displacement_m3_rad, P.pump_nominal_speed_rad_s,
                                             P.pump_volumetric_efficiency, P.pump_nominal_viscosity_m2_s,
                                             RHO, P.pump_nominal_pressure_Pa)
    k = pump.leakage_coefficient_m3_s_Pa(k_hp, NU, RHO)
    q, dq_dw, dq_dp = pump.pump_flow_m3_s(P.pump_nominal_speed_rad_s, P.pump_nominal_pressure_Pa,
                                          P.pump_displacement_m3_rad, k, 0.0)
    assert q / (P.pump_displacement_m3_rad * P.pump_nominal_speed_rad_s) == pytest.approx(0.99, rel=1e-12)
    assert dq_dp == -k
    assert pump.pump_torque_Nm(1e6, 1e-7, 0.5) == pytest.approx(0.2)


def test_motor_steady_state_and_saturation():
    kb = 1 / P.motor_speed_constant_rad_s_V
    w, v = 200.0, 12.0
    i_ss = (v - kb * w) / P.motor_resistance_ohm
    assert (motor.current_rate_A_s(v, w, i_ss, P.motor_resistance_ohm, P.motor_inductance_H, kb)
            == pytest.approx(0, abs=1e-9))
    vv, dv, dvi = motor.drive_voltage_V(10.0, 1.0, 23.0, 0.1, 0.0, 3.8, 50.0, 0.05)
    assert (vv, dv, dvi) == (10.0, 1.0, 0.0)
    assert motor.drive_voltage_V(40.0, 1.0, 23.0, 0.1, 0.0, 3.8, 50.0, 0.05)[0] == 23.0
    assert motor.drive_voltage_V(-40.0, 1.0, 23.0, 0.1, 0.0, 3.8, 50.0, 0.05)[0] == -23.0
    limited = motor.drive_voltage_V(20.0, 4.8, 23.0, 0.1, 1.0, 3.8, 50.0, 0.05)[0]
    assert limited < 20.0 - 40.0


def test_smooth_helpers_are_c1():
    for f, x in ((lambda u: smoothing.soft_ramp(u, 1.0), 0.3),
                 (lambda u: smoothing.soft_saturation(u, -1, 1, 0.2), 0.95),
                 (lambda u: smoothing.smoothstep(u), 0.4), (lambda u: smoothing.signed_sqrt(u, 2.0), 0.7)):
        assert f(x)[1] == pytest.approx(fd(lambda u, f=f: f(u)[0], x, 1e-6), rel=1e-6)
    assert smoothing.soft_ramp(-1e-3, 1.0) == (0.0, 0.0)


def test_cylinder_force_volumes_and_end_stop():
    assert cylinder.hydraulic_force_N(2e6, 1e6, 4.96e-4, 5.72e-4) == pytest.approx(992 - 572)
    vr, vc = cylinder.chamber_volumes_m3(0.05, 4.96e-4, 5.72e-4, 1e-4, 1e-4, 0.2)
    assert vr == pytest.approx(1e-4 + 4.96e-4 * 0.05) and vc == pytest.approx(1e-4 + 5.72e-4 * 0.15)
    x0 = cylinder.end_stop_rest_position_m(467.0, 1e8, 1e-6)
    f, dfx, _ = cylinder.end_stop_force_N(x0, 0.0, 0.2, 1e8, 2e3, 1e-6)
    assert f == pytest.approx(467.0, rel=1e-12) and dfx < 0
    assert cylinder.end_stop_force_N(0.1, 0.01, 0.2, 1e8, 2e3, 1e-6) == (0.0, 0.0, 0.0)
    assert cylinder.end_stop_force_N(0.2 + 1e-5, 0.0, 0.2, 1e8, 2e3, 1e-6)[0] < 0
