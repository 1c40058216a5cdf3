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
        # the seal family: preload, pressure-proportional part, viscous part (the data
        # separate them as far as they can; a flat one is flagged, not fatal)
        "seal_friction": (_fp("seal_friction", "F_coulomb_N", 2.0, 0.05, 400.0),
                          _fp("seal_friction", "pressure_coefficient_m2", 1e-9, 1e-11, 1e-5),
                          _fp("seal_friction", "viscous_N_s_m", 1.0, 1e-2, 5e3)),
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


#: nuisance parameters whose prior comes from the dataset's stated instrument accuracy
#: (``calibration.<channel>.accuracy_rel``, one standard deviation; documented defaults)
SENSOR_PRIORS = {"sensor.pressure_gain_error": "calibration.pressure.accuracy_rel",
                 "sensor.position_gain_error": "calibration.position.accuracy_rel"}


def nuisance_priors(metadata: dict, params) -> dict[str, tuple[float, float]]:
    """What the lab knows, as priors ``key -> (mean, sd)``: the transducers' gain errors
    from their calibration accuracies, the cap-side cracking pressure from the
    datasheet tolerance (``check_valve.cracking_tolerance_rel``).  The fit is then
    MAP (``identify.transient.fit``)."""
    from hafo_id.io.contract import lift_option

    out = {key: (0.0, lift_option(metadata, opt)) for key, opt in SENSOR_PRIORS.items()}
    crack = float(params.check_valve_cap_cracking_Pa)
    out["check_valve_cracking.cracking_pressure_Pa"] = (
        crack, lift_option(metadata, "check_valve.cracking_tolerance_rel") * crack)
    return out


#: threshold effects start from several points across their active range: from a start
#: where the threshold is never reached the data do not depend on it at all (a flat
#: start is a start problem, not "unidentifiable"); the best of the starts is kept
MULTI_STARTS = {"motor_torque_limit": {"current_limit_A": (1.5, 2.5, 3.5, 5.0)}}


def candidate_starts(effect: str) -> list[dict[str, float]]:
    """Starting values to try for ``effect`` (``{param: value}``; ``[{}]``: the default)."""
    grid = MULTI_STARTS.get(effect)
    if not grid:
        return [{}]
    name, values = next(iter(grid.items()))
    return [{f"{effect}.{name}": v} for v in values]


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
