"""The advice check of the Monte-Carlo benchmark (issue #15 item 5): record what was
advised, refit, and compare the shrinkage with the prediction.

A diagnosis names the parameter combinations its records leave loose and computes,
from the information matrix, how much each candidate channel would shrink each of
them (:func:`hafo_id.diagnose.identifiability.analyse`, ``diagnosis.json``
``identifiability`` and ``advice``).  On the plant that advice can be followed: the
same rig, drawn from the same scenario, is recorded again with the advised channel
added, and the final model is refitted with that channel in its residuals
(:func:`~hafo_id.diagnose.identifiability.refit_with_channels`).  The measured
shrinkage is the combination's posterior sd before over its sd at the refit (each
from its own residual level and autocorrelation time, not the assumed ones).

Per scenario (:func:`check_scenario`):

1. the final model is rebuilt from the chain's records
   (:func:`hafo_id.diagnose.benchmark_chain.final_fit_of_chain`) and refitted from its
   final values on the selection runs, with the diagnosis's priors and integrator
   tolerance (a few iterations: it starts at the optimum), and analysed again.  The
   check uses this analysis, so prediction and measurement rest on one fit; whether
   its loose combinations are the diagnosis's own is recorded (``as_diagnosed``);
2. per loose combination, the channel advice with the largest predicted factor is
   checked when that factor is at least ``identifiability.MIN_FACTOR`` (the advice the
   diagnosis keeps) and the channel is not recorded yet;
3. per advised channel, the lift test is recorded again with the channel added (the
   scenario's hardware, mechanisms, protocol and seed; only the channel list differs)
   and ingested; the runs are prepared as the thesis-channel fit's were (no recorded
   speed as input, no current output) and the refit adds the channel.

A check passes when the measured factor is within a factor of 2 of the prediction
(the issue's criterion).  The benchmark aggregates the checks
(:func:`advice_summary`); a scenario whose check fails says why (``error``) and
counts as not checked.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: a check passes when measured / predicted lies in [1 / WITHIN, WITHIN]
WITHIN = 2.0
#: refit of the rebuilt final model from its final values (residual evaluations)
REFIT_MAX_NFEV = 12
#: the refit with the advised channel (as the plant test of tests/test_identifiability.py)
CHANNEL_REFIT_MAX_NFEV = 20


def advised_checks(analysis: dict, recorded: set[str] | frozenset[str] = frozenset()) -> list[dict]:
    """The checks an analysis calls for: per loose combination (``analysis["_loose"]``,
    with a relative sd), its channel advice with the largest predicted factor, when
    that factor is at least ``identifiability.MIN_FACTOR`` and the channel is neither
    recorded nor already compared with.

    Returns a list of ``{"combination", "channel", "predicted"}``.
    """
    from hafo_id.diagnose.identifiability import MIN_FACTOR

    out = []
    for comb in analysis.get("_loose") or []:
        if comb.get("relative_sd") is None:
            continue
        rows = [a for a in analysis.get("advice") or []
                if a.get("shrinks") == comb["combination"] and a.get("kind") == "channel"
                and a.get("factor") is not None and not a.get("already_recorded")
                and a.get("channel") not in recorded]
        if not rows:
            continue
        best = max(rows, key=lambda a: a["factor"])
        if best["factor"] >= MIN_FACTOR:
            out.append({"combination": comb["combination"], "channel": best["channel"],
                        "predicted": float(best["factor"])})
    return out


def _diagnosis_path(chain: dict, chain_dir: Path) -> Path:
    """The chain's diagnosis.json: where the chain wrote it, else in the chain's folder
    (a work folder moved since)."""
    p = Path(chain.get("diagnosis_json") or "")
    if p.is_file():
        return p
    lift = (chain.get("datasets") or {}).get("lift")
    return chain_dir / "reports" / "diagnosis" / f"{lift}.json"


def rebuilt_final_fit(chain_dir: str | Path, lift_dataset: str, diagnosis_json: str | Path,
                      settings: dict | None = None, n_jobs: int = 1):
    """The diagnosis's final model refitted from its final values on its selection runs,
    on the diagnosis's own objective: ``(FitResult, runs, diagnosis doc, dataset)``.

    The objective is rebuilt as :func:`hafo_id.diagnose.selection.diagnose` builds it:
    the nuisance priors (``candidates.nuisance_priors``); with the phase error model
    (``diagnosis.error_model``), the runs' weights from the residuals of the unweighted
    baseline fit (refitted here, from the same start and with the drive the diagnosis
    chose for it: the fit is deterministic) and the priors' weight at that point
    (``error_model.weighted_objective``, the diagnosis's own function); the final
    integrator tolerance.  The refit's
    ``chisqr`` beside the diagnosis's says whether the rebuild is faithful."""
    from hafo_id.diagnose.benchmark_chain import final_fit_of_chain
    from hafo_id.diagnose.candidates import nuisance_priors
    from hafo_id.diagnose.error_model import weighted_objective
    from hafo_id.diagnose.selection import Settings
    from hafo_id.identify.transient import drive_architecture, fit, with_drive_architecture

    rebuilt, runs, diag = final_fit_of_chain(chain_dir, lift_dataset, diagnosis_json)
    ds = rebuilt.dataset
    s = Settings.from_config(dict(settings or {}))
    spec = rebuilt.spec
    priors = nuisance_priors(ds.metadata_si, spec.base)
    prior_weight = None
    if s.error_model == "phase":
        # the baseline the weights came from: with the drive the diagnosis chose for it
        base = rebuilt.baseline
        chosen = (diag.get("drive_architecture") or {}).get("chosen")
        if chosen and chosen != drive_architecture(base):
            base = with_drive_architecture(base, chosen) or base
        first = fit(base.with_priors(priors), runs, s.max_nfev, n_jobs)
        runs, prior_weight = weighted_objective(first, runs)
    rtol = ((diag.get("solver") or {}).get("final") or {}).get("rtol")
    if rtol:
        spec = dataclasses.replace(spec, rtol=float(rtol))
    final = fit(spec.with_priors(priors), runs, REFIT_MAX_NFEV, n_jobs, prior_weight=prior_weight)
    return final, runs, diag, ds


def record_with_channel(scenario_id: str, channel: str, out_dir: str | Path, raw_dir: str | Path,
                        ingest_settings: dict | None = None):
    """The scenario's lift test recorded again with ``channel`` added to its channels
    (hardware, mechanisms, protocol and seed of ``hafo_id.bench.scenarios.write_scenario``),
    ingested into ``out_dir``: the processed ``Dataset``.  ``raw_dir``: the scenario's
    raw records, whose dynamometer and pump-stand datasets the lift test's
    ``characterization`` names (copied beside it; never modified)."""
    from hafo_id.bench.lift_test import record_lift_test
    from hafo_id.bench.scenarios import draw_scenario
    from hafo_id.io.ingest import ingest

    sc = draw_scenario(scenario_id)
    if channel in sc.protocol.channels:
        raise ValueError(f"scenario {scenario_id}: channel {channel!r} is already recorded")
    protocol = dataclasses.replace(sc.protocol, channels=(*sc.protocol.channels, channel))
    lift_id = f"lift-{sc.id}"
    rec = record_lift_test(lift_id, sc.hardware, seed=sc.seed + 3, protocol=protocol,
                           characterization={"motor": f"dyno-{sc.id}", "pump": f"pump-{sc.id}"},
                           nominal=sc.nominal)
    out = Path(out_dir)
    for other in (f"dyno-{sc.id}", f"pump-{sc.id}"):
        shutil.copytree(Path(raw_dir) / other, out / "raw" / other)
    rec.write(out / "raw")
    return ingest(out / "raw" / lift_id, out / "processed" / lift_id, settings=dict(ingest_settings or {}))


def check_scenario(scenario_id: str, chain_json: str | Path, out_json: str | Path,
                   settings: dict | None = None, n_jobs: int = 1) -> dict[str, Any]:
    """The advice check of one benchmark scenario (module docstring); writes ``out_json``
    and returns its document: ``checks`` (per checked combination: ``channel``,
    ``predicted``, ``measured``, ``ratio`` = measured / predicted, ``within``), ``why``
    when nothing is checked, ``error`` when the check failed, and its cost."""
    from hafo_id.diagnose import identifiability as idf
    from hafo_id.diagnose.error_model import carried_weights
    from hafo_id.identify.transient import prepare_runs
    from hafo_id.io.results import finite_json, write_json

    cfg = dict(settings or {})
    t0, c0 = time.perf_counter(), time.process_time()
    chain_json = Path(chain_json)
    chain = json.loads(chain_json.read_text())
    doc: dict[str, Any] = {"id": scenario_id, "checks": [], "why": None, "error": None}
    try:
        if not chain.get("completed"):
            doc["why"] = f"the chain did not complete ({chain.get('failed_stage')})"
            return doc
        lift = chain["datasets"]["lift"]
        diag_path = _diagnosis_path(chain, chain_json.parent)
        diagnosis = json.loads(diag_path.read_text())
        recorded = set(diagnosis.get("channels_recorded") or [])
        doc["channels_recorded"] = sorted(recorded)
        # a quick exit: the diagnosis advised no channel that is not recorded
        if not advised_checks({"_loose": diagnosis.get("identifiability") or [],
                               "advice": diagnosis.get("advice") or []}, recorded):
            doc["why"] = "the diagnosis advised recording no new channel"
            return doc
        final, runs, _, ds = rebuilt_final_fit(chain_json.parent, lift, diag_path, cfg.get("diagnosis"), n_jobs)
        analysis = idf.analyse(final, runs, ds.metadata_si, sorted(recorded), n_jobs)
        todo = advised_checks(analysis, recorded)
        combos_diag = {c["combination"] for c in diagnosis.get("identifiability") or []}
        doc["refit"] = {"chisqr_diagnosis": (diagnosis["final"]["fit"] or {}).get("chisqr"),
                        "chisqr": final.chisqr, "success": final.success}
        if not todo:
            doc["why"] = "the refitted final model's analysis advises recording no new channel"
            return doc
        loose = {c["combination"]: c for c in analysis["_loose"]}
        velocity_window = float(cfg.get("ingest", {}).get("velocity_window_s", 0.25))
        names = {r.name for r in runs}
        for channel in dict.fromkeys(t["channel"] for t in todo):
            tmp = Path(tempfile.mkdtemp(prefix=f"hafo-advice-{scenario_id}-"))
            try:
                ds2 = record_with_channel(scenario_id, channel, tmp, chain_json.parent / "raw", cfg.get("ingest"))
                # the runs as the thesis-channel fit had them: the new channel enters the refit only
                # and weighed by the same error model (the phase weights the fit was judged with)
                runs2 = carried_weights(runs, [r for r in prepare_runs([ds2], velocity_window, current_output=None,
                                                                       speed_input=False) if r.name in names])
                meas = {channel: idf.channel_measurements([ds2], runs2, channel)}
                refit = idf.refit_with_channels(final, runs2, meas, ds2.metadata_si,
                                                max_nfev=CHANNEL_REFIT_MAX_NFEV, n_jobs=n_jobs)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            for t in (t for t in todo if t["channel"] == channel):
                comb = loose[t["combination"]]
                sd_after = refit.sd_of(comb, final)
                sd_after_fitted = refit.sd_of(comb, final, carry="fitted")
                moved = {k: [final.values[k], refit.spec.values(refit.u).get(k)] for k in comb["_keys"]}
                measured = comb["relative_sd"] / sd_after if sd_after > 0 else math.inf
                ratio = measured / t["predicted"]
                doc["checks"].append({**t, "relative_sd_before": comb["relative_sd"], "relative_sd_after": sd_after,
                                      "measured": measured, "ratio": ratio,
                                      "within": 1.0 / WITHIN <= ratio <= WITHIN,
                                      "as_diagnosed": t["combination"] in combos_diag,
                                      "on_bound": comb.get("on_bound"),
                                      "refit_nfev": refit.nfev,
                                      # the same combination of the fitted coordinates instead
                                      # (``Refit.sd_of``), and where its members went
                                      "relative_sd_after_fitted": sd_after_fitted,
                                      "members_before_after": moved,
                                      # each block's residual variance (rows scaled as the fit's: a new
                                      # channel at its assumed noise gives about the fit's level) and
                                      # autocorrelation time at the refit
                                      "refit_s2": refit.s2, "refit_tau": refit.tau,
                                      "fit_s2": final.chisqr / max(final.n_data, 1)})
    except Exception as exc:  # recorded, not fatal: the benchmark counts what was checked
        doc["error"] = f"{type(exc).__name__}: {exc}"
        log.exception("advice check of %s failed", scenario_id)
    finally:
        doc["cost"] = {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0}
        write_json(out_json, finite_json(doc))
    return doc


def _largest_move(check: dict) -> float | None:
    """The largest factor ``max(x_after / x_before, x_before / x_after)`` over the
    combination's members of one check (``members_before_after``), or ``None`` when
    none has two values of one sign."""
    out = None
    for before, after in (check.get("members_before_after") or {}).values():
        if before is None or after is None or before * after <= 0:
            continue
        f = max(after / before, before / after)
        out = f if out is None else max(out, f)
    return out


def advice_summary(docs: list[dict]) -> dict[str, Any]:
    """The benchmark's advice check over the scenarios' check documents: the fraction of
    checks whose measured shrinkage is within a factor of ``WITHIN`` of the predicted
    (k/n with its Wilson 95 % interval), the median and range of measured / predicted,
    per channel, and the scenarios checked, with nothing to check and failed."""
    from hafo_id.diagnose.benchmark import proportion
    from hafo_id.diagnose.identifiability import MIN_FACTOR

    checks = [c for d in docs for c in d.get("checks") or []]
    ratios = [c["ratio"] for c in checks if math.isfinite(c["ratio"])]
    by_channel = {}
    for ch in sorted({c["channel"] for c in checks}):
        these = [c for c in checks if c["channel"] == ch]
        by_channel[ch] = {**proportion(sum(1 for c in these if c["within"]), len(these)),
                          "median_ratio": statistics.median(c["ratio"] for c in these)}
    inside = [c for c in checks if not c.get("on_bound")]
    moves = [m for m in (_largest_move(c) for c in checks) if m is not None]
    return {
        **proportion(sum(1 for c in checks if c["within"]), len(checks)),
        # a member on its bound: the local analysis overstates the spread on that side
        # (the diagnosis says so); these checks apart
        "no_member_on_bound": proportion(sum(1 for c in inside if c["within"]), len(inside)),
        "criterion": f"measured shrinkage within a factor of {WITHIN:g} of the predicted",
        "median_ratio": statistics.median(ratios) if ratios else None,
        "ratio_range": [min(ratios), max(ratios)] if ratios else None,
        "median_predicted": statistics.median(c["predicted"] for c in checks) if checks else None,
        # the advice's use, whatever the prediction's accuracy: the recorded channel
        # shrank the combination by at least the factor the diagnosis advises from
        "shrank_by_min_factor": proportion(sum(1 for c in checks if c["measured"] >= MIN_FACTOR), len(checks)),
        # how far the refit with the new record went from the fit the prediction is
        # local to: per check, the largest factor by which a member's value changed
        "median_largest_member_move": statistics.median(moves) if moves else None,
        "by_channel": by_channel,
        "scenarios_checked": sum(1 for d in docs if d.get("checks")),
        "scenarios_nothing_to_check": sum(1 for d in docs if not d.get("checks") and not d.get("error")),
        "scenarios_failed": sorted(d["id"] for d in docs if d.get("error")),
    }
