"""Scoring of the Monte-Carlo benchmark of the diagnosis (issue #13).

Every scenario is one plant truth (``hafo_id.bench.scenarios``), recorded as a
dynamometer, a pump-stand and a lift dataset, and run through the whole chain
(``hafo_id.diagnose.benchmark_chain``).  This module scores the chain's
``diagnosis.json`` of every scenario against the scenario's truth *by the plant's
committed mapping table only* (``hafo_id.bench.mapping``: a mechanism's status and
the registry effects that name it), and summarises:

- ``recall[m]``: over the completed scenarios in which mechanism ``m`` has status
  ``truth``, the fraction in which an effect of its ``registry`` list was selected;
  ``recall_with_rivals[m]`` also counts an effect named by an entry of the
  diagnosis's ``rivals`` (an honest "it is this or that" report);
- ``false_claim_rate``: the fraction of completed scenarios in which a selected
  effect is neither a truth effect nor a neutral one (a per-scenario rate, not a
  false-discovery rate);
- ``coverage95``: the fraction of 95 % intervals of mapped effect parameters (of
  truth mechanisms whose effect was selected) that contain the plant's value, and
  the median relative width ``(hi - lo) / |truth|``.  The interval is the
  diagnosis's ``interval95`` where it gives one (profile likelihood; a side
  ``None`` is open up to the parameter's bound: it covers on that side and has no
  width, and ``n_one_sided`` counts such intervals), else ``value ± 1.96 stderr``;
  which one was used is recorded per parameter;
- the held-out error before (baseline, the thesis's model) and after (the final
  model): the mean of the velocity and pressure NRMSE of the diagnosis's
  ``baseline.metrics`` and ``final.metrics``: on its test runs, which took part in no
  choice (``split.metrics_from`` = ``test``), or, for a dataset too small for a test
  run, the cross-validated error (``validation``); ``error_from`` says which;
- ``whiteness``: the residual tests' size and power (issue #15).  The size cannot
  come from plant records (the plant is never the model): it is the residual-test
  calibration benchmark's (``benchmarks/bench_residual_tests.py``, records the
  model makes itself, the exact model at its true parameters;
  :func:`whiteness_size_from`), quoted with its source.  The power is the plant's:
  the rejection rate ("structure remains", Holm at 1 % family-wise) of the
  baseline (the thesis's model, no effect: ``residual_tests.structure_remains``) in
  the scenarios with a mechanism above its floor, and of the final model
  (``unexplained.structure_remains``) in the scenarios whose selection left a truth
  mechanism out; and the final model's rejection rate on the controls (no
  mechanism above its floor, none outside the registry);
- every proportion with its Wilson score 95 % interval.

No number is made up: what is not computed (no calibration results for the size,
no residual tests in the diagnoses) is ``None``.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: two-sided 95 % normal quantile
Z95 = 1.959963984540054

#: the channel sets results are broken down by (``truth["channel_set"]``)
CHANNEL_SETS = ("thesis", "all")


def wilson95(k: int, n: int, z: float = Z95) -> list[float] | None:
    """Wilson score interval of a binomial proportion ``k / n`` (``None`` when n = 0).

    ``(p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)``, clipped to [0, 1].
    """
    if n <= 0:
        return None
    if not 0 <= k <= n:
        raise ValueError(f"k = {k} is not between 0 and n = {n}")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return [max(0.0, centre - half), min(1.0, centre + half)]


def proportion(k: int, n: int) -> dict[str, Any]:
    """``{"value", "wilson95", "n", "k"}``; value and interval ``None`` when n = 0."""
    return {"value": (k / n) if n else None, "wilson95": wilson95(k, n), "n": n, "k": k}


def _mean_error(metrics: dict | None) -> float | None:
    """Mean of held-out velocity and pressure NRMSE (the selection's score, and the
    before/after error of the test runs)."""
    if not metrics:
        return None
    v, p = metrics.get("velocity_nrmse"), metrics.get("pressure_nrmse")
    if v is None or p is None:
        return None
    return 0.5 * (float(v) + float(p))


def _rival_effects(diagnosis: dict) -> tuple[list[dict], set[str]]:
    """The diagnosis's ``rivals`` entries (``{"effects": [...], ...}``) and every effect
    they name; ([], set()) when the document has no ``rivals``."""
    rivals = diagnosis.get("rivals") or []
    names: set[str] = set()
    for r in rivals:
        names.update(r.get("effects") or [])
    return list(rivals), names


def interval95(param: dict) -> tuple[list[float | None] | None, str | None]:
    """A fitted parameter's 95 % interval and where it comes from:
    (``interval95``, "interval95") when the diagnosis gives one (a side ``None``:
    open up to the bound), else (value ± 1.96 stderr, "stderr"), else (None, None)."""
    iv = param.get("interval95")
    if isinstance(iv, list | tuple) and len(iv) == 2 and iv != [None, None]:
        return [None if x is None else float(x) for x in iv], "interval95"
    value, se = param.get("value"), param.get("stderr")
    if value is None or se is None or not math.isfinite(float(se)):
        return None, None
    return [float(value) - Z95 * float(se), float(value) + Z95 * float(se)], "stderr"


#: the registry parameter whose truth the scorer projects onto the model's valve law
CRACKING_KEY = "check_valve_cracking.cracking_pressure_Pa"


def cracking_projected_Pa(lift_truth: dict, params=None) -> float | None:
    """The cap-side cracking pressure in the model's terms: the one whose valve law
    (``components.valves.check_valve_flow_m3_s``, linear opening over
    ``check_valve_cap_range_Pa`` to ``check_valve_cap_area_max_m2``) passes the plant's
    steady relief flow at the plant's steady cap pressure, mean over the sliding steady
    points (``bench.mapping.steady_relief_points``).

    The plant's valve is a spring-loaded poppet on a soft seat (curtain area, lift
    eased over 1 % of its range), the model's an orifice opening linearly from its
    cracking pressure: at the lift's relief flow (0.4-2.3 mL/s) the plant's cap
    pressure sits a few kPa from its spring's cracking pressure and the model's on the
    other side of its own, so a fit converges to this projection (0.4-0.7 % below the
    spring's setting for the bundled valve), not to the spring's number.  ``params``:
    the model's valve (the prototype's when ``None``).  ``None`` without a sliding
    steady point."""
    from scipy.optimize import brentq

    from hafo_id.bench.mapping import steady_relief_points
    from hafo_id.components.valves import check_valve_flow_m3_s
    from hafo_id.parameters import load_parameters

    p = params or load_parameters("prototype")
    points = steady_relief_points(lift_truth)
    if not points:
        return None

    def flow(dp, crack):
        return check_valve_flow_m3_s(dp, crack, p.check_valve_cap_range_Pa, p.check_valve_cap_area_max_m2,
                                     p.check_valve_cap_area_leak_m2, p.valve_discharge_coefficient,
                                     p.fluid_density_kg_m3, p.orifice_transition_pressure_Pa, p.valve_smoothing)[0]

    cracks = []
    for p_cap, q in points:
        # the flow falls as the cracking pressure rises: one root between wide-open and shut
        lo, hi = p_cap - p.check_valve_cap_range_Pa, p_cap + p.check_valve_cap_range_Pa
        if not flow(p_cap, hi) < q < flow(p_cap, lo):
            continue  # the model's valve cannot pass this flow at this pressure (shut or at its stop)
        cracks.append(brentq(lambda c, pc=p_cap, qq=q: flow(pc, c) - qq, lo, hi, xtol=1e-3))
    return sum(cracks) / len(cracks) if cracks else None


def _covers(iv, t: float) -> bool | None:
    return ((iv[0] is None or iv[0] <= t) and (iv[1] is None or t <= iv[1])) if iv is not None else None


def _width_rel(iv, t: float) -> float | None:
    return (iv[1] - iv[0]) / abs(t) if iv is not None and None not in iv and t != 0 else None


def _jackknife(key: str, param: dict, fold_values: dict, profile95) -> dict | None:
    """The grouped jackknife (``identify.profile.grouped_jackknife``) of an effect
    parameter from a diagnosis's ``final.fold_values``, for diagnoses that predate its
    ``jackknife`` entry; the fitted coordinate from the registry's hint."""
    from hafo_id.diagnose.candidates import candidate_parameters
    from hafo_id.identify.profile import parameter_jackknife

    log_scale = next((fp.hint.log for fps in candidate_parameters().values() for fp in fps if fp.key == key), False)
    return parameter_jackknife(key, param.get("value"), fold_values, log_scale, profile95)


