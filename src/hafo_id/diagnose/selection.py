"""Closing the loop: residual -> candidate effects -> refit -> held-out error.

1. Split the lift runs into a training and a validation set (by default the runs
   at the middle load are held out, so every validation run is a load the fit
   never saw; ``split: speed`` holds out the middle speed instead).
2. Baseline: the thesis's model with its transient parameters (leakage orifice,
   effective bulk modulus, controller gains) fitted on the training runs.
3. For each candidate effect of the registry: refit (the baseline's parameters
   and the effect's), the held-out error and ΔBIC on the training runs (BIC with
   the effective sample size ``N / tau`` of autocorrelated residuals).
4. Forward selection: the candidate whose held-out error falls most is added if
   (a) the mean held-out NRMSE falls by at least ``min_improvement`` (relative,
   default 10 %), and (b) ΔBIC <= ``max_delta_bic`` (default -10, "very strong"
   evidence on Kass & Raftery's scale).  Refit, repeat until no candidate passes;
   every candidate is tried again at every step (effects mask each other: one that
   did not help before may help once another is in).  After each addition a
   backward step drops any effect that no longer earns its place (it would not
   pass the same bar if it were added last).  Candidates that pass in the same step
   and that the training data do not strongly tell apart from the one added
   (ΔBIC between them above ``max_delta_bic``) are reported as ``rivals``, with
   both fits, never as one silent pick.
   Nuisances carry what the lab knows (calibration accuracies, the datasheet's
   cracking tolerance) as priors: every fit is MAP, and ΔBIC and every comparison
   use that penalised objective.  A nuisance that ends on a bound makes the
   diagnosis say that its conclusion is not to be trusted.
   An effect is never added because it lowers the training error alone: (a) is a
   held-out criterion.  Nothing is added once the held-out error is within
   ``EXPLAINED_FACTOR`` of the measurement noise floor (there is nothing left to
   explain, and a relative gain there is noise).
5. What remains is described (whiteness, signatures) and reported as unexplained
   when the final residual is not white or still moves with load or speed.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from hafo_id.diagnose.candidates import (
    candidate_parameters,
    candidate_starts,
    excluded_by,
    fixed_parameters,
)
from hafo_id.diagnose.residuals import describe, signatures, whiteness
from hafo_id.effects import get_effect
from hafo_id.identify import IdentificationError
from hafo_id.identify.transient import (
    ModelSpec,
    RunData,
    SimulationCounter,
    fit,
    mean_metric,
    noise_floor,
    run_metrics,
    simulate_runs,
)

#: the final held-out error counts as explained when it is within this factor of
#: the measurement noise floor (the NRMSE white measurement noise alone would
#: leave); the factor allows for what is not white noise but no model defect either:
#: calibration gain errors, zero drift and quantisation of the transducers.
EXPLAINED_FACTOR = 2.0

#: the baseline's nuisance parameters (what the thesis's model fits besides its
#: physics): one ending on its bound means the data pushed it past what it can be
NUISANCES = ("cylinder_leak_area_m2", "fluid_bulk_modulus_Pa", "controller_kp_V_s_rad",
             "controller_ki_V_rad", "sensor.pressure_gain_error", "sensor.position_gain_error")

log = logging.getLogger(__name__)


@dataclass
class Settings:
    split: str = "load"
    min_improvement: float = 0.10
    max_delta_bic: float = -10.0
    max_effects: int = 3
    force_in: tuple[str, ...] = ()
    force_out: tuple[str, ...] = ()
    max_nfev: int = 40
    n_jobs: int = 2

    @classmethod
    def from_config(cls, cfg: dict | None) -> Settings:
        cfg = dict(cfg or {})
        for key in ("force_in", "force_out"):
            cfg[key] = tuple(cfg.get(key, ()))
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in cfg.items() if k in known})


def split_runs(runs: list[RunData], by: str = "load") -> tuple[list[RunData], list[RunData]]:
    """Training and validation runs: hold out the middle value of ``by`` (load or speed)."""
    key = (lambda r: round(r.load_N, 6)) if by == "load" else (lambda r: round(r.speed_command_rpm, 6))
    values = sorted({key(r) for r in runs})
    if len(values) < 3:
        raise IdentificationError(
            f"holding out a {by} needs at least three different {by}s among the lift runs; "
            f"there are {len(values)} ({', '.join(f'{v:g}' for v in values)})")
    held = values[len(values) // 2]
    train = [r for r in runs if key(r) != held]
    valid = [r for r in runs if key(r) == held]
    return train, valid


def _metrics(spec: ModelSpec, runs: list[RunData], n_jobs: int, counter: SimulationCounter | None = None):
    sims = simulate_runs(spec, [spec.u0()], runs, n_jobs, counter)[0]
    rows = [run_metrics(s, r) for s, r in zip(sims, runs, strict=True)]
    return sims, rows


def _summary(rows: list[dict]) -> dict:
    return {"velocity_nrmse": mean_metric(rows, "velocity_nrmse"),
            "pressure_nrmse": mean_metric(rows, "pressure_nrmse")}


def _score(summary: dict) -> float:
    v, p = summary["velocity_nrmse"], summary["pressure_nrmse"]
    if v is None or p is None:
        return math.inf
    return 0.5 * (v + p)


def _extend(spec: ModelSpec, effect: str, values: dict, runs: list[RunData]) -> ModelSpec:
    free = tuple(spec.with_values(values).free) + candidate_parameters()[effect]
    effects = {k: dict(v) for k, v in spec.effects.items()}
    fixed = fixed_parameters(effect, runs)
    if fixed:
        effects[effect] = {**effects.get(effect, {}), **fixed}
    return ModelSpec(spec.base, effects, free)


def _without(spec: ModelSpec, effect: str, values: dict) -> ModelSpec:
    """``spec`` with ``effect`` and its free parameters taken out."""
    spec = spec.with_values(values)
    free = tuple(fp for fp in spec.free if fp.effect != effect)
    effects = {k: dict(v) for k, v in spec.effects.items() if k != effect}
    return ModelSpec(spec.base, effects, free)


def _param_doc(result, effect: str) -> dict:
    """The candidate's fitted parameters, and those set from the runs (``fixed``)."""
    out = {}
    for fp in result.spec.free:
        if fp.effect == effect:
            out[fp.name] = {"value": result.values[fp.key], "stderr": result.stderr.get(fp.key),
                            "unit": fp.unit}
    units = {q.name: q.unit for q in get_effect(effect).parameters}
    for name, value in result.spec.effects.get(effect, {}).items():
        if name not in out:
            out[name] = {"value": float(value), "stderr": None, "unit": units.get(name, ""), "fixed": True}
    return out


