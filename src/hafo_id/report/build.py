"""Typeset PDF validation reports from the files the pipeline wrote.

``build_validation_report`` (the whole prototype, ``<reports_dir>/validation-report.pdf``)
and ``build_dataset_report`` (one dataset, ``<reports_dir>/datasets/<id>.pdf``) read
the results contract (docs/outputs.md) -- ``<processed_dir>/<id>/ingest.json`` and its
parquet runs, ``<processed_dir>/identified/<stage>.json``, ``<reports_dir>/tables/*.csv``,
``<reports_dir>/diagnosis.json`` and the figures -- and never refit or recompute a
result.  They gather what they read into one JSON data file; the Typst template
(``templates/report.typ``) reads that file with Typst's ``json()``, so every number
in the text is the pipeline's number, formatted once, by :func:`fmt`
(3 significant digits; scientific outside [1e-3, 1e3)).  The PDF is compiled by the
Typst engine (the ``typst`` Python package, offline, with its bundled fonts only so
the output does not depend on the machine) as PDF/A-2b for archiving.

This module assembles the report; its parts live by topic:
:mod:`~hafo_id.report.formatting` (numbers, units, rich text),
:mod:`~hafo_id.report.results` (reading the results contract),
:mod:`~hafo_id.report.figure_files` (which figure goes where, captions, print size),
the section builders :mod:`~hafo_id.report.sections_data` (provenance, datasets),
:mod:`~hafo_id.report.sections_components` (the identification stages),
:mod:`~hafo_id.report.sections_diagnosis` (validation metrics, diagnosis, benchmark),
:mod:`~hafo_id.report.sections_design` (design study), and
:mod:`~hafo_id.report.typeset` (the Typst compile).  The names other modules import
from ``hafo_id.report.build`` stay importable from here.

Where a results file is missing, the report says in one line that the stage has
not run; it never fills in a number.

The data-overview figure of each dataset (``figures/data-<id>.png``) is made by
:mod:`hafo_id.report.figures_data` (the workflow has a rule for it); when it is
missing the builders draw it.
"""

from __future__ import annotations

import datetime as _dt
import logging
import shutil
import tempfile
from pathlib import Path

# the builders' parts, by topic; what other modules and the tests import from here
# stays importable from here
from hafo_id.report.figure_files import _figures_for, _stage_figure, figure_caption, figure_stage
from hafo_id.report.formatting import (
    _column_unit,
    _difference_pct,
    fmt,
    fmt_int,
    fmt_text,
    plain_text,
    unit_text,
)
from hafo_id.report.results import STAGES, Results, _build_time, git_state
from hafo_id.report.sections_components import _stage_sections
from hafo_id.report.sections_data import _dataset_section, _provenance
from hafo_id.report.sections_design import _design_section
from hafo_id.report.sections_diagnosis import (
    METRICS,
    _benchmark_section,
    _diagnosis_section,
    _metrics_section,
    _record_next,
    metrics_verdict,
    validation_verdict,
)
from hafo_id.report.typeset import compile_report

__all__ = [
    "METRICS",
    "STAGES",
    "Results",
    "_benchmark_section",
    "_column_unit",
    "_design_section",
    "_difference_pct",
    "_record_next",
    "_stage_figure",
    "build_dataset_report",
    "build_validation_report",
    "compile_report",
    "figure_caption",
    "figure_stage",
    "fmt",
    "fmt_int",
    "fmt_text",
    "git_state",
    "metrics_verdict",
    "plain_text",
    "unit_text",
    "validation_verdict",
]

log = logging.getLogger(__name__)