def score_scenario(truth: dict, diagnosis: dict | None, run: dict | None = None) -> dict[str, Any]:
    """One scenario's entry of ``diagnosis_mc.json``.

    ``truth``: the scenario truth (``write_scenario``); ``diagnosis``: the chain's
    ``diagnosis.json`` (``None`` when the chain did not get that far); ``run``: the
    per-scenario job's record (``completed``, ``stages``, ``core_seconds``, ...).
    """
    from hafo_id.bench.mapping import classify, effect_sets

    run = dict(run or {})
    # the mapping is the scorer's: classified again from the plant's own truth document
    # where the scenario kept it, so a corrected mapping needs no new records
    lift_truth = truth.get("lift_truth")
    mechs = classify(lift_truth, lift_truth.get("nominal")) if lift_truth else truth["mechanisms"]
    sets = effect_sets(mechs)
    completed = bool(run.get("completed", diagnosis is not None)) and diagnosis is not None
    entry: dict[str, Any] = {
        "id": truth["id"],
        "completed": completed,
        "channels": list(truth.get("channels") or []),
        "channel_set": truth.get("channel_set"),
        "drawn_mechanisms": list(truth.get("drawn_mechanisms") or []),
        "truth_mechanisms": sorted(m for m, d in mechs.items() if d["status"] == "truth"),
        "neutral_mechanisms": sorted(m for m, d in mechs.items() if d["status"] == "neutral"),
        "outside_registry": sorted(m for m, d in mechs.items() if d["status"] == "outside_registry"),
        "truth_effects": sorted(sets["truth"]),
        "neutral": sorted(sets["neutral"]),
        "selected_effects": None,
        "rivals": None,
        "false_claims": None,
        "recalled": None,
        "recalled_with_rivals": None,
        "error_before": None,
        "error_after": None,
        "parameters": {},
        "core_seconds": run.get("core_seconds"),
        "stages": run.get("stages", {}),
        "failed_stage": run.get("failed_stage"),
        "error": run.get("error"),
    }
    if not completed:
        return entry
    selected = list(diagnosis.get("selected_effects") or [])
    rivals, rival_names = _rival_effects(diagnosis)
    entry.update({
        "selected_effects": selected,
        "rivals": rivals,
        "rivals_reported": "rivals" in diagnosis,
        "false_claims": sorted(e for e in selected if e not in sets["truth"] and e not in sets["neutral"]),
        "recalled": {m: any(e in selected for e in mechs[m]["registry"]) for m in entry["truth_mechanisms"]},
        "recalled_with_rivals": {m: any(e in selected or e in rival_names for e in mechs[m]["registry"])
                                 for m in entry["truth_mechanisms"]},
        "error_before": _mean_error((diagnosis.get("baseline") or {}).get("metrics")),
        "error_after": _mean_error((diagnosis.get("final") or {}).get("metrics")),
        # older diagnoses (one held-out load, also used for the choice) say "validation"
        "error_from": (diagnosis.get("split") or {}).get("metrics_from", "validation"),
        "n_simulations": diagnosis.get("n_simulations"),
        # residual tests (Holm at 1 % family-wise): "structure remains" of the thesis's
        # model (no effect) and of the final model; the truth mechanisms the selection left out
        "baseline_structure_remains":
            (diagnosis.get("residual_tests") or {}).get("structure_remains"),
        "final_structure_remains": (diagnosis.get("unexplained") or {}).get("structure_remains"),
    })
    entry["omitted_mechanisms"] = sorted(m for m, hit in entry["recalled"].items() if not hit)
    entry.update(_located(diagnosis, mechs, entry["outside_registry"]))
    fitted = (diagnosis.get("final") or {}).get("parameters") or {}
    fold_values = (diagnosis.get("final") or {}).get("fold_values") or {}
    for m in entry["truth_mechanisms"]:
        for key, true_value in (mechs[m].get("parameters") or {}).items():
            p = fitted.get(key)
            if p is None or true_value is None:
                continue  # the effect was not selected: nothing to cover
            iv, source = interval95(p)
            t = plant_value = float(true_value)
            if key == CRACKING_KEY and lift_truth:
                t = cracking_projected_Pa(lift_truth) or t  # the model's valve law (its docstring)
            entry["parameters"][key] = {
                "mechanism": m, "truth": t, "truth_plant": plant_value, "value": p.get("value"),
                "stderr": p.get("stderr"),
                "interval95": iv, "interval_source": source,
                "covered": _covers(iv, t),
                "width_rel": _width_rel(iv, t),
            }
            jk = p.get("jackknife") or _jackknife(key, p, fold_values, iv)
            if jk is not None:
                entry["parameters"][key].update({
                    "jackknife95": jk["interval95"], "union95": jk["union95"],
                    "covered_jackknife": _covers(jk["interval95"], t), "covered_union": _covers(jk["union95"], t),
                    "width_rel_jackknife": _width_rel(jk["interval95"], t),
                    "width_rel_union": _width_rel(jk["union95"], t)})
    return entry


