"""One scenario of the Monte-Carlo benchmark of the diagnosis: the whole chain in one
process, each stage timed.

``run_chain`` calls the package's stage functions as the workflow's jobs do
(``workflow/scripts/{ingest,identify_component,identify_leakage,diagnose_dataset}.py``):
ingestion of every dataset of the scenario's raw directory, the motor and pump stages,
the leakage stage and the diagnosis, into the scenario's own processed and reports
folders (the results contract's layout).  Every stage is timed by process CPU time
(``time.process_time``: core-seconds, all threads) and wall time.  Before the
diagnosis, the first call of the compiled simulator is timed on its own
(``numba_first_call``): in a fresh process that is loading the compiled model from
numba's cache, or compiling it when the cache has no entry for the model's source.

A stage that raises does not end the job: the record says ``completed: false``, the
stage and the message, and the later stages are not run.
"""

from __future__ import annotations

import json
import logging
import os
import time
import traceback
from pathlib import Path
from typing import Any

from hafo_id.io.results import write_json

log = logging.getLogger(__name__)

#: the stages in the order they run
STAGES = ("ingest", "motor", "pump", "leakage", "numba_first_call", "diagnosis")


class _Timer:
    def __init__(self, stages: dict, name: str):
        self.stages, self.name = stages, name

    def __enter__(self):
        self.c0, self.w0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.stages[self.name] = {"cpu_s": time.process_time() - self.c0,
                                  "wall_s": time.perf_counter() - self.w0}
        return False


def _cache_entries() -> int:
    from hafo_id._numba_cache import cache_dir

    d = cache_dir()
    return sum(1 for _ in d.rglob("*.nbi")) if d.is_dir() else 0


def first_simulation() -> dict[str, Any]:
    """Time the first call of the compiled lift-test simulator in this process (a 0.6 s
    experiment, one thread) and say whether numba compiled (new cache index files)."""
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate_batch
    from hafo_id.parameters import load_parameters

    before = _cache_entries()
    simulate_batch([load_parameters("prototype")], LiftExperiment.from_rpm(1400.0, 350.0, duration_s=0.6),
                   n_jobs=1)
    after = _cache_entries()
    from hafo_id._numba_cache import cache_dir

    return {"cache_dir": str(cache_dir()), "cache_index_files_before": before,
            "compiled": after > before}