def diagnose(base_spec: ModelSpec, runs: list[RunData], settings: Settings | None = None,
             progress=None, priors: dict[str, tuple[float, float]] | None = None) -> dict:
    """Run the closing-the-loop procedure; returns the diagnosis document.

    ``priors``: ``key -> (mean, sd)`` for nuisance and candidate parameters, what the
    lab states (``candidates.nuisance_priors``); every fit is then MAP.
    """
    s = settings or Settings()
    t0 = time.perf_counter()
    counter = SimulationCounter()
    train, valid = split_runs(runs, s.split)
    priors = dict(priors or {})
    n_fits = 0

    def say(msg):
        log.info(msg)
        if progress:
            progress(msg)

    def refit(spec: ModelSpec):
        nonlocal n_fits
        n_fits += 1
        return fit(spec.with_priors(priors), train, s.max_nfev, s.n_jobs, simulations=counter)

    def held_out(res) -> dict:
        return _summary(_metrics(res.spec, valid, s.n_jobs, counter)[1])

    def earns(res_with, res_without, summ_with, summ_without) -> tuple[bool, float, float]:
        """Does the richer model pass the forward bar against the poorer one?"""
        improvement = (1.0 - _score(summ_with) / _score(summ_without)) if _score(summ_without) > 0 else 0.0
        d = delta_bic_common(res_without, res_with)
        return bool(improvement >= s.min_improvement and d <= s.max_delta_bic), improvement, d

    say(f"baseline fit on {len(train)} training runs ({len(valid)} held out by {s.split})")
    current = refit(base_spec)
    baseline_fit = current
    _, base_rows_v = _metrics(current.spec, valid, s.n_jobs, counter)
    base_summary = _summary(base_rows_v)
    selected: list[str] = []
    steps = []
    all_candidates = []
    rivals: list[dict] = []
    dropped: list[dict] = []
    names = [n for n in candidate_parameters() if n not in s.force_out]
    for forced in s.force_in:
        if forced not in candidate_parameters():
            raise IdentificationError(f"force_in names {forced!r}, which is not a candidate effect; "
                                      f"candidates: {sorted(candidate_parameters())}")
        say(f"forced in: {forced}")
        current = refit(_extend(current.spec, forced, current.values, train))
        selected.append(forced)
    cur_summary = held_out(current)
    floors = [noise_floor(r) for r in valid]
    floor = {k: float(np.mean([f[k] for f in floors])) for k in ("velocity_nrmse", "pressure_nrmse")}

    def at_noise_floor(summary) -> bool:
        return all(summary[k] is not None and summary[k] <= EXPLAINED_FACTOR * floor[k] for k in floor)

    stopped_at_noise = False
    tried_sets: set[frozenset] = {frozenset(selected)}
    while len(selected) < s.max_effects:
        if at_noise_floor(cur_summary):
            stopped_at_noise = True
            say("held-out error at the noise floor: nothing left to explain")
            break
        todo = [n for n in names if n not in selected and n not in excluded_by(selected)
                and frozenset(selected + [n]) not in tried_sets]
        if not todo:
            say("every candidate has been tried against this model")
            break
        # the model to beat gets the same optimisation effort as a candidate: refit it
        # from where it is, so a candidate is not credited with the fit's extra iterations
        again = refit(current.spec)
        if again.chisqr < current.chisqr:
            current, cur_summary = again, held_out(again)
            if at_noise_floor(cur_summary):
                stopped_at_noise = True
                say("held-out error at the noise floor after refitting: nothing left to explain")
                break
        step_rows = []
        for name in todo:
            say(f"step {len(steps) + 1}: candidate {name}")
            fits, errors = [], []
            for start in candidate_starts(name):
                try:
                    fits.append(refit(_extend(current.spec, name, current.values, train).with_values(start)))
                except Exception as exc:  # a candidate whose fit fails is reported, not fatal
                    errors.append(str(exc)[:500])
            if not fits:
                step_rows.append({"effect": name, "error": "; ".join(errors), "accepted": False})
                continue
            res = min(fits, key=lambda f: f.chisqr)
            summ = held_out(res)
            passes, improvement, delta_bic = earns(res, current, summ, cur_summary)
            step_rows.append({
                "effect": name,
                "parameters": _param_doc(res, name),
                "metrics": summ,
                "train_chisqr": res.chisqr,
                "validation_improvement": improvement,
                "delta_bic": delta_bic,
                "flags": res.flags,
                "passes": passes,
                "_fit": res,
            })
        passing = [r for r in step_rows if r.get("passes")]
        best = max(passing, key=lambda r: r["validation_improvement"]) if passing else None
        if best is not None:
            best = _prefer_simpler(best, passing, s.max_delta_bic)
            rivals += _rivals(best, passing, s.max_delta_bic, len(steps) + 1)
        for r in step_rows:
            r["accepted"] = r is best
        steps.append({"step": len(steps) + 1, "before": cur_summary,
                      "candidates": [{k: v for k, v in r.items() if k != "_fit"} for r in step_rows]})
        if best is None:
            break
        selected.append(best["effect"])
        tried_sets.add(frozenset(selected))
        current = best["_fit"]
        cur_summary = best["metrics"]
        steps[-1]["added"] = best["effect"]
        say(f"added {best['effect']}: held-out error {100 * best['validation_improvement']:.1f} % lower, "
            f"ΔBIC {best['delta_bic']:.1f}")
        # backward: drop what no longer earns its place against the model without it
        for name in [e for e in selected[:-1] if e not in s.force_in]:
            poorer = refit(_without(current.spec, name, current.values))
            summ_poorer = held_out(poorer)
            keep, improvement, d = earns(current, poorer, cur_summary, summ_poorer)
            if not keep:
                say(f"dropped {name}: with {best['effect']} in, it no longer earns its place "
                    f"(held-out {100 * improvement:.1f} %, ΔBIC {d:.1f})")
                dropped.append({"effect": name, "step": len(steps), "validation_improvement": improvement,
                                "delta_bic": d})
                selected.remove(name)
                tried_sets.add(frozenset(selected))
                current, cur_summary = poorer, summ_poorer
        steps[-1]["after"] = cur_summary
        steps[-1]["selected_after"] = list(selected)
        steps[-1]["per_run_after"] = _per_run(current.spec, train, valid, s.n_jobs, counter)
    rivals = [r for r in rivals if r["effects"][0] in selected and r["effects"][1] not in selected]
    trust = _trust(current)
    for st in steps:
        all_candidates += [dict(c, step=st["step"]) for c in st["candidates"]]
    # final model on all runs: per-run metrics for the table (train and validation)
    final_sims_v, final_rows_v = _metrics(current.spec, valid, s.n_jobs, counter)
    _, final_rows_t = _metrics(current.spec, train, s.n_jobs, counter)
    base_sims_t, base_rows_t = _metrics(baseline_fit.spec, train, s.n_jobs, counter)
    base_sims_v, _ = _metrics(baseline_fit.spec, valid, s.n_jobs, counter)
    base_all_sims = base_sims_t + base_sims_v
    base_all_rows = base_rows_t + base_rows_v
    final_sims_t, _ = _metrics(current.spec, train, s.n_jobs, counter)
    white_base = whiteness(_residuals(base_all_sims, train + valid))
    sig_base = signatures(train + valid, base_all_sims, base_all_rows)
    final_all = final_sims_t + final_sims_v
    white_final = whiteness(_residuals(final_all, train + valid))
    sig_final = signatures(train + valid, final_all, final_rows_t + final_rows_v)
    ratio = {k: (cur_summary[k] / floor[k]) if floor[k] > 0 and cur_summary[k] is not None else None
             for k in floor}
    remaining = any(r is not None and r > EXPLAINED_FACTOR for r in ratio.values())
    closest = None
    # the closest candidate is one tried against the final model (a last step that
    # added an effect tried its rivals against the model before it)
    if remaining and steps and not steps[-1].get("added"):
        last = [c for c in steps[-1]["candidates"] if not c.get("accepted") and "validation_improvement" in c]
        if last:
            best_c = max(last, key=lambda c: c["validation_improvement"])
            if best_c["validation_improvement"] > 0.02:
                closest = {"effect": best_c["effect"],
                           "validation_improvement": best_c["validation_improvement"],
                           "delta_bic": best_c["delta_bic"]}
    per_run = []
    for model, rows_t, rows_v in (("baseline", base_rows_t, base_rows_v),
                                  ("final", final_rows_t, final_rows_v)):
        for split, rows, rr in (("train", rows_t, train), ("validation", rows_v, valid)):
            for row, run in zip(rows, rr, strict=True):
                per_run.append({"dataset": run.dataset, "run": run.name, "model": model,
                                "split": split, **row})
    doc = {
        "split": {"by": s.split, "train": [r.name for r in train], "validation": [r.name for r in valid]},
        "settings": {"min_improvement": s.min_improvement, "max_delta_bic": s.max_delta_bic,
                     "force_in": list(s.force_in), "force_out": list(s.force_out)},
        "baseline": {"effects": [], "metrics": base_summary,
                     "per_run": _run_rows(train, base_rows_t, valid, base_rows_v),
                     "parameters": baseline_fit.parameters_doc(), "fit": baseline_fit.fit_doc(),
                     "flags": baseline_fit.flags},
        "residual_tests": {"whiteness_p": white_base["whiteness_p"],
                           "fraction_outside_band": white_base["fraction_outside_band"],
                           "acf_mean": white_base["acf_mean"],
                           "signatures": {k: v for k, v in sig_base.items() if k != "detail"},
                           "signature_detail": sig_base["detail"],
                           "description": describe(sig_base, white_base)},
        "candidates": all_candidates,
        "steps": steps,
        "selected_effects": selected,
        "rivals": rivals,
        "dropped": dropped,
        "trust": trust,
        "priors": {k: {"mean": m, "sd": sd} for k, (m, sd) in sorted(priors.items())},
        "final": {"effects": selected, "metrics": cur_summary,
                  "effect_notes": _effect_notes(current, selected, train + valid),
                  "parameters": current.parameters_doc(), "fit": current.fit_doc(),
                  "flags": current.flags},
        "noise_floor": {"metrics": floor, "final_to_noise": ratio, "stopped_at_noise": stopped_at_noise,
                        "explained_factor": EXPLAINED_FACTOR},
        "unexplained": {"remaining": remaining,
                        "closest_candidate": closest,
                        "whiteness_p": white_final["whiteness_p"],
                        "fraction_outside_band": white_final["fraction_outside_band"],
                        "signatures": {k: v for k, v in sig_final.items() if k != "detail"},
                        "description": (describe(sig_final, white_final) + _closest_words(closest)
                                        if remaining else
                                        "the held-out error is at the measurement noise floor "
                                        f"(velocity {ratio['velocity_nrmse']:.2f}x, pressure "
                                        f"{ratio['pressure_nrmse']:.2f}x the noise NRMSE); "
                                        + describe(sig_final, white_final))},
        "per_run": per_run,
        "traces": _traces(train + valid, base_all_sims, final_all, len(train)),
        "n_fits": n_fits,
        "n_simulations": counter.n,
        "elapsed_s": time.perf_counter() - t0,
    }
    return doc