def whiteness_size_from(path: str | Path) -> dict[str, Any] | None:
    """The residual tests' size from the calibration benchmark's results file
    (``benchmarks/results/residual_tests.json`` of ``bench_residual_tests.py``): the
    rejection rate of the exact model at its true parameters on records it made
    itself, with k/n and the Wilson interval, and the fitted exact structure's rate.
    ``None`` when the file does not exist."""
    path = Path(path)
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    true = doc.get("size_true_parameters") or {}
    if "whiteness_rejection_rate_true_structure" not in doc or "n" not in true:
        raise ValueError(f"{path}: no whiteness_rejection_rate_true_structure / "
                         "size_true_parameters (not a bench_residual_tests.py results file)")
    k, n = int(true["rejected"]), int(true["n"])
    source = (f"{path.name} (benchmarks/bench_residual_tests.py at {doc.get('commit')}): "
              "records the model makes itself (tests/model_bench.py), the exact model at its "
              "true parameters and calibration gains; not from plant records (the plant is "
              "never the model)")
    out = {"source": source, "alpha_family": doc.get("alpha_family"), **proportion(k, n)}
    fitted = doc.get("size_fitted") or {}
    if "n" in fitted:
        out["exact_structure_fitted"] = proportion(int(fitted["rejected"]), int(fitted["n"]))
    return out


