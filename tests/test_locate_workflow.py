"""Locating the missing term through the workflow, on the plant (issue #16 item 4).

Each test records a benchmark scenario on the plant (drawn hardware, the plant's own
mechanisms, none of them the model's), runs the chain of stages a user's workflow
runs (``diagnose.benchmark_chain.run_chain``, as tests/test_mismatch_workflow.py) and
checks ``diagnosis.json`` ``unexplained.located`` against the plant's truth
(``bench/plant_mapping.yaml`` ``balance``).

The scenarios were chosen by what they hold, not by the outcome: the strongest
seal friction with every channel recorded (mc-062, 21 % of the load force) with
``seal_friction`` forced out of the search; the longest pressure-transducer lag
with nothing else above its floor (mc-019, 35 ms, every channel); the largest oil
warming with nothing else above its floor and no temperature record (mc-154,
14.9 K over the session, the thesis's two channels: temperature is no input);
a control with no mechanism above its floor (mc-068, every channel).
A test the method fails is marked ``xfail(strict=True)`` with the measured figures
(measured at bb6f72b + fc7c07e's model output grid, 01:55 UTC 2026-12-15; the
ranking of diagnose.disturbance decides which balance comes first).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hafo_id.bench.scenarios import draw_scenario, write_scenario

pytestmark = [pytest.mark.slow, pytest.mark.workflow]

_CACHE: dict = {}


@pytest.fixture(scope="module")
def diagnosed(tmp_path_factory):
    """The chain's outcome per scenario (each scenario run once for its tests)."""
    from hafo_id.diagnose.benchmark_chain import run_chain

    def run(scenario_id: str, **overrides):
        key = (scenario_id, tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                         for k, v in overrides.items())))
        if key not in _CACHE:
            tmp = tmp_path_factory.mktemp(scenario_id)
            sc = draw_scenario(scenario_id)
            truth = write_scenario(sc, tmp / "raw")
            cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
            cfg["diagnosis"] = {**cfg.get("diagnosis", {}), **overrides}
            rec = run_chain(tmp / "raw", tmp / "work", tmp / "chain.json", cfg, n_jobs=2)
            assert rec["completed"], rec["error"]
            doc = json.loads(Path(rec["diagnosis_json"]).read_text())
            located = doc["unexplained"].get("located")
            assert located is not None, doc["unexplained"].get("locate_error")
            _CACHE[key] = (sc, truth, doc, located)
        return _CACHE[key]

    return run


def _keys(entry) -> set[str]:
    return {t["key"] for t in entry["terms"]}


def _balances(located) -> list[str]:
    return [e["balance"] for e in located]


# ---------------------------------------------------------------- seal friction, forced out
def test_seal_friction_left_out_is_located_in_the_piston_force(diagnosed):
    """Seal friction of 21 % of the load force (34 N at the mean steady point) with the
    seal effect forced out: the first balance located is the piston force balance
    (eq. 2.9), and its term has the seal family's form, which the words say was left out."""
    sc, truth, doc, located = diagnosed("mc-062", force_out=["seal_friction"])
    assert sc.mechanisms == ("seal_friction",) and sc.channel_set == "all"
    assert "seal_friction" not in doc["selected_effects"]
    assert _balances(located)[:1] == ["piston_force"], located
    entry = located[0]
    assert entry["terms"], entry
    assert "seal_friction" in entry["matches_registry_effect"]
    assert "told to leave out" in entry["words"]


@pytest.mark.xfail(strict=True, reason=(
    "measured on mc-062 (seal_friction forced out, check_valve_cracking selected): the "
    "piston-force disturbance is described by Δp = p_cap - p_rod alone (2.91e-5 N/Pa, 95 % "
    "2.83e-5 to 2.99e-5, 69 % of it; at a 1-2 MPa rod pressure a force of 30-60 N opposing "
    "the lift), no constant or sign(v) term (before fc7c07e: p_rod, p_cap, T and +118 N): "
    "the plant's seal friction has pressure-proportional parts"))
def test_seal_friction_left_out_is_a_constant_or_sign_term_near_the_truth(diagnosed):
    """The located piston-force term is a constant or sign(v) of the plant's steady
    friction's size (opposing the lift: negative), within 50 %."""
    sc, truth, doc, located = diagnosed("mc-062", force_out=["seal_friction"])
    entry = located[0]
    assert entry["balance"] == "piston_force"
    level = [t["coefficient"] for t in entry["terms"] if t["key"] in ("const", "sign_v")]
    assert level, entry["terms"]
    from hafo_id.bench.mapping import steady_friction_N

    true_N = steady_friction_N(truth["lift_truth"])
    assert -sum(level) == pytest.approx(true_N, rel=0.5), (level, true_N)


