"""One fit dialect for every stage (docs/outputs.md, "The fit block"): the component
stages' lmfit results and the transient fit write the same keys, the same correlation
keys and the same bound flag, and the diagnosis's trust reads the structured field."""

from __future__ import annotations

import lmfit
import numpy as np
import pytest

from hafo_id.diagnose.selection import _trust
from hafo_id.effects import get_effect
from hafo_id.identify import (
    bound_flag,
    correlation_key,
    fit_block,
    fit_entry,
    fit_flags,
    lmfit_name,
    split_correlation_key,
)
from hafo_id.identify.transient import BASELINE_FREE, FitResult, ModelSpec

CONTRACT_KEYS = {"method", "success", "nfev", "chisqr", "redchi", "aic", "bic"}


def _bounded_line_fit():
    """y = 2 x + 1 fitted with the slope capped at 1.5: the slope ends on its upper bound."""
    x = np.linspace(0.0, 1.0, 20)
    y = 2.0 * x + 1.0
    p = lmfit.Parameters()
    p.add("slope", value=1.0, min=0.0, max=1.5)
    p.add("offset", value=0.0)
    return lmfit.minimize(lambda q: q["slope"] * x + q["offset"] - y, p, method="least_squares")


def test_component_fit_block_has_the_contract_keys_and_the_bound():
    res = _bounded_line_fit()
    block = fit_entry(res, "least squares")
    assert CONTRACT_KEYS <= set(block)
    assert block["n_data"] == 20 and block["n_varys"] == 2
    assert "ndata" not in block and "nvarys" not in block
    assert block["on_bound"] == {"slope": "upper"}
    assert fit_flags(res) == [bound_flag("slope", "upper", 1.5)]
    # the best offset with the slope held at 1.5 is 1.25 (mean of y - 1.5 x)
    assert res.params["offset"].value == pytest.approx(1.25, rel=1e-6)
    for key in block["correlations"]:
        assert set(split_correlation_key(key)) <= {"slope", "offset"}


def test_a_stage_that_does_not_iterate_writes_null_evaluations():
    block = fit_block("closed form", success=True, nfev=None, chisqr=None, redchi=None, aic=None,
                      bic=float("nan"), n_data=9, n_varys=3, message="closed form")
    assert block["nfev"] is None and block["bic"] is None and block["n_data"] == 9
    assert block["correlations"] == {} and block["on_bound"] == {}


def test_lmfit_names_and_correlation_keys_round_trip():
    key = "seal_friction.F_coulomb_N"
    assert lmfit_name(key) == "seal_friction__F_coulomb_N" and lmfit_name(key).isidentifier()
    with pytest.raises(ValueError, match="reserves"):
        lmfit_name("bad__name")
    assert split_correlation_key(correlation_key(key, "fluid_bulk_modulus_Pa")) == (
        key, "fluid_bulk_modulus_Pa")
    with pytest.raises(ValueError, match="not a correlation key"):
        split_correlation_key("a:b")


def _transient_result(on_bound: dict[str, str]) -> FitResult:
    coulomb = get_effect("seal_friction").parameters[0]
    free = (*BASELINE_FREE, coulomb.varied(start=20.0, lower=0.0, upper=200.0, log=False))
    spec = ModelSpec(None, {}, free)
    values = {fp.key: fp.value for fp in free}
    for k, side in on_bound.items():
        fp = next(f for f in free if f.key == k)
        values[k] = fp.lower if side == "lower" else fp.upper
    flags = [bound_flag(k, s, values[k], next(f for f in free if f.key == k).unit)
             for k, s in on_bound.items()]
    return FitResult(spec, np.zeros(len(free)), values, dict.fromkeys(values), {}, flags, True, 10,
                     1.0, 1000, 100.0, 10.0, 0.0, 0.0, 0.1, "ok", on_bound=on_bound)


def test_transient_bound_is_structured_and_worded_as_the_components():
    res = _transient_result({"controller_ki_V_rad": "lower", "seal_friction.F_coulomb_N": "upper"})
    assert res.bound_flags == {
        "controller_ki_V_rad": "controller_ki_V_rad on its lower bound (0.02 V/rad)",
        "seal_friction.F_coulomb_N": "seal_friction.F_coulomb_N on its upper bound (200 N)"}
    assert set(res.bound_flags.values()) == set(res.flags)
    doc = res.fit_doc()
    assert CONTRACT_KEYS <= set(doc) and doc["n_data"] == 1000 and doc["n_varys"] == len(res.values)
    assert doc["on_bound"] == res.on_bound
    assert res.parameters_doc()["controller_ki_V_rad"]["on_bound"] == "lower"
    assert "on_bound" not in res.parameters_doc()["fluid_bulk_modulus_Pa"]


def test_trust_fails_on_a_nuisance_on_its_bound_only():
    nuisance = _trust(_transient_result({"controller_ki_V_rad": "lower"}))
    assert nuisance["trusted"] is False
    assert nuisance["reasons"][0].startswith("controller_ki_V_rad on its lower bound (0.02 V/rad)")
    effect = _trust(_transient_result({"seal_friction.F_coulomb_N": "upper"}))
    assert effect == {"trusted": True, "reasons": []}
