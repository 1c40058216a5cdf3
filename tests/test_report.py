"""PDF reports: they build, open, carry every section, and print the pipeline's numbers.

The processed tree is real ingestion output of the small example datasets; the
identified/*.json, tables/*.csv, diagnosis.json and stage figures are TEST
FIXTURES written below in the results contract's layout (docs/outputs.md) -- the
numbers are the reference thesis's Table 2.4 and made-up fit results, chosen so
that formatting is exercised (scientific notation, negative values, null stderr,
a flagged parameter).  The tests check that the report prints what those files
hold, formatted by the one formatter, and never something else.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from examples import write_examples

from hafo_id.io.ingest import ingest
from hafo_id.report.build import (
    build_dataset_report,
    build_validation_report,
    figure_stage,
    fmt,
    fmt_text,
    unit_text,
)

pypdf = pytest.importorskip("pypdf")
pytest.importorskip("typst")

CONFIG = {
    "raw_dir": "raw",
    "processed_dir": "p",
    "reports_dir": "r",
    "report": {"thresholds": {"velocity_nrmse": 0.2, "pressure_nrmse": 0.2,
                              "pressure_rise_time_error_s": 0.25}},
}

#: Table 2.4 of the reference thesis: (speed rpm, load lbf, orifice area m2).
TABLE_2_4 = [
    (2000, 105, 1.40e-7), (2000, 80, 1.37e-7), (2000, 55, 1.38e-7),
    (1400, 105, 1.09e-7), (1400, 80, 1.05e-7), (1400, 55, 1.025e-7),
    (800, 105, 6.6e-8), (800, 80, 5.8e-8), (800, 55, 4.8e-8),
]
#: the "simulation area" column (fixture value per speed, as the stage would write it).
BY_SPEED = {2000: 1.39e-7, 1400: 1.0e-7, 800: 6.0e-8}

PROV = {"raw_sha256": {}, "package_version": "0.1.0", "config": {}}

DIAGNOSIS = {
    "dataset": "lift-example",
    "baseline": {"effects": [], "metrics": {"velocity_nrmse": 0.3127, "pressure_nrmse": 0.2249},
                 "per_run": [{"run": "s0800_l080", "split": "validation", "velocity_nrmse": 0.3371,
                              "pressure_nrmse": 0.2283}]},
    "steps": [{"step": 1, "added": "seal_friction",
               "per_run_after": [{"run": "s0800_l080", "split": "validation", "velocity_nrmse": 0.0777,
                                  "pressure_nrmse": 0.0444}]}],
    "residual_tests": {"whiteness_p": 1.2e-9, "signatures": {"load": 0.81, "velocity_sign": 0.12}},
    "candidates": [
        {"effect": "seal_friction", "parameters": {"F_coulomb_N": {"value": 25.3, "stderr": 3.1}},
         "metrics": {"velocity_nrmse": 0.0812, "pressure_nrmse": 0.0534},
         "validation_improvement": 0.7403, "delta_bic": -812.4, "accepted": True},
        {"effect": "entrained_air", "parameters": {"gas_fraction": {"value": 0.0021, "stderr": None}},
         "metrics": {"velocity_nrmse": 0.3011, "pressure_nrmse": 0.2102},
         "validation_improvement": 0.031, "delta_bic": 4.7, "accepted": False},
    ],
    "selected_effects": ["seal_friction"],
    "final": {"effects": ["seal_friction"], "metrics": {"velocity_nrmse": 0.0812, "pressure_nrmse": 0.0534}},
    "unexplained": {"remaining": True,
                    "description": "a 40 ms lag of the pressure rise at the lightest load"},
}


def _write_csv(path: Path, header: list[str], rows: list[list]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def _figure(path_png: Path, caption: str | None = None) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 2.5))
    ax = fig.subplots()
    ax.plot([0, 1, 2], [0, 1, 0.5])
    path_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path_png, dpi=80)
    fig.savefig(path_png.with_suffix(".pdf"))
    if caption:
        path_png.with_name(path_png.stem + ".caption.txt").write_text(caption)


def populate(root: Path, with_transient: bool = True, with_diagnosis: bool = True) -> tuple[Path, Path]:
    raw, processed, reports = root / "raw", root / "p", root / "r"
    write_examples(raw)
    for folder in sorted(raw.iterdir()):
        ingest(folder, processed / folder.name)
    hashes = {ds: json.loads((processed / ds / "ingest.json").read_text())["raw_sha256"]
              for ds in ("dyno-example", "pump-example", "lift-example")}
    ident = processed / "identified"
    ident.mkdir(parents=True)
    fit = {"method": "lmfit least_squares", "success": True, "nfev": 57, "chisqr": 41.2,
           "redchi": 1.07, "aic": -1523.3, "bic": -1490.8, "n_data": 42, "n_varys": 3}
    (ident / "motor.json").write_text(json.dumps({
        "stage": "motor", "datasets": ["dyno-example"],
        "parameters": {
            "torque_constant": {"value": 0.0357, "stderr": None, "unit": "N m/A", "fixed": "datasheet"},
            "resistance": {"value": 0.6214, "stderr": 0.0123, "unit": "ohm"},
            "friction_viscous": {"value": 2.31e-6, "stderr": 4.2e-7, "unit": "N m s/rad"},
            "current_limit": {"value": 3.01, "stderr": None, "unit": "A"},
        },
        "fit": {**fit, "correlations": {"resistance~friction_viscous": -0.934,
                                "resistance~current_limit": 0.04},
                "on_bound": {"current_limit": "upper"}},
        "provenance": {**PROV, "raw_sha256": hashes["dyno-example"]},
        "flags": ["current_limit on its upper bound (3.01 A)"],
    }))
    (ident / "pump.json").write_text(json.dumps({
        "stage": "pump", "datasets": ["pump-example"],
        "parameters": {"eta_vol": {"value": 0.9912, "stderr": 0.0021, "unit": "1"},
                       "eta_mech": {"value": 0.7046, "stderr": 0.0113, "unit": "1"}},
        "fit": {**fit, "success": False, "nfev": 2000},
        "provenance": {**PROV, "raw_sha256": hashes["pump-example"]},
        "flags": ["fit did not converge: maximum number of function evaluations"],
    }))
    (ident / "leakage.json").write_text(json.dumps({
        "stage": "leakage", "datasets": ["lift-example"],
        "parameters": {f"orifice_area_{s}rpm": {"value": a, "stderr": a * 0.04, "unit": "m2"}
                       for s, a in BY_SPEED.items()},
        "fit": {**fit, "method": "eq. 2.24 per run, mean over loads"},
        "provenance": {**PROV, "raw_sha256": hashes["lift-example"]},
    }))
    if with_transient:
        (ident / "transient.json").write_text(json.dumps({
            "stage": "transient", "datasets": ["lift-example"],
            "parameters": {"controller_gain": {"value": 12.7, "stderr": 0.9, "unit": "1"},
                           "bulk_modulus_eff": {"value": 1.52e9, "stderr": 8.0e7, "unit": "Pa"}},
            "fit": fit, "provenance": {**PROV, "raw_sha256": hashes["lift-example"]},
        }))
    tables = reports / "tables"
    _write_csv(tables / "leakage_areas.csv", ["dataset", "run", "speed_command_rpm", "load_lbf", "orifice_area_m2"],
               [["lift-example", f"s{s:04d}_l{lo:03d}", s, lo, a] for s, lo, a in TABLE_2_4])
    _write_csv(tables / "leakage_areas_by_speed.csv", ["speed_command_rpm", "orifice_area_m2", "n_runs"],
               [[s, a, 3] for s, a in BY_SPEED.items()])
    _write_csv(tables / "pump_points.csv",
               ["dataset", "run", "speed_rpm", "pressure_Pa", "flow_m3_s", "torque_Nm", "power_out_W",
                "eta_vol", "eta_mech", "eta_total"],
               [["pump-example", "speed_0459", 459.2, 6.89e5, 3.03e-6, 0.0245, 2.09, 0.991, 0.70, 0.694]])
    _write_csv(tables / "motor_points.csv",
               ["dataset", "run", "direction", "speed_command_rpm", "speed_rpm", "torque_Nm", "voltage_V",
                "current_A", "power_out_W", "efficiency"],
               [["dyno-example", "cw_0900", "cw", 900, 897.1, 0.0353, 24.0, 1.19, 3.31, 0.116]])
    metrics = ["velocity_nrmse", "pressure_nrmse", "velocity_ss_error_rel", "pressure_ss_error_rel",
               "pressure_rise_time_error_s"]
    rows = []
    for i, (s, lo, _a) in enumerate(TABLE_2_4):
        split = "validation" if i % 3 == 1 else "train"
        run = f"s{s:04d}_l{lo:03d}"
        rows.append(["lift-example", run, "baseline", split, 0.31, 0.22, -0.042, 0.031, 0.31])
        rows.append(["lift-example", run, "final", split, 0.081, 0.053, -0.004, 0.002, 0.041])
    _write_csv(tables / "validation_metrics.csv", ["dataset", "run", "model", "split", *metrics], rows)
    if with_diagnosis:
        (reports / "diagnosis.json").write_text(json.dumps(DIAGNOSIS))
    figs = reports / "figures"
    _figure(figs / "fig3_15_leakage_velocity_800rpm.png",
            "Piston velocity at 800 rpm commanded, model and measurement (test fixture).")
    _figure(figs / "pump_efficiency.png")
    _figure(figs / "transient_pressure_lift-example.png", "Rod-side pressure, lift-example (test fixture).")
    for rpm in (1400, 2000, 800):  # written out of order: the report orders them by speed
        _figure(figs / f"validation-velocity-lift-example-{rpm}rpm.png", f"Velocity fixture at {rpm} rpm.")
    _figure(figs / "design" / "fig3_3_pump.png")  # no caption file: the writer's caption is used
    return processed, reports


def pdf_text(path: Path) -> str:
    reader = pypdf.PdfReader(path)
    return "\n".join(p.extract_text() for p in reader.pages)


def squash(s: str) -> str:
    return re.sub(r"\s+", "", s)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    processed, reports = populate(root)
    val = build_validation_report(processed, reports, CONFIG, reports / "validation-report.pdf")
    lift = build_dataset_report(processed, reports, "lift-example", CONFIG, reports / "datasets" / "lift-example.pdf")
    dyno = build_dataset_report(processed, reports, "dyno-example", CONFIG, reports / "datasets" / "dyno-example.pdf")
    gait = build_dataset_report(processed, reports, "gait-example", CONFIG, reports / "datasets" / "gait-example.pdf")
    return {"root": root, "processed": processed, "reports": reports, "validation": val,
            "lift": lift, "dyno": dyno, "gait": gait}


# ---------------------------------------------------------------- formatting (fast)
@pytest.mark.parametrize(("x", "s"), [
    (1.39e-7, "1.39e-7"), (1.025e-7, "1.02e-7"), (0.31, "0.310"), (74.03, "74.0"), (-812.4, "-812"),
    (2000.0, "2.00e3"), (999.6, "1.00e3"), (0.001, "0.00100"), (0.000999, "9.99e-4"), (0.0, "0"),
    (1.52e9, "1.52e9"), (None, None), (float("nan"), None),
])
def test_fmt_three_significant_digits(x, s):
    assert fmt(x) == s


def test_fmt_text_and_units():
    assert fmt_text("1.39e-7") == "1.39×10−7"
    assert fmt_text("-812") == "−812"
    assert unit_text("m2") == "m²" and unit_text("m3/s") == "m³/s"
    assert unit_text("N m/A") == "N·m/A" and unit_text("ohm") == "Ω" and unit_text("1") == ""


def test_figure_stage_from_file_names():
    assert figure_stage("fig3_15_velocity_800rpm") == "leakage"
    assert figure_stage("fig3_18_pressure") == "transient"
    assert figure_stage("pump_efficiency") == "pump"
    assert figure_stage("diagnosis-residuals") == "diagnosis"
    assert figure_stage("fig3_2_piston") is None


# ---------------------------------------------------------------- the PDFs
SECTIONS = ["The answer", "Data overview", "Identified parameters", "Comparison figures",
            "Validation metrics", "Diagnosis", "Design", "Limitations"]


@pytest.mark.slow
def test_reports_exist_open_and_have_sections(built):
    for key in ("validation", "lift", "dyno", "gait"):
        path = built[key]
        assert path.is_file() and path.stat().st_size > 10_000
        reader = pypdf.PdfReader(path)
        assert len(reader.pages) >= 2
        text = pdf_text(path)
        for i, section in enumerate(SECTIONS, start=1):
            assert re.search(rf"{i}\s*{section}", text), f"{key}: section {i} {section} missing"
        assert "Validation report" in text or "Dataset report" in text
    assert set(p.name for p in (built["reports"] / "datasets").iterdir()) == {
        "lift-example.pdf", "dyno-example.pdf", "gait-example.pdf"}


def _appendix(path: Path) -> str:
    """The text of the provenance appendix (from its heading to the end)."""
    text = pdf_text(path)
    i = text.rfind("Provenance and configuration")
    assert i > text.find("Limitations") > 0, "the provenance appendix must follow the limitations"
    return text[i:]


@pytest.mark.slow
def test_provenance_is_an_appendix(built):
    """Issue #17 item 4: hashes and configuration go to an appendix, not page 1."""
    reader = pypdf.PdfReader(built["validation"])
    first = squash(reader.pages[0].extract_text())
    appendix = _appendix(built["validation"])
    for ds in ("dyno-example", "pump-example", "lift-example", "gait-example"):
        assert ds in appendix
    flat = squash(appendix)
    for ds in ("dyno-example", "lift-example", "gait-example"):
        info = json.loads((built["processed"] / ds / "ingest.json").read_text())
        for h in info["raw_sha256"].values():
            assert h in flat and h not in first
    assert "0.1.0" in appendix
    assert "velocity_nrmse:0.2" in flat and "velocity_nrmse:0.2" not in first  # the configuration dump
    assert re.search(r"Build date\s*\d{4}-\d\d-\d\d", appendix)
    assert re.search(r"Git commit\s*([0-9a-f]{40}|not a git checkout)", appendix)


