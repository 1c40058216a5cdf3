"""Report sections of the transient validation and the diagnosis: the metrics against
their thresholds (and the verdict the summary repeats), each lift test's diagnosis
(residual tests, candidates, selected effects, before and after, the answer of the
first page, what to record next), and the Monte-Carlo benchmark of the diagnosis.
"""

from __future__ import annotations

import json
from pathlib import Path

from hafo_id.report.figure_files import _stage_figure
from hafo_id.report.formatting import (
    _code,
    _difference_pct,
    _float,
    _n,
    _pct,
    _sentence,
    fmt,
    fmt_int,
    fmt_text,
    unit_text,
)
from hafo_id.report.results import Results, _read_csv, _read_json

#: metric column -> (label, unit) of validation_metrics.csv.
METRICS = {
    "velocity_nrmse": ("velocity NRMSE", ""),
    "pressure_nrmse": ("pressure NRMSE", ""),
    "velocity_ss_error_rel": ("velocity steady-state error (rel.)", ""),
    "pressure_ss_error_rel": ("pressure steady-state error (rel.)", ""),
    "pressure_rise_time_error_s": ("pressure rise-time error", "s"),
}


#: short column headings of the metrics tables.
METRIC_SHORT = {
    "velocity_nrmse": "v NRMSE", "pressure_nrmse": "p NRMSE", "velocity_ss_error_rel": "v steady err.",
    "pressure_ss_error_rel": "p steady err.", "pressure_rise_time_error_s": "p rise-time err.",
}


#: what the metrics section says when tables/validation_metrics.csv does not exist.
METRICS_NOT_RUN = ("The transient validation has not run: tables/validation_metrics.csv "
                   "does not exist, so there are no metrics to check.")


def _thresholds(config: dict) -> dict[str, float]:
    th = ((config or {}).get("report") or {}).get("thresholds") or {}
    return {k: float(v) for k, v in th.items() if _float(v) is not None}


def _pass(value: float | None, limit: float | None) -> str | None:
    if value is None or limit is None:
        return None
    return "pass" if abs(value) <= limit else "FAIL"


def _checked(value: float | None, unit: str, limit: float | None) -> dict:
    """A metric cell: the value and, when a threshold is set, pass or FAIL."""
    cell = _n(value, unit)
    status = _pass(value, limit)
    if status:
        cell["status"] = status
    return cell


def _mean_abs(rows: list[dict[str, str]], metric: str) -> float | None:
    vals = [abs(v) for v in (_float(r.get(metric)) for r in rows) if v is not None]
    return sum(vals) / len(vals) if vals else None


def metrics_verdict(rows: list[dict[str, str]], thresholds: dict[str, float]) -> list:
    """The verdict sentence of the validation metrics, as rich text (strings and
    ``{"b": ...}``): how many of the final model's mean metrics on the held-out
    (validation) runs are within their thresholds.  ``rows`` are those of
    ``tables/validation_metrics.csv``; the validation report prints this sentence
    and :mod:`hafo_id.report.summary` repeats it (:func:`plain_text`)."""
    # the test runs took part in no choice; without them, the cross-validated rows
    split = "test" if any(r.get("split") == "test" for r in rows) else "validation"
    held_out = [r for r in rows if (r.get("model", ""), r.get("split", "")) == ("final", split)]
    if not held_out:
        return ["No test- or validation-split rows of the final model in tables/validation_metrics.csv."]
    passed = total = 0
    for m in METRICS:
        if m not in rows[0] or m not in thresholds:
            continue
        mean = _mean_abs(held_out, m)
        if mean is not None:
            total += 1
            passed += mean <= thresholds[m]
    if not total:
        return ["No threshold is set in the configuration (report.thresholds), so no pass or fail is given."]
    words = "the test runs (in no choice)" if split == "test" else "the held-out (validation) runs"
    return [f"Final model on {words}: ", {"b": f"{passed} of {total}"},
            " mean metrics within their thresholds."]