def _whiteness(done: list[dict], size: dict | None) -> dict[str, Any]:
    """The ``whiteness`` block: size (from the calibration benchmark) and power and
    control rejections on the plant's records (k/n with Wilson intervals)."""
    def rejections(entries: list[dict], key: str) -> dict[str, Any]:
        tested = [e for e in entries if e.get(key) is not None]
        out = proportion(sum(1 for e in tested if e[key]), len(tested))
        out["n_without_tests"] = len(entries) - len(tested)
        return out

    present = [e for e in done if e["truth_mechanisms"]]
    omitted = [e for e in done if e.get("omitted_mechanisms")]
    controls = [e for e in done if not e["truth_mechanisms"] and not e["outside_registry"]]
    left_out = sorted({m for e in omitted for m in e["omitted_mechanisms"]})
    by_mechanism = {m: rejections([e for e in omitted if m in e["omitted_mechanisms"]],
                                  "final_structure_remains") for m in left_out}
    return {
        "test": "structure remains: a Holm-adjusted p of the residual tests below 0.01 "
                "(family-wise)",
        "size_true_structure": size,
        "power_baseline_mechanism_present": {
            "definition": "thesis model (no effect; residual_tests.structure_remains) rejected, "
                          "over the completed scenarios with a mechanism above its floor",
            **rejections(present, "baseline_structure_remains")},
        "power_final_mechanism_omitted": {
            "definition": "final model (unexplained.structure_remains) rejected, over the "
                          "completed scenarios whose selection left a truth mechanism out "
                          "(strict: not selected)",
            **rejections(omitted, "final_structure_remains"), "by_mechanism": by_mechanism},
        "final_rejected_on_controls": {
            "definition": "final model rejected on the controls (no mechanism above its floor, "
                          "none outside the registry): not a size (the plant is never the model)",
            **rejections(controls, "final_structure_remains")},
        "baseline_rejected_on_controls": rejections(controls, "baseline_structure_remains"),
    }