@pytest.mark.slow
def test_first_page_leads_with_the_answer(built):
    """Page 1: the verdict, the error before and after, the selected effects with their
    intervals, what stays unexplained, what to record next."""
    for key in ("validation", "lift"):
        first = squash(pypdf.PdfReader(built[key]).pages[0].extract_text())
        assert "Theanswer" in first and "Verdict" in first
        assert "Finalmodelontheheld-out(validation)runs:3of3" in first
        for m in ("velocity_nrmse", "pressure_nrmse"):
            assert fmt_text(fmt(DIAGNOSIS["baseline"]["metrics"][m])) in first
            assert fmt_text(fmt(DIAGNOSIS["final"]["metrics"][m])) in first
        f = DIAGNOSIS["candidates"][0]["parameters"]["F_coulomb_N"]
        lo, hi = f["value"] - 1.96 * f["stderr"], f["value"] + 1.96 * f["stderr"]
        assert f"F_coulomb_N{fmt_text(fmt(f['value']))}±{fmt_text(fmt(f['stderr']))}" in first
        assert f"[{fmt_text(fmt(lo))},{fmt_text(fmt(hi))}]" in first
        assert squash(DIAGNOSIS["unexplained"]["description"]) in first
        assert "Whattorecordnext" in first
        assert "recordsnotrustjudgement" in first  # the fixture has no 'trust'


