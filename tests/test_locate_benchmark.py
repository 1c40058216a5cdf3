"""The benchmark scorer's located balance (issue #16): per outside-registry scenario
the balance named in ``unexplained.located`` against the plant mapping's ``balance``
of the mechanism, and the summary's ``located_right_balance`` (k/n, Wilson)."""

from __future__ import annotations

from test_diagnosis_benchmark import _diagnosis, _mech, _truth

from hafo_id.diagnose.benchmark import score_scenario, summarise, wilson95


def _lag_truth(sid, extra=None):
    lag = {**_mech("outside_registry", []), "balance": "pressure_measurement"}
    return _truth(sid, {"pressure_transducer_lag": lag, **(extra or {})})


def _located(balance):
    doc = _diagnosis([])
    doc["unexplained"] = {"remaining": True, "located": [] if balance is None else [
        {"balance": balance, "terms": [{"expression": "dp_rod/dt", "coefficient": -0.02, "unit": "Pa/(Pa/s)",
                                        "interval95": [-0.03, -0.01]}], "explained_fraction": 0.5}]}
    return doc


def test_located_balance_scored_against_the_mapping():
    right = score_scenario(_lag_truth("mc-1"), _located("pressure_measurement"))
    wrong = score_scenario(_lag_truth("mc-2"), _located("rod_flow"))
    nothing = score_scenario(_lag_truth("mc-3"), _located(None))
    old = score_scenario(_lag_truth("mc-4"), _diagnosis([]))  # written before #16: not scored
    control = score_scenario(_truth("mc-5", {}), _located("piston_force"))
    assert right["located_balance"] == "pressure_measurement"
    assert right["located_right_balance"] == {"pressure_transducer_lag": True}
    assert right["located_terms"] == ["dp_rod/dt"]
    assert wrong["located_right_balance"] == {"pressure_transducer_lag": False}
    assert nothing["located_balance"] is None
    assert nothing["located_right_balance"] == {"pressure_transducer_lag": False}
    assert old["located_reported"] is False and old["located_right_balance"] is None
    s = summarise([right, wrong, nothing, old, control])["located_right_balance"]
    assert (s["k"], s["n"]) == (1, 3)
    assert s["wilson95"] == wilson95(1, 3)
    assert s["by_mechanism"]["pressure_transducer_lag"]["n"] == 3
    assert s["named"] == {"pressure_measurement": 1, "rod_flow": 1, "nothing": 1}
    assert (s["any_step"]["k"], s["any_step"]["n"]) == (1, 3)
    assert (s["controls_located_any"]["k"], s["controls_located_any"]["n"]) == (1, 1)


def test_balances_are_named_by_what_their_terms_explain_and_scored_both_ways():
    """The located balances are named by the share of the residual their terms explain
    (locate.ranked_order), the disturbance's gain breaking ties, a balance no term
    describes last; the scorer names the first by that rule whatever order the
    diagnosis wrote, and keeps the first by the gain alone beside it."""
    from hafo_id.diagnose.locate import ranked_order

    located = [{"balance": "rod_flow", "loglik_gain": 9e5, "explained_fraction": 0.30},
               {"balance": "position_measurement", "loglik_gain": 5e6, "explained_fraction": 0.0},
               {"balance": "pressure_measurement", "loglik_gain": 2e5, "explained_fraction": 0.80},
               {"balance": "cap_flow", "loglik_gain": 3e5, "explained_fraction": 0.30}]
    assert ranked_order(located) == [2, 0, 3, 1]
    assert ranked_order([]) == []
    doc = _diagnosis([])
    doc["unexplained"] = {"remaining": True, "located": [{**e, "terms": []} for e in located]}
    e = score_scenario(_lag_truth("mc-1"), doc)
    assert e["located_balance"] == "pressure_measurement"
    assert e["located_balances"] == ["pressure_measurement", "rod_flow", "cap_flow", "position_measurement"]
    assert e["located_balance_by_gain"] == "position_measurement"
    assert e["located_right_balance"] == {"pressure_transducer_lag": True}
    assert e["located_right_balance_by_gain"] == {"pressure_transducer_lag": False}
    s = summarise([e])["located_right_balance"]
    assert (s["k"], s["by_gain"]["k"], s["by_gain"]["n"]) == (1, 0, 1)
