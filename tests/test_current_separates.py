"""The supply current separates cylinder friction from a cracking-pressure shift
(issue #14 item 1): the pump draws from the cap side, so friction F_f raises the
pump's pressure difference by F_f/A_R, a cap-side cracking shift by only
(1 - A_R/A_C) of the rod-pressure shift it causes.  Two lifts with the same rod
pressure, one by friction and one by a higher cracking pressure, draw different
currents, and the cap pressure shows the cracking shift."""

from __future__ import annotations

import numpy as np
import pytest

from hafo_id.circuit import LiftExperiment, simulate
from hafo_id.identify.transient import CurrentOutput
from hafo_id.parameters import load_parameters

OUTPUT = CurrentOutput(quiescent_current_A=0.06)
#: a characterised pump and motor: the lift model's shaft load (the pump stage's torque law)
DRAG = {"pump_torque_coulomb_Nm": 0.008, "pump_torque_viscous_Nm_s_rad": 5e-5, "pump_total_efficiency": 0.99 / 1.27,
        "pump_pressure_friction_stribeck": 0.63, "pump_friction_stribeck_speed_rad_s": 77.0,
        "motor_friction_viscous_Nm_s_rad": 5e-6}


def _steady(params, effects=None):
    exp = LiftExperiment.from_test_point(1400, 80, duration_s=2.5)
    res = simulate(params, exp, effects)
    tail = res.time_s > 2.0
    cur = OUTPUT.supply_current_A(res)
    return {k: float(np.mean(v[tail])) for k, v in (
        ("p_rod", res["pressure_rod_Pa"]), ("p_cap", res["pressure_cap_Pa"]),
        ("dp_pump", res["pump_pressure_difference_Pa"]), ("current", cur),
        ("v", res["velocity_m_s"]))}


def test_friction_and_cracking_shift_with_one_rod_pressure_draw_different_currents():
    p = load_parameters("prototype", DRAG)
    a_r, a_c = p.cylinder_area_rod_m2, p.cylinder_area_cap_m2
    base = _steady(p)
    friction_N = 60.0
    fric = _steady(p, {"seal_friction": {"F_coulomb_N": friction_N}})
    d_rod = fric["p_rod"] - base["p_rod"]
    assert d_rod == pytest.approx(friction_N / a_r, rel=0.05)  # eq. (2.9) at the steady lift
    # the cracking shift that gives the same rod pressure: A_R dp_R = A_C dp_C
    crack = _steady(p.replace(check_valve_cap_cracking_Pa=p.check_valve_cap_cracking_Pa + d_rod * a_r / a_c))
    assert crack["p_rod"] - base["p_rod"] == pytest.approx(d_rod, rel=0.05)
    # the pump's pressure difference: all of the shift with friction, (1 - A_R/A_C) of it with cracking
    assert fric["dp_pump"] - base["dp_pump"] == pytest.approx(d_rod, rel=0.05)
    assert crack["dp_pump"] - base["dp_pump"] == pytest.approx(d_rod * (1 - a_r / a_c), rel=0.15)
    # the current follows the pump torque: friction draws ~A_C/(A_C - A_R) = 7.5x the cracking's extra current
    di_f, di_c = fric["current"] - base["current"], crack["current"] - base["current"]
    assert di_f > 0.05 and 0 < di_c < di_f / 4
    assert di_f / di_c == pytest.approx(a_c / (a_c - a_r), rel=0.2)
    # and the cap pressure shows the cracking shift, not the friction
    assert crack["p_cap"] - base["p_cap"] == pytest.approx(d_rod * a_r / a_c, rel=0.1)
    assert abs(fric["p_cap"] - base["p_cap"]) < 0.05 * d_rod * a_r / a_c
