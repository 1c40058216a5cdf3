"""Closing the loop under model-plant mismatch, through the stages (issue #14).

Each test records a benchmark scenario on the plant: drawn hardware, every channel
of the raw-data contract, the plant's own mechanisms (a current-mode drive with a
clamp, distributed line, poppet valves, dissolving gas ...), none of them the
model's.  It then runs the chain of stages a user's workflow runs (ingestion,
motor, pump, leakage, diagnosis: ``diagnose.benchmark_chain.run_chain``, the
functions the Snakemake rules call) and checks the diagnosis against the plant's
truth in the registry's terms (``bench/plant_mapping.yaml``).

The scenarios were chosen by what they hold (one mechanism well above its floor,
or none), not by the outcome. The Monte-Carlo benchmark measures the rates.
"""

from __future__ import annotations

import json

import pytest
import yaml

from hafo_id.bench.scenarios import draw_scenario, write_scenario

pytestmark = [pytest.mark.slow, pytest.mark.workflow]


def _diagnose(tmp_path, scenario_id: str):
    from pathlib import Path

    from hafo_id.diagnose.benchmark_chain import run_chain

    sc = draw_scenario(scenario_id)
    truth = write_scenario(sc, tmp_path / "raw")
    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    rec = run_chain(tmp_path / "raw", tmp_path / "work", tmp_path / "chain.json", cfg, n_jobs=2)
    assert rec["completed"], rec["error"]
    doc = json.loads(Path(rec["diagnosis_json"]).read_text())
    return sc, truth, doc


def _neutral_effects(truth) -> set[str]:
    return {e for m in truth["mechanisms"].values() if m["status"] == "neutral" for e in m["registry"]}


def test_a_flow_loss_is_found_when_the_motor_speed_is_recorded(tmp_path):
    """Manifold carry-over of 7.7 % of the displaced volume (floor 2 %): with the
    recorded speed driving the pump, the loss cannot hide in the drive's gains.

    A strict xfail until 2026-12-24 (under the 10 % bar the loss lowered the held-out
    error by 2.5-4.2 % only, ΔBIC -330 to -720, and was never added).  Measured with
    the paired fold test, the default since: the neutral cracking (8.2 %) and friction
    (8.1 %) at steps 1-2, the loss at step 3 (2.5 %, every fold lower, ΔBIC -720),
    fitted 0.081 (95 % 0.068-0.094, the plant's 0.077); test-run velocity NRMSE 0.081
    -> 0.020.  A strict xfail again from 81e6676 (the loss's paired p 0.017 / 0.034 at
    steps 1-2, nothing added after the cracking), passing again at 9b43517 (measured
    2026-12-24, not bisected): cracking (8.4 %) and friction (8.1 %) at steps 1-2, the
    loss at step 3 by the prior route (3.8 % lower, ΔBIC -628, paired p 0.047; it
    releases the potentiometer's gain from -6.0 and the speed monitor's from +11.3
    prior sd), fitted 0.081 (95 % 0.068-0.094, the plant's 0.077); test-run velocity
    NRMSE 0.079 -> 0.021."""
    sc, truth, doc = _diagnose(tmp_path, "mc-113")
    assert sc.channel_set == "all" and sc.mechanisms == ("manifold_carryover",)
    assert "motor_speed" in doc["channels_used"]
    assert "speed_proportional_flow_loss" in doc["selected_effects"]
    fitted = doc["final"]["parameters"]["speed_proportional_flow_loss.loss_fraction"]["value"]
    true = truth["mechanisms"]["manifold_carryover"]["parameters"]["speed_proportional_flow_loss.loss_fraction"]
    # the speed monitor's and the potentiometer's gains (priors 0.2 % and 0.5 %) take part
    # of a loss that scales like them (measured at 91b42d3: 0.056 against the plant's
    # 0.077; within 25 % before the plateau's blocks were weighed by their own spread)
    assert fitted == pytest.approx(true, rel=0.35)
    extra = set(doc["selected_effects"]) - {"speed_proportional_flow_loss"} - _neutral_effects(truth)
    assert not extra, extra
    assert doc["final"]["metrics"]["velocity_nrmse"] < 0.5 * doc["baseline"]["metrics"]["velocity_nrmse"]


def test_a_control_selects_nothing_beyond_neutral_effects(tmp_path):
    """A scenario with no mechanism above its floor: whatever is selected must be
    neutral (at the plant's nominal level), e.g. the drive's nominal clamp, which
    the drive fit names from the speed record."""
    sc, truth, doc = _diagnose(tmp_path, "mc-068")
    assert sc.mechanisms == () and sc.channel_set == "all"
    assert set(doc["selected_effects"]) <= _neutral_effects(truth), doc["selected_effects"]


