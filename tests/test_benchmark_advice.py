"""The benchmark's advice check (issue #15 item 5; hafo_id.diagnose.benchmark_advice):
which advice it follows, and how it scores what following it gave."""

from __future__ import annotations

import pytest

from hafo_id.diagnose.benchmark import wilson95
from hafo_id.diagnose.benchmark_advice import WITHIN, advice_summary, advised_checks
from hafo_id.diagnose.identifiability import MIN_FACTOR


def _row(comb, channel, factor, kind="channel", recorded=False):
    return {"shrinks": comb, "kind": kind, "channel": channel, "factor": factor, "already_recorded": recorded}


def test_the_check_follows_the_strongest_new_channel_of_each_loose_combination():
    analysis = {
        "_loose": [{"combination": "a + b", "relative_sd": 0.8}, {"combination": "c - d", "relative_sd": 0.5},
                   {"combination": "e", "relative_sd": None}, {"combination": "f + g", "relative_sd": 2.0}],
        "advice": [
            _row("a + b", "current", 1.5), _row("a + b", "pressure_cap", 4.0),
            _row("a + b", "motor_speed", 9.0, recorded=True),  # compared already: nothing to record
            {"shrinks": "a + b", "kind": "run", "factor": 20.0},  # a run, not a channel
            _row("c - d", "current", MIN_FACTOR * 0.99),  # below what the diagnosis advises
            _row("e", "current", 3.0),  # no relative sd: nothing to compare
            _row("f + g", "pressure_cap", 1.3), _row("f + g", "current", 2.5),
            {"shrinks": "f + g", "kind": "protocol", "factor": None},
        ],
    }
    got = advised_checks(analysis)
    assert got == [{"combination": "a + b", "channel": "pressure_cap", "predicted": 4.0},
                   {"combination": "f + g", "channel": "current", "predicted": 2.5}]
    # a channel the dataset records is never "recorded again"
    got = advised_checks(analysis, recorded={"pressure_cap"})
    assert got == [{"combination": "a + b", "channel": "current", "predicted": 1.5},
                   {"combination": "f + g", "channel": "current", "predicted": 2.5}]


def _check(channel, predicted, measured, on_bound=None):
    ratio = measured / predicted
    return {"combination": "x", "channel": channel, "predicted": predicted, "measured": measured,
            "ratio": ratio, "within": 1 / WITHIN <= ratio <= WITHIN, "on_bound": on_bound}


def test_the_summary_counts_checks_within_a_factor_of_two():
    docs = [
        {"id": "mc-1", "checks": [_check("pressure_cap", 4.0, 4.0), _check("current", 2.0, 0.8)]},
        {"id": "mc-2", "checks": [_check("pressure_cap", 2.0, 5.0, on_bound={"a": "lower"}),
                                  _check("current", 1.5, 2.85)]},
        {"id": "mc-3", "checks": [], "why": "the diagnosis advised recording no new channel", "error": None},
        {"id": "mc-4", "checks": [], "error": "IdentificationError: the refit failed"},
    ]
    s = advice_summary(docs)
    # ratios 1.0 (in), 0.4 (out: below 1/2), 2.5 (out), 1.9 (in)
    assert (s["k"], s["n"]) == (2, 4)
    assert s["wilson95"] == pytest.approx(wilson95(2, 4))
    assert s["median_ratio"] == pytest.approx((1.0 + 1.9) / 2)
    assert s["ratio_range"] == pytest.approx([0.4, 2.5])
    assert s["median_predicted"] == pytest.approx(2.0)  # of 4.0, 2.0, 2.0, 1.5
    assert (s["no_member_on_bound"]["k"], s["no_member_on_bound"]["n"]) == (2, 3)
    assert (s["by_channel"]["current"]["k"], s["by_channel"]["current"]["n"]) == (1, 2)
    assert s["by_channel"]["pressure_cap"]["median_ratio"] == pytest.approx((1.0 + 2.5) / 2)
    assert (s["scenarios_checked"], s["scenarios_nothing_to_check"]) == (2, 1)
    assert s["scenarios_failed"] == ["mc-4"]
    # measured 4.0, 0.8, 5.0, 2.85: three shrank by the advice's least factor (1.2)
    assert (s["shrank_by_min_factor"]["k"], s["shrank_by_min_factor"]["n"]) == (3, 4)
    assert s["median_largest_member_move"] is None  # no check says where its members went
    docs[0]["checks"][0]["members_before_after"] = {"a": [1e-10, 4e-9], "b": [5.0, 2.5], "c": [-0.01, 0.002]}
    docs[0]["checks"][1]["members_before_after"] = {"a": [2.0, 3.0]}
    assert advice_summary(docs)["median_largest_member_move"] == pytest.approx((40.0 + 1.5) / 2)
    empty = advice_summary([])
    assert empty["n"] == 0 and empty["value"] is None and empty["median_ratio"] is None
