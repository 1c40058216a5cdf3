"""Effects: registry contents and the physical direction of each effect."""

import numpy as np
import pytest

from hafo_id.circuit import LiftExperiment
from hafo_id.circuit import layout as L
from hafo_id.circuit.packing import base_slots, pack
from hafo_id.circuit.simulation import simulate
from hafo_id.effects import EFFECTS, get_effect, list_effects, resolve_effects
from hafo_id.parameters import load_parameters

P = load_parameters()
EXP = LiftExperiment.from_rpm(2000, 467.0)
AR = P.cylinder_area_rod_m2
REQUIRED = {"seal_friction", "entrained_air", "laminar_leakage", "speed_proportional_flow_loss",
            "check_valve_cracking", "motor_torque_limit", "pressure_dependent_leakage"}


@pytest.fixture(scope="module")
def base():
    return simulate(P, EXP)


def steady(r, name):
    return float(np.mean(r[name][r["time_s"] > 4.0]))


def test_registry_documents_every_effect():
    assert REQUIRED <= set(list_effects())
    for name, eff in EFFECTS.items():
        assert eff.name == name and len(eff.physics) > 100 and eff.summary
        for prm in eff.parameters:
            assert prm.lower <= prm.value <= prm.upper and prm.unit and prm.description
    with pytest.raises(KeyError):
        get_effect("no_such_effect")
    with pytest.raises(ValueError):
        resolve_effects({"seal_friction": {"F_coulomb_N": -1.0}})
    with pytest.raises(KeyError):
        resolve_effects({"seal_friction": {"F_coulombs": 1.0}})


def test_all_off_is_the_thesis_model():
    off = pack(P, EXP, None)
    assert np.array_equal(off, pack(P, EXP, {name: False for name in EFFECTS}))
    s = base_slots(P)
    assert s["gas_fraction"] == 0 and s["seal_on"] == 0 and s["laminar_leak_coefficient_m3_s_Pa"] == 0
    assert s["pump_speed_loss_fraction"] == 0 and s["current_limit_on"] == 0
    assert off[L.P_MOVING_MASS_KG] == P.piston_mass_kg
    assert off[L.P_CHECK_VALVE_CAP_CRACKING_PA] == P.check_valve_cap_cracking_Pa


def test_seal_friction_raises_the_plateau_by_coulomb_over_area(base):
    r = simulate(P, EXP, {"seal_friction": {"F_coulomb_N": 30.0}})
    dp = steady(r, "pressure_rod_Pa") - steady(base, "pressure_rod_Pa")
    assert dp == pytest.approx(30.0 / AR, rel=0.02)
    # the friction force holds the Coulomb level and the viscous part, which by default
    # is the damping D it replaces
    v = steady(r, "velocity_m_s")
    assert steady(r, "friction_force_N") == pytest.approx(30.0 + P.cylinder_damping_N_s_m * v, rel=1e-3)


def test_seal_friction_viscous_part_replaces_the_damping_of_eq_2_9(base):
    """While seal_friction is on, its viscous part b is the piston's whole viscous drag:
    b = D reproduces the thesis's model, b = 0 removes D v from the force balance."""
    same = simulate(P, EXP, {"seal_friction": {"F_coulomb_N": 0.0, "viscous_N_s_m": P.cylinder_damping_N_s_m}})
    assert steady(same, "pressure_rod_Pa") == pytest.approx(steady(base, "pressure_rod_Pa"), rel=1e-6)
    none = simulate(P, EXP, {"seal_friction": {"F_coulomb_N": 0.0, "viscous_N_s_m": 0.0}})
    drop = steady(base, "pressure_rod_Pa") - steady(none, "pressure_rod_Pa")
    assert drop == pytest.approx(P.cylinder_damping_N_s_m * steady(base, "velocity_m_s") / AR, rel=0.02)


def test_entrained_air_slows_the_pressure_rise(base):
    r = simulate(P, EXP, {"entrained_air": {"alpha": 0.02}})
    target = 0.5 * steady(base, "pressure_rod_Pa")
    t_base = base["time_s"][np.argmax(base["pressure_rod_Pa"] > target)]
    t_air = r["time_s"][np.argmax(r["pressure_rod_Pa"] > target)]
    assert t_air > t_base + 0.02
    assert steady(r, "pressure_rod_Pa") == pytest.approx(steady(base, "pressure_rod_Pa"), rel=1e-3)
    assert steady(r, "bulk_modulus_rod_Pa") < P.fluid_bulk_modulus_Pa