def test_record_next_from_advice_rivals_and_channels():
    from hafo_id.report.build import _record_next, plain_text

    assert plain_text(_record_next({"advice": ["record the cap-side pressure"]})[0]) == \
        "record the cap-side pressure."
    words = [plain_text(s) for s in _record_next({
        "rivals": [{"effects": ["seal_friction", "laminar_leakage"], "reason": "both pass"}],
        "channels_note": "recorded but not used by the diagnosis yet: current"})]
    assert words[0].startswith("Record what tells seal_friction from laminar_leakage apart")
    assert words[1] == "Use what is already recorded: recorded but not used by the diagnosis yet: current."
    assert not any(re.search(r"\d", w) for w in words[:1])  # no number is made up


@pytest.mark.slow
def test_fit_table_in_the_manner_of_lmfit(built):
    text = squash(pdf_text(built["validation"]))
    assert "parameterstartboundsvalue±std.errorrel.errorunitnoteFLAG" in text
    # resistance 0.6214 ± 0.0123: relative error 1.98 %; no start or bounds recorded: —
    assert f"resistance——{fmt_text(fmt(0.6214))}±{fmt_text(fmt(0.0123))}{fmt_text(fmt(100 * 0.0123 / 0.6214))}%Ω" \
        in text
    assert "datapoints(n_data)42" in text and "effectivedatapoints(n_eff)—" in text
    # the fit block's correlations, keyed "a~b" (hafo_id.identify.correlation_key)
    assert f"resistance–friction_viscous{fmt_text(fmt(-0.934))}" in text
    assert "resistance–current_limit" not in text  # below 0.1, as lmfit's report leaves it out


