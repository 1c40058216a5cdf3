"""The oil's viscosity from its recorded temperature (issue #14 item 1): the raw-data
contract's law nu(T) = nu_ref exp(-c (T - T_ref)), a run's viscosity in its
experiment, and the packed model (pump leakage, eqs 2.14-2.15; pipe) using it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hafo_id.circuit import LiftExperiment, simulate
from hafo_id.circuit import layout as L
from hafo_id.circuit.packing import pack
from hafo_id.components.fluid import viscosity_at_temperature_m2_s
from hafo_id.components.pump import hagen_poiseuille_coefficient
from hafo_id.parameters import load_parameters

NU40 = 40e-6


def test_law_at_its_anchors_and_limits():
    assert viscosity_at_temperature_m2_s(40.0, NU40, 40.0, 0.03) == NU40
    # one 1/c above the reference: a factor e lower; below it: e higher
    assert viscosity_at_temperature_m2_s(40.0 + 1 / 0.03, NU40, 40.0, 0.03) == pytest.approx(NU40 / math.e)
    assert viscosity_at_temperature_m2_s(40.0 - 1 / 0.05, NU40, 40.0, 0.05) == pytest.approx(NU40 * math.e)
    t = np.linspace(0.0, 90.0, 91)
    nu = viscosity_at_temperature_m2_s(t, NU40, 40.0, 0.03)
    assert np.all(np.diff(nu) < 0) and np.all(nu > 0)  # thinner when warmer, never zero
    assert np.allclose(np.log(nu[1:] / nu[:-1]), -0.03)  # constant slope of ln nu
    assert np.all(viscosity_at_temperature_m2_s(t, NU40, 40.0, 0.0) == NU40)  # c = 0: isothermal oil
    for bad in (float("nan"), -300.0):
        with pytest.raises(ValueError, match="temperature"):
            viscosity_at_temperature_m2_s(bad, NU40)
    with pytest.raises(ValueError, match="coefficient"):
        viscosity_at_temperature_m2_s(40.0, NU40, 40.0, -0.01)


def test_packing_uses_the_runs_viscosity():
    """k_leak = k_HP / (nu rho) (eqs 2.14-2.15) and the pipe's nu are the run's."""
    p = load_parameters("prototype")
    nu_hot = viscosity_at_temperature_m2_s(60.0, p.fluid_viscosity_m2_s)
    exp = LiftExperiment.from_test_point(1400, 80)
    v_ref, v_hot = pack(p, exp), pack(p, exp.replace(fluid_viscosity_m2_s=nu_hot))
    k_hp = hagen_poiseuille_coefficient(p.pump_displacement_m3_rad, p.pump_nominal_speed_rad_s,
                                        p.pump_volumetric_efficiency, p.pump_nominal_viscosity_m2_s,
                                        p.fluid_density_kg_m3, p.pump_nominal_pressure_Pa)
    assert v_hot[L.P_FLUID_VISCOSITY_M2_S] == nu_hot
    assert v_hot[L.P_PUMP_LEAKAGE_COEFFICIENT_M3_S_PA] == pytest.approx(k_hp / (nu_hot * p.fluid_density_kg_m3))
    assert v_hot[L.P_PUMP_LEAKAGE_COEFFICIENT_M3_S_PA] / v_ref[L.P_PUMP_LEAKAGE_COEFFICIENT_M3_S_PA] == (
        pytest.approx(p.fluid_viscosity_m2_s / nu_hot))
    assert np.array_equal(pack(p, exp.replace(fluid_viscosity_m2_s=None)), v_ref)
    with pytest.raises(ValueError, match="fluid_viscosity_m2_s"):
        exp.replace(fluid_viscosity_m2_s=0.0)


def test_a_warmer_run_leaks_more():
    """Same lift at 25 and 60 degC: the warm oil's pump leaks more (laminar, ~1/nu), so
    the pump delivers less and the piston rises slower; the pump's flow deficit at
    each instant is k_HP/(nu rho) times its pressure difference."""
    # a leakier pump than the prototype's 99 % so that the difference is well above the tolerances
    p = load_parameters("prototype", {"pump_volumetric_efficiency": 0.90, "pump_total_efficiency": 0.60})
    exp = LiftExperiment.from_test_point(800, 105, duration_s=2.5)
    out = {}
    for temp in (25.0, 60.0):
        nu = viscosity_at_temperature_m2_s(temp, p.fluid_viscosity_m2_s)
        res = simulate(p, exp.replace(fluid_viscosity_m2_s=nu))
        steady = res.time_s > 2.0
        w, q, dp = (res[k][steady] for k in ("motor_speed_rad_s", "pump_flow_m3_s", "pump_pressure_difference_Pa"))
        k_leak = float(np.mean((p.pump_displacement_m3_rad * w - q) / dp))
        out[temp] = (nu, k_leak, float(np.mean(res["velocity_m_s"][steady])), float(np.mean(dp)))
    (nu_c, k_c, v_c, dp_c), (nu_h, k_h, v_h, dp_h) = out[25.0], out[60.0]
    assert nu_h < nu_c
    assert k_h / k_c == pytest.approx(nu_c / nu_h, rel=1e-6)
    # the piston is slower by the extra leak over the rod area (the pipe's lower drop in
    # the thinner oil changes the pump's pressure difference by a fraction of a per cent)
    dv = (k_h * dp_h - k_c * dp_c) / p.cylinder_area_rod_m2
    assert abs(v_h) < abs(v_c)
    assert abs(v_c) - abs(v_h) == pytest.approx(dv, rel=0.05)
