"""Build the flat parameter vector and the initial state from named inputs.

``pack`` is the only place where named SI parameters, switched-on effects and the
experiment become the float64 vector the compiled model reads; derived quantities
(K_b, k_leak of eqs. 2.14-2.15, eta_mech, the moving mass) are computed here.
"""

from __future__ import annotations

import numpy as np

from hafo_id.circuit import layout as L
from hafo_id.circuit.experiment import LiftExperiment
from hafo_id.components.cylinder import end_stop_rest_position_m
from hafo_id.components.pump import hagen_poiseuille_coefficient, leakage_coefficient_m3_s_Pa
from hafo_id.effects.registry import EffectsSpec, get_effect, resolve_effects
from hafo_id.parameters import Parameters

_CAP_MODES = {"check_valve": L.CAP_CHECK_VALVE, "tank": L.CAP_TANK, "blocked": L.CAP_BLOCKED}

#: parameters copied unchanged (same name in the parameter set and the vector)
_DIRECT = [s for s in L.SLOTS if s in set(Parameters.__dataclass_fields__)]
#: slot name -> index in the vector, and the set of slot names (checked on every pack)
_INDEX = {n: getattr(L, "P_" + n.upper()) for n in L.SLOTS}
_SLOT_SET = frozenset(L.SLOTS)


def base_slots(params: Parameters) -> dict[str, float]:
    """Slot values of the thesis model (every effect off)."""
    s: dict[str, float] = {n: float(getattr(params, n)) for n in _DIRECT}
    s["motor_back_emf_constant_V_s_rad"] = 1.0 / params.motor_speed_constant_rad_s_V
    k_hp = hagen_poiseuille_coefficient(
        params.pump_displacement_m3_rad, params.pump_nominal_speed_rad_s, params.pump_volumetric_efficiency,
        params.pump_nominal_viscosity_m2_s, params.fluid_density_kg_m3, params.pump_nominal_pressure_Pa)
    s["pump_leakage_coefficient_m3_s_Pa"] = leakage_coefficient_m3_s_Pa(
        k_hp, params.fluid_viscosity_m2_s, params.fluid_density_kg_m3)
    s["pump_mechanical_efficiency"] = params.pump_total_efficiency / params.pump_volumetric_efficiency
    # effects off
    s.update(current_limit_on=0.0, current_limit_A=1e9, current_limit_gain_V_A=0.0,
             current_limit_smoothing_A=1.0, pump_speed_loss_fraction=0.0,
             laminar_leak_coefficient_m3_s_Pa=0.0, leak_pressure_dependence_on=0.0,
             leak_reference_pressure_Pa=1e9, gas_fraction=0.0, polytropic_index=1.4, seal_on=0.0,
             seal_coulomb_N=0.0, seal_stribeck_N=0.0, seal_stribeck_speed_m_s=1.0,
             seal_viscous_N_s_m=0.0, seal_pressure_coefficient_m2=0.0, seal_smoothing_speed_m_s=1.0,
             seal_pressure_smoothing_Pa=1000.0, load_mass_fraction=0.0,
             seal_film_leak_coefficient_m3_s_Pa_per_m_s=0.0)
    return s


def pack(params: Parameters, experiment: LiftExperiment, effects: EffectsSpec = None) -> np.ndarray:
    """The float64 parameter vector for ``params`` + ``effects`` + ``experiment``."""
    if not isinstance(params, Parameters):
        raise TypeError(f"params must be a hafo_id.parameters.Parameters, got {type(params).__name__}")
    if experiment.fluid_viscosity_m2_s is not None:  # the run's oil (its temperature)
        params = params.replace(fluid_viscosity_m2_s=experiment.fluid_viscosity_m2_s)
    s = base_slots(params)  # the pump's k_leak (eqs 2.14-2.15) and the pipe with the run's viscosity
    # the experiment first: an effect may depend on the test point (entrained_air_by_load)
    s["cap_mode"] = float(_CAP_MODES[experiment.cap_relief])
    s["load_N"] = experiment.load_N
    s["speed_command_rad_s"] = experiment.speed_command_rad_s
    s["command_start_s"] = experiment.command_start_s
    s["command_ramp_rate_rad_s2"] = experiment.command_ramp_rate_rad_s2 or 0.0
    s["duration_s"] = experiment.duration_s
    for name, values in resolve_effects(effects).items():
        get_effect(name).apply(s, values)
    s["moving_mass_kg"] = params.piston_mass_kg + s.pop("load_mass_fraction") * experiment.load_N / params.gravity_m_s2
    if s.keys() != _SLOT_SET:
        missing = sorted(_SLOT_SET - s.keys())
        extra = sorted(s.keys() - _SLOT_SET)
        raise RuntimeError(f"parameter vector layout mismatch: missing {missing}, unexpected {extra}")
    vec = np.empty(L.N_PARAMS)
    vec[[_INDEX[k] for k in s]] = list(s.values())
    return vec


def initial_state(pvec: np.ndarray) -> np.ndarray:
    """At rest: no current, no speed, zero gauge pressures (tank pressure), the weight
    resting on the extended end stop."""
    y = np.zeros(L.N_STATES)
    y[L.X_PRESSURE_ROD] = pvec[L.P_TANK_PRESSURE_PA] * 0.0
    y[L.X_POSITION] = end_stop_rest_position_m(pvec[L.P_LOAD_N], pvec[L.P_END_STOP_STIFFNESS_N_M],
                                               pvec[L.P_END_STOP_SMOOTHING_M])
    return y


def slot_values(pvec: np.ndarray) -> dict[str, float]:
    """Name -> value of a packed vector (for error messages and reports)."""
    return {n: float(pvec[i]) for i, n in enumerate(L.SLOTS)}