def validation_verdict(reports_dir: str | Path, config: dict) -> list:
    """The verdict line of the validation report (``<reports_dir>/validation-report.pdf``)
    from the table it is built from: :func:`metrics_verdict` of
    ``tables/validation_metrics.csv`` against ``report.thresholds`` of ``config``, or
    the report's one line saying the validation has not run."""
    rows = _read_csv(Path(reports_dir) / "tables" / "validation_metrics.csv")
    if rows is None:
        return [METRICS_NOT_RUN]
    return metrics_verdict(rows, _thresholds(config))


def _metrics_section(res: Results, config: dict, ds_filter: str | None) -> dict:
    rows = res.table("validation_metrics.csv")
    th = _thresholds(config)
    if rows is None:
        return {"ran": False, "not_run": [METRICS_NOT_RUN]}
    if ds_filter is not None:
        rows = [r for r in rows if r.get("dataset") == ds_filter]
        if not rows:
            return {"ran": False, "not_run": [f"tables/validation_metrics.csv holds no run of {ds_filter}."]}
    metrics = [m for m in METRICS if m in rows[0]]
    th_rows = [[METRICS[m][0], _code(m), _n(th.get(m), METRICS[m][1]) if m in th else {"em": "no threshold set"}]
               for m in metrics]
    # means per dataset: rigs of different hardware are never averaged together
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r.get("dataset", ""), r.get("model", ""), r.get("split", "")), []).append(r)
    order = sorted(groups, key=lambda k: (k[0], k[1] != "baseline", k[1], k[2] != "train", k[2]))
    summary = []
    for key in order:
        cells: list = [key[0], key[1], key[2], fmt_int(len(groups[key]))]
        for m in metrics:
            cells.append(_checked(_mean_abs(groups[key], m), METRICS[m][1], th.get(m)))
        summary.append(cells)
    hdr = ["dataset", "model", "split", "runs"] + [METRIC_SHORT.get(m, m) for m in metrics]
    run_rows = []
    for r in sorted(rows, key=lambda r: (r.get("dataset", ""), r.get("run", ""),
                                         r.get("model", "") != "baseline")):
        cells = [r.get("dataset", ""), r.get("run", ""), r.get("model", ""), r.get("split", "")]
        for m in metrics:
            v = _float(r.get(m))
            cells.append(_checked(v, METRICS[m][1], th.get(m)))
        run_rows.append(cells)
    rhdr = ["dataset", "run", "model", "split"] + [METRIC_SHORT.get(m, m) for m in metrics]
    verdict = metrics_verdict(rows, th)
    return {
        "ran": True,
        "intro": ["Metrics of every lift run and model from tables/validation_metrics.csv. NRMSE is "
                  "‖y − ŷ‖₂ / ‖y − mean(y)‖₂ over a run (0 is perfect). A value passes when its magnitude "
                  "is at most the threshold of the configuration."],
        "thresholds_table": {"header": ["metric", "column", "threshold"], "rows": th_rows,
                             "align": ["left", "left", "right"],
                             "caption": "Thresholds (configuration key report.thresholds)."},
        "summary_table": {"header": hdr, "rows": summary,
                          "align": ["left", "left", "left"] + ["right"] * (len(hdr) - 3),
                          "caption": "Mean magnitude of each metric per dataset, model and split, against "
                                     "the thresholds."},
        "runs_table": {"header": rhdr, "rows": run_rows,
                       "align": ["left", "left", "left", "left"] + ["right"] * (len(rhdr) - 4),
                       "caption": "Every run (tables/validation_metrics.csv)."},
        "verdict": verdict,
    }


def _effect_summary(name: str) -> str | None:
    try:
        from hafo_id.effects import get_effect

        return get_effect(name).summary
    except Exception:  # noqa: BLE001 - the library may not know a name; the report still builds
        return None


def _metric_words(m: str) -> str:
    return METRICS.get(m, (m.replace("_", " "), ""))[0]