@pytest.mark.slow
def test_figures_by_speed_and_design_figures_in_design(built):
    text = pdf_text(built["validation"])
    pos = [text.find(f"Velocity fixture at {rpm} rpm") for rpm in (800, 1400, 2000)]
    assert all(p > 0 for p in pos) and pos == sorted(pos), pos
    design = text.rfind("Design")
    cap = text.find("Fig 3.3 — pressure and flow out of the pump")
    assert cap > text.find("7 Design") > 0 and cap < text.find("8 Limitations"), (cap, design)
    assert "Fig3 3 pump" not in text and "Fig pump" not in text


def test_figure_text_is_at_least_7_pt_at_print_size(tmp_path):
    from matplotlib.figure import Figure
    from PIL import Image

    from hafo_id.report import style
    from hafo_id.report.build import _stage_figure

    fig = Figure(figsize=(11.0, 4.0))
    axes = fig.subplots(1, 3)
    for ax in axes:
        ax.plot([0, 1], [0, 1], label="a legend")
        ax.set_xlabel("time (s)", fontsize=5)
        ax.legend(fontsize="x-small")
    style.save(fig, tmp_path / "wide", caption="A wide test figure.")
    placed = _stage_figure(tmp_path / "wide.png", tmp_path, "c")
    assert placed["print_min_font_pt"] >= 7.0
    with Image.open(tmp_path / "wide.png") as im:
        assert im.text["Description"] == "A wide test figure."
        assert im.size[0] / im.info["dpi"][0] <= style.PRINT_WIDTH_IN + 0.01


