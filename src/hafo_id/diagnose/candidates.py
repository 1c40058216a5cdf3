"""Candidate effects the diagnosis may add, with their free parameters.

Each candidate is an effect of the registry (``hafo_id.effects``) with the
parameters the fit varies, their starting values and physical bounds (within
the registry's own bounds).  Starting values are small — the effect nearly off —
so that a candidate only moves away from the baseline if the data ask for it.
"""

from __future__ import annotations

from hafo_id.effects import get_effect
from hafo_id.identify.transient import FreeParameter


def _fp(effect: str, name: str, start: float, lower: float, upper: float, log: bool = True):
    p = {q.name: q for q in get_effect(effect).parameters}[name]
    lower, upper = max(lower, p.lower), min(upper, p.upper)
    return FreeParameter(name, start, lower, upper, p.unit, effect=effect, log=log)


def candidate_parameters() -> dict[str, tuple[FreeParameter, ...]]:
    """effect name -> the free parameters of that candidate."""
    return {
        "seal_friction": (_fp("seal_friction", "F_coulomb_N", 2.0, 0.05, 400.0),),
        "entrained_air": (_fp("entrained_air", "alpha", 1e-3, 1e-6, 0.1),),
        "entrained_air_by_load": (_fp("entrained_air_by_load", "alpha_ref", 1e-3, 1e-6, 0.1),
                                  _fp("entrained_air_by_load", "load_slope", 0.0, -5.0, 5.0, log=False)),
        "laminar_leakage": (_fp("laminar_leakage", "coefficient_m3_s_Pa", 1e-14, 1e-17, 1e-10),),
        "speed_dependent_seal_leakage": (
            _fp("speed_dependent_seal_leakage", "coefficient_m3_s_Pa_per_m_s", 1e-12, 1e-14, 5e-9),),
        "speed_proportional_flow_loss": (
            _fp("speed_proportional_flow_loss", "loss_fraction", 5e-3, 1e-5, 0.5),),
        "check_valve_cracking": (
            _fp("check_valve_cracking", "cracking_pressure_Pa", 8.6e5, 5e4, 3.0e6),),
        "motor_torque_limit": (_fp("motor_torque_limit", "current_limit_A", 15.0, 0.5, 45.0),),
        "pressure_dependent_leakage": (
            _fp("pressure_dependent_leakage", "reference_pressure_Pa", 5e7, 1e4, 1e9),),
    }


def fixed_parameters(effect: str, runs) -> dict[str, float]:
    """Effect parameters that are not fitted but set from the runs: the reference load
    of ``entrained_air_by_load`` is the mean load of the training runs (its
    ``alpha_ref`` is then the gas content of a typical run, and nearly uncorrelated
    with the slope)."""
    if effect == "entrained_air_by_load":
        return {"reference_load_N": sum(r.load_N for r in runs) / len(runs)}
    return {}


def excluded_by(selected: list[str]) -> set[str]:
    """Candidates that model the same physics as an effect already in the model (the
    registry's ``excludes``, both ways): adding one would count it twice."""
    out: set[str] = set()
    for name in selected:
        out |= set(get_effect(name).excludes)
    for name in candidate_parameters():
        if set(get_effect(name).excludes) & set(selected):
            out.add(name)
    return out