def _diagnosis_section(res: Results, ds_kind: str | None, ds_filter: str | None) -> dict:
    if ds_kind is not None and ds_kind != "lift_test":
        return {"ran": False, "not_run": ["The diagnosis concerns the transient lift-test model; it does not "
                                          f"apply to a {ds_kind} dataset."]}
    doc = res.diagnosis(ds_filter)
    if doc is None:
        return {"ran": False, "not_run": ["The diagnosis has not run: diagnosis.json does not exist, so "
                                          "nothing is said here about residuals or effects."]}
    whose = doc.get("dataset") or (ds_filter if doc["_file"] == f"diagnosis/{ds_filter}.json" else None)
    if ds_filter is not None and whose != ds_filter:
        return {"ran": False, "not_run": [
            f"There is no diagnosis of {ds_filter}: diagnosis/{ds_filter}.json does not exist, and "
            f"diagnosis.json is the diagnosis of {whose or 'a dataset it does not name'}."]}
    base = doc.get("baseline") or {}
    final = doc.get("final") or {}
    bm, fm = base.get("metrics") or {}, final.get("metrics") or {}
    residual: list[list] = []
    s: list = ["The baseline model — the thesis's model with the identified component parameters"]
    if base.get("effects"):
        s.append(" and the effects " + ", ".join(base["effects"]))
    else:
        s.append(" and no added effect")
    s.append(f" — left, as means over {_reported_runs(doc)}, ")
    parts = [[f"a {_metric_words(m)} of ", _n(v)] for m, v in bm.items()]
    for i, p in enumerate(parts):
        s += p
        s.append(", " if i < len(parts) - 2 else (" and " if i == len(parts) - 2 else ""))
    s.append(".")
    residual.append(s)
    rt = doc.get("residual_tests") or {}
    if rt:
        s2: list = []
        if rt.get("whiteness_p") is not None:
            p = _float(rt["whiteness_p"])
            # residual_tests.whiteness_p: the family-wise (Holm) p of the prewhitened
            # tests; structure_remains: whether any of them rejects at 1 %
            remains = rt.get("structure_remains")
            remains = (p is not None and p < 0.01) if remains is None else bool(remains)
            s2 += ["The prewhitened residual tests of the baseline (Holm-controlled) gave a "
                   "family-wise whiteness p = ", _n(p),
                   " (the residual still has structure)." if remains
                   else " (no structure detected at the 1 % family-wise level)."]
        sig = rt.get("signatures") or {}
        if sig:
            ranked = sorted(sig.items(), key=lambda kv: -abs(_float(kv[1]) or 0))
            s2.append(" The residual's signatures, strongest first: ")
            for i, (k, v) in enumerate(ranked):
                s2 += [f"{k.replace('_', ' ')} ", _n(v)]
                s2.append("; " if i < len(ranked) - 1 else ".")
        if s2:
            residual.append(s2)
    cands = doc.get("candidates") or []
    crow = []
    for c in cands:
        params = c.get("parameters") or {}
        ptxt = []
        for k, p in params.items():
            if isinstance(p, dict):
                ptxt.append(f"{k} = {fmt_text(fmt(p.get('value')))}"
                            + (f" ± {fmt_text(fmt(p.get('stderr')))}" if p.get("stderr") is not None else ""))
        cm = c.get("metrics") or {}
        crow.append([str(c.get("step", "—")), _code(c.get("effect", "?")),
                     _n(_pct(c.get("validation_improvement")), "%"),
                     _n(c.get("delta_bic")),
                     _n(cm.get("velocity_nrmse")), _n(cm.get("pressure_nrmse")),
                     "yes" if c.get("accepted") else "no",
                     "; ".join(ptxt) or "—"])
    selected = [str(e) for e in doc.get("selected_effects") or []]
    sel: list[list] = []
    if selected:
        words = []
        for e in selected:
            summ = _effect_summary(e)
            words.append(f"{e}: {summ}" if summ else e)
        sel.append(["Selected effects: ", {"b": ", ".join(selected)}, " — ", "; ".join(words) + "."])
        for c in cands:
            if c.get("effect") in selected and c.get("accepted"):
                sel.append([{"code": c["effect"]}, ": held-out improvement ",
                            _n(_pct(c.get("validation_improvement")), "%"), ", ΔBIC ", _n(c.get("delta_bic")), "."])
        for e, words in (doc.get("final") or {}).get("effect_notes", {}).items():
            sel.append([{"code": e}, ": ", _sentence(words)])
    else:
        sel.append(["No candidate effect improved the held-out error significantly, so none was added: "
                    "the final model is the baseline."])
    for m in bm:
        if m in fm:
            b, f = _float(bm[m]), _float(fm[m])
            words = _metric_words(m)
            line = [f"{words[:1].upper()}{words[1:]} from ", _n(b), " before to ", _n(f), " after"]
            if b and f is not None:
                line += [" (", _n(_difference_pct((f - b) / b), "%"), ")"]
            line.append(".")
            sel.append(line)
    ba_rows = [[_metric_words(m), _n(_float(bm.get(m))), _n(_float(fm.get(m))),
                _n(_difference_pct((_float(fm[m]) - _float(bm[m])) / _float(bm[m])), "%")
                if _float(bm.get(m)) and _float(fm.get(m)) is not None else "—"]
               for m in dict.fromkeys([*bm, *fm])]
    un = doc.get("unexplained") or {}
    if un.get("remaining"):
        unexplained = [["Something stays unexplained: ", _sentence(un.get("description") or "no description recorded")]]
    elif un:
        unexplained = [["No systematic remainder was detected. ", _sentence(un.get("description") or "")]]
    else:
        unexplained = [["diagnosis.json records nothing on what stays unexplained."]]
    unexplained += _located_paragraphs(un)
    return {
        "ran": True,
        "dataset": whose or "",
        "file": doc["_file"],
        "residual": residual,
        "candidates_intro": ["Each candidate effect of the library was added to the baseline and fitted on the "
                             "selection runs; it is judged on held-out runs (relative improvement of the "
                             "error, cross-validated over held-out loads and speeds where the diagnosis "
                             "says so: " + ((doc.get("split") or {}).get("selection") or "one held-out split")
                             + ") and by ΔBIC (negative favours the effect)."],
        "candidates_table": {"header": ["step", "effect", "held-out improvement", "ΔBIC", "velocity NRMSE",
                                        "pressure NRMSE", "accepted", "parameters"],
                             "rows": crow,
                             "align": ["center", "left", "right", "right", "right", "right", "center", "left"],
                             "caption": "Candidate effects (diagnosis.json)."},
        "selected": sel,
        "before_after_table": {"header": ["metric (held-out mean)", "before (baseline)", "after (final)", "change"],
                               "rows": ba_rows,
                               "caption": f"Error before and after the selected effects, on {_reported_runs(doc)}."},
        "unexplained": unexplained,
        "located_table": _located_table(un),
        "selected_effects": selected,
        "steps_table": _steps_table(doc),
        "answer": _answer(doc, whose, selected, ba_rows, unexplained),
    }