def test_units_of_column_names_and_no_noise_in_differences():
    from hafo_id.report.build import _column_unit, _difference_pct

    assert _column_unit("velocity_m_s") == "m/s" and unit_text(_column_unit("velocity_m_s")) == "m/s"
    assert _column_unit("flow_m3_s") == "m3/s" and _column_unit("motor_speed_rad_s") == "rad/s"
    assert _column_unit("pressure_rod_Pa") == "Pa" and _column_unit("torque_Nm") == "N m"
    assert _column_unit("time_s") == "s" and _column_unit("gait_percent") == "%"
    assert _difference_pct(-4.4e-16) == 0.0 and fmt(_difference_pct(-4.4e-16)) == "0"
    assert _difference_pct(0.264) == pytest.approx(26.4)


@pytest.mark.slow
def test_table_2_4_areas_as_in_the_tables(built):
    tables = built["reports"] / "tables"
    by_run = list(csv.DictReader((tables / "leakage_areas.csv").read_text().splitlines()))
    by_speed = list(csv.DictReader((tables / "leakage_areas_by_speed.csv").read_text().splitlines()))
    for key in ("validation", "lift"):
        text = squash(pdf_text(built[key]))
        assert "Table2.4" in text
        for r in by_run + by_speed:
            expected = fmt_text(fmt(float(r["orifice_area_m2"])))
            assert expected in text, f"{key}: area {expected} not in the PDF"
    assert "1.39×10−7" in squash(pdf_text(built["validation"]))  # formatter sanity


@pytest.mark.slow
def test_diagnosis_numbers_and_selected_effects(built):
    for key in ("validation", "lift"):
        text = squash(pdf_text(built[key]))
        for m in ("velocity_nrmse", "pressure_nrmse"):
            before = fmt_text(fmt(DIAGNOSIS["baseline"]["metrics"][m]))
            after = fmt_text(fmt(DIAGNOSIS["final"]["metrics"][m]))
            assert before in text and after in text
        assert "0.313" in text and "0.0812" in text
        assert "Selectedeffects:seal_friction" in text
        seal = DIAGNOSIS["candidates"][0]
        assert fmt_text(fmt(seal["delta_bic"])) in text  # −812
        assert fmt_text(fmt(100 * seal["validation_improvement"])) in text  # 74.0
        assert squash(DIAGNOSIS["unexplained"]["description"]) in text
        # per-run error before and after every step
        base_run, after_run = DIAGNOSIS["baseline"]["per_run"][0], DIAGNOSIS["steps"][0]["per_run_after"][0]
        for row in (base_run, after_run):
            assert fmt_text(fmt(row["velocity_nrmse"])) + "/" + fmt_text(fmt(row["pressure_nrmse"])) in text
        assert "+seal_friction(step1)" in text