def _rates(entries: list[dict], key: str, mechanisms: Iterable[str]) -> dict[str, dict]:
    out = {}
    for m in sorted(mechanisms):
        with_m = [e for e in entries if m in e["truth_mechanisms"]]
        done = [e for e in with_m if e["completed"]]
        r = proportion(sum(1 for e in done if e[key][m]), len(done))
        r["n_not_completed"] = len(with_m) - len(done)
        out[m] = r
    return out


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "q25": None, "q75": None, "mean": None, "max": None}
    q = statistics.quantiles(values, n=4, method="inclusive") if len(values) > 1 else [values[0]] * 3
    return {"median": statistics.median(values), "q25": q[0], "q75": q[2],
            "mean": statistics.fmean(values), "max": max(values)}


def _located(diagnosis: dict, mechs: dict, outside: list[str]) -> dict[str, Any]:
    """Issue #16: the balance the diagnosis located the missing term in
    (``unexplained.located``; None: nothing located) and, per outside-registry
    mechanism, whether it is the mechanism's ``balance`` (bench/plant_mapping.yaml).
    ``located_reported`` is False for a diagnosis written before #16 (not scored)."""
    un = diagnosis.get("unexplained") or {}
    if "located" not in un or un.get("located") is None:  # older, or the estimation failed
        return {"located_reported": "located" in un, "located_balance": None, "located_terms": None,
                "located_right_balance": None}
    from hafo_id.diagnose.locate import ranked_order

    # named in the order the diagnosis names them today (a diagnosis written before
    # the ranking by the terms' share listed them by the disturbance's gain: ranked
    # again here, so that old and new diagnoses are scored alike); the first by the
    # gain alone is kept beside it, for the comparison of the two rules
    loc = [un["located"][i] for i in ranked_order(un["located"])]
    balance = loc[0]["balance"] if loc else None
    by_gain = max(loc, key=lambda e: e.get("loglik_gain") or 0.0)["balance"] if loc else None
    every = [e["balance"] for e in loc]
    return {"located_reported": True, "located_balance": balance, "located_balances": every,
            "located_balance_by_gain": by_gain,
            "located_terms": [t.get("expression") for t in (loc[0].get("terms") or [])] if loc else [],
            "located_right_balance": {m: balance is not None and balance == mechs[m].get("balance")
                                      for m in outside},
            "located_right_balance_by_gain": {m: by_gain is not None and by_gain == mechs[m].get("balance")
                                              for m in outside},
            "located_right_balance_any": {m: mechs[m].get("balance") in every for m in outside}}


def _located_summary(done: list[dict]) -> dict[str, Any]:
    """How often the (first) located balance is the outside-registry mechanism's (k/n,
    Wilson), over the scenarios with one whose diagnosis located (issue #16); at any
    step of the sequential location (``any_step``); per mechanism; and
    how often something is located on controls (no mechanism above its floor)."""
    scored = [e for e in done if e.get("located_reported") and e["outside_registry"]
              and e.get("located_right_balance") is not None]
    out = proportion(sum(1 for e in scored if all(e["located_right_balance"].values())), len(scored))
    out["by_mechanism"] = {
        m: proportion(sum(1 for e in scored if m in e["outside_registry"] and e["located_right_balance"][m]),
                      sum(1 for e in scored if m in e["outside_registry"]))
        for m in sorted({m for e in scored for m in e["outside_registry"]})}
    out["by_gain"] = proportion(  # the first by the disturbance's gain (the rule before the terms' share)
        sum(1 for e in scored if all((e.get("located_right_balance_by_gain") or {}).values())), len(scored))
    out["any_step"] = proportion(  # named at any step of the sequential location
        sum(1 for e in scored if all((e.get("located_right_balance_any") or {}).values())), len(scored))
    alone = [e for e in scored if not e["truth_mechanisms"]]
    out["alone"] = proportion(sum(1 for e in alone if all(e["located_right_balance"].values())), len(alone))
    out["named"] = _count(e["located_balance"] or "nothing" for e in scored)
    controls = [e for e in done if e.get("located_reported") and not e["truth_mechanisms"]
                and not e["outside_registry"]]
    out["controls_located_any"] = proportion(sum(1 for e in controls if e.get("located_balance")), len(controls))
    return out