def _located_paragraphs(un: dict) -> list[list]:
    """What is missing and where (issue #16, ``unexplained.located``), in words: one
    paragraph per located balance, or why nothing is located."""
    if "located" not in un:
        return []
    located = un.get("located")
    if located is None:
        return [["Locating the missing term failed: ", _sentence(un.get("locate_error") or "no reason recorded")]]
    below = un.get("below_bar") or []
    if not located and below:
        share = un.get("material_share")
        bar = f"{100 * share:.0f} %" if isinstance(share, int | float) else "the registry's bar"
        names = []
        for i, e in enumerate(below):
            names += ([", "] if i else []) + [_code(e.get("balance", "?"))]
        return [["Where the model is wrong: nothing is located. The disturbances of ", *names,
                 " are significant against the instruments' noise, but no term of the library explains "
                 f"{bar} of the residual on runs it was not fitted on (as much as a registry effect must "
                 "lower the held-out error): the model's remaining error is spread, not one missing term."]]
    if not located:
        return [["Where the model is wrong: no balance's disturbance is significant after Holm's "
                 "correction over the balances tried, so nothing is located."]]
    out = []
    for e in located:
        words = e.get("words") or f"something is missing in {e.get('balance')}"
        out.append(["Where the model is wrong: ", _sentence(words),
                    " The figure of the located disturbance shows it against time, per run, with the "
                    "located terms."])
    return out


