"""Build the flat parameter vector and the initial state from named inputs.

``pack`` is the only place where named SI parameters, switched-on effects and the
experiment become the float64 vector the compiled model reads; derived quantities
(K_b, k_leak of eqs. 2.14-2.15, eta_mech, the pump's viscous drag at the run's oil,
the moving mass) are computed here.  The
vector's layout is that of the registered term effects
(:func:`hafo_id.circuit.layout.model_layout`); every value an effect holds when it is
off comes from its declaration (a term effect's block) or from the base layout
(:data:`hafo_id.circuit.layout.THESIS_VALUES`).
"""

from __future__ import annotations

import numpy as np

from hafo_id.circuit import layout as L
from hafo_id.circuit.experiment import LiftExperiment
from hafo_id.components.cylinder import end_stop_rest_position_m
from hafo_id.components.pump import hagen_poiseuille_coefficient, leakage_coefficient_m3_s_Pa
from hafo_id.effects.registry import EFFECTS, EffectsSpec, get_effect, resolve_effects, term_effects
from hafo_id.parameters import Parameters
from hafo_id.parameters.spec import check_value

_CAP_MODES = {"check_valve": L.CAP_CHECK_VALVE, "tank": L.CAP_TANK, "blocked": L.CAP_BLOCKED}

#: parameters copied unchanged (same name in the parameter set and the vector)
_DIRECT = [s for s in L.SLOTS if s in set(Parameters.__dataclass_fields__)]
#: packing inputs that are not slots, with their thesis values: the fraction of the
#: load's mass moving with the rod (effect load_inertia; the moving mass is derived)
_INPUTS = {"load_mass_fraction": 0.0}


#: registry contents (ids of the registered effects) -> (those effects, their layout);
#: the effects are held so that their ids stay theirs
_LAYOUTS: dict[tuple, tuple] = {}


def current_layout() -> L.ModelLayout:
    """The parameter-vector layout of the registered term effects (cheap: looked up by
    the registry's contents, built when they change)."""
    key = tuple(map(id, EFFECTS.values()))
    hit = _LAYOUTS.get(key)
    if hit is None:
        hit = _LAYOUTS[key] = (tuple(EFFECTS.values()), L.model_layout(term_effects()))
    return hit[1]


def base_slots(params: Parameters, layout: L.ModelLayout | None = None,
               viscosity_m2_s: float | None = None) -> dict[str, float]:
    """Slot values of the thesis model (every effect off): the base slots (and the
    packing inputs) and every registered term effect's block, off.  ``viscosity_m2_s``
    (validated like the parameter): the run's oil in place of ``params.fluid_viscosity_m2_s``
    (the pump's leakage coefficient, eqs 2.14-2.15, and the pipe)."""
    layout = layout or current_layout()
    s: dict[str, float] = {n: float(getattr(params, n)) for n in _DIRECT}
    nu = params.fluid_viscosity_m2_s
    if viscosity_m2_s is not None:
        check_value("fluid_viscosity_m2_s", viscosity_m2_s)
        nu = s["fluid_viscosity_m2_s"] = float(viscosity_m2_s)
    s["motor_back_emf_constant_V_s_rad"] = 1.0 / params.motor_speed_constant_rad_s_V
    k_hp = hagen_poiseuille_coefficient(
        params.pump_displacement_m3_rad, params.pump_nominal_speed_rad_s, params.pump_volumetric_efficiency,
        params.pump_nominal_viscosity_m2_s, params.fluid_density_kg_m3, params.pump_nominal_pressure_Pa)
    s["pump_leakage_coefficient_m3_s_Pa"] = leakage_coefficient_m3_s_Pa(k_hp, nu, params.fluid_density_kg_m3)
    s["pump_mechanical_efficiency"] = params.pump_total_efficiency / params.pump_volumetric_efficiency
    # the pump's viscous drag at the run's oil (Petroff: proportional to the viscosity)
    s["pump_torque_viscous_Nm_s_rad"] = params.pump_torque_viscous_Nm_s_rad * nu / params.pump_nominal_viscosity_m2_s
    # effects off: the thesis's values of the re-parameterised base slots, the blocks off
    s.update(L.THESIS_VALUES)
    s.update(_INPUTS)
    s.update(layout.off)
    return s