def _n_fitted(row: dict) -> int:
    return sum(1 for p in row["parameters"].values() if not p.get("fixed"))


def _prefer_simpler(best: dict, passing: list[dict], max_delta_bic: float) -> dict:
    """Parsimony between candidates that model the same physics (the registry's
    ``excludes``; e.g. ``entrained_air_by_load`` nests ``entrained_air`` at zero
    slope): the richer one is kept only if the training data support its extra
    parameters strongly (ΔBIC of richer against simpler <= ``max_delta_bic``);
    otherwise the simpler one, which also passed, is added."""
    rivals = [r for r in passing if r is not best and r["effect"] in get_effect(best["effect"]).excludes
              and _n_fitted(r) < _n_fitted(best)]
    for r in sorted(rivals, key=lambda r: -r["validation_improvement"]):
        d = delta_bic_common(r["_fit"], best["_fit"])
        if d > max_delta_bic:
            best["parsimony"] = (f"not added: {r['effect']} passes too and the extra parameters of "
                                 f"{best['effect']} are not supported (ΔBIC {d:.1f} against it)")
            r["parsimony"] = f"added in place of {best['effect']} (simpler; ΔBIC of the richer {d:.1f})"
            return r
        best["parsimony"] = f"preferred to {r['effect']} (ΔBIC {d:.1f} against it)"
    return best