def run_chain(raw_dir: str | Path, work_dir: str | Path, out_json: str | Path,
              settings: dict | None = None, n_jobs: int = 1) -> dict[str, Any]:
    """Run ingestion, motor, pump, leakage and diagnosis on the datasets of ``raw_dir``
    (one dynamometer, one pump-stand and one lift dataset); write the record to
    ``out_json`` and return it.

    ``settings``: the pipeline's configuration (``config/config.yaml``: ``max_file_mb``,
    ``ingest``, ``leakage``, ``diagnosis``).  ``n_jobs``: threads of the diagnosis's
    simulations (1 so that a 2-core machine runs two scenarios at once).
    """
    from hafo_id.diagnose.jobs import run_diagnosis_stage
    from hafo_id.identify.jobs import run_component_stage, run_leakage_stage
    from hafo_id.io.ingest import ingest
    from hafo_id.pipeline import Discovery

    cfg = dict(settings or {})
    raw_dir, work = Path(raw_dir), Path(work_dir)
    processed, reports = work / "processed", work / "reports"
    ident = processed / "identified"
    disc = Discovery(raw_dir)
    record: dict[str, Any] = {"raw_dir": str(raw_dir), "work_dir": str(work), "completed": False,
                              "failed_stage": None, "error": None, "stages": {}, "n_jobs": n_jobs,
                              "numba_num_threads_env": os.environ.get("NUMBA_NUM_THREADS")}
    stages = record["stages"]
    t_job = time.perf_counter()
    cpu_job = time.process_time()
    stage = "setup"
    try:
        lifts = disc.of_kind("lift_test")
        if len(lifts) != 1:
            raise ValueError(f"{raw_dir}: expected one lift-test dataset, found {lifts}")
        lift = lifts[0]
        char = disc.characterization(lift)
        motor_ds, pump_ds = char.get("motor"), char.get("pump")
        if not motor_ds or not pump_ds:
            raise ValueError(f"lift test {lift}: its dataset.yaml names no motor and pump datasets")
        record["datasets"] = {"motor": motor_ds, "pump": pump_ds, "lift": lift}
        stage = "ingest"
        with _Timer(stages, stage):
            for ds in (motor_ds, pump_ds, lift):
                ingest(raw_dir / ds, processed / ds, cfg.get("max_file_mb", 64), dict(cfg.get("ingest", {})))
        comp_cfg = {"max_file_mb": cfg.get("max_file_mb", 64)}
        docs = {}
        for stage, ds in (("motor", motor_ds), ("pump", pump_ds)):
            docs[stage] = ident / stage / f"{ds}.json"
            with _Timer(stages, stage):
                run_component_stage(stage, processed / ds, docs[stage], ident / stage / f"{ds}_points.csv",
                                    {"stage": stage, **comp_cfg})
        stage = "leakage"
        leak = ident / "leakage" / f"{lift}.json"
        with _Timer(stages, stage):
            run_leakage_stage(processed / lift, docs["pump"], leak, ident / "leakage" / f"{lift}_areas.csv",
                              ident / "leakage" / f"{lift}_areas_by_speed.csv", dict(cfg.get("leakage", {})))
        stage = "numba_first_call"
        with _Timer(stages, stage):
            record["numba"] = first_simulation()
        stage = "diagnosis"
        diag_cfg = {**dict(cfg.get("diagnosis", {})),
                    "velocity_window_s": cfg.get("ingest", {}).get("velocity_window_s", 0.25),
                    "n_jobs": n_jobs}
        diagnosis = reports / "diagnosis" / f"{lift}.json"
        with _Timer(stages, stage):
            run_diagnosis_stage(processed / lift, docs["pump"], docs["motor"], leak,
                                ident / "transient" / f"{lift}.json", diagnosis,
                                ident / "transient" / f"{lift}_metrics.csv", diag_cfg)
        record["diagnosis_json"] = str(diagnosis)
        record["completed"] = True
    except Exception as exc:  # recorded, not fatal: the benchmark scores what completed
        record["failed_stage"] = stage
        record["error"] = f"{type(exc).__name__}: {exc}"
        log.error("stage %s failed:\n%s", stage, traceback.format_exc())
    record["chain_cpu_s"] = time.process_time() - cpu_job
    record["chain_wall_s"] = time.perf_counter() - t_job
    # the whole process's CPU time so far: imports and interpreter start included
    record["process_cpu_s"] = time.process_time()
    write_json(out_json, record)
    return record


def final_fit_of_chain(work_dir: str | Path, lift_dataset: str, diagnosis_json: str | Path):
    """The final model a chain's diagnosis selected, rebuilt from its records (the
    analyses that come after the diagnosis, e.g. :mod:`hafo_id.diagnose.disturbance`,
    run on it without refitting): ``(fit, selection runs, diagnosis doc)``, ``fit``
    holding ``spec`` (the baseline with the selected effects and the final values),
    ``u``, ``baseline`` (the stage's baseline spec, at its starting values),
    ``dataset`` (the processed lift dataset) and ``runs`` (every run, the test runs
    too).  The runs are prepared as the stage prepares them (the recorded speed
    as input when every run has it; the drive's limit is then judged on the drive
    alone and is not part of the hydraulic model; the drive's architecture is the final
    model's)."""
    import types

    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
    from hafo_id.diagnose.selection import _extend
    from hafo_id.identify.transient import CurrentOutput, prepare_runs, with_drive_architecture
    from hafo_id.io.dataset import load_processed

    work = Path(work_dir)
    diag = json.loads(Path(diagnosis_json).read_text())
    ds = load_processed(work / "processed" / lift_dataset)

    def doc(stage):
        found = sorted((work / "processed" / "identified" / stage).glob("*.json"))
        return json.loads(found[0].read_text()) if found else None

    pump, motor, leak = doc("pump"), doc("motor"), doc("leakage")
    params = lift_parameters(ds.metadata_si, pump, motor)
    current = CurrentOutput.from_stages(pump, motor)
    runs = prepare_runs([ds], 0.25, current_output=current, speed_input=True)
    driven = [r for r in runs if r.experiment.speed_input is not None]
    if driven and len(driven) < len(runs):  # as the stage: one model for all runs
        runs = prepare_runs([ds], 0.25, current_output=current)
        driven = []
    baseline = spec = baseline_spec(params, leak, speed_input=bool(driven))
    if (diag.get("drive_architecture") or {}).get("final") == "current":  # the cascaded drive's gains
        spec = with_drive_architecture(spec, "current") or spec
    for effect in diag["final"]["effects"]:
        if not (driven and effect == "motor_torque_limit"):
            spec = _extend(spec, effect, {}, runs)
    spec = spec.with_values({k: v["value"] for k, v in diag["final"]["parameters"].items()
                             if v.get("value") is not None})
    selection = set(diag["split"]["selection_runs"])
    fit = types.SimpleNamespace(spec=spec, u=spec.u0(), baseline=baseline, dataset=ds, runs=runs)
    return fit, [r for r in runs if r.name in selection], diag