# ---------------------------------------------------------------- pressure-transducer lag
def test_a_pressure_transducer_lag_is_located_in_the_pressure_measurement(diagnosed):
    """A 35 ms first-order lag of the rod-pressure transducer, nothing else above its
    floor: the pressure measurement is located (at some step of the sequential
    location) with a lag term, and the lag it reads is the plant's within 50 %."""
    sc, truth, doc, located = diagnosed("mc-019")
    lag = truth["mechanisms"]["pressure_transducer_lag"]
    assert sc.mechanisms == ("pressure_transducer_lag",) and lag["status"] == "outside_registry"
    assert "pressure_measurement" in _balances(located), located
    entry = located[_balances(located).index("pressure_measurement")]
    assert _keys(entry) & {"dp_dt", "p_delay_10ms", "p_delay_30ms", "p_delay_100ms"}, entry["terms"]
    # the lag terms add up (to first order in the delay) to the reading's lag
    assert entry["reading_lag_s"] == pytest.approx(lag["magnitude"], rel=0.5), (
        entry["reading_lag_s"], lag["magnitude"], entry["terms"])


def test_a_pressure_transducer_lag_names_the_pressure_measurement_first(diagnosed):
    """The first balance of the sequential location is the pressure measurement."""
    sc, truth, doc, located = diagnosed("mc-019")
    assert _balances(located)[:1] == ["pressure_measurement"], located


# ---------------------------------------------------------------- oil warming, no temperature
def test_oil_warming_without_temperature_is_located_in_a_flow_balance(diagnosed):
    """Oil warming of 14.9 K over the session, nothing else above its floor, the thesis's
    two channels (no temperature: it is no input): the first balance located is a flow
    balance (plant_mapping: rod_flow)."""
    sc, truth, doc, located = diagnosed("mc-154")
    assert "temperature" not in doc["channels_used"]
    assert sc.mechanisms == ("oil_warming",)
    assert truth["mechanisms"]["oil_warming"]["status"] == "outside_registry"
    assert _balances(located)[:1] in (["rod_flow"], ["cap_flow"]), located


@pytest.mark.xfail(strict=True, reason=(
    "measured on mc-154: the rod-flow disturbance is described by dp_rod/dt (-2.0e-14 "
    "m3/s/(Pa/s), 40 % of it), v, |v|v and p_cap; the run-dependent flow term Δp × k_run "
    "explains under 0.1 % alone and is dropped, also with the plant's true recording order "
    "(the raw-data contract records no run order; dataset.yaml lists the runs by name, the "
    "plant records loads in increasing order); the leakage stage's per-speed orifice areas, "
    "fitted on the same warming session, take much of it"))
def test_oil_warming_without_temperature_is_a_viscosity_term(diagnosed):
    sc, truth, doc, located = diagnosed("mc-154")
    flows = [e for e in located if e["balance"] in ("rod_flow", "cap_flow")]
    assert any(_keys(e) & {"dp_run", "dp_visc", "T"} for e in flows), located


# ---------------------------------------------------------------- control
@pytest.mark.xfail(strict=True, reason=(
    "measured on mc-068 (no mechanism above its floor) at 5de993c + the registry's bar for "
    "located terms: every balance's disturbance is 'significant' against the noise (the plant "
    "is not the model) and two are material: rod_flow (dp_rod/dt, p_cap, p_rod, |v|v: 28 % "
    "of the residual on held-out runs) and piston_force (a constant, p_rod, dp_rod/dt, T: "
    "21 %), above the 19 % bar; motor_torque (18 %) is below it.  Before the bar all three "
    "were located (piston_force p_rod; rod_flow dp_rod/dt, a constant, p_cap; motor_torque "
    "a constant, Δp, T)"))
def test_a_control_locates_nothing(diagnosed):
    """No mechanism above its floor: nothing located."""
    sc, truth, doc, located = diagnosed("mc-068")
    assert sc.mechanisms == () and sc.channel_set == "all"
    assert not any(m["status"] == "outside_registry" for m in truth["mechanisms"].values())
    assert located == [], located