def _rivals(best: dict, passing: list[dict], max_delta_bic: float, step: int) -> list[dict]:
    """Candidates of one step that pass the bar too and that the training data do not
    strongly tell apart from the one added (ΔBIC of the added against them above
    ``max_delta_bic``); nested variants of the same physics (``excludes``) are a
    parsimony question, not rivals.  Both fits are reported."""
    out = []
    for r in passing:
        if r is best or r["effect"] in get_effect(best["effect"]).excludes \
                or best["effect"] in get_effect(r["effect"]).excludes:
            continue
        d = delta_bic_common(r["_fit"], best["_fit"])
        if d > max_delta_bic:
            out.append({
                "effects": [best["effect"], r["effect"]],
                "step": step,
                "reason": (f"both pass the bar at step {step} (held-out error "
                           f"{100 * best['validation_improvement']:.0f} % and "
                           f"{100 * r['validation_improvement']:.0f} % lower) and the training data do "
                           f"not strongly prefer {best['effect']} (ΔBIC {d:.1f} against {r['effect']}): "
                           "the recorded channels cannot separate them"),
                "fits": {x["effect"]: {"parameters": x["parameters"], "metrics": x["metrics"],
                                       "delta_bic": x["delta_bic"]} for x in (best, r)},
            })
    return out