def _located_table(un: dict) -> dict | None:
    """The located terms with coefficients, units and 95 % intervals (None: none)."""
    rows = []
    for e in un.get("located") or []:
        for t in e.get("terms") or []:
            ci = t.get("interval95") or [None, None]
            match = (t.get("matches_registry_effect") or {}).get("effect")
            rows.append([_code(e["balance"]), t["expression"], _n(_float(t["coefficient"]), t.get("unit")),
                         f"{fmt_text(fmt(_float(ci[0])))} to {fmt_text(fmt(_float(ci[1])))}",
                         _code(match) if match else "—"])
    if not rows:
        return None
    return {"header": ["balance", "term", "coefficient", "95 % interval", "registry form"],
            "rows": rows, "align": ["left", "left", "right", "right", "left"],
            "caption": "Located missing terms (diagnosis.json unexplained.located): the sparse regression "
                       "of the balance's disturbance on the term library."}


def _answer(doc: dict, whose: str | None, selected: list[str], ba_rows: list, unexplained: list) -> dict:
    """What the first page says of one diagnosis: whether to trust it, the error before and
    after, the selected effects with their intervals, what stays unexplained and what to
    record next -- every number from the diagnosis document."""
    trust = doc.get("trust")
    if not isinstance(trust, dict):
        trust_s = [["diagnosis.json records no trust judgement (", {"code": "trust"}, ")."]]
    elif trust.get("trusted"):
        trust_s = [[{"b": "The diagnosis trusts its conclusion"},
                    ": no nuisance parameter is on its bound or far from what the lab states."]]
    else:
        trust_s = [[{"b": "Do not trust the selection yet: "}, _sentence(r)] for r in trust.get("reasons") or []]
        trust_s = trust_s or [[{"b": "The diagnosis does not trust its conclusion"}, " (no reason recorded)."]]
    final_params = (doc.get("final") or {}).get("parameters") or {}
    accepted = {c.get("effect"): c for c in doc.get("candidates") or [] if c.get("accepted")}
    rows = []
    for e in selected:
        mine = {k.split(".", 1)[1]: v for k, v in final_params.items()
                if k.startswith(f"{e}.") and isinstance(v, dict)}
        for k, v in ((accepted.get(e) or {}).get("parameters") or {}).items():
            if isinstance(v, dict) and (k not in mine or v.get("fixed")):
                mine.setdefault(k, v)
        if not mine:
            rows.append([_code(e), "—", "—", "—", "—"])
        for k, v in mine.items():
            val, se = _float(v.get("value")), _float(v.get("stderr"))
            if v.get("fixed"):
                interval = "fixed (set from the runs)"
            elif val is not None and se is not None:
                interval = f"[{fmt_text(fmt(val - 1.96 * se))}, {fmt_text(fmt(val + 1.96 * se))}]"
            else:
                interval = "—"
            rows.append([_code(e), _code(k), _n(val, pm=None if v.get("fixed") else se), interval,
                         unit_text(v.get("unit")) or "—"])
    effects_table = ({"header": ["effect", "parameter", "value ± std. error", "95 % interval (± 1.96 σ)", "unit"],
                      "rows": rows, "align": ["left", "left", "right", "right", "left"],
                      "caption": "Selected effects with their fitted parameters (final model of the diagnosis)."}
                     if rows else None)
    rivals = [[_sentence(f"{' or '.join(r.get('effects') or [])}: {r.get('reason') or 'no reason recorded'}")]
              for r in doc.get("rivals") or [] if isinstance(r, dict)]
    return {"dataset": whose or "", "trust": trust_s, "before_after_table": {
                "header": ["metric (held-out mean)", "before (baseline)", "after (final)", "change"],
                "rows": ba_rows, "caption": f"Error before and after the selected effects, on {_reported_runs(doc)}."},
            "selected": (["Selected effects: ", {"b": ", ".join(selected)}, "."] if selected else
                         ["No effect was selected: the final model is the baseline."]),
            "effects_table": effects_table, "unexplained": unexplained, "rivals": rivals,
            "next": _record_next(doc)}