def test_entrained_air_by_load_trends_with_the_run_load():
    """alpha(F) = alpha_ref exp(kappa (F/F_ref - 1)); kappa = 0 is entrained_air; both on is refused."""
    v = {"alpha_ref": 0.002, "load_slope": -1.5, "reference_load_N": 356.0}
    for load in (244.6, 356.0, 467.1):
        exp = EXP.replace(load_N=load)
        got = pack(P, exp, {"entrained_air_by_load": v})[L.P_GAS_FRACTION]
        assert got == pytest.approx(0.002 * np.exp(-1.5 * (load / 356.0 - 1)), rel=1e-12)
    flat = pack(P, EXP, {"entrained_air_by_load": {**v, "load_slope": 0.0}})
    assert np.array_equal(flat, pack(P, EXP, {"entrained_air": {"alpha": 0.002}}))
    with pytest.raises(ValueError, match="same physics"):
        resolve_effects({"entrained_air": {}, "entrained_air_by_load": {}})
    # the §4.3 signature: with more air in the light-load run it rises later than the
    # heavy one, which with one gas content rises later
    def t95(effects, load):
        r = simulate(P, LiftExperiment.from_rpm(1400, load, duration_s=2.8), effects)
        t, p = r["time_s"], r["pressure_rod_Pa"]
        return t[np.argmax(p >= 0.95 * np.mean(p[t > 2.3]))]
    const = {"entrained_air": {"alpha": 0.002}}
    trend = {"entrained_air_by_load": {"alpha_ref": 0.002, "load_slope": -2.0}}
    assert t95(const, 244.6) < t95(const, 467.1)
    assert t95(trend, 244.6) > t95(trend, 467.1)


def test_laminar_leakage_adds_leak_and_slows_the_piston(base):
    k = 2e-12
    r = simulate(P, EXP, {"laminar_leakage": {"coefficient_m3_s_Pa": k}})
    assert steady(r, "velocity_m_s") < steady(base, "velocity_m_s")
    dp = steady(r, "pressure_rod_Pa") - steady(r, "pressure_cap_Pa")
    orifice = P.cylinder_leak_discharge_coefficient * P.cylinder_leak_area_m2 * np.sqrt(2 * dp / P.fluid_density_kg_m3)
    assert steady(r, "flow_leak_m3_s") == pytest.approx(orifice + k * dp, rel=1e-4)


def test_speed_proportional_flow_loss_reduces_flow_by_beta(base):
    r = simulate(P, EXP, {"speed_proportional_flow_loss": {"loss_fraction": 0.1}})
    ideal = P.pump_displacement_m3_rad * steady(r, "motor_speed_rad_s")
    assert steady(r, "pump_flow_m3_s") == pytest.approx(0.9 * ideal, rel=2e-3)
    assert steady(r, "velocity_m_s") < steady(base, "velocity_m_s")


def test_check_valve_cracking_sets_the_cap_pressure():
    r = simulate(P, EXP, {"check_valve_cracking": {"cracking_pressure_Pa": 50 * 6894.757}})
    overshoot = steady(r, "pressure_cap_Pa") - 50 * 6894.757  # opening needed to pass (A_C - A_R) v
    assert 0 < overshoot < 0.05 * P.check_valve_cap_range_Pa


def test_motor_torque_limit_caps_the_current(base):
    exp = EXP.replace(sample_rate_Hz=10000.0, duration_s=3.0)
    free = simulate(P, exp)
    assert free["motor_current_A"].max() > 20.0  # the thesis's unlimited drive at the speed step
    r = simulate(P, exp, {"motor_torque_limit": {"current_limit_A": 8.0}})
    assert 7.8 < r["motor_current_A"].max() < 8.0 + 0.6
    assert r["motor_speed_rad_s"][-1] == pytest.approx(EXP.speed_command_rad_s, rel=1e-3)