LIMITATIONS_FIXED = [
    "The bundled dynamometer, pump-stand and lift-test records are emulated by the project's "
    "virtual test bench (hafo_id.bench), not measured on the thesis's hardware, whose raw "
    "records are not public. Agreement shown here is agreement with the bench's physics, "
    "including effects the bench adds on purpose; it validates the identification and "
    "diagnosis method, not the prototype itself. Only the gait dataset is real measured data.",
    "The transient model is lumped: one pressure per cylinder chamber, isothermal oil with "
    "constant density and viscosity, orifice leakage with the discharge coefficient 0.7 of "
    "eq. 2.24, tubing as a lumped resistance. The identified parameters are those of this "
    "model structure; outside the tested speeds and loads they are extrapolations.",
    "Uncertainties are standard errors from the fits' covariance (scaled by the reduced "
    "chi-square): they cover measurement noise under the model, not model-structure error. "
    "'not estimated' means the fit could not give one; no value is substituted.",
    "Pass or fail compares run-level metrics against the thresholds of the configuration "
    "(report.thresholds); the thresholds are a project choice, not a standard.",
]


def _limitations(stages: dict[str, dict | None], stage_sections: list[dict], metrics: dict,
                 diagnoses: list[dict], infos: dict[str, dict]) -> dict:
    run: list[list] = []
    for s in stage_sections:
        if not s["ran"]:
            run.append(s["not_run"])
        elif s["flags"]:
            run.append([f"The {s['name']} fit carries {len(s['flags'])} flag(s); its parameters "
                        "marked FLAG should not be used without review."])
    if not metrics.get("ran"):
        run.append(metrics["not_run"])
    for diagnosis in diagnoses:
        of = (f" of {diagnosis['dataset']}" if len(diagnoses) > 1 and diagnosis.get("dataset")
              else "")
        if not diagnosis.get("ran"):
            run.append(diagnosis["not_run"])
        elif (diagnosis.get("unexplained")
              and diagnosis["unexplained"][0][0].startswith("Something")):
            run.append([f"The final model{of} leaves a systematic remainder (see the diagnosis); "
                        "its predictions carry that error."])
    n_warn = sum(len(i.get("warnings", [])) for i in infos.values())
    if n_warn:
        run.append([f"Ingestion raised {n_warn} warning(s) on the raw data (listed in the data "
                    "overview)."])
    return {"fixed": [[t] for t in LIMITATIONS_FIXED], "run": run}


def _assemble(res: Results, ids: list[str], config: dict, title: str, subtitle: str,
              ds_filter: str | None, build_dir: Path, built: _dt.datetime) -> dict:
    infos = {ds: res.ingest(ds) for ds in ids}
    kinds = {infos[ds]["kind"] for ds in ids}
    if ds_filter is None:
        stage_names = list(STAGES)
    else:
        stage_names = [n for n, s in STAGES.items() if s["kind"] in kinds]
    stages = {n: res.stage(n, ds_filter) for n in stage_names}
    stems = res.figure_stems()
    known_ids = res.dataset_ids() or ids
    stage_sections = [sec for n in stage_names
                      for sec in _stage_sections(res, n, stages[n], ds_filter, build_dir, stems,
                                                 known_ids)]
    ds_kind = infos[ds_filter]["kind"] if ds_filter else None
    metrics = (_metrics_section(res, config, ds_filter) if ds_kind in (None, "lift_test")
               else {"ran": False, "not_run": [f"Validation metrics concern the lift tests; a "
                                               f"{ds_kind} dataset has none."]})
    if ds_filter is None:  # every lift test's own diagnosis, else the primary's diagnosis.json
        lifts = [ds for ds in ids if infos[ds]["kind"] == "lift_test"
                 and (res.reports / "diagnosis" / f"{ds}.json").is_file()]
        diagnoses = ([_diagnosis_section(res, None, ds) for ds in lifts]
                     or [_diagnosis_section(res, None, None)])
    else:
        diagnoses = [_diagnosis_section(res, ds_kind, ds_filter)]
    diag_figs, diag_missing = _figures_for("diagnosis", stems, ds_filter, known_ids, build_dir)
    if any(g["ran"] for g in diagnoses):
        stage_sections.append({"name": "diagnosis", "title": "Diagnosis — diagnosis.json",
                               "ran": True, "figures": diag_figs,
                               "figures_not_embedded": diag_missing, "flags": [], "tables": [],
                               "figure_only": True})
    provenance = _provenance(res, ids, infos, config, stages, built)
    datasets = [_dataset_section(res, ds, infos[ds], build_dir) for ds in ids]
    provenance["results_read"] = list(res.read)
    if not stage_names:
        params_intro = [f"No identification stage applies to a {ds_kind} dataset."]
    else:
        params_intro = ["Parameters as the identification stages wrote them: value ± standard "
                        "error, 3 significant digits, SI units. 'not estimated' marks a standard "
                        "error the fit could not give; FLAG marks a fit that failed, a parameter "
                        "at a bound, or an estimate clipped to its physical range (within what "
                        "noise explains)."]
    data = {
        "title": title,
        "subtitle": subtitle,
        "answer": {"verdict": (metrics.get("verdict") if metrics.get("ran")
                               else metrics.get("not_run")),
                   "diagnoses": [{**g["answer"], "many": len(diagnoses) > 1} if g.get("ran")
                                 else {"not_run": g["not_run"]} for g in diagnoses]},
        "provenance": provenance,
        "data_intro": ["The ingested data: runs, samples and the range of each main channel "
                       "after calibration to SI (processed/<id>/ingest.json and the run parquet "
                       "files). The figures show the channels against time; they involve no "
                       "model."],
        "datasets": datasets,
        "parameters_intro": params_intro,
        "stages": [s for s in stage_sections if not s.get("figure_only")],
        "figures_intro": ["Every figure of the figures folder that belongs to a stage that applies "
                          "here, with its caption; they compare model and measurement as in "
                          "§3.3–3.4 of the reference thesis."],
        "metrics": metrics,
        "diagnoses": diagnoses,
        "limitations": _limitations(stages, stage_sections, metrics, diagnoses, infos),
        # the benchmark of the diagnosis belongs to the validation report only
        "benchmark": _benchmark_section(config, build_dir) if ds_filter is None else None,
        "design": (_design_section(res, build_dir, stems, ds_filter, known_ids)
                   if ds_filter is None or ds_kind == "gait"
                   else {"ran": False, "not_run": ["The design study concerns the gait dataset."]}),
    }
    # the figures section lists the diagnosis figures after the stages'
    data["figure_stages"] = stage_sections
    return data


