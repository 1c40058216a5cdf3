"""Candidate effects the diagnosis may add, with their free parameters.

Each candidate is an effect of the registry (``hafo_id.effects``) with at least one
parameter that declares :class:`~hafo_id.effects.registry.Fit` hints; the free
parameters, their starting values and bounds (the fit's within the registry's own),
the extra starts and the priors are read from the effects' declarations, so an effect
registered anywhere (one file) is a candidate without an edit here.  Starting values
are small -- the effect nearly off -- so that a candidate only moves away from the
baseline if the data ask for it.
"""

from __future__ import annotations

from hafo_id.effects import EFFECTS, get_effect
from hafo_id.identify.transient import FreeParameter


def _free(effect: str, p) -> FreeParameter:
    f = p.fit
    return FreeParameter(p.name, f.start, max(f.lower, p.lower), min(f.upper, p.upper), p.unit, effect=effect,
                         log=f.log)


def candidate_parameters() -> dict[str, tuple[FreeParameter, ...]]:
    """effect name -> the free parameters of that candidate (registration order; the
    parameters in their declaration order)."""
    out = {}
    for name, eff in EFFECTS.items():
        free = tuple(_free(name, p) for p in eff.parameters if p.fit is not None)
        if free:
            out[name] = free
    return out


#: nuisance parameters whose prior comes from the dataset's stated instrument accuracy
#: (``calibration.<channel>.accuracy_rel``, one standard deviation; documented defaults)
SENSOR_PRIORS = {"sensor.pressure_gain_error": "calibration.pressure.accuracy_rel",
                 "sensor.position_gain_error": "calibration.position.accuracy_rel",
                 # the speed monitor's gain, when the recorded speed drives the model
                 "sensor.speed_gain_error": "calibration.motor_speed.accuracy_rel"}


def nuisance_priors(metadata: dict, params) -> dict[str, tuple[float, float]]:
    """What the lab knows, as priors ``key -> (mean, sd)``: the transducers' gain errors
    from their calibration accuracies, and every effect parameter that declares a prior
    (``Fit.prior``: the mean from the rig's parameter set, the relative standard
    deviation from a metadata option -- the cap-side cracking pressure from the datasheet
    tolerance ``check_valve.cracking_tolerance_rel``).  The fit is then MAP
    (``identify.transient.fit``)."""
    from hafo_id.io.contract import lift_option

    out = {key: (0.0, lift_option(metadata, opt)) for key, opt in SENSOR_PRIORS.items()}
    for name, eff in EFFECTS.items():
        for p in eff.parameters:
            if p.fit is not None and p.fit.prior is not None:
                mean_parameter, sd_rel_option = p.fit.prior
                mean = float(getattr(params, mean_parameter))
                out[f"{name}.{p.name}"] = (mean, lift_option(metadata, sd_rel_option) * mean)
    return out


def candidate_starts(effect: str) -> list[dict[str, float]]:
    """Starting values to try for ``effect`` (``{param: value}``; ``[{}]``: the default):
    the declared ``Fit.starts`` of its first parameter that has any (threshold effects
    start from several points across their active range: from a start where the
    threshold is never reached the data do not depend on it at all -- a flat start is a
    start problem, not "unidentifiable"; the best of the starts is kept)."""
    for p in get_effect(effect).parameters:
        if p.fit is not None and p.fit.starts:
            return [{f"{effect}.{p.name}": v} for v in p.fit.starts]
    return [{}]


def fixed_parameters(effect: str, runs) -> dict[str, float]:
    """Effect parameters that are not fitted but set from the runs (the effect's
    ``set_from_runs``; e.g. the reference load of ``entrained_air_by_load`` is the mean
    load of the training runs)."""
    eff = get_effect(effect)
    return dict(eff.set_from_runs(runs)) if eff.set_from_runs is not None else {}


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
