"""Design optimisation: constraint closed forms, Pareto properties, §4.5 comparison."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hafo_id.design import optimise as o
from hafo_id.design.gait_source import load_bundled_gait
from hafo_id.io.units import INCH_M, PSI_PA


@pytest.fixture(scope="module")
def demand():
    return o.demand_from_gait(load_bundled_gait())


def test_cylinder_pressures_closed_form():
    A_C, A_R, pc = 5.72e-4, 4.96e-4, 125 * PSI_PA
    p_r, p_c = o.cylinder_pressures(np.array([467.0]), np.array([0.02]), A_C, A_R, pc)
    assert p_c[0] == pytest.approx(pc)
    assert p_r[0] == pytest.approx((467.0 + pc * A_C) / A_R)
    # eq 2.25 = F / (p_R A_R) = F / (F + p_crack A_C); the thesis's ~50 % at 125 psi
    eta = 467.0 / (p_r[0] * A_R)
    assert eta == pytest.approx(o.cylinder_force_efficiency(467.0, A_C, pc))
    assert 0.45 < eta < 0.52
    # extending under a dorsiflexor load: rod side at tank, p_C = -F/A_C
    p_r, p_c = o.cylinder_pressures(np.array([-50.0]), np.array([-0.1]), A_C, A_R, pc)
    assert p_r[0] == 0.0 and p_c[0] == pytest.approx(50.0 / A_C)


def test_pump_model_matches_thesis_efficiencies():
    eta_v, eta_m, _ = o.pump_efficiencies(np.array([2000.0, 2000.0]),
                                          np.array([2000, 500]) * PSI_PA)
    assert eta_v[0] == pytest.approx(0.99, abs=1e-6)
    assert eta_m == pytest.approx([0.76, 0.62], abs=2e-3)
    # shaft model agrees with the closed-form efficiencies when pumping
    D = 0.4e-6
    dp = 1000 * PSI_PA
    w, T = o.pump_shaft(np.array([1e-5]), np.array([dp]), D)
    ev, em, et = o.pump_efficiencies(w / (2 * math.pi / 60), np.array([dp]))
    assert (dp * 1e-5) / (T * w) == pytest.approx(et[0], rel=1e-3)


def test_constraints_match_closed_forms(demand):
    d = o.Design(0.07, 0.5 * INCH_M, 0.4e-6, 6000.0, 1.0, 90 * PSI_PA)
    res = o.evaluate(d, demand).iloc[0]
    A_C = math.pi * (0.5 * INCH_M) ** 2 / 4
    A_R = A_C * (1 - o.ROD_TO_BORE**2)
    # peak rod pressure: at the peak plantarflexor moment while retracting
    tr = o.evaluate(d, demand, traces=True)
    k = int(np.argmax(tr["force_N"][0]))
    assert tr["pressure_rod_Pa"][0, k] == pytest.approx(
        (demand.torque_Nm[k] / 0.07 + 90 * PSI_PA * A_C) / A_R)
    assert res["g_pressure"] == pytest.approx(res["peak_pressure_Pa"] / (2000 * PSI_PA) - 1)
    assert res["g_torque"] == pytest.approx(res["peak_motor_torque_Nm"] / 1.0 - 1)
    assert res["g_voltage"] == pytest.approx(res["peak_voltage_V"] / 24.0 - 1)
    assert res["torque_constant_Nm_A"] == pytest.approx(24.0 / (6000 * math.pi / 30))
    # energy: the battery never delivers less than the ankle takes on average
    assert res["avg_battery_power_W"] > res["avg_ankle_power_W"]


def test_nondominated_sort():
    F = np.array([[1, 5], [2, 3], [3, 4], [4, 1], [2, 3], [5, 5]], float)
    assert o.nondominated(F).tolist() == [True, True, False, True, False, False]
    rng = np.random.default_rng(1)
    G = rng.random((200, 2))
    m = o.nondominated(G)
    for a in np.nonzero(m)[0]:
        assert not np.any(np.all(G <= G[a], axis=1) & np.any(G < G[a], axis=1))


@pytest.mark.slow
def test_pareto_points_feasible_and_nondominated(demand):
    sample, front = o.pareto_front(o.DesignSpace(), demand, n_samples=6000, n_levels=4, maxiter=80)
    assert len(front) >= 3
    assert front["feasible"].all()
    again = o.evaluate(front[list(o.VARIABLES)].to_numpy(), demand)
    assert (again["max_violation"] <= 1e-9).all()
    F = front[list(o.OBJECTIVES)].to_numpy()
    for a in range(len(F)):
        assert not np.any(np.all(F <= F[a], axis=1) & np.any(F < F[a], axis=1))
    feas = sample[sample["feasible"]]
    # no feasible sample point dominates the front
    for f in feas[list(o.OBJECTIVES)].to_numpy():
        assert not np.any(np.all(f <= F, axis=1) & np.any(f < F, axis=1))


@pytest.mark.slow
def test_thesis_constrained_optimum_near_section_4_5(demand):
    """§4.5: 5 cm arm, ½ in, 0.40 cc/rev, 6000 rpm, ~1.2 N m, ~2000 psi.

    Tolerances, measured, with this subject's 5.04 rad/s peak velocity (the thesis's
    own 0.2 m/s on 5 cm implies 4 rad/s): arm within +45 % of 5 cm (the speed limit
    caps r at about 7 cm, the pressure rating floors it at about 6.3 cm), motor
    torque within 25 % of 1.2 N m, peak pressure within 12 % of 2000 psi.
    """
    for objective in o.OBJECTIVES:
        opt = o.thesis_constrained_optimum(demand, objective=objective)
        assert opt["feasible"]
        cmp = o.compare_with_recommendation(opt)
        assert 0.0 < cmp["moment_arm_m"]["relative_difference"] < 0.45
        assert abs(cmp["peak_motor_torque_Nm"]["relative_difference"]) < 0.25
        assert abs(cmp["peak_pressure_psi"]["relative_difference"]) < 0.12
        assert opt["peak_motor_speed_rpm"] <= 6000.0 + 1e-6
    # the thesis's own 5 cm point breaks the 2000 psi rating on this gait
    rec = o.evaluate(o.THESIS_RECOMMENDATION, demand).iloc[0]
    assert rec["g_pressure"] > 0


@pytest.mark.slow
def test_optimiser_improves_on_prototype(demand):
    proto = o.evaluate(o.PROTOTYPE, demand).iloc[0]
    assert not proto["feasible"]  # too slow by an order of magnitude (§3.5)
    assert proto["g_speed"] > 5
    best = o.minimise(o.DesignSpace(), demand, maxiter=120)
    assert best["feasible"]
    assert best["avg_battery_power_W"] < 0.1 * proto["avg_battery_power_W"]


def test_sweep_point_and_table(demand):
    params = {"bore_in": 0.5, "displacement_cc_rev": 0.4, "motor_speed_rpm": 6000.0,
              "cracking_psi": 100.0}
    out = o.sweep_point(params, demand, np.linspace(0.04, 0.09, 11), np.geomspace(0.5, 2.0, 8))
    assert out["n_evaluated"] == 88
    assert out["n_feasible"] > 0
    lo, hi = out["feasible_moment_arm_m"]
    assert 0.055 < lo <= hi < 0.075
    table = o.sweep_table([out])
    assert (table["sweep_bore_in"] == 0.5).all() and table["feasible"].all()
