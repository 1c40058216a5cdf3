"""Forward-selection rules that need no simulation: parsimony between rival
candidates (the registry's ``excludes``) and the exclusion of a rival once one is in."""

from __future__ import annotations

import math
from types import SimpleNamespace

from hafo_id.diagnose.candidates import candidate_parameters, excluded_by, fixed_parameters
from hafo_id.diagnose.selection import _prefer_simpler, delta_bic_common


def _fit(chisqr: float, k: int, n_eff: float = 1000.0):
    return SimpleNamespace(chisqr=chisqr, values={f"p{j}": 0.0 for j in range(k)}, n_eff=n_eff)


def _row(effect: str, improvement: float, fit, n_params: int) -> dict:
    return {"effect": effect, "validation_improvement": improvement, "_fit": fit,
            "parameters": {f"q{j}": {"value": 1.0, "stderr": 0.1} for j in range(n_params)}}


def test_richer_rival_needs_strong_support_for_its_extra_parameter():
    simple = _row("entrained_air", 0.30, _fit(100.0, 7), 1)
    # the richer one lowers the held-out error a little more but its training fit is
    # barely better: ΔBIC = 1000 ln(99.9/100) + ln(1000) > -10 -> the simpler is added
    rich = _row("entrained_air_by_load", 0.31, _fit(99.9, 8), 2)
    assert delta_bic_common(simple["_fit"], rich["_fit"]) > -10
    assert _prefer_simpler(rich, [simple, rich], -10.0) is simple
    assert "in place of entrained_air_by_load" in simple["parsimony"]
    # a strongly better training fit keeps the richer one
    rich2 = _row("entrained_air_by_load", 0.45, _fit(70.0, 8), 2)
    simple2 = _row("entrained_air", 0.20, _fit(100.0, 7), 1)
    d = delta_bic_common(simple2["_fit"], rich2["_fit"])
    assert math.isclose(d, 1000 * math.log(0.7) + math.log(1000))
    assert _prefer_simpler(rich2, [simple2, rich2], -10.0) is rich2
    # an unrelated passing candidate is no rival
    other = _row("seal_friction", 0.2, _fit(100.0, 7), 1)
    assert _prefer_simpler(rich2, [other, rich2], -10.0) is rich2


def test_rivals_are_never_both_in_the_model():
    assert "entrained_air_by_load" in excluded_by(["entrained_air"])
    assert "entrained_air" in excluded_by(["entrained_air_by_load"])
    assert not excluded_by(["seal_friction"]) & set(candidate_parameters())


def test_reference_load_is_the_mean_training_load():
    runs = [SimpleNamespace(load_N=f) for f in (244.65, 244.65, 467.06, 467.06)]
    assert fixed_parameters("entrained_air_by_load", runs) == {"reference_load_N": (244.65 + 467.06) / 2}
    assert fixed_parameters("seal_friction", runs) == {}