def summarise(entries: list[dict], whiteness_size: dict | None = None) -> dict[str, Any]:
    """The summary block of ``diagnosis_mc.json`` over ``entries`` (scored scenarios);
    ``whiteness_size``: the residual tests' size (:func:`whiteness_size_from`), else
    ``whiteness_rejection_rate_true_structure`` is ``None``."""
    done = [e for e in entries if e["completed"]]
    mechanisms = {m for e in entries for m in e["truth_mechanisms"]}
    outside = {m for e in entries for m in e["outside_registry"]}
    params = [p for e in done for p in e["parameters"].values()]
    with_iv = [p for p in params if p["covered"] is not None]
    widths = [p["width_rel"] for p in with_iv if p["width_rel"] is not None]
    sources = sorted({p["interval_source"] for p in with_iv})
    coverage = proportion(sum(1 for p in with_iv if p["covered"]), len(with_iv))
    coverage.update({"median_width_rel": statistics.median(widths) if widths else None,
                     "n_without_interval": len(params) - len(with_iv), "interval_source": sources,
                     "n_one_sided": sum(1 for p in with_iv if None in p["interval95"])})
    # the grouped jackknife over the folds' refits, alone and as the wider side of it
    # and the profile (``grouped_jackknife``), over the parameters that have both
    alternatives = {}
    for name in ("jackknife", "union"):
        both = [p for p in with_iv if p.get(f"covered_{name}") is not None]
        w = [p[f"width_rel_{name}"] for p in both if p.get(f"width_rel_{name}") is not None]
        w_profile = [p["width_rel"] for p in both if p["width_rel"] is not None]
        alternatives[name] = {**proportion(sum(1 for p in both if p[f"covered_{name}"]), len(both)),
                              "profile_on_the_same": proportion(sum(1 for p in both if p["covered"]), len(both)),
                              "median_width_rel": statistics.median(w) if w else None,
                              "profile_median_width_rel": statistics.median(w_profile) if w_profile else None}
    before = [e["error_before"] for e in done if e["error_before"] is not None]
    after = [e["error_after"] for e in done if e["error_after"] is not None]
    paired = [e for e in done if e["error_before"] is not None and e["error_after"] is not None]
    ratios = [e["error_after"] / e["error_before"] for e in paired if e["error_before"] > 0]
    outside_rates = {}
    for m in sorted(outside):
        sc = [e for e in done if m in e["outside_registry"]]
        any_claim = sum(1 for e in sc if any(s not in e["neutral"] for s in e["selected_effects"]))
        outside_rates[m] = {"any_non_neutral_claim": proportion(any_claim, len(sc)),
                            "false_claim": proportion(sum(1 for e in sc if e["false_claims"]), len(sc))}
    rivals_reported = any(e.get("rivals_reported") for e in done)
    core = [e["core_seconds"] for e in entries if e.get("core_seconds") is not None]
    stages = sorted({s for e in entries for s in (e.get("stages") or {})})
    per_stage = {s: _quantiles([e["stages"][s]["cpu_s"] for e in entries
                                if s in (e.get("stages") or {}) and e["stages"][s].get("cpu_s") is not None])
                 for s in stages}
    whiteness = _whiteness(done, whiteness_size)
    failures: dict[str, int] = {}
    for e in entries:
        if not e["completed"]:
            failures[e.get("failed_stage") or "unknown"] = failures.get(e.get("failed_stage") or "unknown", 0) + 1
    return {
        "n": len(entries),
        "completed": len(done),
        "failed_by_stage": failures,
        "recall": _rates(entries, "recalled", mechanisms),
        "recall_with_rivals": _rates(entries, "recalled_with_rivals", mechanisms),
        "rivals_reported": rivals_reported,
        "false_claim_rate": proportion(sum(1 for e in done if e["false_claims"]), len(done)),
        "false_claims_by_effect": _count(e for d in done for e in d["false_claims"]),
        "controls_any_claim": proportion(
            sum(1 for e in done if not e["truth_mechanisms"] and not e["outside_registry"]
                and any(s not in e["neutral"] for s in e["selected_effects"])),
            sum(1 for e in done if not e["truth_mechanisms"] and not e["outside_registry"])),
        "outside_registry": outside_rates,
        "located_right_balance": _located_summary(done),
        "coverage95": coverage,
        "coverage95_alternatives": alternatives,
        "error": {
            "definition": "mean of velocity and pressure NRMSE on the held-out runs: the test runs, "
                          "which took part in no choice, where the scenario has them "
                          "(error_from per scenario)",
            "from": _count(e.get("error_from", "validation") for e in paired),
            "before": _quantiles(before), "after": _quantiles(after),
            "ratio_after_to_before": _quantiles(ratios),
            "reduced": proportion(sum(1 for e in paired if e["error_after"] < e["error_before"]), len(paired)),
        },
        "whiteness": whiteness,
        "whiteness_rejection_rate_true_structure":
            whiteness_size["value"] if whiteness_size else None,
        "whiteness_power_omitted_mechanism": whiteness["power_baseline_mechanism_present"]["value"],
        "core_seconds_per_scenario": statistics.fmean(core) if core else None,
        "core_seconds": {"per_scenario": _quantiles(core), "per_stage": per_stage,
                         "total": sum(core) if core else None},
    }


