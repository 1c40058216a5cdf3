"""Candidate effects the diagnosis may add, with their free parameters.

Each candidate is an effect of the registry (``hafo_id.effects``) with at least one
parameter that declares a fit :class:`~hafo_id.parameters.vocabulary.Hint`; the free
parameters (the declared parameters with their hints resolved,
:meth:`~hafo_id.parameters.vocabulary.Parameter.varied`: starting values, the fit's
bounds within the physical ones), the extra starts and the priors are read from the
effects' declarations, so an effect
registered anywhere (one file) is a candidate without an edit here.  Starting values
are small -- the effect nearly off -- so that a candidate only moves away from the
baseline if the data ask for it.
"""

from __future__ import annotations

from hafo_id.effects import EFFECTS, get_effect
from hafo_id.identify.transient import SENSOR_PARAMETERS
from hafo_id.parameters.vocabulary import LabPrior, Parameter


def candidate_parameters() -> dict[str, tuple[Parameter, ...]]:
    """effect name -> the free parameters of that candidate (registration order; the
    parameters in their declaration order)."""
    out = {}
    for name, eff in EFFECTS.items():
        free = tuple(p.varied() for p in eff.parameters if p.hint is not None)
        if free:
            out[name] = free
    return out


def nuisance_priors(metadata: dict, params) -> dict[str, tuple[float, float]]:
    """What the lab knows, as priors ``key -> (mean, sd)``: every parameter whose hint
    declares a :class:`~hafo_id.parameters.vocabulary.LabPrior`, resolved for this
    dataset -- the transducers' gain errors (``identify.transient.SENSOR_PARAMETERS``)
    from their calibration accuracies (``calibration.<channel>.accuracy_rel``, one
    standard deviation; documented defaults), and the effects' parameters (the mean
    from the rig's parameter set, the relative standard deviation from a metadata
    option -- the cap-side cracking pressure from the datasheet tolerance
    ``check_valve.cracking_tolerance_rel``).  The fit is then MAP
    (``identify.transient.fit``)."""
    declared = [*SENSOR_PARAMETERS.values(), *(p for eff in EFFECTS.values() for p in eff.parameters)]
    return {p.key: p.hint.prior.resolve(params, metadata) for p in declared
            if p.hint is not None and isinstance(p.hint.prior, LabPrior)}


def candidate_starts(effect: str) -> list[dict[str, float]]:
    """Starting values to try for ``effect`` (``{param: value}``; ``[{}]``: the default):
    the declared ``Hint.starts`` of its first parameter that has any (threshold effects
    start from several points across their active range: from a start where the
    threshold is never reached the data do not depend on it at all -- a flat start is a
    start problem, not "unidentifiable"; the best of the starts is kept)."""
    for p in get_effect(effect).parameters:
        if p.hint is not None and p.hint.starts:
            return [{p.key: v} for v in p.hint.starts]
    return [{}]


def nested_start(effect: str) -> dict[str, float]:
    """The candidate's free parameters where the effect is off (``Parameter.off``):
    from there the extended model is the model without it (a parameter that takes over
    a base parameter's role starts at the base's value anyway, ``selection._extend``).
    Its optimum therefore lies no higher than the nested model's objective; a fit that
    ends above it has failed, and this is where to restart it.  ``{}`` when the effect
    declares no off value (a threshold such as a current limit is off only in the
    limit).  An off value outside the fitted range (a gas content fitted in log space
    from 1e-6) is taken at the nearest end of it: the model there differs from the
    nested one by less than the solver's tolerance (tested)."""
    return {p.key: float(min(max(p.off, p.lower), p.upper))
            for p in candidate_parameters().get(effect, ()) if p.off is not None}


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