def residual_tests_of_chain(work_dir: str | Path, lift_dataset: str, diagnosis_json: str | Path,
                            adjust_for_fit: bool = True, n_jobs: int = 1) -> dict[str, Any]:
    """The residual tests of a chain's diagnosis made again on its records, at the
    current code (:func:`hafo_id.diagnose.residual_tests.residual_tests`, on every run
    as the diagnosis makes them): ``{"baseline": block, "final": block}`` for the
    thesis model at the diagnosis's baseline values (with the drive it chose for it)
    and for the final model at its final values (:func:`final_fit_of_chain`).  Nothing
    is refitted; a results file's residual-test rows can so be measured again when the
    tests change (``benchmarks/diagnosis_mc/scripts/residual_retest.py``)."""
    import dataclasses

    from hafo_id.diagnose.residual_tests import residual_tests
    from hafo_id.identify.transient import drive_architecture, with_drive_architecture

    rebuilt, _, diag = final_fit_of_chain(work_dir, lift_dataset, diagnosis_json)
    base = rebuilt.baseline
    chosen = (diag.get("drive_architecture") or {}).get("chosen")
    if chosen and chosen != drive_architecture(base):
        base = with_drive_architecture(base, chosen) or base
    base = base.with_values({k: v["value"] for k, v in diag["baseline"]["parameters"].items()
                             if v.get("value") is not None and k in {fp.key for fp in base.free}})
    final = rebuilt.spec
    rtol = ((diag.get("solver") or {}).get("final") or {}).get("rtol")
    if rtol:
        final = dataclasses.replace(final, rtol=float(rtol))
    runs = rebuilt.runs
    return {"baseline": residual_tests(base, runs, n_jobs, adjust_for_fit=adjust_for_fit),
            "final": residual_tests(final, runs, n_jobs, adjust_for_fit=adjust_for_fit)}


def record_scenario(scenario_id: str, raw_dir: str | Path, truth_json: str | Path,
                    timing_json: str | Path) -> dict[str, Any]:
    """Draw scenario ``scenario_id`` and record its three datasets into ``raw_dir``
    (``hafo_id.bench.scenarios.write_scenario``); write its truth to ``truth_json``
    and the time the recording took to ``timing_json``."""
    from hafo_id.bench.scenarios import draw_scenario, write_scenario

    c0, w0 = time.process_time(), time.perf_counter()
    sc = draw_scenario(scenario_id)
    truth = write_scenario(sc, Path(raw_dir))
    timing = {"id": scenario_id, "seed": sc.seed,
              "record": {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - w0},
              "process_cpu_s": time.process_time()}
    write_json(truth_json, truth)
    write_json(timing_json, timing)
    return truth