def _trust(result) -> dict:
    """Whether the conclusion can be trusted: not when a nuisance ended on its bound
    (the data pushed it past what it physically can be: some unmodelled effect is
    hiding in it)."""
    reasons = [f for k, f in result.bound_flags.items() if k in NUISANCES]
    reasons += [f for f in result.flags if "prior standard deviations" in f]
    return {"trusted": not reasons,
            "reasons": [r + ": an unmodelled effect may be hiding in it; do not trust the selection "
                        "until it is understood" for r in reasons]}


def _effect_notes(result, selected: list[str], runs: list[RunData]) -> dict[str, str]:
    """What the fitted values of run-dependent effects mean for the runs (registry hook)."""
    out = {}
    for name in selected:
        eff = get_effect(name)
        if eff.describe_runs is None:
            continue
        values = {fp.name: result.values[fp.key] for fp in result.spec.free if fp.effect == name}
        values = {**eff.defaults(), **result.spec.effects.get(name, {}), **values}
        out[name] = eff.describe_runs(values, [r.load_N for r in runs])
    return out


def _run_rows(train: list[RunData], rows_t: list[dict], valid: list[RunData], rows_v: list[dict]) -> list[dict]:
    """Per-run NRMSE of velocity and pressure, with the run's split."""
    return [{"run": r.name, "split": split, "velocity_nrmse": row["velocity_nrmse"],
             "pressure_nrmse": row["pressure_nrmse"]}
            for split, runs, rows in (("train", train, rows_t), ("validation", valid, rows_v))
            for r, row in zip(runs, rows, strict=True)]


