"""Report sections of the identification stages (motor, pump, leakage and the transient
stage, whose documents share one layout): the parameter table in the manner of lmfit's
fit report, the fit statistics, the correlations of the fit block, the stage's
tables and figures.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from hafo_id.report.figure_files import _figures_for
from hafo_id.report.formatting import (
    _code,
    _float,
    _n,
    fmt,
    fmt_int,
    fmt_text,
    unit_text,
)
from hafo_id.report.results import STAGES, Results


def _param_rows(doc: dict) -> list[list]:
    """Rows of the parameter table; FLAG marks a parameter on a bound (the fit block's
    ``on_bound``, or the entry's own), clipped to its range, or named in a flag."""
    flags = [str(f) for f in doc.get("flags") or []]
    on_bound = (doc.get("fit") or {}).get("on_bound") or {}
    rows = []
    for name, p in (doc.get("parameters") or {}).items():
        if not isinstance(p, dict):
            continue
        value, stderr, unit = p.get("value"), p.get("stderr"), p.get("unit")
        if p.get("fixed"):
            note = f"fixed ({p['fixed']}), not estimated"
        elif p.get("not_identified"):
            low = (p.get("interval95") or [None])[0]
            note = f"not identified: {p['not_identified']}" + (
                f"; the data need at least {fmt_text(fmt(low))}" if low is not None else "")
        elif stderr is None:
            note = "not estimated"
        else:
            note = ""
        mine = [f for f in flags if re.search(rf"\b{re.escape(name)}\b", f)]
        side = p.get("on_bound") or on_bound.get(name)
        if side:
            note = f"{note}; on its {side} bound" if note else f"on its {side} bound"
        flag = {"flag": "FLAG"} if mine or side or p.get("clipped") else ""
        if p.get("clipped"):
            note = f"{_clipped_note(p)}; {note}" if note else _clipped_note(p)
        if p.get("description"):
            note = f"{note}; {p['description']}" if note else str(p["description"])
        rows.append([_code(name), _n(_start(p)), _bounds_text(p), _n(value, pm=stderr),
                     _n(_rel_error(value, stderr), "%"), unit_text(unit) or "—", note, flag])
    return rows


def _start(p: dict) -> Any:
    """A parameter's starting value as its stage recorded it (``init``/``start``), else None."""
    for key in ("init", "init_value", "start"):
        if p.get(key) is not None:
            return p[key]
    return None


def _bounds_text(p: dict) -> str:
    """``[lower, upper]`` as the stage recorded them; "—" where it did not."""
    b = p.get("bounds")
    lo = p.get("lower", p.get("min", b[0] if isinstance(b, list | tuple) and len(b) == 2 else None))
    hi = p.get("upper", p.get("max", b[1] if isinstance(b, list | tuple) and len(b) == 2 else None))
    if lo is None and hi is None:
        return "—"
    return f"[{fmt_text(fmt(lo))}, {fmt_text(fmt(hi))}]"


def _rel_error(value: Any, stderr: Any) -> float | None:
    v, e = _float(value), _float(stderr)
    if v is None or e is None or v == 0:
        return None
    return 100.0 * abs(e / v)


#: correlations smaller in magnitude are not listed (lmfit's fit report: ``min_correl``)
MIN_CORRELATION = 0.1


def _correlations(doc: dict) -> list[tuple[str, str, float]]:
    """Correlations between fitted parameters: the fit block's ``correlations``
    (``{"a~b": c}``, :func:`hafo_id.identify.correlation_key`) of magnitude at least
    ``MIN_CORRELATION``, largest first."""
    from hafo_id.identify import split_correlation_key

    raw = (doc.get("fit") or {}).get("correlations") or {}
    out = [(*split_correlation_key(str(k)), float(v)) for k, v in raw.items()
           if _float(v) is not None and abs(float(v)) >= MIN_CORRELATION]
    return sorted(out, key=lambda r: -abs(r[2]))


def _fit_statistics(doc: dict) -> dict:
    """The fit statistics of a stage in the manner of lmfit's fit report; "—" for what
    the stage did not record."""
    fit = doc.get("fit") or {}
    params = [p for p in (doc.get("parameters") or {}).values() if isinstance(p, dict)]
    n_varys = fit.get("n_varys")
    if n_varys is None and params:  # a stage that did not count them: its non-fixed entries
        n_varys = sum(1 for p in params if not p.get("fixed"))
    rows = [["fitting method", fit.get("method") or "—"],
            ["converged", "—" if fit.get("success") is None
             else ("yes" if fit.get("success") else "NO")],
            ["function evaluations", fmt_int(fit.get("nfev"))],
            ["data points (n_data)", fmt_int(fit.get("n_data"))],
            ["effective data points (n_eff)", _n(fit.get("n_eff"))],
            ["variables", fmt_int(n_varys)],
            ["χ²", _n(fit.get("chisqr"))], ["reduced χ²", _n(fit.get("redchi"))],
            ["AIC", _n(fit.get("aic"))], ["BIC", _n(fit.get("bic"))]]
    return {"header": ["fit statistic", "value"], "rows": rows, "align": ["left", "left"],
            "caption": "Fit statistics as the stage recorded them (— where it did not)."}


def _clipped_note(p: dict) -> str:
    """The note of a value a stage clipped to its physical range (raw estimate kept)."""
    return (f"clipped to its physical range: raw estimate {fmt(p.get('raw_value'))}, "
            f"value used {fmt(p.get('value'))} (noise explains the difference)")


def _input_rows(doc: dict) -> list[list]:
    """Rows for the model inputs a stage took from earlier stages and loading flagged
    (``inputs`` of identified/transient.json: a pump efficiency clipped to its range)."""
    rows = []
    for name, p in (doc.get("inputs") or {}).items():
        if not isinstance(p, dict):
            continue
        note = "input from an earlier stage" + (", clipped to its physical range: "
                                                if p.get("clipped") else ": ")
        note += "; ".join(str(f) for f in p.get("flags") or [])
        rows.append([_code(name), "—", "—", _n(p.get("value")), "—",
                     unit_text(p.get("unit")) or "—", note, {"flag": "FLAG"}])
    return rows


def _stage_tables(res: Results, name: str, ds_filter: str | None) -> list[dict]:
    out = []
    if name == "leakage":
        rows = res.table("leakage_areas.csv")
        by_speed = res.table("leakage_areas_by_speed.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            # the mean of the run's own dataset (a table from before it named its dataset: by speed)
            mean = {(r.get("dataset"), _float(r["speed_command_rpm"])): r for r in (by_speed or [])}
            body = []
            for r in sorted(sel, key=lambda r: (r.get("dataset", ""),
                                                -(_float(r["speed_command_rpm"]) or 0),
                                                -(_float(r["load_lbf"]) or 0))):
                sp = _float(r["speed_command_rpm"])
                m = mean.get((r.get("dataset"), sp)) or mean.get((None, sp))
                body.append([r.get("dataset", ""), fmt_int(sp), fmt_int(r["load_lbf"]),
                             r.get("run", ""), _n(_float(r["orifice_area_m2"]), "m2"),
                             _n(_float(m["orifice_area_m2"]), "m2") if m else "—"])
            out.append({"header": ["dataset", "speed (rpm)", "load (lbf)", "run", "orifice area",
                                   "simulation area"],
                        "rows": body, "align": ["left", "right", "right", "left", "right", "right"],
                        "caption": "Table 2.4 reproduced: leakage orifice area per lift run "
                                   "(eq. 2.24) and the mean over loads at each commanded speed "
                                   "used by the simulation (tables/leakage_areas.csv, "
                                   "tables/leakage_areas_by_speed.csv)."})
        elif by_speed is not None:
            sel = [r for r in by_speed
                   if ds_filter is None or r.get("dataset") in (None, ds_filter)]
            out.append({"header": ["dataset", "speed (rpm)", "simulation area", "runs"],
                        "rows": [[r.get("dataset", ""), fmt_int(r["speed_command_rpm"]),
                                  _n(_float(r["orifice_area_m2"]), "m2"), fmt_int(r["n_runs"])]
                                 for r in sel],
                        "caption": "Mean leakage orifice area by commanded speed (Table 2.4)."})
    elif name == "pump":
        rows = res.table("pump_points.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            body = [[r.get("run", ""), _n(_float(r["speed_rpm"])), _n(_float(r["pressure_Pa"])),
                     _n(_float(r["flow_m3_s"])), _n(_float(r["torque_Nm"])),
                     _n(_float(r["eta_vol"])), _n(_float(r["eta_mech"])),
                     _n(_float(r["eta_total"]))] for r in sel]
            out.append({"header": ["run", "speed (rpm)", "pressure (Pa)", "flow (m³/s)",
                                   "torque (N·m)", "η vol", "η mech", "η total"], "rows": body,
                        "caption": f"Steady pressure plateaus ({len(body)}; "
                                   "tables/pump_points.csv)."})
    elif name == "motor":
        rows = res.table("motor_points.csv")
        if rows is not None:
            sel = [r for r in rows if ds_filter is None or r.get("dataset") == ds_filter]
            body = [[r.get("run", ""), r.get("direction", ""), fmt_int(r["speed_command_rpm"]),
                     _n(_float(r["speed_rpm"])), _n(_float(r["torque_Nm"])),
                     _n(_float(r["voltage_V"])), _n(_float(r["current_A"])),
                     _n(_float(r["efficiency"]))] for r in sel]
            out.append({"header": ["run", "dir.", "command (rpm)", "speed (rpm)", "torque (N·m)",
                                   "voltage (V)", "current (A)", "efficiency"], "rows": body,
                        "caption": f"Steady torque plateaus ({len(body)}; "
                                   "tables/motor_points.csv)."})
    return out


def _stage_sections(res: Results, name: str, doc: dict | None, ds_filter: str | None,
                    build_dir: Path, stems: dict[str, dict[str, Path]],
                    known_ids: list[str]) -> list[dict]:
    """The sections of a stage: one, or in the validation report one per dataset when
    the stage ran on several (its combined document holds only the primary's
    parameters; every dataset's own document is under ``by_dataset``)."""
    per_dataset = sorted((doc or {}).get("by_dataset") or {})
    if ds_filter is not None or len(per_dataset) < 2:
        return [_stage_section(res, name, doc, ds_filter, build_dir, stems, known_ids)]
    out = []
    for ds in per_dataset:
        own = res.stage(name, ds)
        if own is None or own.get("datasets") != [ds]:
            own = dict(doc["by_dataset"][ds])
        out.append(_stage_section(res, name, own, ds, build_dir, stems, known_ids,
                                  f"{STAGES[name]['title']} of {ds} — "
                                  f"identified/{name}/{ds}.json"))
    return out


def _stage_section(res: Results, name: str, doc: dict | None, ds_filter: str | None,
                   build_dir: Path, stems: dict[str, dict[str, Path]], known_ids: list[str],
                   title: str | None = None) -> dict:
    spec = STAGES[name]
    title = title or f"{spec['title']} — identified/{name}.json"
    base = {"name": name, "title": title, "ran": doc is not None, "figures": [],
            "figures_not_embedded": [], "flags": [], "tables": []}
    if doc is None:
        base["not_run"] = [f"The {name} stage has not run: identified/{name}.json does not exist, "
                           "so this report shows no result of it."]
        return base
    covered = [str(d) for d in doc.get("datasets", [])]
    if ds_filter is not None and ds_filter not in covered:
        base["ran"] = False
        base["not_run"] = [f"The {name} stage has run on {', '.join(covered) or 'no dataset'}, "
                           f"but not on {ds_filter}."]
        return base
    fit = doc.get("fit") or {}
    flags = [str(f) for f in doc.get("flags") or []]
    if fit and fit.get("success") is False and not any("converge" in f for f in flags):
        flags.insert(0, "fit reported success = false")
    summary: list = [f"Fitted on {', '.join(covered)} ({spec['thesis']} of the reference thesis). "]
    if fit:
        summary += [f"Method: {fit.get('method', 'not recorded')}. Converged: ",
                    {"b": "yes" if fit.get("success") else "NO"}, "; ",
                    {"num": fmt_int(fit.get("nfev"))}, " function evaluations; χ² = ",
                    _n(fit.get("chisqr")),
                    ", reduced χ² = ", _n(fit.get("redchi")), ", AIC = ", _n(fit.get("aic")),
                    ", BIC = ", _n(fit.get("bic"))]
        if fit.get("n_data") is not None:
            summary += [", ", {"num": fmt_int(fit.get("n_data"))}, " data points"]
        summary.append(".")
    base["summary"] = summary
    base["flags"] = flags
    base["parameters_table"] = {
        "header": ["parameter", "start", "bounds", "value ± std. error", "rel. error", "unit",
                   "note", "FLAG"],
        "rows": _param_rows(doc) + _input_rows(doc),
        "align": ["left", "right", "right", "right", "right", "left", "left", "center"],
        "caption": f"Parameters of the {name} stage (identified/{name}.json), as in lmfit's fit "
                   "report: start and bounds where the stage recorded them (— where it did not), "
                   "value and standard error, relative error |σ/value|; FLAG marks a parameter "
                   "named in a flag of the fit or clipped to its physical range (the note gives "
                   "the raw estimate and the value used).",
    }
    base["fit_table"] = _fit_statistics(doc)
    corr = _correlations(doc)
    base["correlations_table"] = ({
        "header": ["parameters", "correlation"],
        "rows": [[f"{a} – {b}", _n(c)] for a, b, c in corr], "align": ["left", "right"],
        "caption": "Correlations between fitted parameters that the stage recorded (as in lmfit's "
                   f"fit report, those smaller than {MIN_CORRELATION:g} in magnitude are not "
                   "listed)."} if corr else None)
    base["tables"] = _stage_tables(res, name, ds_filter)
    figs, missing = _figures_for(name, stems, ds_filter, known_ids, build_dir)
    base["figures"], base["figures_not_embedded"] = figs, missing
    return base