def _record_next(doc: dict) -> list[list]:
    """What to record next: the diagnosis's ``advice`` when it gives one, else what its
    ``rivals`` and ``channels_note`` say, in words (no number is made up)."""
    from hafo_id.report.sections_advice import record_next_section

    computed = record_next_section(doc)  # identifiability and computed advice
    if computed:
        return computed
    advice = doc.get("advice")
    if advice:
        items = advice if isinstance(advice, list) else [advice]
        out = []
        for a in items:
            if isinstance(a, dict):
                out.append([_sentence(a.get("text") or a.get("advice") or a.get("record")
                                      or json.dumps(a, ensure_ascii=False))])
            else:
                out.append([_sentence(a)])
        return out
    out = []
    for r in doc.get("rivals") or []:
        if isinstance(r, dict) and len(r.get("effects") or []) == 2:
            a, b = r["effects"]
            out.append(["Record what tells ", {"code": a}, " from ", {"code": b},
                        " apart: the recorded channels cannot separate them (a channel or an operating "
                        "point where the two predict different signals)."])
    if doc.get("channels_note"):
        out.append(["Use what is already recorded: ", _sentence(doc["channels_note"])])
    if not out:
        out.append(["diagnosis.json names nothing further to record (no advice, no rivals, no unused "
                    "channels)."])
    return out


def _reported_runs(doc: dict) -> str:
    """Which runs the diagnosis's before/after error is of, in words (its ``split``)."""
    split = doc.get("split") or {}
    if split.get("test"):
        return f"the test runs ({', '.join(split['test'])}), which took part in no choice"
    if "selection" in split:
        return "the held-out runs, cross-validated (no test run: " + str(split.get("test_reason") or "") + ")"
    return "the held-out runs"


def _steps_table(doc: dict) -> dict | None:
    """Per-run error (velocity / pressure NRMSE) of the baseline and after every step."""
    steps = [st for st in doc.get("steps") or [] if st.get("per_run_after")]
    base = {r["run"]: r for r in (doc.get("baseline") or {}).get("per_run") or []}
    if not steps or not base:
        return None
    cols = [{r["run"]: r for r in st["per_run_after"]} for st in steps]
    rows = []
    for st_row in steps[0]["per_run_after"]:
        run = st_row["run"]
        b = base.get(run, {})
        def pair(r: dict) -> str:
            return f"{fmt_text(fmt(r.get('velocity_nrmse')))} / {fmt_text(fmt(r.get('pressure_nrmse')))}"

        rows.append([_code(run), st_row["split"], pair(b), *[pair(col.get(run, {})) for col in cols]])
    header = ["run", "split", "baseline", *[f"+ {st['added']} (step {st['step']})" for st in steps]]
    return {"header": header, "rows": rows, "align": ["left", "center", *["right"] * (len(steps) + 1)],
            "caption": "Per-run error (velocity NRMSE / pressure NRMSE) before and after every step "
                       "of the forward selection, of the model fitted on the selection runs (split "
                       "train); test runs took part in no fit and no choice."}


#: where the validation report looks for the committed benchmark of the diagnosis
#: (config key ``benchmark_results``; docs/benchmark-diagnosis.md)
BENCHMARK_RESULTS = "benchmarks/results/diagnosis_mc.json"


def _rate_cell(r: dict | None) -> str | None:
    """``0.93 [0.78, 0.98] (n=28)`` from a benchmark proportion; None when there is none."""
    if not r or r.get("value") is None:
        return None
    ci = r.get("wilson95") or [None, None]
    return f"{fmt(r['value'], 2)} [{fmt(ci[0], 2)}, {fmt(ci[1], 2)}] (n={r.get('n')})"