def _per_run(spec: ModelSpec, train: list[RunData], valid: list[RunData], n_jobs: int,
             counter: SimulationCounter | None = None) -> list[dict]:
    """Per-run NRMSE of a model on every run (train and validation)."""
    _, rows = _metrics(spec, train + valid, n_jobs, counter)
    return _run_rows(train, rows[:len(train)], valid, rows[len(train):])


def _closest_words(closest: dict | None) -> str:
    if not closest:
        return "; no candidate effect of the registry lowers the held-out error"
    return (f"; the closest candidate, {closest['effect']}, lowers the held-out error by "
            f"{100 * closest['validation_improvement']:.0f} % but does not pass the bar "
            f"(ΔBIC {closest['delta_bic']:.1f}): it explains part of the pattern, not all of it")


def _traces(runs, base_sims, final_sims, n_train) -> list[dict]:
    """Measured and simulated signals of every run (for the overlay figures)."""
    rows = []
    for k, (run, b, f) in enumerate(zip(runs, base_sims, final_sims, strict=True)):
        nan = np.full(run.t_s.size, np.nan)
        rows.append({
            "dataset": run.dataset, "run": run.name, "split": "train" if k < n_train else "validation",
            "speed_command_rpm": run.speed_command_rpm, "load_N": run.load_N,
            "time_s": run.t_s, "velocity_m_s": run.velocity_m_s, "pressure_rod_Pa": run.pressure_Pa,
            "velocity_baseline_m_s": b[0] if b is not None else nan,
            "pressure_baseline_Pa": b[1] if b is not None else nan,
            "velocity_final_m_s": f[0] if f is not None else nan,
            "pressure_final_Pa": f[1] if f is not None else nan,
        })
    return rows


def delta_bic_common(old, new) -> float:
    """BIC(new) - BIC(old) with one effective sample size (the old model's ``N/tau``).

    Each fit's own ``tau`` differs; comparing BICs built on different sample sizes
    would reward a model for making its residuals more correlated.
    """
    n_eff = old.n_eff
    k_old, k_new = len(old.values), len(new.values)
    return float(n_eff * math.log(max(new.chisqr, 1e-300) / max(old.chisqr, 1e-300))
                 + (k_new - k_old) * math.log(n_eff))


def _residuals(sims, runs):
    out = []
    for sim, r in zip(sims, runs, strict=True):
        if sim is None:
            continue
        out.append((r.pressure_Pa - sim[1]) / r.p_scale * math.sqrt(r.t_s.size))
        out.append((r.velocity_m_s - sim[0]) / r.v_scale * math.sqrt(r.t_s.size))
    return [np.asarray(x) for x in out]
