"""Report section of the design study: the inverse method's peak requirements, the
optimisation's feasible region, Pareto front and optimum against §4.5 of the reference
thesis, and the design figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hafo_id.report.figure_files import _figures_for
from hafo_id.report.formatting import (
    _difference_pct,
    _float,
    _n,
    fmt_int,
)
from hafo_id.report.results import Results

_DESIGN_QUANTITIES = {
    "moment_arm_m": ("moment arm", "m"), "bore_diameter_m": ("bore diameter", "m"),
    "displacement_m3_rev": ("pump displacement", "m3/rev"),
    "motor_max_speed_rpm": ("motor speed rating", "rpm"),
    "peak_motor_torque_Nm": ("peak motor torque", "N m"),
    "motor_max_torque_Nm": ("motor torque rating", "N m"),
    "peak_pressure_psi": ("peak pressure", "psi"),
    "peak_motor_speed_rpm": ("peak motor speed", "rpm"),
}


def _design_section(res: Results, build_dir: Path | None = None, stems: dict | None = None,
                    ds_filter: str | None = None, known_ids: list[str] | None = None) -> dict:
    """The design study (issue: inverse method, optimisation), from its tables, with the
    design figures (figures/design/: Figs 3.2-3.7 of the reference thesis, Pareto front)."""
    peaks = res.table("design_peak_requirements.csv")
    summary = res.design_summary()
    figs: tuple[list, list] = ([], [])
    if build_dir is not None and stems is not None:
        figs = _figures_for("design", stems, ds_filter, known_ids or [], build_dir)
    if peaks is None and summary is None and not any(figs):
        return {"ran": False, "not_run": ["The design stage has not run (no design tables)."]}
    out: dict[str, Any] = {"ran": True, "paragraphs": [], "tables": [], "figures": figs[0],
                           "figures_not_embedded": figs[1]}
    if peaks is None and summary is None:
        out["paragraphs"].append(["The design tables (tables/design_peak_requirements.csv, "
                                  "design_optimisation_summary.json) do not exist; only the design "
                                  "figures are shown."])
    if peaks is not None:
        rows = [[r["comparison"].replace("_", " "), r["configuration"],
                 r["quantity"].replace("_", " "), _n(_float(r["peak_value"]), r["unit"]),
                 fmt_int(r["gait_percent_at_peak"])]
                for r in peaks if r["comparison"] == "moment_arm"]
        out["tables"].append({"header": ["comparison", "configuration", "quantity", "peak",
                                         "gait %"],
                              "rows": rows, "align": ["left", "left", "left", "right", "right"],
                              "caption": "Peak requirements of the inverse method (eqs 2.1-2.8) on "
                                         "the gait dataset, moment arm 14 cm against 10 cm "
                                         "(tables/design_peak_requirements.csv)."})
    if summary is not None:
        fr = summary.get("feasible_region", {})
        out["paragraphs"].append([
            "Optimisation over moment arm, bore, pump displacement, motor speed and torque ratings "
            "and cracking pressure together, on the gait dataset ",
            {"code": str(summary.get("gait"))},
            ": objectives ", summary.get("objectives", {}).get("power", ""), " and ",
            summary.get("objectives", {}).get("mass", ""), ". Of ", _n(fr.get("n_samples")),
            " sampled designs ", fmt_int(fr.get("n_feasible")),
            " are feasible; the Pareto front has ",
            fmt_int(summary.get("pareto_points")), " points (tables/design_pareto.csv)."])
        tc = summary.get("thesis_constrained", {}).get("avg_battery_power_W", {})
        vs = tc.get("vs_section_4_5", {})
        if vs:
            rows = []
            for key, v in vs.items():
                label, unit = _DESIGN_QUANTITIES.get(key, (key.replace("_", " "), ""))
                rows.append([label, _n(v.get("value"), unit), _n(v.get("thesis"), unit),
                             _n(_difference_pct(v["relative_difference"]), "%")
                             if v.get("relative_difference") is not None else "—"])
            out["tables"].append({"header": ["quantity", "optimum found", "thesis §4.5",
                                             "difference"],
                                  "rows": rows, "align": ["left", "right", "right", "right"],
                                  "caption": "Constrained as the thesis was (0.5 in bore, "
                                             "0.4 cc/rev, 6000 rpm, 2000 psi), the minimum-power "
                                             "design against the §4.5 recommendations."})
        rec = summary.get("thesis_recommendation_evaluated")
        if rec:
            words = ["The §4.5 recommendation evaluated on this gait ("]
            words += [_n(rec.get("moment_arm_m"), "m"), " arm, ",
                      _n(rec.get("bore_diameter_m"), "m"),
                      " bore) needs a peak pressure of ", _n(rec.get("peak_pressure_psi"), "psi"),
                      " and a peak motor torque of ", _n(rec.get("peak_motor_torque_Nm"), "N m"),
                      "; it is ",
                      {"b": "feasible" if rec.get("feasible") else "not feasible"}]
            if not rec.get("feasible"):
                names = {"g_pressure": "the pressure rating", "g_torque": "the motor torque rating",
                         "g_speed": "the motor speed rating", "g_voltage": "the supply voltage",
                         "g_cracking": "the cracking pressure needed to extend the cylinder"}
                broken = [names[k] for k in names if (rec.get(k) or 0) > 0]
                words.append(": it exceeds " + " and ".join(broken) + " by "
                             + ", ".join(f"{100 * rec[k]:.0f} %" for k in names
                                         if (rec.get(k) or 0) > 0)
                             + " on this subject's gait, which is why the optimum moves to a "
                             "longer arm and a lower torque (docs/design-optimisation.md).")
            else:
                words.append(".")
            out["paragraphs"].append(words)
    return out