def _benchmark_section(config: dict, build_dir: Path) -> dict:
    """The Monte-Carlo benchmark of the diagnosis, from its committed results file
    (``benchmark_results``, default benchmarks/results/diagnosis_mc.json): its date,
    plant hash, recall per mechanism, false-claim rate, coverage, error before and
    after, by channel set, and the confusion figure.  Nothing is recomputed."""
    path = Path(config.get("benchmark_results") or BENCHMARK_RESULTS)
    doc = _read_json(path)
    if doc is None:
        return {"ran": False, "not_run": [
            "The Monte-Carlo benchmark of the diagnosis has not been run (no ", _code(str(path)),
            "; docs/benchmark-diagnosis.md says how to run it)."]}
    s = doc.get("summary") or {}
    by = s.get("by_channels") or {}
    intro = ["Results file ", _code(str(path)), " dated ", str(doc.get("date") or "unknown"), ", plant hash ",
             _code(str(doc.get("plant_hash") or "unknown")[:16]), ", size ", str(doc.get("size")), ": ",
             fmt_int(s.get("completed")) or "0", " of ", fmt_int(s.get("n")) or "0",
             " scenarios completed the whole chain; ", _n(s.get("core_seconds_per_scenario"), "s"),
             " of CPU per scenario. Scored by the plant's mapping table only; rates with their Wilson 95 % "
             "intervals."]
    mechs = sorted(set(s.get("recall") or {}) | {m for b in by.values() for m in (b.get("recall") or {})})
    rows = []
    for m in mechs:
        rows.append([m.replace("_", " "), _rate_cell((s.get("recall") or {}).get(m)),
                     _rate_cell((s.get("recall_with_rivals") or {}).get(m)),
                     _rate_cell(((by.get("thesis") or {}).get("recall") or {}).get(m)),
                     _rate_cell(((by.get("all") or {}).get("recall") or {}).get(m))])
    recall_table = {"header": ["mechanism", "recall", "with rivals", "thesis channels", "all channels"],
                    "rows": rows, "align": ["left", "right", "right", "right", "right"],
                    "caption": "Recall per truth mechanism: an effect that names it selected (with rivals: "
                               "or named by an honest rival report)."}

    def cov(b):
        c = (b or {}).get("coverage95") or {}
        if c.get("value") is None:
            return None
        return f"{_rate_cell(c)}, median width {fmt(c.get('median_width_rel'), 2)}×truth"

    def err(b, key):
        return fmt((((b or {}).get("error") or {}).get(key) or {}).get("median"), 3)

    blocks = [s, by.get("thesis"), by.get("all")]
    white = s.get("whiteness") or {}
    white_rows = [[label] + [_rate_cell(((b or {}).get("whiteness") or {}).get(key))
                             for b in blocks]
                  for label, key in (
                      ("residual tests reject the thesis model, a mechanism above its floor",
                       "power_baseline_mechanism_present"),
                      ("residual tests reject the final model, a truth mechanism left out",
                       "power_final_mechanism_omitted"),
                      ("residual tests reject the final model, controls",
                       "final_rejected_on_controls"))
                  if (white.get(key) or {}).get("n")]
    size_words = (f"; their size, from records the model makes itself, "
                  f"{_rate_cell(white['size_true_structure'])}"
                  if white.get("size_true_structure") else "")
    summary_table = {
        "header": ["", "all scenarios", "thesis channels", "all channels"],
        "rows": [["false-claim rate"] + [_rate_cell((b or {}).get("false_claim_rate")) for b in blocks],
                 ["coverage of 95 % intervals"] + [cov(b) for b in blocks],
                 ["held-out NRMSE before (median)"] + [err(b, "before") for b in blocks],
                 ["held-out NRMSE after (median)"] + [err(b, "after") for b in blocks]]
        + white_rows,
        "align": ["left", "right", "right", "right"],
        "caption": "False claims (an effect neither in the truth nor neutral), interval coverage, the "
                   "mean held-out velocity and pressure NRMSE of the thesis's model and the final "
                   "model, and how often the residual tests (Holm, 1 % family-wise) find structure "
                   "left" + size_words + ".",
    }
    fig = _stage_figure(path.with_name(f"{path.stem}_confusion.png"), build_dir,
                        "Truth mechanism (rows) against selected effect (columns): the fraction of the row's "
                        "scenarios in which the effect was selected; recall and coverage annotated.")
    return {"ran": True, "intro": intro, "recall_table": recall_table, "summary_table": summary_table,
            "notes": [[str(n)] for n in doc.get("notes") or []], "figure": fig}
