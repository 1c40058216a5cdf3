"""Forward-selection rules that need no simulation: parsimony between rival
candidates (the registry's ``excludes``) and the exclusion of a rival once one is in."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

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


# ------------------------------------------------------------ data use (issue #14 item 6)


def _grid_runs(speeds=(800, 1400, 2000), loads=(55, 80, 105)):
    """Placeholders with the settings of a lift-test grid (no signals): enough for the split."""
    from hafo_id.io.units import LBF_N

    return [SimpleNamespace(name=f"s{s:04d}_l{f:03d}", load_N=f * LBF_N, speed_command_rpm=float(s))
            for s in speeds for f in loads]


def test_the_test_run_is_the_centre_of_the_grid_and_in_no_fold():
    from hafo_id.diagnose.selection import plan_split

    plan = plan_split(_grid_runs())
    assert [r.name for r in plan.test] == ["s1400_l080"]
    assert plan.selection_words == "leave-one-load-out and leave-one-speed-out"
    assert len(plan.folds) == 6
    for f in plan.folds:
        seen = {r.name for r in f.held + f.train}
        assert "s1400_l080" not in seen
        assert seen == {r.name for r in plan.selection}  # every other run is in the fold
        assert not {r.name for r in f.held} & {r.name for r in f.train}
    # every selection run is held out by one load fold and one speed fold
    held = [r.name for f in plan.folds for r in f.held]
    assert sorted(held) == sorted(2 * [r.name for r in plan.selection])
    assert plan.doc()["test"] == ["s1400_l080"] and plan.doc()["metrics_from"] == "test"


def test_two_speeds_hold_out_an_interior_load_and_small_datasets_none():
    from hafo_id.diagnose.selection import plan_split

    plan = plan_split(_grid_runs(speeds=(800, 2000)))
    # interior in load, its load and speed both recorded in other runs; the lower speed on a tie
    assert [r.name for r in plan.test] == ["s0800_l080"]
    assert {f.name.split()[0] for f in plan.folds} == {"load", "speed"}
    small = plan_split(_grid_runs(speeds=(800, 2000), loads=(55, 105)))
    assert small.test == [] and "only 4 lift runs" in small.test_reason
    assert small.doc()["metrics_from"] == "validation" and len(small.folds) == 4
    # one speed: only load folds, and a run at the middle load is still the test run
    line = plan_split(_grid_runs(speeds=(1400,), loads=(40, 55, 80, 105, 130)))
    assert [r.name for r in line.test] == ["s1400_l080"]
    assert line.selection_words == "leave-one-load-out"
    assert len(line.folds) == 3  # at most three folds per setting: lowest, middle, highest


@pytest.mark.slow
def test_test_runs_take_part_in_no_fit_and_no_choice(monkeypatch):
    """Instrument every fit and every simulation the selection asks for: the test run
    enters none of them before the selection is over, and the reported before/after
    error is the test run's (records with an undeclared gas content, so that the
    selection has something to choose)."""
    from hafo_id.diagnose import selection
    from hafo_id.diagnose.selection import Settings, diagnose
    from hafo_id.identify.transient import mean_metric

    runs = _simulated_grid()
    calls: list[tuple[str, set[str]]] = []
    real_fit, real_sim = selection.fit, selection.simulate_runs

    def spy_fit(spec, on, *a, **k):
        calls.append(("fit", {r.name for r in on}))
        return real_fit(spec, on, *a, **k)

    def spy_sim(spec, points, on, *a, **k):
        calls.append(("simulate", {r.name for r in on}))
        return real_sim(spec, points, on, *a, **k)

    monkeypatch.setattr(selection, "fit", spy_fit)
    monkeypatch.setattr(selection, "simulate_runs", spy_sim)
    keep = "entrained_air"
    settings = Settings(max_effects=1, max_nfev=6,
                        force_out=tuple(n for n in candidate_parameters() if n != keep))
    doc = diagnose(_baseline(), runs, settings)
    test = doc["split"]["test"]
    assert test == ["s0800_l080"]
    fits = [k for k, (kind, _) in enumerate(calls) if kind == "fit"]
    assert len(fits) >= 3  # the baseline, the refitted model to beat, the candidate
    for kind, names in calls[:fits[-1] + 1]:
        assert "s0800_l080" not in names, (kind, names)
    # after the selection: simulated (per-run tables, final metrics), never fitted
    assert any("s0800_l080" in names for kind, names in calls[fits[-1] + 1:])
    rows = doc["per_run"]
    for model in ("baseline", "final"):
        mine = [r for r in rows if r["model"] == model and r["split"] == "test"]
        assert [r["run"] for r in mine] == test
        for key in ("velocity_nrmse", "pressure_nrmse"):
            assert doc[model]["metrics"][key] == pytest.approx(mean_metric(mine, key))
        # the selection runs: in-sample (train) and cross-validated (validation) rows
        assert {r["run"] for r in rows if r["model"] == model and r["split"] == "validation"} == \
            set(doc["split"]["selection_runs"])
    # the records hold 0.3 % of gas the baseline lacks: it is found, and the test run's
    # error falls with it
    assert doc["selected_effects"] == ["entrained_air"]
    score = lambda m: m["velocity_nrmse"] + m["pressure_nrmse"]  # noqa: E731
    assert score(doc["final"]["metrics"]) < 0.5 * score(doc["baseline"]["metrics"])


def _simulated_grid():
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate
    from hafo_id.identify.transient import RunData
    from hafo_id.io.ingest import differentiate
    from hafo_id.parameters import load_parameters

    p = load_parameters("prototype", {"cylinder_stroke_m": 0.0508, "cylinder_leak_area_m2": 8e-8,
                                      "fluid_bulk_modulus_Pa": 1.2e9})
    rng = np.random.default_rng(7)
    out = []
    for rpm in (800, 2000):
        for lbf in (55, 80, 105):
            exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.6, sample_rate_Hz=100.0)
            r = simulate(p, exp, {"entrained_air": {"alpha": 0.003}})
            t = r.time_s
            x = r["position_m"] + rng.normal(0, 2e-6, t.size)
            pr = r["pressure_rod_Pa"] + rng.normal(0, 3e3, t.size)
            keep = t >= exp.command_start_s - 0.1
            out.append(RunData("synthetic", f"s{rpm:04d}_l{lbf:03d}", exp, t[keep],
                               differentiate(t, x, 0.25)[keep], pr[keep], float(rpm), exp.load_N, 0.25,
                               2e-6, t))
    return out


def _baseline():
    from hafo_id.identify.transient import ModelSpec
    from hafo_id.parameters import SPEC_BY_NAME, load_parameters

    free = (SPEC_BY_NAME["cylinder_leak_area_m2"].varied(start=1.5e-7),
            SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.7e9))
    return ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": 0.0508}), {}, free)


@pytest.mark.slow
def test_the_gauss_newton_fold_step_agrees_with_refitting_each_fold():
    """The default fold refit (one Gauss-Newton step from the fit on every selection
    run) against least-squares refits of every fold, for a baseline that lacks the gas
    in the records (so that the fold models do move): the held-out errors agree, and
    more chord steps (``fold_gn_steps``) agree better."""
    from hafo_id.diagnose.selection import cross_validate, plan_split
    from hafo_id.identify.transient import fit

    runs = _simulated_grid()
    plan = plan_split(runs)
    res = fit(_baseline(), plan.selection, max_nfev=30)
    one_step = cross_validate(res, plan.folds, plan.selection, 2)
    refits = cross_validate(res, plan.folds, plan.selection, 2, fold_max_nfev=20,
                            refit=lambda spec, on, n: fit(spec, on, n))
    assert set(one_step["folds"]) == set(refits["folds"]) == {f.name for f in plan.folds}
    for name, m in refits["folds"].items():
        for key in ("velocity_nrmse", "pressure_nrmse"):
            assert one_step["folds"][name][key] == pytest.approx(m[key], rel=0.15), (name, key)
    # chord steps (the same Jacobian, the fold's residuals at each new point) come
    # closer to the refits (measured: worst fold 7.5 % off with one step, 2.9 % with four)
    chord = cross_validate(res, plan.folds, plan.selection, 2, fold_gn_steps=4)

    def worst(cv):
        return max(abs(cv["folds"][n][k] / m[k] - 1) for n, m in refits["folds"].items()
                   for k in ("velocity_nrmse", "pressure_nrmse"))

    assert worst(chord) < 0.05 and worst(chord) < 0.7 * worst(one_step), (worst(chord), worst(one_step))
    # each fold's refitted parameters (the leave-group-out estimates, ``fold_values``):
    # the Gauss-Newton step lands near the fold's least-squares refit
    for name, values in refits["fold_values"].items():
        assert set(values) == set(res.values)
        for key, v in values.items():
            assert one_step["fold_values"][name][key] == pytest.approx(v, rel=0.05), (name, key)
    # and they do move: without the gas, the bulk modulus depends on which speed is held
    # out (measured: 226-306 MPa against 259 MPa on every run)
    e = [v["fluid_bulk_modulus_Pa"] / res.values["fluid_bulk_modulus_Pa"] - 1 for v in refits["fold_values"].values()]
    assert max(e) > 0.1 and min(e) < -0.1


def _nuisance_fit(values: dict, on_bound: dict | None = None):
    return SimpleNamespace(values=dict(values), on_bound=dict(on_bound or {}), stderr={})


def test_a_nuisance_far_from_the_lab_value_or_on_its_bound_is_strained():
    from hafo_id.diagnose.selection import STRAINED_Z, strained_nuisances

    priors = {"sensor.position_gain_error": (0.0, 0.005), "sensor.speed_gain_error": (0.0, 0.002),
              "sensor.pressure_gain_error": (0.0, 0.005)}
    fit = _nuisance_fit({"sensor.position_gain_error": -0.005 * (STRAINED_Z + 0.1),
                         "sensor.speed_gain_error": 0.002 * (STRAINED_Z - 0.1),
                         "sensor.pressure_gain_error": 0.0},
                        on_bound={"sensor.pressure_gain_error": "lower"})
    # each strained one maps to the lab's value: the start a candidate is also fitted from
    assert strained_nuisances(fit, priors) == {"sensor.position_gain_error": 0.0,
                                               "sensor.pressure_gain_error": 0.0}
    # a prior on a parameter the model does not fit is no nuisance of it
    assert strained_nuisances(_nuisance_fit({}), priors) == {}


def test_an_effect_that_takes_over_a_strained_gain_releases_it_and_names_it_as_rival():
    from hafo_id.diagnose.selection import _nuisance_rivals, released_nuisances

    priors = {"sensor.position_gain_error": (0.0, 0.005)}
    poorer = _nuisance_fit({"sensor.position_gain_error": -0.03}, {"sensor.position_gain_error": "lower"})
    richer = _nuisance_fit({"sensor.position_gain_error": -0.002})
    assert released_nuisances(poorer, richer, priors) == {"sensor.position_gain_error": [-6.0, -0.4]}
    # still strained with the effect: nothing released
    assert released_nuisances(poorer, _nuisance_fit({"sensor.position_gain_error": -0.02}), priors) == {}
    # nothing strained before: nothing to release
    assert released_nuisances(richer, richer, priors) == {}
    best = {"effect": "speed_proportional_flow_loss", "releases": {"sensor.position_gain_error": [-6.0, -0.4]},
            "validation_improvement": 0.008, "delta_bic": -303.0, "parameters": {}, "metrics": {}}
    (rival,) = _nuisance_rivals(best, poorer, {"objective": 1.0}, 2)
    assert rival["effects"] == ["speed_proportional_flow_loss", "sensor.position_gain_error"]
    assert rival["against"] == "nuisance" and "-6.0" in rival["reason"]
    assert set(rival["fits"]) == set(rival["effects"])


def test_a_candidate_that_the_added_one_explains_away_is_reported_as_its_rival():
    from hafo_id.diagnose.selection import _explained_away

    def row(effect, improvement, passes, d=-50.0):
        return {"effect": effect, "validation_improvement": improvement, "passes": passes, "delta_bic": d,
                "parameters": {}, "metrics": {}}

    friction, cracking, gas = row("seal_friction", 0.32, True), row("check_valve_cracking", 0.22, True), \
        row("entrained_air", 0.15, True)
    # with friction in, the cracking shift adds nothing, the free gas still passes
    now = [row("check_valve_cracking", 0.001, False, 4.5), row("entrained_air", 0.14, True)]
    (rival,) = _explained_away(friction, [friction, cracking, gas], now, 2, [])
    assert rival["effects"] == ["seal_friction", "check_valve_cracking"] and rival["step"] == 1
    assert set(rival["fits"]) == {"seal_friction", "check_valve_cracking"}
    # a pair already named at the step before is not named twice
    assert _explained_away(friction, [friction, cracking], now, 2, [rival]) == []
    # a candidate whose refit failed at the next step (no improvement figure) proves nothing
    assert _explained_away(friction, [friction, cracking], [{"effect": "check_valve_cracking"}], 2, []) == []


def test_an_effect_earns_its_place_by_the_bar_or_by_the_prior_and_always_by_bic():
    from hafo_id.diagnose.selection import earns_place

    released = {"sensor.speed_gain_error": [-4.0, -1.2]}
    assert earns_place(0.12, -50.0, {}, 0.10, -10.0) == (True, "bar")
    assert earns_place(0.12, -5.0, {}, 0.10, -10.0) == (False, None)  # not strongly supported
    assert earns_place(0.02, -50.0, released, 0.10, -10.0) == (True, "prior")
    assert earns_place(-0.01, -50.0, released, 0.10, -10.0) == (False, None)  # predicts worse
    assert earns_place(0.02, -50.0, {}, 0.10, -10.0) == (False, None)
    # under the paired test the bar is no route to enter, but it is one to stay
    assert earns_place(0.16, -267.0, {}, 0.10, -10.0, p_paired=0.058, alpha=0.01) == (False, None)
    assert earns_place(0.16, -267.0, {}, 0.05, -10.0, p_paired=0.058, alpha=0.05, bar_too=True) == (True, "bar")
    assert earns_place(0.03, -267.0, {}, 0.05, -10.0, p_paired=0.058, alpha=0.05, bar_too=True) == (False, None)
    assert earns_place(0.03, -267.0, {}, 0.05, -10.0, p_paired=0.02, alpha=0.05, bar_too=True) == (True, "paired")
    assert earns_place(0.16, -5.0, {}, 0.05, -10.0, p_paired=0.001, alpha=0.05, bar_too=True) == (False, None)


def test_the_bar_to_stay_is_below_the_bar_to_enter():
    """An effect that entered at 12 % and adds 6.6 % once another is in stays (the
    backward bar, 5 %), one that adds 3 % goes; a bar to stay above the bar to enter
    is refused, since an effect between them would be added and dropped in turn."""
    from hafo_id.diagnose.selection import Settings, earns_place
    from hafo_id.identify import IdentificationError

    s = Settings.from_config({})
    assert s.min_improvement_to_keep < s.min_improvement
    assert earns_place(0.066, -434.0, {}, s.min_improvement, s.max_delta_bic)[0] is False
    assert earns_place(0.066, -434.0, {}, s.min_improvement_to_keep, s.max_delta_bic)[0] is True
    assert earns_place(0.03, -60.0, {}, s.min_improvement_to_keep, s.max_delta_bic)[0] is False
    with pytest.raises(IdentificationError, match="min_improvement_to_keep"):
        Settings.from_config({"min_improvement": 0.05, "min_improvement_to_keep": 0.1})


def _fold_summary(objectives):
    return {"folds": {f"fold {k}": {"objective": v} for k, v in enumerate(objectives)}}


def test_paired_fold_p_is_students_t_on_the_folds_log_ratios():
    from scipy.stats import t as student_t

    from hafo_id.diagnose.selection import paired_fold_p

    without = _fold_summary([1.0, 2.0, 1.5, 0.8, 1.2, 3.0])
    ratios = np.array([0.90, 0.95, 0.88, 0.97, 0.92, 0.91])
    d = np.log(ratios)
    t_stat = d.mean() / (d.std(ddof=1) / np.sqrt(d.size))
    p = paired_fold_p(_fold_summary(ratios * [1.0, 2.0, 1.5, 0.8, 1.2, 3.0]), without)
    assert p == pytest.approx(student_t.cdf(t_stat, 5), rel=1e-12)
    assert p < 0.01  # every fold 3-12 % lower: "no lower" is rejected at the default level (p 0.0012)
    # five folds 30 % lower, one 60 % higher: not significant even at 5 %
    mixed = np.array([0.70, 0.70, 0.70, 0.70, 0.70, 1.60])
    p_mixed = paired_fold_p(_fold_summary(mixed * [1.0, 2.0, 1.5, 0.8, 1.2, 3.0]), without)
    assert p_mixed > 0.05  # (p 0.086)
    # the scale of the objectives does not matter, only their ratios
    assert paired_fold_p(_fold_summary(10 * ratios), _fold_summary([10.0] * 6)) == pytest.approx(
        paired_fold_p(_fold_summary(ratios), _fold_summary([1.0] * 6)), rel=1e-12)
    assert paired_fold_p(_fold_summary([0.5, 0.5]), _fold_summary([1.0, 1.0])) is None  # too few folds


def test_paired_run_p_pairs_each_runs_fold_mean_objective():
    from scipy.stats import t as student_t

    from hafo_id.diagnose.selection import paired_run_p, run_objectives

    # each run held out twice (one load fold, one speed fold): its objective is the mean
    per_run_without = {f"r{k}": [{"objective": 1.0 + k}, {"objective": 3.0 + k}] for k in range(8)}
    factors = np.array([0.90, 0.93, 0.97, 0.88, 0.95, 0.91, 0.99, 0.94])
    per_run_with = {f"r{k}": [{"objective": factors[k] * (1.0 + k)}, {"objective": factors[k] * (3.0 + k)}]
                    for k in range(8)}
    runs_without, runs_with = run_objectives(per_run_without), run_objectives(per_run_with)
    assert runs_without["r2"] == pytest.approx(4.0)
    d = np.log(factors)
    p = paired_run_p({"runs": runs_with}, {"runs": runs_without})
    assert p == pytest.approx(student_t.cdf(d.mean() / (d.std(ddof=1) / np.sqrt(8)), 7), rel=1e-12)
    # the same eight ratios taken as six fold ratios (the first six) give a larger p:
    # fewer pairs, fewer degrees of freedom
    d6 = d[:6]
    assert p < student_t.cdf(d6.mean() / (d6.std(ddof=1) / np.sqrt(6)), 5)
    # a run whose fold has no objective is left out of the pairs; fewer than 3 pairs: None
    per_run_with["r0"] = [{"objective": None}, {"objective": 1.0}]
    assert "r0" not in {k for k, v in run_objectives(per_run_with).items() if v is not None}
    assert paired_run_p({"runs": {"a": 0.5, "b": 0.4}}, {"runs": {"a": 1.0, "b": 1.0}}) is None
    # the criterion is a setting; an unknown name is refused with the choices
    from hafo_id.diagnose.selection import Settings
    from hafo_id.identify import IdentificationError

    assert Settings.from_config({"held_out_test": "paired_runs"}).held_out_test == "paired_runs"
    with pytest.raises(IdentificationError, match="paired_runs"):
        Settings.from_config({"held_out_test": "runs"})


def test_the_paired_route_replaces_the_bar_and_keeps_bic_and_the_prior():
    from hafo_id.diagnose.selection import Settings, earns_place
    from hafo_id.identify import IdentificationError

    # a consistent 6 % fall (p 1e-4) enters with the paired test, not with the 10 % bar
    assert earns_place(0.06, -80.0, {}, 0.10, -10.0) == (False, None)
    assert earns_place(0.06, -80.0, {}, 0.10, -10.0, p_paired=1e-4, alpha=0.01) == (True, "paired")
    # a 25 % mean fall carried by two folds of six (p 0.2) does not
    assert earns_place(0.25, -80.0, {}, 0.10, -10.0, p_paired=0.2, alpha=0.01) == (False, None)
    assert earns_place(0.06, -5.0, {}, 0.10, -10.0, p_paired=1e-4, alpha=0.01) == (False, None)  # ΔBIC
    released = {"sensor.speed_gain_error": [-4.0, -1.2]}
    assert earns_place(0.01, -50.0, released, 0.10, -10.0, p_paired=0.4, alpha=0.01) == (True, "prior")
    s = Settings.from_config({"held_out_test": "paired"})
    assert s.paired_alpha <= s.paired_alpha_to_keep
    with pytest.raises(IdentificationError, match="paired_alpha"):
        Settings.from_config({"held_out_test": "paired", "paired_alpha": 0.1, "paired_alpha_to_keep": 0.05})
    with pytest.raises(IdentificationError, match="held_out_test"):
        Settings.from_config({"held_out_test": "t"})


def test_the_drive_architecture_swaps_the_gains_and_is_chosen_by_bic():
    """``with_drive_architecture`` sets ``drive_current_mode`` and swaps the free PI
    gains for the other architecture's (their units differ); with the recorded speed
    as the input no gain is fitted and there is nothing to swap.  ``choose`` keeps the
    cascade only when its ΔBIC against the thesis's drive is at most ``max_delta_bic``."""
    from hafo_id.diagnose.jobs import baseline_spec
    from hafo_id.diagnose.selection import Settings, _drive_architecture
    from hafo_id.identify import IdentificationError
    from hafo_id.identify.transient import drive_architecture, with_drive_architecture
    from hafo_id.parameters import load_parameters

    params = load_parameters()
    spec = baseline_spec(params, None)
    assert drive_architecture(spec) == "voltage"
    cascade = with_drive_architecture(spec, "current")
    assert drive_architecture(cascade) == "current" and cascade.base.drive_current_mode == 1.0
    names = [fp.name for fp in cascade.free]
    assert "controller_kp_A_s_rad" in names and "controller_ki_A_rad" in names
    assert not any(n.endswith("_V_s_rad") or n.endswith("_V_rad") for n in names)
    assert len(cascade.free) == len(spec.free)
    back = with_drive_architecture(cascade, "voltage")
    assert [fp.name for fp in back.free] == [fp.name for fp in spec.free] and back.base.drive_current_mode == 0.0
    assert with_drive_architecture(baseline_spec(params, None, speed_input=True), "current") is None

    def fake_fit(chisqr, spec_):
        return SimpleNamespace(chisqr=chisqr, n_eff=1000.0, values={fp.key: fp.value for fp in spec_.free},
                               spec=spec_)

    thesis = fake_fit(100.0, spec)
    s = Settings.from_config({"drive_architecture": "choose"})
    for cascade_chisqr, kept in ((99.5, "voltage"), (95.0, "current"), (101.0, "voltage")):
        # ΔBIC = 1000 ln(c / 100): -5.0 (not enough), -51.3 (kept), +9.95
        fit, doc = _drive_architecture(thesis, spec, s, lambda sp, c=cascade_chisqr: fake_fit(c, sp),
                                       lambda m: None)
        assert doc["chosen"] == kept and drive_architecture(fit.spec) == kept
    fit, doc = _drive_architecture(thesis, spec, Settings(), lambda sp: fake_fit(1.0, sp), lambda m: None)
    assert fit is thesis and doc["chosen"] == "voltage"  # the default takes the thesis's drive, unfitted
    with pytest.raises(IdentificationError, match="drive_architecture"):
        Settings.from_config({"drive_architecture": "servo"})