def test_pressure_dependent_leakage_reduces_leak_at_pressure(base):
    r = simulate(P, EXP, {"pressure_dependent_leakage": {"reference_pressure_Pa": 2e6}})
    assert steady(r, "flow_leak_m3_s") < steady(base, "flow_leak_m3_s") * (1 / (1 + 1.9e6 / 2e6)) * 1.1
    assert steady(r, "velocity_m_s") > steady(base, "velocity_m_s")


def test_load_inertia_adds_the_weight_mass():
    v = pack(P, EXP, ["load_inertia"])
    assert v[L.P_MOVING_MASS_KG] == pytest.approx(P.piston_mass_kg + 467.0 / 9.80665)
    r = simulate(P, EXP, ["load_inertia"])
    assert np.isfinite(r["pressure_rod_Pa"]).all()


def test_every_effect_at_its_declared_off_values_is_the_thesis_model():
    """The declarations' ``off`` values: an effect switched on with every parameter that
    has one at it (the others at their defaults) simulates the thesis model exactly."""
    exp = EXP.replace(duration_s=1.5)
    base = simulate(P, exp)
    checked = []
    for name, eff in EFFECTS.items():
        off = {p.name: p.off for p in eff.parameters if p.off is not None}
        if not off:
            continue
        # a parameter that takes over a base parameter's role is "off" at the base's value:
        # the same model, its term computed in another order (equal within the solver's tolerance)
        off |= {prm: getattr(P, key) for prm, key in eff.takes_over}
        r = simulate(P, exp, {name: off})
        if eff.takes_over:
            np.testing.assert_allclose(r.states, base.states, rtol=1e-5, atol=1e-9, err_msg=name)
        else:
            assert np.array_equal(r.states, base.states), name
        checked.append(name)
    assert {"seal_friction", "entrained_air", "laminar_leakage", "speed_proportional_flow_loss"} <= set(checked)


def test_a_declaration_that_cannot_work_is_refused():
    from hafo_id.effects import Effect, Hint, Parameter, registered

    prm = Parameter("k", "1", "a coefficient", value=0.5, lower=0.0, upper=1.0, off=0.0)
    kernel = get_effect("laminar_leakage").kernel
    with pytest.raises(ValueError, match="hook and a kernel"):
        Effect("x", "s", "p", (prm,), hook="piston_force")
    with pytest.raises(ValueError, match="unknown hook"):
        Effect("x", "s", "p", (prm,), hook="no_such_hook", kernel=kernel)
    with pytest.raises(ValueError, match="neither"):
        Effect("x", "s", "p", (prm,))
    bad_fit = Parameter("k", "1", "a coefficient", value=0.5, lower=0.0, upper=1.0, hint=Hint(2.0, 0.1, 5.0))
    with pytest.raises(ValueError, match="fit start"):
        Effect("x", "s", "p", (bad_fit,), hook="rod_cap_leak_flow", kernel=kernel)
    log_at_zero = Parameter("k", "1", "a coefficient", value=0.5, lower=0.0, upper=1.0,
                            hint=Hint(0.1, 0.0, 1.0))
    with pytest.raises(ValueError, match="log scale"):
        Effect("x", "s", "p", (log_at_zero,), hook="rod_cap_leak_flow", kernel=kernel)
    eff = Effect("throwaway_leak", "s", "p", (prm,), hook="rod_cap_leak_flow", kernel=kernel)
    with registered(eff):
        assert "throwaway_leak" in list_effects()
        with pytest.raises(ValueError, match="registered twice"):
            with registered(eff):
                pass
        assert "throwaway_leak" in list_effects()
    assert "throwaway_leak" not in list_effects()


def test_a_reparameterising_effect_writes_only_the_slots_it_declares():
    """``apply`` changes the declared base slots and nothing else; a term effect's
    switch-on writes its own block only."""
    base = base_slots(P)
    base.update(load_N=EXP.load_N)
    for name, eff in EFFECTS.items():
        s = dict(base)
        eff.switch_on(s, eff.resolve({}))
        changed = {k for k in s if s[k] != base.get(k)}
        assert s.keys() == base.keys(), name
        if eff.is_term:  # its own block, and the base slots its apply declares
            assert changed <= {slot for slot, _ in eff.block()} | set(eff.sets), name
        else:
            assert changed <= set(eff.sets) and set(eff.sets) <= set(L.SLOTS) | {"load_mass_fraction"}, name