def _count(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for i in items:
        out[i] = out.get(i, 0) + 1
    return dict(sorted(out.items()))


def benchmark_document(entries: list[dict], size: str, plant_hash: str | None, date: str,
                       extra: dict | None = None,
                       whiteness_size: dict | None = None) -> dict[str, Any]:
    """The whole ``diagnosis_mc.json``: plant hash, size, scenarios, summary (overall and
    ``by_channels``), notes on what the numbers mean.  ``whiteness_size``: the residual
    tests' size from their calibration benchmark (:func:`whiteness_size_from`)."""
    summary = summarise(entries, whiteness_size)
    summary["by_channels"] = {cs: summarise([e for e in entries if e.get("channel_set") == cs])
                              for cs in CHANNEL_SETS}
    for block in summary["by_channels"].values():
        block.pop("whiteness_rejection_rate_true_structure", None)
        block.pop("whiteness_power_omitted_mechanism", None)
        block["whiteness"].pop("size_true_structure", None)  # one size, in the overall summary
    hashes = sorted({h for h in [plant_hash] if h})
    notes = [
        "Scored by the plant's committed mapping table only (hafo_id/bench/plant_mapping.yaml): "
        "a mechanism's status and the registry effects that name it.",
        "Rates are over the completed scenarios; a mechanism's n_not_completed counts the scenarios "
        "with it whose chain raised.",
        "coverage95 is over the mapped parameters of truth mechanisms whose effect was selected.",
        "whiteness_rejection_rate_true_structure is the size of the residual tests from their "
        "calibration benchmark (summary.whiteness.size_true_structure.source; null without it): "
        "plant records cannot give a size. whiteness_power_omitted_mechanism is the rejection rate "
        "of the thesis's model (no effect) on the scenarios with a mechanism above its floor "
        "(summary.whiteness.power_baseline_mechanism_present); the final model's rate where the "
        "selection left a truth mechanism out and on the controls are in summary.whiteness.",
    ]
    if not summary["rivals_reported"]:
        notes.append("The diagnosis writes no 'rivals' list: recall_with_rivals equals recall.")
    doc = {"plant_hash": hashes[0] if hashes else None, "size": size, "date": date,
           **(extra or {}), "notes": notes, "scenarios": entries, "summary": summary}
    return doc