def _build(processed_dir, reports_dir, config, out_pdf, ids, title, subtitle, ds_filter,
           keep_data: Path | None = None) -> Path:
    res = Results(processed_dir, reports_dir)
    built = _build_time()
    out_pdf = Path(out_pdf)
    parent = out_pdf.parent if out_pdf.parent.is_dir() else None
    with tempfile.TemporaryDirectory(prefix=".report-", dir=parent) as tmp:
        build_dir = Path(tmp)
        data = _assemble(res, ids, config or {}, title, subtitle, ds_filter, build_dir, built)
        compile_report(data, build_dir, out_pdf, built)
        if keep_data is not None:
            shutil.copyfile(build_dir / "data.json", keep_data)
    log.info("wrote %s (%d results files read)", out_pdf, len(res.read))
    return out_pdf


def build_dataset_report(processed_dir: str | Path, reports_dir: str | Path, dataset_id: str,
                         config: dict, out_pdf: str | Path) -> Path:
    """Typeset the report of one dataset into ``out_pdf``
    (``<reports_dir>/datasets/<id>.pdf``)."""
    Path(out_pdf).parent.mkdir(parents=True, exist_ok=True)
    return _build(processed_dir, reports_dir, config, out_pdf, [dataset_id],
                  f"Dataset report: {dataset_id}", "hafo-id — HAFO power transmission",
                  dataset_id)


def build_validation_report(processed_dir: str | Path, reports_dir: str | Path, config: dict,
                            out_pdf: str | Path) -> Path:
    """Typeset the validation report of the whole prototype into ``out_pdf``
    (``<reports_dir>/validation-report.pdf``), over every ingested dataset."""
    res = Results(processed_dir, reports_dir)
    ids = res.dataset_ids()
    if not ids:
        raise FileNotFoundError(f"no ingested dataset under {processed_dir} (no */ingest.json)")
    Path(out_pdf).parent.mkdir(parents=True, exist_ok=True)
    return _build(processed_dir, reports_dir, config, out_pdf, ids,
                  "Validation report: HAFO hydraulic power transmission",
                  "hafo-id — identification and model validation", None)