@pytest.mark.slow
def test_parameters_flags_and_metrics(built):
    text = pdf_text(built["validation"])
    flat = squash(text)
    assert fmt_text(fmt(0.6214)) + "±" + fmt_text(fmt(0.0123)) in flat
    assert fmt_text(fmt(2.31e-6)) + "±" + fmt_text(fmt(4.2e-7)) in flat
    assert "notestimated" in flat and "fixed(datasheet)" in flat
    assert "notestimated;onitsupperbound" in flat  # current_limit: the fit block's on_bound
    assert "FLAG" in text
    assert "fitdidnotconverge" in flat and "Converged:NO" in flat
    assert "pass" in text and "FAIL" in text  # baseline fails 0.2 NRMSE, final passes
    assert "Finalmodelontheheld-out(validation)runs:3of3" in flat


@pytest.mark.slow
def test_dataset_reports_keep_to_their_dataset(built):
    dyno = squash(pdf_text(built["dyno"]))
    assert fmt_text(fmt(0.6214)) in dyno
    assert "1.39×10−7" not in dyno and "seal_friction" not in dyno
    assert "doesnotapplytoadynamometerdataset" in dyno
    gait = squash(pdf_text(built["gait"]))
    assert "Noidentificationstageappliestoagaitdataset" in gait
    lift = squash(pdf_text(built["lift"]))
    assert "Rod-sidepressure,lift-example(testfixture)" in lift
    assert "Pistonvelocityat800rpm" in lift


@pytest.mark.slow
def test_missing_stage_is_said_not_run(tmp_path):
    processed, reports = populate(tmp_path, with_transient=False, with_diagnosis=False)
    (reports / "tables" / "validation_metrics.csv").unlink()
    out = build_validation_report(processed, reports, CONFIG, reports / "validation-report.pdf")
    text = squash(pdf_text(out))
    assert "Thetransientstagehasnotrun:identified/transient.jsondoesnotexist" in text
    assert "Thediagnosishasnotrun:diagnosis.jsondoesnotexist" in text
    assert "Thetransientvalidationhasnotrun" in text
    assert "Selectedeffects" not in text and "0.0812" not in text


@pytest.mark.slow
def test_pages_render_to_images(built, tmp_path):
    if shutil.which("pdftoppm") is None:
        pytest.skip("pdftoppm (Debian/Ubuntu package poppler-utils) is not installed")
    for key in ("validation", "gait"):
        n = len(pypdf.PdfReader(built[key]).pages)
        prefix = tmp_path / key
        subprocess.run(["pdftoppm", "-r", "40", "-png", str(built[key]), str(prefix)], check=True,
                       capture_output=True)
        pngs = sorted(tmp_path.glob(f"{key}*.png"))
        assert len(pngs) == n
        assert all(p.stat().st_size > 1000 for p in pngs)


def test_design_section_reads_the_design_tables(tmp_path):
    """The design section is built from the design stage's files; absent, it says so."""
    import json as _json

    from hafo_id.report.build import Results, _design_section

    res = Results(tmp_path / "p", tmp_path / "r")
    assert _design_section(res) == {"ran": False, "not_run": ["The design stage has not run (no design tables)."]}
    tables = tmp_path / "r" / "tables"
    tables.mkdir(parents=True)
    summary = {"gait": "gait-x", "objectives": {"power": "P", "mass": "M"},
               "feasible_region": {"n_samples": 1000, "n_feasible": 17}, "pareto_points": 5,
               "thesis_constrained": {"avg_battery_power_W": {"vs_section_4_5": {
                   "moment_arm_m": {"value": 0.063, "thesis": 0.05, "relative_difference": 0.26}}}},
               "thesis_recommendation_evaluated": {"moment_arm_m": 0.05, "bore_diameter_m": 0.0127,
                                                   "peak_pressure_psi": 2531.8, "peak_motor_torque_Nm": 1.35,
                                                   "feasible": False, "g_pressure": 0.266, "g_torque": -0.1}}
    (tables / "design_optimisation_summary.json").write_text(_json.dumps(summary))
    sec = _design_section(res)
    assert sec["ran"] is True
    words = " ".join(str(w) for para in sec["paragraphs"] for w in para)
    assert "17" in words and "exceeds the pressure rating by 27 %" in words
    assert sec["tables"][0]["rows"][0][0] == "moment arm"


@pytest.mark.slow
def test_dataset_report_lists_values_not_stated_by_the_dataset(built):
    # the example lift test states its geometry but no instrument accuracies (ingest.json fallbacks)
    lift = squash(pdf_text(built["lift"]))
    assert "Valuesnotstatedbythedatasetlift-example" in lift
    assert "check_valve.cracking_tolerance_rel" in lift and "calibration.position.accuracy_rel" in lift
    assert "Valuesnotstated" not in squash(pdf_text(built["dyno"]))
