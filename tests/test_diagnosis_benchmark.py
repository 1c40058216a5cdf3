"""The Monte-Carlo benchmark of the diagnosis (issue #13): scoring with hand-made
truths and diagnoses of known answers, and (slow) the 6-scenario workflow."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hafo_id.diagnose.benchmark import (
    benchmark_document,
    cracking_projected_Pa,
    interval95,
    proportion,
    score_scenario,
    summarise,
    whiteness_size_from,
    wilson95,
)

ROOT = Path(__file__).resolve().parents[1]


def _mech(status, registry, parameters=None):
    return {"status": status, "magnitude": 0.1, "floor": 0.05, "registry": registry,
            "parameters": parameters or {}}


def _truth(sid, mechanisms, channel_set="all"):
    base = {
        "seal_friction": _mech("neutral", ["seal_friction"], {"seal_friction.F_coulomb_N": 2.0}),
        "free_gas": _mech("neutral", ["entrained_air", "entrained_air_by_load"],
                          {"entrained_air.alpha": 1e-4}),
        "bypass_leak": _mech("absent", ["laminar_leakage"]),
        "cracking_shift": _mech("absent", ["check_valve_cracking"]),
        "pressure_transducer_lag": _mech("absent", []),
    }
    base.update(mechanisms)
    return {"id": sid, "plant_hash": "ab" * 32, "channels": ["position", "pressure_rod"],
            "channel_set": channel_set, "lift_dataset": f"lift-{sid}", "mechanisms": base}


def _diagnosis(selected, params=None, before=(0.4, 0.2), after=(0.1, 0.1), rivals=None):
    doc = {"selected_effects": selected,
           "baseline": {"metrics": {"velocity_nrmse": before[0], "pressure_nrmse": before[1]}},
           "final": {"effects": selected, "parameters": params or {},
                     "metrics": {"velocity_nrmse": after[0], "pressure_nrmse": after[1]}}}
    if rivals is not None:
        doc["rivals"] = rivals
    return doc


def test_wilson_interval_closed_form():
    # 18/20: p = 0.9, z = 1.959964; centre (0.9 + z^2/40)/(1 + z^2/20), half-width as below
    z = 1.959963984540054
    p, n = 0.9, 20
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    lo, hi = wilson95(18, 20)
    assert lo == pytest.approx(centre - half, rel=1e-12)
    assert hi == pytest.approx(centre + half, rel=1e-12)
    # the published value (e.g. statsmodels proportion_confint(18, 20, method="wilson"))
    assert (lo, hi) == pytest.approx((0.6989663547715127, 0.9721335187862318), abs=1e-9)
    assert wilson95(0, 10)[0] == 0.0 and wilson95(10, 10)[1] == pytest.approx(1.0)
    assert wilson95(0, 0) is None
    with pytest.raises(ValueError):
        wilson95(3, 2)
    assert proportion(0, 0) == {"value": None, "wilson95": None, "n": 0, "k": 0}


def test_the_cracking_truth_is_projected_onto_the_models_valve_law():
    """A plant whose cap valve obeys the model's own law (linear opening from its
    cracking pressure) projects to exactly that cracking pressure; the bundled plant's
    soft-seated poppet relieves its steady flows a few kPa from its spring's setting,
    and its projection is 0.2-1 % below that setting (the fit's pseudo-true value)."""
    from scipy.optimize import brentq

    from hafo_id.components.valves import check_valve_flow_m3_s
    from hafo_id.parameters import load_parameters

    p = load_parameters("prototype")
    crack, bore, rod = 9.1e5, 0.027, 0.0095
    a_c = math.pi * bore**2 / 4
    a_r = a_c - math.pi * rod**2 / 4

    def flow(dp):
        return check_valve_flow_m3_s(dp, crack, p.check_valve_cap_range_Pa, p.check_valve_cap_area_max_m2,
                                     p.check_valve_cap_area_leak_m2, p.valve_discharge_coefficient,
                                     p.fluid_density_kg_m3, p.orifice_transition_pressure_Pa, p.valve_smoothing)[0]

    runs = []
    for v in (0.006, 0.012, 0.024, 0.0):  # the last does not slide: left out
        p_cap = brentq(lambda x, q=(a_c - a_r) * v: flow(x) - q, crack - 1e5, crack + 1e5, xtol=1e-6) if v else crack
        runs.append({"steady": {"pressure_cap_Pa": p_cap, "velocity_m_s": v}})
    hw = {k: {"value": v} for k, v in (("bore_m", bore), ("rod_diameter_m", rod), ("cap_valve_cracking_Pa", crack),
                                        ("cap_valve_full_lift_Pa", 2.4e5))}
    doc = {"hardware": {"rig": hw}, "runs": runs}
    assert cracking_projected_Pa(doc, p) == pytest.approx(crack, abs=1.0)
    bundled = json.loads((ROOT / "tests" / "truth" / "lift-hafo-bench.json").read_text())
    spring = bundled["hardware"]["rig"]["cap_valve_cracking_Pa"]["value"]
    assert -0.01 < cracking_projected_Pa(bundled) / spring - 1.0 < -0.002


def test_interval_from_interval95_or_stderr():
    assert interval95({"value": 1.0, "stderr": 0.1, "interval95": [0.5, 1.7]}) == ([0.5, 1.7], "interval95")
    iv, src = interval95({"value": 1.0, "stderr": 0.1})
    assert src == "stderr" and iv == pytest.approx([1.0 - 0.196, 1.0 + 0.196], rel=1e-3)
    assert interval95({"value": 1.0, "stderr": None}) == (None, None)


def test_score_recall_false_claim_coverage():
    truth = _truth("mc-001", {"bypass_leak": _mech("truth", ["laminar_leakage"],
                                                   {"laminar_leakage.coefficient_m3_s_Pa": 2e-13})})
    # laminar leakage named (hit), entrained_air neutral (no claim), pressure_dependent_leakage false
    params = {"laminar_leakage.coefficient_m3_s_Pa": {"value": 2.1e-13, "stderr": 0.1e-13}}
    e = score_scenario(truth, _diagnosis(["laminar_leakage", "entrained_air", "pressure_dependent_leakage"],
                                         params), {"completed": True, "core_seconds": 30.0})
    assert e["recalled"] == {"bypass_leak": True}
    assert e["false_claims"] == ["pressure_dependent_leakage"]
    assert e["neutral"] == ["entrained_air", "entrained_air_by_load", "seal_friction"]
    assert e["error_before"] == pytest.approx(0.3) and e["error_after"] == pytest.approx(0.1)
    p = e["parameters"]["laminar_leakage.coefficient_m3_s_Pa"]
    assert p["covered"] is True and p["interval_source"] == "stderr"
    assert p["width_rel"] == pytest.approx(2 * 1.959964 * 0.1e-13 / 2e-13, rel=1e-5)
    # truth outside the interval: not covered
    params_far = {"laminar_leakage.coefficient_m3_s_Pa": {"value": 4e-13, "stderr": 0.1e-13}}
    e2 = score_scenario(truth, _diagnosis(["laminar_leakage"], params_far), {"completed": True})
    assert e2["parameters"]["laminar_leakage.coefficient_m3_s_Pa"]["covered"] is False
    assert e2["false_claims"] == []


def test_rivals_count_only_with_rivals():
    truth = _truth("mc-002", {"seal_friction": _mech("truth", ["seal_friction"])})
    rivals = [{"effects": ["seal_friction", "check_valve_cracking"], "reason": "not separable"}]
    e = score_scenario(truth, _diagnosis(["check_valve_cracking"], rivals=rivals), {"completed": True})
    assert e["recalled"] == {"seal_friction": False}
    assert e["recalled_with_rivals"] == {"seal_friction": True}
    assert e["false_claims"] == ["check_valve_cracking"]
    assert e["rivals_reported"] is True


def test_summary_rates_by_channel_and_not_completed():
    mech = {"bypass_leak": _mech("truth", ["laminar_leakage"])}
    entries = [
        score_scenario(_truth("mc-a", mech, "thesis"), _diagnosis(["laminar_leakage"]), {"completed": True}),
        score_scenario(_truth("mc-b", mech, "all"), _diagnosis([], after=(0.4, 0.2)), {"completed": True}),
        score_scenario(_truth("mc-c", mech, "all"), _diagnosis(["laminar_leakage"]), {"completed": True}),
        score_scenario(_truth("mc-d", mech, "all"), None,
                       {"completed": False, "failed_stage": "diagnosis", "error": "boom"}),
        score_scenario(_truth("mc-e", {"pressure_transducer_lag": _mech("outside_registry", [])}, "all"),
                       _diagnosis(["seal_friction", "check_valve_cracking"]), {"completed": True}),
    ]
    s = summarise(entries)
    assert s["n"] == 5 and s["completed"] == 4
    assert s["failed_by_stage"] == {"diagnosis": 1}
    r = s["recall"]["bypass_leak"]
    assert (r["k"], r["n"], r["n_not_completed"]) == (2, 3, 1)
    assert r["wilson95"] == pytest.approx(wilson95(2, 3))
    assert s["false_claim_rate"]["k"] == 1 and s["false_claim_rate"]["n"] == 4
    out = s["outside_registry"]["pressure_transducer_lag"]
    # seal_friction is neutral there: only check_valve_cracking is a claim
    assert out["any_non_neutral_claim"]["value"] == 1.0 and out["false_claim"]["value"] == 1.0
    assert (s["error"]["reduced"]["k"], s["error"]["reduced"]["n"]) == (3, 4)  # mc-b: nothing selected
    assert s["error"]["before"]["median"] == pytest.approx(0.3)
    assert s["whiteness_rejection_rate_true_structure"] is None
    doc = benchmark_document(entries, "test", "ab" * 32, "2026-01-01T00:00:00+00:00")
    by = doc["summary"]["by_channels"]
    assert by["thesis"]["recall"]["bypass_leak"]["value"] == 1.0
    assert by["all"]["recall"]["bypass_leak"]["value"] == 0.5
    assert doc["summary"]["recall_with_rivals"] == doc["summary"]["recall"]
    assert any("recall_with_rivals equals recall" in n for n in doc["notes"])
    json.dumps(doc, allow_nan=False)


def _tested(doc, baseline_rejects, final_rejects):
    doc["residual_tests"] = {"structure_remains": baseline_rejects}
    doc["unexplained"] = {"structure_remains": final_rejects}
    return doc


def test_whiteness_size_and_power(tmp_path):
    """The whiteness block on entries of known answers: power of the baseline where a
    mechanism is above its floor, of the final model where the selection left one out,
    the final model's rejections on controls; the size from the calibration file."""
    leak = {"bypass_leak": _mech("truth", ["laminar_leakage"])}
    both = {**leak, "seal_friction": _mech("truth", ["seal_friction"])}
    done = {"completed": True}
    entries = [
        # leak present and found: baseline rejected, final not
        score_scenario(_truth("mc-a", leak), _tested(_diagnosis(["laminar_leakage"]), True, False),
                       done),
        # leak present, not found: both rejected
        score_scenario(_truth("mc-b", leak), _tested(_diagnosis([]), True, True), done),
        # two present, friction left out: baseline not rejected (a miss of power), final rejected
        score_scenario(_truth("mc-c", both), _tested(_diagnosis(["laminar_leakage"]), False, True),
                       done),
        # controls: one final model rejected, one not
        score_scenario(_truth("mc-d", {}), _tested(_diagnosis([]), True, True), done),
        score_scenario(_truth("mc-e", {}), _tested(_diagnosis([]), False, False), done),
        # an older diagnosis without residual tests: counted as without tests, not as a rejection
        score_scenario(_truth("mc-f", leak), _diagnosis([]), done),
        score_scenario(_truth("mc-g", leak), None,
                       {"completed": False, "failed_stage": "diagnosis"}),
    ]
    assert entries[2]["omitted_mechanisms"] == ["seal_friction"]
    assert entries[0]["omitted_mechanisms"] == []
    assert entries[1]["baseline_structure_remains"] is True
    assert entries[5]["final_structure_remains"] is None
    calib = tmp_path / "residual_tests.json"
    calib.write_text(json.dumps({"alpha_family": 0.01, "commit": "abc1234",
                                 "whiteness_rejection_rate_true_structure": 1 / 40,
                                 "size_true_parameters": {"rate": 1 / 40, "rejected": 1, "n": 40},
                                 "size_fitted": {"rate": 0.2, "rejected": 4, "n": 20}}))
    size = whiteness_size_from(calib)
    assert (size["k"], size["n"]) == (1, 40) and size["wilson95"] == pytest.approx(wilson95(1, 40))
    assert "abc1234" in size["source"] and size["exact_structure_fitted"]["k"] == 4
    assert whiteness_size_from(tmp_path / "absent.json") is None
    s = summarise(entries, size)
    w = s["whiteness"]
    pb = w["power_baseline_mechanism_present"]  # mc-a, mc-b, mc-c tested; mc-f without tests
    assert (pb["k"], pb["n"], pb["n_without_tests"]) == (2, 3, 1)
    assert pb["wilson95"] == pytest.approx(wilson95(2, 3))
    pf = w["power_final_mechanism_omitted"]  # mc-b (leak), mc-c (friction); mc-f without tests
    assert (pf["k"], pf["n"], pf["n_without_tests"]) == (2, 2, 1)
    assert pf["by_mechanism"]["seal_friction"]["k"] == 1
    assert pf["by_mechanism"]["bypass_leak"]["n"] == 1
    ctl = w["final_rejected_on_controls"]
    assert (ctl["k"], ctl["n"]) == (1, 2)
    assert s["whiteness_rejection_rate_true_structure"] == pytest.approx(1 / 40)
    assert s["whiteness_power_omitted_mechanism"] == pytest.approx(2 / 3)
    doc = benchmark_document(entries, "test", "ab" * 32, "2026-01-01T00:00:00+00:00",
                             whiteness_size=size)
    assert "size_true_structure" not in doc["summary"]["by_channels"]["all"]["whiteness"]
    assert doc["summary"]["whiteness"]["size_true_structure"]["n"] == 40
    json.dumps(doc, allow_nan=False)
    with pytest.raises(ValueError, match="not a bench_residual_tests.py results file"):
        calib.write_text(json.dumps({"n": 3}))
        whiteness_size_from(calib)


@pytest.mark.slow
@pytest.mark.workflow
def test_six_scenarios_every_stage_completes(tmp_path):
    """The 'test' size (6 scenarios) through the benchmark's Snakefile: every stage of
    the chain completes on every scenario, and the results file and figure exist."""
    pytest.importorskip("hafo_id.bench.scenarios")
    from hafo_id.diagnose.benchmark_chain import STAGES

    snakefile = ROOT / "benchmarks" / "diagnosis_mc" / "Snakefile"
    cmd = [sys.executable, "-m", "snakemake", "-s", str(snakefile), "--cores", "2",
           "--directory", str(tmp_path), "--workflow-profile", "none", "--config", "size=test",
           f"work_dir={tmp_path / 'work'}", f"results_dir={tmp_path / 'results'}",
           f"pipeline_config={ROOT / 'config' / 'config.yaml'}"]
    # a bound on a hung job, not a speed test (benchmarks/ measure speed): the six
    # chains take 6-10 min on 2 idle cores and more beside other jobs
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=2400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads((tmp_path / "results" / "diagnosis_mc_test.json").read_text())
    assert len(doc["scenarios"]) == 6
    for e in doc["scenarios"]:
        assert e["completed"], (e["id"], e["failed_stage"], e["error"])
        assert set(STAGES) <= set(e["stages"]), e["id"]
    assert (tmp_path / "results" / "diagnosis_mc_test_confusion.png").stat().st_size > 0
    assert (tmp_path / "results" / "diagnosis_mc_test_confusion.pdf").stat().st_size > 0
    # the advice check ran on every scenario; where it refitted, on the diagnosis's own
    # objective (the rebuilt final model at the diagnosis's sum of squares)
    adv = doc["summary"]["advice_check"]
    assert adv["scenarios_failed"] == [], [e["advice_check"]["error"] for e in doc["scenarios"]]
    assert adv["scenarios_checked"] + adv["scenarios_nothing_to_check"] == 6
    for e in doc["scenarios"]:
        a = e["advice_check"]
        if a["refit"]:
            assert a["refit"]["chisqr"] == pytest.approx(a["refit"]["chisqr_diagnosis"], rel=1e-3), e["id"]
        for c in a["checks"]:
            assert c["measured"] > 0 and c["within"] == (0.5 <= c["measured"] / c["predicted"] <= 2.0)
    # the residual tests made again on the cached records (residual_retest.py) give the
    # diagnoses' own decisions, and with the estimation error taken out say how
    from hafo_id.diagnose.benchmark_advice import _diagnosis_path
    from hafo_id.diagnose.benchmark_chain import residual_tests_of_chain

    for e in doc["scenarios"]:
        (d,) = (tmp_path / "work").glob(f"*/{e['id']}-*")
        chain = json.loads((d / "chain.json").read_text())
        args = (d, chain["datasets"]["lift"], _diagnosis_path(chain, d))
        plain = residual_tests_of_chain(*args, adjust_for_fit=False)
        assert (plain["baseline"]["structure_remains"], plain["final"]["structure_remains"]) == (
            e["baseline_structure_remains"], e["final_structure_remains"]), e["id"]
        adjusted = residual_tests_of_chain(*args)["final"]
        assert adjusted["fit_adjustment"]["rank"] >= 1 and adjusted["n_tests"] == plain["final"]["n_tests"]


def test_validation_report_section_reads_results_file(tmp_path):
    from hafo_id.report.build import _benchmark_section, plain_text

    missing = _benchmark_section({"benchmark_results": str(tmp_path / "none.json")}, tmp_path)
    assert missing["ran"] is False and "has not been run" in plain_text(missing["not_run"])
    mech = {"bypass_leak": _mech("truth", ["laminar_leakage"])}
    entries = [score_scenario(_truth(f"mc-{i}", mech), _diagnosis(["laminar_leakage"] if i < 3 else []),
                              {"completed": True}) for i in range(4)]
    path = tmp_path / "diagnosis_mc.json"
    path.write_text(json.dumps(benchmark_document(entries, "full", "cd" * 32, "2026-01-02T00:00:00+00:00")))
    sec = _benchmark_section({"benchmark_results": str(path)}, tmp_path)
    assert sec["ran"] is True and sec["figure"] is None  # no figure file beside it
    text = plain_text(sec["intro"])
    assert "2026-01-02" in text and "cdcdcdcd" in text
    row = sec["recall_table"]["rows"][0]
    assert row[0] == "bypass leak" and row[1].startswith("0.75 [") and row[1].endswith("(n=4)")
    # none tested: no rows of the residual tests
    assert not any(r[0].startswith("residual tests") for r in sec["summary_table"]["rows"])
    # with residual tests: the rejection rates are rows; their size, from the calibration, in
    # the caption
    tested = [score_scenario(_truth(f"mc-{i}", mech), _tested(_diagnosis([]), True, i > 0),
                             {"completed": True}) for i in range(3)]
    size = {"value": 0.0, "wilson95": wilson95(0, 40), "n": 40, "k": 0, "source": "calibration"}
    path.write_text(json.dumps(benchmark_document(tested, "full", "cd" * 32, "2026-01-02T00:00:00+00:00",
                                                  whiteness_size=size)))
    sec = _benchmark_section({"benchmark_results": str(path)}, tmp_path)
    rows = {r[0]: r for r in sec["summary_table"]["rows"]}
    left_out = rows["residual tests reject the final model, a truth mechanism left out"]
    present = rows["residual tests reject the thesis model, a mechanism above its floor"]
    assert left_out[1].endswith("(n=3)") and present[1].startswith("1.0 [")
    assert "(n=40)" in sec["summary_table"]["caption"]


def test_the_scorer_scores_the_grouped_jackknife_from_the_fold_refits():
    """A diagnosis whose narrow profile interval misses the truth, while its fold refits
    scatter about it: the jackknife (from ``final.fold_values``, in the registry's log
    coordinate) and its union with the profile cover; the summary counts both against
    the profile on the same parameters."""
    key = "laminar_leakage.coefficient_m3_s_Pa"
    truth = _truth("mc-003", {"bypass_leak": _mech("truth", ["laminar_leakage"], {key: 2e-13})})
    doc = _diagnosis(["laminar_leakage"], {key: {"value": 2.6e-13, "stderr": 0.05e-13,
                                                 "interval95": [2.5e-13, 2.7e-13]}})
    doc["final"]["fold_values"] = {f"load {i} N": {key: v} for i, v in enumerate((1.9e-13, 2.6e-13, 3.4e-13))}
    doc["final"]["fold_values"] |= {f"speed {i} rpm": {key: v} for i, v in enumerate((2.2e-13, 2.7e-13, 2.9e-13))}
    e = score_scenario(truth, doc, {"completed": True})
    p = e["parameters"][key]
    assert p["covered"] is False and p["covered_jackknife"] is True and p["covered_union"] is True
    lo, hi = p["jackknife95"]
    assert math.log(hi / 2.6e-13) == pytest.approx(-math.log(lo / 2.6e-13))  # fitted in log
    assert p["union95"] == [lo, hi] and p["width_rel_union"] > p["width_rel"]
    s = summarise([e])["coverage95_alternatives"]
    assert s["jackknife"]["k"] == 1 and s["jackknife"]["n"] == 1 and s["union"]["profile_on_the_same"]["k"] == 0