def test_friction_is_found_when_speed_and_current_are_recorded(tmp_path):
    """Seal friction of 21 % of the load force (floor 4 %), every channel recorded: the
    seal family is selected, and the fitted friction law, evaluated where the lifts
    run (the plant's steady pressures and speeds), gives the plant's friction there
    within 35 % (the plant's law has two seal pressure coefficients and a Stribeck
    part where the registry's has one coefficient)."""
    from hafo_id.bench.mapping import plant_friction_at_steady_N, registry_friction_at_steady_N

    sc, truth, doc = _diagnose(tmp_path, "mc-062")
    assert sc.channel_set == "all" and sc.mechanisms == ("seal_friction",)
    assert {"motor_speed", "current"} <= set(doc["channels_used"])
    assert "seal_friction" in doc["selected_effects"]
    fit = {k: doc["final"]["parameters"][f"seal_friction.{k}"]["value"]
           for k in ("F_coulomb_N", "pressure_coefficient_m2", "viscous_N_s_m")}
    fitted = registry_friction_at_steady_N(truth["lift_truth"], fit["F_coulomb_N"], fit["pressure_coefficient_m2"],
                                           fit["viscous_N_s_m"])
    assert fitted == pytest.approx(plant_friction_at_steady_N(truth["lift_truth"]), rel=0.35), fit
    extra = set(doc["selected_effects"]) - {"seal_friction"} - _neutral_effects(truth)
    assert not extra, extra


@pytest.mark.xfail(strict=True, reason=(
    "measured at 81e6676 (2026-12-24), with the lift model's shaft loaded by the pump stage's torque law: the "
    "limit's fit now lands near the plant's clamp (2.21 A at step 1, 2.93 A at step 2, against 2.56 A; 1.27 A "
    "with eq. 2.16's nominal eta_mech at 6528203) but it no longer passes the held-out test (0.8-2.8 % lower, "
    "paired p 0.26-0.31; ΔBIC -104): the 1400 rpm fold's refit stays at velocity NRMSE 2.5, K_I ends on its "
    "upper bound and the position gain 3.7 prior sd out. The model's voltage-mode PI with a torque clamp cannot "
    "follow the plant's current-mode drive through the spin-up on the two channels; only the laminar leak is "
    "selected (a false claim). Unchanged with max_nfev 100 and four Gauss-Newton fold steps."))
def test_a_drive_current_limit_is_found_with_the_thesis_two_channels(tmp_path):
    """Only position and rod pressure recorded; the drive clamps the current at 2.6 A
    (its heaviest run barely lifts). The limit is a threshold: its fit must start
    inside its active range (every declared start is fitted), then it is selected
    and lands near the plant's clamp.

    Measured at 4d10ec9 (the model reporting at the record's instants): laminar_leakage
    is added at step 1 (21 % held-out), the limit at step 2 (1.31 A, 23 %, ΔBIC -202)
    and the leak dropped there (3.5 %, ΔBIC +25); then the neutral friction.  At
    269f465 and 9bf6506 the limit's best fit at step 2 ended flat at 26 A and the leak
    stayed (a false claim of the benchmark); at 91b42d3 it found 1.42 A."""
    sc, truth, doc = _diagnose(tmp_path, "mc-030")
    assert sc.channel_set == "thesis" and sc.mechanisms == ("drive_current_limit",)
    assert "motor_torque_limit" in doc["selected_effects"]
    true = truth["mechanisms"]["drive_current_limit"]["parameters"]["motor_torque_limit.current_limit_A"]
    fitted = doc["final"]["parameters"]["motor_torque_limit.current_limit_A"]["value"]
    # the model's drive (a voltage-mode PI with a torque clamp) stands in for the
    # plant's current-mode drive with its own shunt and electronics: the same scale,
    # not the same number (measured at 437f5a1: 1.58 A against the plant's 2.56 A)
    assert 0.5 * true <= fitted <= 2.0 * true, (fitted, true)
    extra = set(doc["selected_effects"]) - {"motor_torque_limit"} - _neutral_effects(truth)
    assert not extra, extra


def test_friction_with_rod_pressure_alone_is_named_with_the_cracking_pressure_as_rival(tmp_path):
    """Seal friction of 21 % of the load force (13 N; floor 4 %), only the thesis's two channels
    (position, rod pressure): the preload and A_C times a cracking-pressure shift lift
    the steady rod pressure alike, so whichever is selected, the other is reported
    beside it as its rival, with both fits (``rivals``), never as one silent pick."""
    sc, truth, doc = _diagnose(tmp_path, "mc-039")
    assert sc.channel_set == "thesis" and sc.mechanisms == ("seal_friction",)
    assert not {"current", "pressure_cap"} & set(doc["channels_used"])
    pair = {"seal_friction", "check_valve_cracking"}
    named = [r for r in doc["rivals"] if set(r["effects"]) == pair]
    assert named, (doc["selected_effects"], [r["effects"] for r in doc["rivals"]])
    assert set(named[0]["fits"]) == pair
    assert named[0]["effects"][0] in doc["selected_effects"]