def pack(params: Parameters, experiment: LiftExperiment, effects: EffectsSpec = None) -> np.ndarray:
    """The float64 parameter vector for ``params`` + ``effects`` + ``experiment``."""
    if not isinstance(params, Parameters):
        raise TypeError(f"params must be a hafo_id.parameters.Parameters, got {type(params).__name__}")
    layout = current_layout()
    # the pump's k_leak (eqs 2.14-2.15) and the pipe with the run's oil (its temperature)
    s = base_slots(params, layout, experiment.fluid_viscosity_m2_s)
    # the experiment first: an effect may depend on the test point (entrained_air_by_load)
    s["cap_mode"] = float(_CAP_MODES[experiment.cap_relief])
    s["load_N"] = experiment.load_N
    s["speed_command_rad_s"] = experiment.speed_command_rad_s
    s["command_start_s"] = experiment.command_start_s
    s["command_ramp_rate_rad_s2"] = experiment.command_ramp_rate_rad_s2 or 0.0
    s["duration_s"] = experiment.duration_s
    for name, values in resolve_effects(effects).items():
        get_effect(name).switch_on(s, values)
    s["moving_mass_kg"] = params.piston_mass_kg + s.pop("load_mass_fraction") * experiment.load_N / params.gravity_m_s2
    index = layout.index
    if s.keys() != index.keys():
        missing = sorted(index.keys() - s.keys())
        extra = sorted(s.keys() - index.keys())
        raise RuntimeError(f"parameter vector layout mismatch: missing {missing}, unexpected {extra}")
    if experiment.speed_input is not None:  # the recorded speed drives the pump
        s["speed_input_on"] = 1.0
        s["speed_input_table_index"] = float(layout.n_params)
    vec = np.empty(layout.n_params)
    vec[[index[k] for k in s]] = list(s.values())
    if experiment.speed_input is not None:
        vec = np.concatenate([vec, experiment.speed_input])
    return vec


def initial_state(pvec: np.ndarray) -> np.ndarray:
    """At rest: no current, no speed, zero gauge pressures (tank pressure), the weight
    resting on the extended end stop."""
    y = np.zeros(L.N_STATES)
    y[L.X_PRESSURE_ROD] = pvec[L.P_TANK_PRESSURE_PA] * 0.0
    y[L.X_POSITION] = end_stop_rest_position_m(pvec[L.P_LOAD_N], pvec[L.P_END_STOP_STIFFNESS_N_M],
                                               pvec[L.P_END_STOP_SMOOTHING_M])
    return y


def check_vector(pvec: np.ndarray, layout: L.ModelLayout) -> None:
    """Raise unless ``pvec`` has ``layout``'s slots (and, with the recorded speed as the
    input, its table after them)."""
    n = layout.n_params
    ok = pvec.ndim == 1 and pvec.shape[0] >= n
    if ok and pvec[L.P_SPEED_INPUT_ON] != 0.0:
        ok = int(pvec[L.P_SPEED_INPUT_TABLE_INDEX]) == n and pvec.shape[0] == n + 3 + 2 * int(pvec[n + 2])
    elif ok:
        ok = pvec.shape[0] == n
    if not ok:
        raise ValueError(f"a parameter vector of {pvec.shape} does not have the layout's {n} slots "
                         "(packed before an effect was registered or unregistered?)")


def slot_values(pvec: np.ndarray, layout: L.ModelLayout | None = None) -> dict[str, float]:
    """Name -> value of a packed vector (for error messages and reports)."""
    layout = layout or current_layout()
    if pvec.ndim != 1 or pvec.shape[0] < layout.n_params:
        raise ValueError(f"a parameter vector of {pvec.shape} does not have the layout's {layout.n_params} slots "
                         "(packed before an effect was registered or unregistered?)")
    return {n: float(pvec[i]) for i, n in enumerate(layout.slots)}