def scenario_entry(truth: dict, timing: dict | None, chain: dict) -> dict[str, Any]:
    """Score one scenario (``benchmark.score_scenario``) with the timings of its record
    and chain jobs: per stage, and ``core_seconds`` = both jobs' whole-process CPU time
    (interpreter start, imports and numba's cache load included; ``startup``)."""
    from hafo_id.diagnose.benchmark import score_scenario

    diagnosis = None
    if chain.get("completed") and chain.get("diagnosis_json"):
        diagnosis = json.loads(Path(chain["diagnosis_json"]).read_text())
    stages = {}
    core = chain.get("process_cpu_s")
    if timing:
        stages["record"] = timing["record"]
        core = (core or 0.0) + timing.get("process_cpu_s", timing["record"]["cpu_s"])
    stages.update(chain.get("stages") or {})
    startup = (chain.get("process_cpu_s") or 0.0) - (chain.get("chain_cpu_s") or 0.0)
    if timing:
        startup += timing.get("process_cpu_s", 0.0) - timing["record"]["cpu_s"]
    stages["startup"] = {"cpu_s": startup, "wall_s": None}
    run = {"completed": chain.get("completed"), "stages": stages, "core_seconds": core,
           "failed_stage": chain.get("failed_stage"), "error": chain.get("error")}
    entry = score_scenario(truth, diagnosis, run)
    entry["numba"] = chain.get("numba")
    entry["chain_wall_s"] = chain.get("chain_wall_s")
    return entry


def aggregate(truths: list, timings: list, chains: list, size: str, plant_hash: str,
              out_json: str | Path, out_png: str | Path, out_pdf: str | Path | None = None,
              advice: list | None = None) -> dict:
    """Score every scenario and write ``diagnosis_mc*.json`` and the confusion figure
    (``<stem>.png`` and ``.pdf``; ``out_pdf`` must be that stem's PDF).  ``advice``: the
    scenarios' advice-check files (:mod:`hafo_id.diagnose.benchmark_advice`), scored
    into each scenario's ``advice_check`` and the summary's."""
    import datetime as dt

    from hafo_id.diagnose.benchmark import benchmark_document
    from hafo_id.report.figures_benchmark import confusion_figure

    if out_pdf is not None and Path(out_pdf).with_suffix("") != Path(out_png).with_suffix(""):
        raise ValueError(f"{out_pdf} and {out_png} must share a stem")
    entries = []
    hashes = set()
    for t, r, c in zip(truths, timings, chains, strict=True):
        truth = json.loads(Path(t).read_text())
        hashes.add(truth.get("plant_hash"))
        entries.append(scenario_entry(truth, json.loads(Path(r).read_text()), json.loads(Path(c).read_text())))
    if hashes - {plant_hash}:
        raise ValueError(f"records of another plant ({sorted(h for h in hashes if h)}) than {plant_hash}")
    date = dt.datetime.now(tz=dt.UTC).replace(microsecond=0).isoformat()
    from hafo_id import __version__
    from hafo_id.diagnose.benchmark import whiteness_size_from

    # the residual tests' size: their calibration benchmark's results beside this file
    size_doc = whiteness_size_from(Path(out_json).parent / "residual_tests.json")
    doc = benchmark_document(entries, size, plant_hash, date, {"package_version": __version__},
                             whiteness_size=size_doc)
    if advice is not None:
        from hafo_id.diagnose.benchmark_advice import advice_summary

        checks = {d["id"]: d for d in (json.loads(Path(a).read_text()) for a in advice)}
        for e in doc["scenarios"]:
            a = checks.get(e["id"])
            if a is not None:
                e["advice_check"] = {k: a.get(k) for k in ("checks", "why", "error", "refit", "cost")}
        doc["summary"]["advice_check"] = advice_summary(list(checks.values()))
    from hafo_id.io.results import finite_json

    write_json(out_json, finite_json(doc))
    confusion_figure(doc, out_png)
    s = doc["summary"]
    log.info("%d/%d scenarios completed; false-claim rate %s; %s core-s per scenario",
             s["completed"], s["n"], s["false_claim_rate"]["value"], s["core_seconds_per_scenario"])
    return doc