def test_each_candidate_where_it_is_off_is_the_model_without_it():
    """``nested_start``: the extended model at its effect's off values simulates the
    model without the effect (the residuals agree to the solver's tolerance), so that a
    candidate's optimum lies no higher than the nested model's objective; a threshold
    without an off value (the drive's current limit) declares none."""
    from hafo_id.diagnose.candidates import nested_start
    from hafo_id.diagnose.selection import _extend
    from hafo_id.identify.transient import residual_vector, simulate_runs

    runs = _simulated_grid()[3:5]
    base = _baseline()
    r0 = residual_vector(simulate_runs(base, [base.u0()], runs, 1)[0], runs)
    assert nested_start("motor_torque_limit") == {}
    assert nested_start("entrained_air") == {"entrained_air.alpha": 1e-6}  # the fitted range's end
    tried = 0
    for name in candidate_parameters():
        start = nested_start(name)
        if not start:
            continue
        spec = _extend(base, name, {fp.key: fp.value for fp in base.free}, runs).with_values(start)
        r = residual_vector(simulate_runs(spec, [spec.u0()], runs, 1)[0], runs)
        assert np.max(np.abs(r - r0)) < 1e-3 * np.max(np.abs(r0)), name
        tried += 1
    assert tried >= 5


def test_a_candidate_fit_above_its_nested_model_is_restarted_where_the_effect_is_off():
    """A candidate whose best fit ends above the model without it by more than the
    slack (one deviance unit) is refitted from the effect's off values and the better
    fit kept; a fit below it, or above by less, is left alone."""
    from hafo_id.diagnose.selection import _extend, _not_above_nested

    base = _baseline()
    current = SimpleNamespace(chisqr=50.0, n_eff=1000.0, values={fp.key: fp.value for fp in base.free}, spec=base)
    extended = _extend(base, "entrained_air", current.values, [])
    calls = []

    def refit(spec):
        calls.append({fp.key: fp.value for fp in spec.free})
        return SimpleNamespace(chisqr=49.0, spec=spec)

    good = SimpleNamespace(chisqr=40.0)
    assert _not_above_nested(good, current, extended, "entrained_air", refit, []) == (good, False, None) and not calls
    # within the slack (0.4 deviance units: 1000 ln(50.02/50)): the integrator's roughness, no restart
    rough = SimpleNamespace(chisqr=50.02)
    assert _not_above_nested(rough, current, extended, "entrained_air", refit, []) == (rough, False, None) and not calls
    stuck = SimpleNamespace(chisqr=130.0)
    res, restarted, failure = _not_above_nested(stuck, current, extended, "entrained_air", refit, [])
    assert restarted and res.chisqr == 49.0 and failure is None
    assert calls[0]["entrained_air.alpha"] == 1e-6
    assert calls[0]["fluid_bulk_modulus_Pa"] == current.values["fluid_bulk_modulus_Pa"]
    worse = lambda spec: SimpleNamespace(chisqr=200.0, spec=spec)  # noqa: E731
    res, restarted, failure = _not_above_nested(stuck, current, extended, "entrained_air", worse, [])
    assert res is stuck and restarted and "optimiser failure" in failure and "also from where it is off" in failure
    errors = []
    limit = _extend(base, "motor_torque_limit", current.values, [])
    res, restarted, failure = _not_above_nested(stuck, current, limit, "motor_torque_limit", refit, errors)
    assert res is stuck and not restarted and "optimiser failure" in failure
