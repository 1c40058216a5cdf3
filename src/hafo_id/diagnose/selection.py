"""Closing the loop: residual -> candidate effects -> refit -> held-out error.

1. Split the lift runs (:func:`plan_split`): a **test** run, chosen deterministically
   near the centre of the tested (load, speed) grid, takes part in no choice; its
   error before and after is the one reported (``final.metrics``).  The other runs,
   the **selection** runs, choose the effects by cross-validation: leave-one-load-out
   and leave-one-speed-out folds (where there are two loads / speeds or more; at most
   ``MAX_FOLDS_PER_SETTING`` of each), the score being the mean held-out error over
   the folds.  A dataset too small for a test run (fewer than ``MIN_RUNS_FOR_TEST``
   runs, or none inside the tested range) has ``test: []`` with the reason, and its
   final metrics are the cross-validated ones, labelled ``validation``.
2. Baseline: the thesis's model with its transient parameters (leakage orifice,
   effective bulk modulus, controller gains) fitted on the selection runs.
3. For each candidate effect of the registry: refit on the selection runs (the
   baseline's parameters and the effect's) for ΔBIC (BIC with the effective sample
   size ``N / tau`` of autocorrelated residuals); its cross-validated error from
   fold fits warm-started at that fit (:func:`cross_validate`: by default one
   Gauss-Newton step of the fold's objective from the full fit, the exact
   leave-group-out refit of a linearised model).
4. Forward selection: the candidate whose held-out error falls most is added if
   (a) the mean held-out NRMSE falls by at least ``min_improvement`` (relative,
   default 10 %), and (b) ΔBIC <= ``max_delta_bic`` (default -10, "very strong"
   evidence on Kass & Raftery's scale).  Refit, repeat until no candidate passes;
   every candidate is tried again at every step (effects mask each other: one that
   did not help before may help once another is in).  After each addition a
   backward step drops any effect that no longer earns its place: added last, it
   would not lower the held-out error by ``min_improvement_to_keep`` (default 5 %,
   below the bar to enter, as stepwise regression's F-to-remove is below its
   F-to-enter: an effect near the bar is not added and dropped in turn).  Candidates that pass in the same step
   and that the selection runs do not strongly tell apart from the one added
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
   when the final error (on the test runs) is not within ``EXPLAINED_FACTOR`` of
   their noise floor.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from hafo_id.diagnose.candidates import (
    candidate_parameters,
    candidate_starts,
    excluded_by,
    fixed_parameters,
    nested_start,
)
from hafo_id.diagnose.error_model import weighted_objective
from hafo_id.diagnose.prediction import prediction_bands, trace_columns
from hafo_id.diagnose.residual_tests import residual_block
from hafo_id.diagnose.residuals import describe, signatures, whiteness
from hafo_id.effects import get_effect
from hafo_id.identify import IdentificationError
from hafo_id.identify.profile import converged_with_intervals, parameter_jackknife
from hafo_id.identify.transient import (
    FIT_RTOLS,
    MAX_SOLVER_ERROR_S2TAU,
    ModelSpec,
    RunData,
    SimulationCounter,
    drive_architecture,
    fit,
    mean_metric,
    noise_floor,
    prior_residuals,
    prior_weight_at,
    residual_vector,
    run_metrics,
    simulate_runs,
    solver_tolerance,
    with_drive_architecture,
)

#: the final held-out error counts as explained when it is within this factor of
#: the measurement noise floor (the NRMSE white measurement noise alone would
#: leave); the factor allows for what is not white noise but no model defect either:
#: calibration gain errors, zero drift and quantisation of the transducers.
EXPLAINED_FACTOR = 2.0

#: the baseline's nuisance parameters (what the thesis's model fits besides its
#: physics): one ending on its bound means the data pushed it past what it can be
NUISANCES = ("cylinder_leak_area_m2", "fluid_bulk_modulus_Pa", "controller_kp_V_s_rad",
             "controller_ki_V_rad", "controller_kp_A_s_rad", "controller_ki_A_rad", "sensor.pressure_gain_error",
             "sensor.position_gain_error", "sensor.speed_gain_error")

log = logging.getLogger(__name__)


#: fewest runs with which one is held out as the test run (the folds need the rest)
MIN_RUNS_FOR_TEST = 5
#: most cross-validation folds per setting (load, speed): with more distinct values,
#: the lowest, the middle and the highest are held out in turn
MAX_FOLDS_PER_SETTING = 3
#: the held-out criteria of ``Settings.held_out_test``
HELD_OUT_TESTS = ("bar", "paired", "paired_runs")
#: the drive architectures of ``Settings.drive_architecture`` ("choose": by the data)
DRIVE_ARCHITECTURES = ("choose", "voltage", "current")
#: candidates whose fit is tried with either drive architecture (``choose``): the two
#: drives differ most at the current limit, where the thesis's unlimited baseline
#: cannot tell them apart
DRIVE_SENSITIVE = ("motor_torque_limit",)
#: fold families of ``Settings.split``
FOLD_FAMILIES = {"load+speed": ("load", "speed"), "load": ("load",), "speed": ("speed",)}


@dataclass
class Settings:
    #: cross-validation folds of the selection: "load+speed" (leave-one-load-out and
    #: leave-one-speed-out), "load" or "speed"
    split: str = "load+speed"
    min_improvement: float = 0.10
    #: the backward step's bar: an effect in the model stays while dropping it would
    #: raise the held-out error by at least this much (``earns_place``); lower than the
    #: bar to enter, as in stepwise regression's F-to-remove below F-to-enter, so an
    #: effect near the bar is not added at one step and dropped at the next
    min_improvement_to_keep: float = 0.05
    #: the held-out criterion: "bar" (the held-out error falls by ``min_improvement``),
    #: "paired" (the folds' held-out objectives fall in a one-sided paired t test on
    #: their log ratio at ``paired_alpha``; ``paired_fold_p``) or "paired_runs" (the same
    #: test over the selection runs' held-out objectives; ``paired_run_p``)
    held_out_test: str = "paired"
    paired_alpha: float = 0.01
    #: the backward step's level for "paired" / "paired_runs" (above ``paired_alpha``:
    #: easier to stay)
    paired_alpha_to_keep: float = 0.05
    max_delta_bic: float = -10.0
    max_effects: int = 3
    force_in: tuple[str, ...] = ()
    force_out: tuple[str, ...] = ()
    max_nfev: int = 40
    #: fold refits: 0 = one Gauss-Newton step from the full fit (``cross_validate``);
    #: n > 0 = a warm-started least-squares fit with a budget of n residual evaluations
    fold_max_nfev: int = 0
    #: with ``fold_max_nfev`` 0: Gauss-Newton steps of each fold's refit, all with the
    #: full fit's Jacobian (a chord iteration: one simulation of the fold per step)
    fold_gn_steps: int = 1
    #: the residuals' error model: "phase" (a variance per run, output and phase, set
    #: at the baseline's optimum; :mod:`hafo_id.diagnose.error_model`) or "none"
    error_model: str = "phase"
    #: the drive in the hydraulic fit (when the recorded speed does not drive the pump):
    #: "voltage" (the thesis's PI commanding the voltage, the default), "current" (a
    #: speed PI cascaded on a current loop, components/motor.py) or "choose" (both
    #: baselines fitted, the cascade kept when its ΔBIC against the thesis's is at most
    #: ``max_delta_bic``, and the candidates of ``DRIVE_SENSITIVE`` fitted with either;
    #: ``_drive_architecture``).  "choose" is not the default: on mc-030 it changed
    #: nothing (docs/closing-the-loop.md)
    drive_architecture: str = "voltage"
    n_jobs: int = 2

    @classmethod
    def from_config(cls, cfg: dict | None) -> Settings:
        cfg = dict(cfg or {})
        for key in ("force_in", "force_out"):
            cfg[key] = tuple(cfg.get(key, ()))
        known = {f for f in cls.__dataclass_fields__}
        out = cls(**{k: v for k, v in cfg.items() if k in known})
        if out.split not in FOLD_FAMILIES:
            raise IdentificationError(f"diagnosis.split is {out.split!r}; one of {sorted(FOLD_FAMILIES)}")
        if not 0.0 <= out.min_improvement_to_keep <= out.min_improvement:
            raise IdentificationError(
                f"diagnosis.min_improvement_to_keep is {out.min_improvement_to_keep}; it must lie between 0 and "
                f"diagnosis.min_improvement ({out.min_improvement}): a bar to stay above the bar to enter "
                "would let an effect be added and dropped in turn")
        if out.held_out_test not in HELD_OUT_TESTS:
            raise IdentificationError(f"diagnosis.held_out_test is {out.held_out_test!r}; one of "
                                      + ", ".join(repr(t) for t in HELD_OUT_TESTS))
        if not 0.0 < out.paired_alpha <= out.paired_alpha_to_keep < 1.0:
            raise IdentificationError(
                f"diagnosis.paired_alpha ({out.paired_alpha}) and paired_alpha_to_keep "
                f"({out.paired_alpha_to_keep}) must satisfy 0 < paired_alpha <= paired_alpha_to_keep < 1: "
                "a level to stay below the level to enter would let an effect be added and dropped in turn")
        if int(out.fold_gn_steps) < 1:
            raise IdentificationError(f"diagnosis.fold_gn_steps is {out.fold_gn_steps}; at least 1")
        if out.drive_architecture not in DRIVE_ARCHITECTURES:
            raise IdentificationError(f"diagnosis.drive_architecture is {out.drive_architecture!r}; one of "
                                      + ", ".join(repr(a) for a in DRIVE_ARCHITECTURES))
        if out.error_model not in ("phase", "none"):
            raise IdentificationError(f"diagnosis.error_model is {out.error_model!r}; one of 'phase', 'none'")
        return out


def _setting(by: str):
    return (lambda r: round(r.load_N, 6)) if by == "load" else (lambda r: round(r.speed_command_rpm, 6))


@dataclass
class Fold:
    """One cross-validation fold: the selection runs at one load (or speed) held out."""

    by: str
    value: float
    held: list[RunData]
    train: list[RunData]

    @property
    def name(self) -> str:
        return f"{self.by} {self.value:.4g} {'N' if self.by == 'load' else 'rpm'}"

    def doc(self) -> dict:
        return {"name": self.name, "by": self.by, "value": self.value,
                "unit": "N" if self.by == "load" else "rpm",
                "validation": [r.name for r in self.held], "train": [r.name for r in self.train]}


@dataclass
class SplitPlan:
    """Test runs (in no choice), selection runs, and the selection's folds."""

    test: list[RunData]
    selection: list[RunData]
    folds: list[Fold]
    test_reason: str | None
    selection_words: str

    def role(self, run: RunData) -> str:
        """``test`` for a test run, else ``train`` (a selection run, fitted on)."""
        return "test" if any(run is t for t in self.test) else "train"

    def doc(self) -> dict:
        return {"selection": self.selection_words, "test": [r.name for r in self.test],
                "test_reason": self.test_reason, "metrics_from": "test" if self.test else "validation",
                "selection_runs": [r.name for r in self.selection],
                "folds": [f.doc() for f in self.folds]}


def choose_test(runs: list[RunData]) -> tuple[list[RunData], str | None]:
    """The test run, deterministically: among the runs that lie strictly inside the
    tested range of load or of speed, and whose load and speed are each either inside
    that range or recorded in another run too (the test then asks the model to
    interpolate, never to extrapolate to a setting no selection run has), the one
    nearest the centre of the (load, speed) grid in rank units; ties go to the lower
    speed, the lower load, then the name.
    Returns ``([], reason)`` when there are fewer than ``MIN_RUNS_FOR_TEST`` runs or no
    such run."""
    if len(runs) < MIN_RUNS_FOR_TEST:
        return [], (f"only {len(runs)} lift runs (a test run needs {MIN_RUNS_FOR_TEST} or more): every run "
                    "is needed by the selection's folds; the metrics reported are the cross-validated "
                    "(validation) errors of the selection runs")
    kl, ks = _setting("load"), _setting("speed")
    loads, speeds = sorted({kl(r) for r in runs}), sorted({ks(r) for r in runs})

    def rank_offset(values, v):
        return (values.index(v) - (len(values) - 1) / 2) / max(len(values) - 1, 1)

    eligible = []
    for r in runs:
        others = [o for o in runs if o is not r]
        in_load, in_speed = loads[0] < kl(r) < loads[-1], speeds[0] < ks(r) < speeds[-1]
        covered = ((in_load or any(kl(o) == kl(r) for o in others))
                   and (in_speed or any(ks(o) == ks(r) for o in others)))
        if covered and (in_load or in_speed):
            d = rank_offset(loads, kl(r)) ** 2 + rank_offset(speeds, ks(r)) ** 2
            eligible.append((d, ks(r), kl(r), r.name, r))
    if not eligible:
        return [], ("no lift run lies inside the tested range of load or speed with its other setting "
                    "recorded in another run (a test run would be an extrapolation); the metrics "
                    "reported are the cross-validated (validation) errors of the selection runs")
    return [min(eligible, key=lambda e: e[:4])[-1]], None


def make_folds(runs: list[RunData], families: tuple[str, ...] = ("load", "speed")) -> list[Fold]:
    """Leave-one-``by``-out folds of ``runs`` for each ``by`` in ``families`` that has
    two values or more (at most ``MAX_FOLDS_PER_SETTING``: then the lowest, middle and
    highest); a fold whose held-out runs another fold already holds out is not repeated."""
    folds, seen = [], set()
    for by in families:
        key = _setting(by)
        values = sorted({key(r) for r in runs})
        if len(values) < 2:
            continue
        if len(values) > MAX_FOLDS_PER_SETTING:
            idx = np.unique(np.round(np.linspace(0, len(values) - 1, MAX_FOLDS_PER_SETTING)).astype(int))
            values = [values[i] for i in idx]
        for v in values:
            held = [r for r in runs if key(r) == v]
            names = frozenset(r.name for r in held)
            if names in seen:
                continue
            seen.add(names)
            folds.append(Fold(by, v, held, [r for r in runs if key(r) != v]))
    return folds


def plan_split(runs: list[RunData], split: str = "load+speed") -> SplitPlan:
    """The diagnosis's use of the runs: test runs (:func:`choose_test`), the others for
    the selection, and the selection's cross-validation folds (:func:`make_folds`)."""
    if split not in FOLD_FAMILIES:
        raise IdentificationError(f"diagnosis.split is {split!r}; one of {sorted(FOLD_FAMILIES)}")
    families = FOLD_FAMILIES[split]
    test, reason = choose_test(runs)
    selection = [r for r in runs if all(r is not t for t in test)]
    folds = make_folds(selection, families)
    if test and not folds:
        test, reason, selection = [], ("holding a test run out would leave the selection no fold; the metrics "
                                       "reported are the cross-validated (validation) errors"), list(runs)
        folds = make_folds(selection, families)
    if not folds:
        raise IdentificationError(
            f"cross-validating the selection needs lift runs at two {' or two '.join(s + 's' for s in families)} "
            f"at least; the {len(runs)} runs have {len({_setting('load')(r) for r in runs})} load(s) and "
            f"{len({_setting('speed')(r) for r in runs})} speed(s)")
    used = [f.by for f in folds]
    words = " and ".join(f"leave-one-{by}-out" for by in families if by in used)
    return SplitPlan(test, selection, folds, reason, words)


#: forward-difference step of the fold Jacobian, in the fitted (log/linear) units (as ``fit``)
JAC_STEP_U = 1e-3


def _blocks(runs: list[RunData]) -> list[int]:
    """Rows of each run's block in ``residual_vector`` (in order)."""
    return [residual_vector([None], [r]).size for r in runs]


def cross_validate(res, folds: list[Fold], selection: list[RunData], n_jobs: int,
                   counter: SimulationCounter | None = None, fold_max_nfev: int = 0,
                   refit=None, fold_gn_steps: int = 1) -> dict:
    """Cross-validated error of the model of fit ``res`` (fitted on ``selection``).

    Each fold's model is the fit refitted without the fold's held-out runs, warm-started
    at ``res``.  By default (``fold_max_nfev = 0``) that refit is one damped Gauss-Newton
    step of the fold's MAP objective from ``res``: with ``r`` and ``J`` the full fit's
    penalised residuals and Jacobian (``FitResult.residuals`` / ``jacobian``, else forward
    differences as in ``fit``) restricted to the fold's training rows and the priors' rows,

        (J^T J + lam diag(J^T J)) du = -J^T r,   lam = 1e-3,

    projected on the bounds; the step is kept if it lowers the fold's objective (else a
    quarter of it, else none).  For a model linear in its parameters that is the exact
    leave-group-out refit; near the full fit it is the first iteration of the refit.
    ``fold_gn_steps = k > 1``: up to ``k`` such steps, each from the last accepted point
    with the same Jacobian and the fold's residuals there (a chord iteration: one
    simulation of the fold per step), until a step lowers the fold's objective by less
    than 1e-4 of it.  ``fold_max_nfev = n > 0``: a least-squares refit
    (``refit(spec, runs, n)``) instead.

    Returns ``{"velocity_nrmse", "pressure_nrmse"}`` (means over the folds of each fold's
    mean over its held-out runs), ``folds`` (the same per fold, by name), ``per_run``
    (``run -> [metrics rows]``: a run's held-out metrics in every fold that held it out)
    and ``fold_values`` (``fold -> {parameter: value}``: each fold's refitted free
    parameters, the leave-group-out estimates a grouped jackknife over the loads and
    speeds is made of).
    """
    spec, u = res.spec, np.asarray(res.u, dtype=float)
    fold_rows: list[list[dict]] = []
    fold_u: list[np.ndarray] = []
    if fold_max_nfev > 0:
        for f in folds:
            fres = refit(spec, f.train, fold_max_nfev)
            fold_u.append(np.asarray(fres.u, dtype=float))
            fold_rows.append(_held_rows(simulate_runs(fres.spec, [fres.spec.u0()], f.held, n_jobs, counter)[0],
                                        f.held))
    else:
        lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
        w = float(getattr(res, "prior_weight", 0.0) or 0.0)
        offsets = np.concatenate([[0], np.cumsum(_blocks(selection))])
        n_prior = sum(1 for fp in spec.free if fp.hint.prior is not None) if w else 0
        r_fit, J_fit = getattr(res, "residuals", None), getattr(res, "jacobian", None)
        if (r_fit is not None and J_fit is not None and r_fit.shape == (offsets[-1] + n_prior,)
                and J_fit.shape == (offsets[-1] + n_prior, u.size)):
            # the fit's own residuals and Jacobian at its optimum (fit on these runs)
            n = int(offsets[-1])
            r0, J = r_fit[:n], J_fit[:n]
            rp0, Jp = r_fit[n:], (J_fit[n:] if n_prior else None)
        else:
            steps = np.where(u + JAC_STEP_U <= hi, JAC_STEP_U, -JAC_STEP_U)
            points = [u] + [u + np.eye(u.size)[j] * steps[j] for j in range(u.size)]
            sims = simulate_runs(spec, points, selection, n_jobs, counter)
            rp = [prior_residuals(spec, x, w) if w else np.zeros(0) for x in points]
            r0 = residual_vector(sims[0], selection)
            J = np.column_stack([(residual_vector(row, selection) - r0) / steps[j]
                                 for j, row in enumerate(sims[1:])])
            rp0 = rp[0]
            Jp = np.column_stack([(rp[j + 1] - rp[0]) / steps[j] for j in range(u.size)]) if rp0.size else None
        index = {r.name: k for k, r in enumerate(selection)}

        def at_full(held: list[RunData]) -> list[dict]:
            return _held_rows(simulate_runs(spec, [u], held, n_jobs, counter)[0], held)

        for f in folds:
            rows = np.concatenate([np.arange(offsets[index[r.name]], offsets[index[r.name] + 1])
                                   for r in f.train])
            Jf, rf = J[rows], r0[rows]
            if Jp is not None:
                Jf, rf = np.vstack([Jf, Jp]), np.concatenate([rf, rp0])
            A = Jf.T @ Jf
            A = A + 1e-3 * np.diag(np.maximum(np.diag(A), 1e-12 * max(float(np.max(np.diag(A))), 1e-300)))
            x_cur, r_cur, cost_cur = u, rf, float(rf @ rf)
            chosen = None
            for _ in range(max(int(fold_gn_steps), 1)):
                du = np.linalg.solve(A, -Jf.T @ r_cur)
                moved = False
                for scale in (1.0, 0.25):
                    x = np.clip(x_cur + scale * du, lo, hi)
                    row = simulate_runs(spec, [x], f.train + f.held, n_jobs, counter)[0]
                    if not all(sim is not None for sim in row):
                        continue
                    rt = residual_vector(row[:len(f.train)], f.train)
                    if w:
                        rt = np.concatenate([rt, prior_residuals(spec, x, w)])
                    if float(rt @ rt) < cost_cur:
                        gain = 1.0 - float(rt @ rt) / cost_cur
                        x_cur, r_cur, cost_cur = x, rt, float(rt @ rt)
                        chosen = _held_rows(row[len(f.train):], f.held)
                        moved = gain > 1e-4
                        break
                if not moved:
                    break
            fold_rows.append(chosen if chosen is not None else at_full(f.held))
            fold_u.append(np.asarray(x_cur, dtype=float))
    per_fold = {f.name: _summary(rows) for f, rows in zip(folds, fold_rows, strict=True)}
    fold_values = {f.name: spec.values(x) for f, x in zip(folds, fold_u, strict=True)}
    per_run: dict[str, list[dict]] = {}
    for f, rows in zip(folds, fold_rows, strict=True):
        for r, row in zip(f.held, rows, strict=True):
            per_run.setdefault(r.name, []).append(row)
    out = {}
    for key in ("velocity_nrmse", "pressure_nrmse", "objective"):
        vals = [m[key] for m in per_fold.values()]
        out[key] = None if any(v is None for v in vals) else float(np.mean(vals))
    return {**out, "folds": per_fold, "per_run": per_run, "fold_values": fold_values}


def _held_rows(sims, held: list[RunData]) -> list[dict]:
    """Metrics rows of held-out runs, each with its ``objective``: the sum of squares
    of its data residuals (``residual_vector``: every output, the fit's weights)."""
    rows = []
    for sim, r in zip(sims, held, strict=True):
        e = residual_vector([sim], [r])
        rows.append({**run_metrics(sim, r), "objective": float(e @ e)})
    return rows


def _mean_rows(rows: list[dict]) -> dict:
    """Per-metric mean of metrics rows (``None`` skipped; ``None`` when all are); a
    flag is true if it is in any row, any other entry is the first row's."""
    out = {}
    for k in rows[0]:
        vals = [r.get(k) for r in rows]
        if any(isinstance(v, bool) for v in vals) and all(isinstance(v, bool) or v is None for v in vals):
            out[k] = any(bool(v) for v in vals)
        elif all(isinstance(v, int | float) or v is None for v in vals):
            out[k] = mean_metric(rows, k)
        else:
            out[k] = vals[0]
    return out


def _metrics(spec: ModelSpec, runs: list[RunData], n_jobs: int, counter: SimulationCounter | None = None):
    sims = simulate_runs(spec, [spec.u0()], runs, n_jobs, counter)[0]
    rows = [run_metrics(s, r) for s, r in zip(sims, runs, strict=True)]
    return sims, rows


def _summary(rows: list[dict]) -> dict:
    out = {"velocity_nrmse": mean_metric(rows, "velocity_nrmse"),
           "pressure_nrmse": mean_metric(rows, "pressure_nrmse")}
    if rows and all("objective" in r for r in rows):
        out["objective"] = mean_metric(rows, "objective")
    return out


def _score(summary: dict) -> float:
    """The held-out error a candidate must lower: the root of the held-out runs'
    objective (every recorded output, the fit's weights) where the summary has it,
    else the mean of the velocity and rod-pressure NRMSEs."""
    if summary.get("objective") is not None:
        return math.sqrt(summary["objective"])
    v, p = summary["velocity_nrmse"], summary["pressure_nrmse"]
    if v is None or p is None:
        return math.inf
    return 0.5 * (v + p)


def _extend(spec: ModelSpec, effect: str, values: dict, runs: list[RunData]) -> ModelSpec:
    """``spec`` with the candidate ``effect`` and its free parameters (at ``values``).
    A parameter that takes over a base parameter's role (the effect's ``takes_over``)
    starts at the base's value."""
    took = {f"{effect}.{name}": getattr(spec.base, base) for name, base in get_effect(effect).takes_over}
    free = tuple(spec.with_values(values).free) + tuple(
        dataclasses.replace(fp, value=float(np.clip(took[fp.key], fp.lower, fp.upper))) if fp.key in took else fp
        for fp in candidate_parameters()[effect])
    effects = {k: dict(v) for k, v in spec.effects.items()}
    fixed = fixed_parameters(effect, runs)
    if fixed:
        effects[effect] = {**effects.get(effect, {}), **fixed}
    return ModelSpec(spec.base, effects, free, spec.rtol)


def _at_solver_tolerance(current, runs: list[RunData], refit, n_jobs: int, counter, say):
    """``(fit, doc)``: ``current``, or its refit at a tighter integrator tolerance when
    the integrator's error varies its objective by more than the data allow
    (:func:`hafo_id.identify.transient.solver_tolerance`).  Specs derived from the
    returned fit keep its tolerance."""
    rtol, doc = solver_tolerance(current, runs, n_jobs, counter)
    if rtol >= current.spec.rtol:
        return current, doc
    was = current.spec.rtol
    again = refit(dataclasses.replace(current.spec, rtol=rtol))
    say(f"integrator tolerance {was:g} -> {rtol:g}: at {was:g} its error varies the objective by "
        f"{doc['noise_s2tau'][f'{was:g}']:.2g} s²τ (S {current.chisqr:.6g} -> {again.chisqr:.6g})")
    doc["refit_chisqr"] = [float(current.chisqr), float(again.chisqr)]
    return again, doc


def _without(spec: ModelSpec, effect: str, values: dict) -> ModelSpec:
    """``spec`` with ``effect`` and its free parameters taken out."""
    spec = spec.with_values(values)
    free = tuple(fp for fp in spec.free if fp.effect != effect)
    effects = {k: dict(v) for k, v in spec.effects.items() if k != effect}
    return ModelSpec(spec.base, effects, free, spec.rtol)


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

    Parameters
    ----------
    base_spec : ModelSpec
        The baseline (the thesis's model and its free transient parameters).
    runs : list of RunData
        The lift runs of one dataset; :func:`plan_split` divides them into test runs
        (in no choice) and the selection runs with their folds.
    settings : Settings, optional
        The bar, the fold families, the fit budgets.
    progress : callable, optional
        Called with one line of text at every stage.
    priors : dict, optional
        ``key -> (mean, sd)`` for nuisance and candidate parameters, what the lab
        states (``candidates.nuisance_priors``); every fit is then MAP.

    Returns
    -------
    dict
        The diagnosis document (``diagnosis.json``; ``per_run`` and ``traces`` are
        popped by the stage into ``validation_metrics.csv`` and the traces file).

    Raises
    ------
    IdentificationError
        ``settings.split`` is not a fold family, the runs cannot be cross-validated
        (fewer than two loads or speeds), or ``force_in`` names no candidate effect.

    Examples
    --------
    Three lift runs of a plant with cross-piston laminar leakage, which the baseline
    lacks; the library is narrowed to that candidate so that the example runs fast:

    >>> from hafo_id.circuit import LiftExperiment, simulate
    >>> from hafo_id.diagnose.candidates import candidate_parameters
    >>> from hafo_id.identify.transient import ModelSpec, RunData
    >>> from hafo_id.io.ingest import differentiate
    >>> from hafo_id.parameters import SPEC_BY_NAME, load_parameters
    >>> params = load_parameters("prototype")
    >>> plant = {"laminar_leakage": {"coefficient_m3_s_Pa": 2e-12}}
    >>> runs = []
    >>> for rpm, lbf in ((800, 55), (800, 105), (1400, 80)):
    ...     lift = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.0, command_start_s=0.1)
    ...     sim = simulate(params, lift, plant)
    ...     t = sim.time_s
    ...     runs.append(RunData("plant", f"s{rpm}_l{lbf}", lift, t,
    ...                         differentiate(t, sim["position_m"], 0.25), sim["pressure_rod_Pa"],
    ...                         float(rpm), lift.load_N, 0.25, 0.0, t))
    >>> base = ModelSpec(params, {}, (SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(),))
    >>> others = tuple(n for n in candidate_parameters() if n != "laminar_leakage")
    >>> doc = diagnose(base, runs, Settings(split="load", force_out=others, max_nfev=15, n_jobs=1))
    >>> doc["selected_effects"], doc["trust"]["trusted"]
    (['laminar_leakage'], True)
    >>> f"{doc['final']['parameters']['laminar_leakage.coefficient_m3_s_Pa']['value']:.3g}"
    '2e-12'
    """
    # the fits' linear algebra is on matrices of a few thousand rows and ten columns:
    # BLAS threads gain nothing there and, beside the integrator's threads (or another
    # job on the cores), made each trust-region SVD a hundred times slower
    with threadpool_limits(limits=1, user_api="blas"):
        return _diagnose(base_spec, runs, settings or Settings(), progress, dict(priors or {}))


def _diagnose(base_spec: ModelSpec, runs: list[RunData], s: Settings, progress,
              priors: dict[str, tuple[float, float]]) -> dict:
    t0 = time.perf_counter()
    counter = SimulationCounter()
    plan = plan_split(runs, s.split)
    train, test, folds = plan.selection, plan.test, plan.folds
    n_fits = 0

    def say(msg):
        log.info(msg)
        if progress:
            progress(msg)

    # one penalised objective for every fit the diagnosis compares: the priors weigh
    # alike in the baseline, every candidate and every fold; a weight per fit would
    # make their chi-squares, and so ΔBIC and the held-out comparisons, differ by the
    # weighting alone.  The weight is the data's noise level at the baseline's
    # optimum (``prior_weight_at``), not at its start, where the residuals are the
    # prototype's misfit and would make the priors rule the data.
    prior_weight: float | None = None

    def refit(spec: ModelSpec, on: list[RunData] | None = None, max_nfev: int | None = None):
        nonlocal n_fits
        n_fits += 1
        return fit(spec.with_priors(priors), train if on is None else on, max_nfev or s.max_nfev, s.n_jobs,
                   simulations=counter, prior_weight=prior_weight)

    def cv(res) -> dict:
        return cross_validate(res, folds, train, s.n_jobs, counter, s.fold_max_nfev, refit, s.fold_gn_steps)

    cv_done: dict[int, tuple] = {}  # id(fit) -> (fit, its cross-validation): per-run rows for the table

    def held_out(res) -> dict:
        out = cv(res)
        cv_done[id(res)] = (res, out)
        return {**{k: v for k, v in out.items() if k not in ("per_run", "fold_values")},
                "runs": run_objectives(out["per_run"])}

    paired = s.held_out_test in ("paired", "paired_runs")

    def earns(res_with, res_without, summ_with, summ_without, forward: bool) -> tuple[bool, float, float, dict,
                                                                                       dict]:
        """Does the richer model earn its place against the poorer one, entering
        (``forward``) or staying?  (``earns_place``; the fourth item names the nuisances
        it releases when it passes by the prior, the last holds both paired p-values,
        ``folds`` (``paired_fold_p``) and ``runs`` (``paired_run_p``), whichever decided.)"""
        improvement = (1.0 - _score(summ_with) / _score(summ_without)) if _score(summ_without) > 0 else 0.0
        d = delta_bic_common(res_without, res_with)
        released = released_nuisances(res_without, res_with, priors)
        p_folds, p_runs = paired_fold_p(summ_with, summ_without), paired_run_p(summ_with, summ_without)
        p = p_runs if s.held_out_test == "paired_runs" else p_folds
        bar = s.min_improvement if forward else s.min_improvement_to_keep
        alpha = (s.paired_alpha if forward else s.paired_alpha_to_keep) if paired else None
        passes, by = earns_place(improvement, d, released, bar, s.max_delta_bic, p_paired=p, alpha=alpha,
                                 bar_too=not forward)
        return passes, improvement, d, (released if by == "prior" else {}), {"folds": p_folds, "runs": p_runs,
                                                                               "route": by}

    say(f"baseline fit on {len(train)} selection runs ({len(folds)} folds: {plan.selection_words}); "
        + (f"test: {', '.join(r.name for r in test)}" if test else f"no test run: {plan.test_reason}"))
    current = refit(base_spec)
    current, drive_doc = _drive_architecture(current, base_spec, s, refit, say)
    if s.error_model == "phase":
        # a residual variance per run, output and phase, at the baseline's optimum,
        # fixed from here on (error_model); the selection runs carry the weights, and
        # the priors weigh as the noise level of those weighted rows
        weighted_train, prior_weight = weighted_objective(current, train)
        weighted = {r.name: r for r in weighted_train}
        runs = [weighted.get(r.name, r) for r in runs]
        plan = plan_split(runs, s.split)
        train, test, folds = plan.selection, plan.test, plan.folds
        current = refit(current.spec)  # the baseline again, on that objective
    elif current.prior_weight > 0:  # the baseline again, now with the weight of its optimum
        prior_weight = prior_weight_at(current, train)
        current = refit(current.spec)
    # the integrator's tolerance from the data's noise: every fit from here on (the
    # candidates' specs derive from this one) simulates at it
    current, solver_doc = _at_solver_tolerance(current, train, refit, s.n_jobs, counter, say)
    baseline_fit = current
    base_summary = held_out(current)
    selected: list[str] = []
    steps = []
    all_candidates = []
    rivals: list[dict] = []
    dropped: list[dict] = []
    backward_tests: list[dict] = []  # every backward test, kept or not, with the route that kept it
    names = [n for n in candidate_parameters() if n not in s.force_out]
    for forced in s.force_in:
        if forced not in candidate_parameters():
            raise IdentificationError(f"force_in names {forced!r}, which is not a candidate effect; "
                                      f"candidates: {sorted(candidate_parameters())}")
        say(f"forced in: {forced}")
        current = refit(_extend(current.spec, forced, current.values, train))
        selected.append(forced)
    cur_summary = held_out(current) if s.force_in else base_summary
    floors = {r.name: noise_floor(r) for r in runs}
    keys = ("velocity_nrmse", "pressure_nrmse")
    # the floor of the cross-validated error: the same mean over folds of held-out runs
    floor_cv = {k: float(np.mean([np.mean([floors[r.name][k] for r in f.held]) for f in folds])) for k in keys}

    def at_noise_floor(summary) -> bool:
        return all(summary[k] is not None and summary[k] <= EXPLAINED_FACTOR * floor_cv[k] for k in keys)

    stopped_at_noise = False
    step_models: list[tuple[dict, ModelSpec]] = []
    tried_sets: set[frozenset] = {frozenset(selected)}
    previous: tuple[dict, list[dict]] | None = None  # the last step's addition and what passed with it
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
            starts = candidate_starts(name)
            strained = strained_nuisances(current, priors)
            starts = starts + [{**st, **strained} for st in starts] if strained else starts
            extended = _extend(current.spec, name, current.values, train)
            chosen_starts = _best_start(extended.with_priors(priors), starts, train, current, s.n_jobs, counter)
            specs = [extended]
            if name in DRIVE_SENSITIVE and s.drive_architecture == "choose":
                # where the drive's architecture shows: at its limit (``_drive_architecture``)
                other = with_drive_architecture(
                    extended, "voltage" if drive_architecture(extended) == "current" else "current")
                specs += [other] if other is not None else []
            for spec_k in specs:
                for start in chosen_starts:
                    try:
                        fits.append(refit(spec_k.with_values(start)))
                    except Exception as exc:  # a candidate whose fit fails is reported, not fatal
                        errors.append(str(exc)[:500])
            if not fits:
                step_rows.append({"effect": name, "error": "; ".join(errors), "accepted": False})
                continue
            res = min(fits, key=lambda f: f.chisqr)
            res, restarted, failure = _not_above_nested(res, current, extended, name, refit, errors)
            summ = held_out(res)
            passes, improvement, delta_bic, released, p_paired = earns(res, current, summ, cur_summary, True)
            step_rows.append({
                "effect": name,
                "drive_architecture": drive_architecture(res.spec),
                "parameters": _param_doc(res, name),
                "metrics": summ,
                "train_chisqr": res.chisqr,
                "validation_improvement": improvement,
                "paired_p": p_paired["folds"],
                "paired_run_p": p_paired["runs"],
                "delta_bic": delta_bic,
                "flags": res.flags + ([failure] if failure else []),
                **({"restarted_nested": True} if restarted else {}),
                "passes": passes,
                **({"releases": released} if released else {}),
                "_fit": res,
            })
        passing = [r for r in step_rows if r.get("passes")]
        if previous is not None:
            rivals += _explained_away(*previous, step_rows, len(steps) + 1, rivals)
        best = max(passing, key=lambda r: r["validation_improvement"]) if passing else None
        previous = (best, passing) if best is not None else None
        if best is not None:
            best = _prefer_simpler(best, passing, s.max_delta_bic)
            rivals += _rivals(best, passing, s.max_delta_bic, len(steps) + 1)
            rivals += _nuisance_rivals(best, current, cur_summary, len(steps) + 1)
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
            keep, improvement, d, _, p_kept = earns(current, poorer, cur_summary, summ_poorer, False)
            backward_tests.append({"effect": name, "step": len(steps), "kept": keep, "route": p_kept["route"],
                         "validation_improvement": improvement, "delta_bic": d,
                         "paired_p": p_kept["folds"], "paired_run_p": p_kept["runs"]})
            if not keep:
                say(f"dropped {name}: with {best['effect']} in, it no longer earns its place "
                    f"(held-out {100 * improvement:.1f} %, ΔBIC {d:.1f})")
                dropped.append({"effect": name, "step": len(steps), "validation_improvement": improvement,
                                "delta_bic": d, "paired_p": p_kept["folds"], "paired_run_p": p_kept["runs"]})
                selected.remove(name)
                tried_sets.add(frozenset(selected))
                current, cur_summary = poorer, summ_poorer
        steps[-1]["after"] = cur_summary
        steps[-1]["selected_after"] = list(selected)
        step_models.append((steps[-1], current.spec))
    rivals = [r for r in rivals if r["effects"][0] in selected and r["effects"][1] not in selected]
    # the selected model, fitted on: a fit that stopped at its budget is not at its
    # optimum, and its intervals (profiles about that point) would not be intervals
    polished = refit(current.spec, max_nfev=2 * s.max_nfev)
    if polished.chisqr < current.chisqr:
        current, cur_summary = polished, held_out(polished)
    # the selected model's effects may switch (a regulating valve, friction): its
    # objective may be rougher than the baseline's at the same tolerance
    at_tol, solver_final = _at_solver_tolerance(current, train, lambda spec: refit(spec, max_nfev=2 * s.max_nfev),
                                                s.n_jobs, counter, say)
    if at_tol is not current:
        current, cur_summary = at_tol, held_out(at_tol)
    for st in steps:
        all_candidates += [dict(c, step=st["step"]) for c in st["candidates"]]
    n_fits_selection, n_sims_selection = n_fits, counter.n
    # intervals about the optimum: a profile that finds a lower point restarts the fit
    # there (the selected effects do not change; the values, metrics and bands that
    # follow are the restarted fit's)
    at_optimum, final_parameters = converged_with_intervals(
        current, train, selected, lambda spec: refit(spec, max_nfev=2 * s.max_nfev), s.n_jobs, counter)
    if at_optimum is not current:
        current, cur_summary = at_optimum, held_out(at_optimum)
    trust = _trust(current)
    # the selection is over: from here on the test runs are simulated, never fitted
    everything = train + test
    for st, spec in step_models:
        st["per_run_after"] = _per_run(spec, everything, plan, s.n_jobs, counter)
    base_sims, base_rows = _metrics(baseline_fit.spec, everything, s.n_jobs, counter)
    final_sims, final_rows = _metrics(current.spec, everything, s.n_jobs, counter)
    bands = prediction_bands(current, train, everything, plan.role, folds, s.n_jobs, counter)
    final_cv = cv_done[id(current)][1] if id(current) in cv_done else cv(current)
    _with_jackknife(final_parameters, final_cv.get("fold_values") or {}, current.spec)
    base_cv = cv_done[id(baseline_fit)][1]
    n_t = len(train)
    if test:
        base_report, final_report = _summary(base_rows[n_t:]), _summary(final_rows[n_t:])
        floor_runs = test
    else:
        base_report, final_report = base_summary, cur_summary
        floor_runs = None
    floor = ({k: float(np.mean([floors[r.name][k] for r in floor_runs])) for k in keys} if floor_runs
             else dict(floor_cv))
    white_base = {**whiteness(_residuals(base_sims, everything)),
                  **residual_block(baseline_fit.spec, everything, s.n_jobs, counter)}
    sig_base = signatures(everything, base_sims, base_rows)
    white_final = {**whiteness(_residuals(final_sims, everything)),
                   **residual_block(current.spec, everything, s.n_jobs, counter)}
    sig_final = signatures(everything, final_sims, final_rows)
    ratio = {k: (final_report[k] / floor[k]) if floor[k] > 0 and final_report[k] is not None else None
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
    for model, rows, cvo in (("baseline", base_rows, base_cv), ("final", final_rows, final_cv)):
        for run, row in zip(everything, rows, strict=True):
            per_run.append({"dataset": run.dataset, "run": run.name, "model": model,
                            "split": plan.role(run), **row})
        for run in train:  # the cross-validated error: the fold refits that held the run out
            held = cvo["per_run"].get(run.name)
            if held:
                per_run.append({"dataset": run.dataset, "run": run.name, "model": model,
                                "split": "validation", **_mean_rows(held)})
    order = {"train": 0, "validation": 1, "test": 2}
    per_run.sort(key=lambda r: (r["model"] != "baseline", order[r["split"]]))
    metrics_words = ("means over the test runs, which took part in no choice" if test else
                     "cross-validated: means over the folds of the held-out selection runs (no test run: "
                     f"{plan.test_reason})")
    doc = {
        "split": plan.doc(),
        "drive_architecture": None if drive_doc is None else {**drive_doc, "final": drive_architecture(current.spec)},
        "settings": {"min_improvement": s.min_improvement,
                     "min_improvement_to_keep": s.min_improvement_to_keep, "held_out_test": s.held_out_test,
                     "paired_alpha": s.paired_alpha, "paired_alpha_to_keep": s.paired_alpha_to_keep,
                     "max_delta_bic": s.max_delta_bic,
                     "force_in": list(s.force_in), "force_out": list(s.force_out), "split": s.split,
                     "fold_max_nfev": s.fold_max_nfev, "fold_gn_steps": s.fold_gn_steps,
                     "drive_architecture": s.drive_architecture},
        "solver": {"baseline": solver_doc, "final": solver_final, "rtol": current.spec.rtol, "method": (
            "the integrator's relative tolerance, chosen at the baseline's optimum (for every fit after it) and "
            f"again at the selected model's: the loosest of {', '.join(f'{t:g}' for t in FIT_RTOLS)} at which "
            "the integrator's error varies the objective by at most "
            f"{MAX_SOLVER_ERROR_S2TAU:g} s²τ (standard deviation over the optimum and ±0.5 standard errors "
            "along each parameter; identify.transient.solver_tolerance)")},
        "metrics_note": f"baseline.metrics and final.metrics: {metrics_words}; steps and candidates: "
                        "cross-validated on the selection runs",
        "baseline": {"effects": [], "metrics": base_report, "validation_metrics": base_summary,
                     "per_run": _run_rows(base_rows, everything, plan),
                     "parameters": baseline_fit.parameters_doc(), "fit": baseline_fit.fit_doc(),
                     "flags": baseline_fit.flags},
        "residual_tests": {"whiteness_p": white_base["whiteness_p"],
                           "cross_correlation_p": white_base["cross_correlation_p"],
                           "structure_remains": white_base["structure_remains"],
                           "prewhitened": white_base["prewhitened"],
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
        "backward": backward_tests,
        "trust": trust,
        "priors": {k: {"mean": m, "sd": sd} for k, (m, sd) in sorted(priors.items())},
        "final": {"effects": selected, "metrics": final_report, "validation_metrics": cur_summary,
                  "effect_notes": _effect_notes(current, selected, everything),
                  "parameters": final_parameters,
                  # each fold's refit of the final model (its leave-one-load / -speed-out
                  # estimates): the spread a grouped jackknife makes of them is what the
                  # choice of operating points moves the estimates by
                  "fold_values": final_cv.get("fold_values"),
                  "fit": current.fit_doc(),
                  "flags": current.flags, "prediction_band": bands["doc"]},
        "noise_floor": {"metrics": floor, "validation_metrics": floor_cv, "final_to_noise": ratio,
                        "stopped_at_noise": stopped_at_noise, "explained_factor": EXPLAINED_FACTOR},
        "unexplained": {"remaining": remaining,
                        "closest_candidate": closest,
                        "whiteness_p": white_final["whiteness_p"],
                        "cross_correlation_p": white_final["cross_correlation_p"],
                        "structure_remains": white_final["structure_remains"],
                        "prewhitened": white_final["prewhitened"],
                        "fraction_outside_band": white_final["fraction_outside_band"],
                        "signatures": {k: v for k, v in sig_final.items() if k != "detail"},
                        "description": (describe(sig_final, white_final) + _closest_words(closest)
                                        if remaining else
                                        f"the {'test' if test else 'held-out'} error is at the measurement "
                                        f"noise floor (velocity {ratio['velocity_nrmse']:.2f}x, pressure "
                                        f"{ratio['pressure_nrmse']:.2f}x the noise NRMSE); "
                                        + describe(sig_final, white_final))},
        "per_run": per_run,
        "traces": _traces(everything, base_sims, final_sims, plan, bands["traces"]),
        "n_fits": n_fits,
        "n_simulations": counter.n,
        "cost": {"fits_selection": n_fits_selection, "simulations_selection": n_sims_selection,
                 "simulations_after_selection": counter.n - n_sims_selection},
        "elapsed_s": time.perf_counter() - t0,
    }
    doc["_final_fit"] = (current, train)  # for identifiability.analysis_block (the stage pops it)
    return doc


def _with_jackknife(parameters: dict, fold_values: dict, spec: ModelSpec) -> None:
    """Each parameter with an ``interval95`` gets ``jackknife``: the grouped jackknife
    over the folds' refits (``identify.profile.grouped_jackknife``), in its fitted
    coordinate, with the wider-per-side union of it and the profile interval."""
    log_scale = {fp.key: fp.hint.log for fp in spec.free}
    for key, entry in parameters.items():
        if "interval95" not in entry:
            continue
        jk = parameter_jackknife(key, entry.get("value"), fold_values, log_scale.get(key, False), entry["interval95"])
        if jk is not None:
            entry["jackknife"] = jk


def run_objectives(per_run: dict[str, list[dict]]) -> dict[str, float | None]:
    """Each selection run's held-out objective: the mean over the folds that held it
    out (``cross_validate``'s ``per_run``); ``None`` where a fold has none."""
    out = {}
    for name, rows in per_run.items():
        vals = [row.get("objective") for row in rows]
        out[name] = None if not vals or any(v is None for v in vals) else float(np.mean(vals))
    return out


def _one_sided_t_p(d: np.ndarray) -> float:
    """One-sided p of Student's t that the mean of ``d`` is not below 0."""
    sd = float(np.std(d, ddof=1))
    if sd == 0.0:
        return 0.0 if d[0] < 0 else 1.0
    from scipy.stats import t as student_t

    return float(student_t.cdf(float(np.mean(d)) / (sd / math.sqrt(d.size)), d.size - 1))


def paired_run_p(summ_with: dict, summ_without: dict) -> float | None:
    """One-sided p-value that the richer model's held-out objective is not lower, from
    the selection runs' paired log ratios ``d_r = ln(J_with,r / J_without,r)`` (each
    run's objective the mean over the folds that held it out, ``run_objectives``):
    Student's t with ``n - 1`` degrees of freedom over the ``n`` runs.  More pairs than
    :func:`paired_fold_p` (every selection run, against six folds with two families of
    three), so more power for an effect that helps every run a little; runs held out in
    the same fold share that fold's refit, so their ratios are not independent and the
    level is nominal (its size is measured on the benchmark's controls).  ``None`` with
    fewer than 3 runs carrying an objective.  ``held_out_test: paired_runs`` uses it."""
    rw, ro = summ_with.get("runs") or {}, summ_without.get("runs") or {}
    keys = [k for k in ro if k in rw and (ro[k] or 0) > 0 and (rw[k] or 0) > 0]
    if len(keys) < 3:
        return None
    return _one_sided_t_p(np.log([rw[k] / ro[k] for k in keys]))


def _drive_architecture(current, base_spec: ModelSpec, s: Settings, refit, say) -> tuple:
    """The baseline with the drive the data support (``Settings.drive_architecture``).

    The thesis states its PI's gains without units (§2.4.1): a PI commanding the
    voltage (eqs 2.11-2.12, the thesis's reading) and a speed PI cascaded on a current
    loop (the servo amplifiers such motors are sold with) are both drives that exist,
    with the same number of parameters, and they differ where it matters to the
    diagnosis: at the current limit and through the spin-up.  With "choose" both
    baselines are fitted from the same start and the cascade is kept when its ΔBIC
    against the thesis's is at most ``max_delta_bic``; below the limit the two are
    often alike (mc-030: ΔBIC +0.8), so the candidates of :data:`DRIVE_SENSITIVE` are
    fitted with either drive as well and the better fit is the candidate's (its row's
    ``drive_architecture``; ``final`` in the document).  Returns the fit to go on with
    and ``diagnosis.json``'s ``drive_architecture`` (``None`` when the drive is not in
    the hydraulic fit: the recorded speed drives the pump)."""
    given = drive_architecture(base_spec)
    want = s.drive_architecture
    other = "current" if given == "voltage" else "voltage"
    alt_spec = with_drive_architecture(base_spec, other)
    if alt_spec is None:
        return current, None
    if want == given:
        return current, {"chosen": given, "how": "set (diagnosis.drive_architecture)"}
    alt = refit(alt_spec)
    if want == other:
        return alt, {"chosen": other, "how": "set (diagnosis.drive_architecture)"}
    fits = {given: current, other: alt}
    thesis, cascade = fits["voltage"], fits["current"]
    d = delta_bic_common(thesis, cascade)
    chosen = "current" if d <= s.max_delta_bic else "voltage"
    say(f"drive: the cascaded current-mode drive against the thesis's voltage-mode PI, ΔBIC {d:.1f}: "
        f"{'the cascade' if chosen == 'current' else 'the thesis'}'s kept")
    return fits[chosen], {
        "chosen": chosen, "how": "chosen by the baseline's fit (diagnosis.drive_architecture: choose)",
        "delta_bic_current_vs_voltage": d, "max_delta_bic": s.max_delta_bic,
        "objective": {"voltage": thesis.chisqr, "current": cascade.chisqr},
        "gains": {a: {k: v for k, v in f.values.items() if k.startswith("controller_")} for a, f in fits.items()},
    }


def paired_fold_p(summ_with: dict, summ_without: dict) -> float | None:
    """One-sided p-value that the richer model's held-out objective is not lower, from
    the folds' paired log ratios ``d_f = ln(J_with,f / J_without,f)``: Student's t on
    ``mean(d) / (sd(d) / sqrt(k))`` with ``k - 1`` degrees of freedom (small when every
    fold's held-out error falls by about the same factor).  ``None`` with fewer than 3
    folds carrying an objective.  The folds share runs (each selection run is held out
    once per family), so the level is nominal; ``held_out_test: paired`` uses it."""
    fw, fo = summ_with.get("folds") or {}, summ_without.get("folds") or {}
    keys = [k for k in fo if k in fw and (fo[k].get("objective") or 0) > 0 and (fw[k].get("objective") or 0) > 0]
    if len(keys) < 3:
        return None
    return _one_sided_t_p(np.log([fw[k]["objective"] / fo[k]["objective"] for k in keys]))


def earns_place(improvement: float, delta_bic: float, released: dict, bar: float,
                max_delta_bic: float, p_paired: float | None = None,
                alpha: float | None = None, bar_too: bool = False) -> tuple[bool, str | None]:
    """Does a richer model earn its place against a poorer one, and by which route?

    By prediction (``"bar"``): its held-out error is ``bar`` (relative) lower; or, with
    ``alpha`` given (``held_out_test: paired``), the folds' paired test rejects "no
    lower" at ``alpha`` (``p_paired``, :func:`paired_fold_p`, route ``"paired"``).  By what
    the lab knows (``"prior"``): it releases a strained nuisance of the poorer model
    (``released_nuisances``) and predicts no worse.  Either way the penalised training
    objective must prefer it strongly, ΔBIC <= ``max_delta_bic``.  The forward step
    uses ``Settings.min_improvement`` as the bar, the backward step the lower
    ``Settings.min_improvement_to_keep`` (Efroymson's stepwise regression: the level
    to remove below the level to enter, or an effect on the margin cycles).

    ``bar_too`` (the backward step under a paired test): the bar is a route as well as
    the test, so an effect whose removal raises the held-out error by ``bar`` stays
    although the six folds' ratios scatter (on the quick benchmark at 9b43517 mc-051's
    by-pass leak, 16 % of the held-out error and ΔBIC −267, was dropped at p 0.058):
    staying asks "does the model without it predict no worse?", and a paired p above
    the level does not say that it does."""
    if delta_bic > max_delta_bic:
        return False, None
    if alpha is not None and p_paired is not None and p_paired <= alpha and improvement > 0.0:
        return True, "paired"
    if (alpha is None or bar_too) and improvement >= bar:
        return True, "bar"
    if released and improvement >= 0.0:
        return True, "prior"
    return False, None


#: how far (in deviance units, ``s²τ``: ``nested_excess``) a candidate's best fit may
#: end above the model without it before it counts as an optimiser failure.  Below it
#: lies the integrator's own roughness (at most ``MAX_SOLVER_ERROR_S2TAU`` = 0.1 at the
#: chosen tolerance) and the candidate whose data do not want it, fitted to the end of
#: its range (a gas content of 1e-6): on the first ten quick-benchmark diagnoses at
#: 445ae6b, without this slack, 69 candidate fits ended above their nested model, 54
#: were restarted (a fit each) and 49 still ended above it, 42 of those by less than
#: one unit (median 0.25)
NESTED_SLACK = 1.0


def nested_excess(res, current) -> float:
    """How far ``res`` ends above ``current`` in deviance units: ``n_eff ln(S/S₀)``
    (``current``'s effective sample size, as ``delta_bic_common``): the rise of
    ``D = ΔS/(s²τ)`` for a small excess."""
    return float(current.n_eff * math.log(max(res.chisqr, 1e-300) / max(current.chisqr, 1e-300)))


def _not_above_nested(res, current, extended: ModelSpec, effect: str, refit, errors: list[str]):
    """``(fit, restarted, failure)``: the candidate's best fit, or -- when it ends more
    than ``NESTED_SLACK`` deviance units above the model without the effect
    (``current``), which the extended model reproduces where the effect is off -- the
    better of it and a refit from there (``candidates.nested_start``); ``failure`` is
    the flag's text when the fit kept still ends that far above, else ``None``.  A
    candidate's penalised optimum lies no higher than its nested model's; a fit above
    it stopped in a poor basin or at its budget (on plant mc-049 the gas content's fit
    at step 2 ended 160 % above the model without it), and its held-out comparison
    would weigh the optimiser, not the physics."""

    def verdict(fit, restarted: bool):
        excess = nested_excess(fit, current)
        if excess <= NESTED_SLACK:
            return fit, restarted, None
        return fit, restarted, (
            f"the fit ends {excess:.3g} deviance units above the model without {effect} (S {fit.chisqr:.6g} > "
            f"{current.chisqr:.6g}" + (", also from where it is off" if restarted else "")
            + "): an optimiser failure, not evidence against it")

    if nested_excess(res, current) <= NESTED_SLACK:
        return res, False, None
    start = nested_start(effect)
    if not start:
        return verdict(res, False)
    try:
        again = refit(extended.with_values({**current.values, **start}))
    except Exception as exc:  # reported with the candidate, as its other fits' failures
        errors.append(f"restart where {effect} is off: {str(exc)[:400]}")
        return verdict(res, True)
    return verdict(again if again.chisqr < res.chisqr else res, True)


def _best_start(spec: ModelSpec, starts: list[dict], runs: list[RunData], current, n_jobs: int,
                counter: SimulationCounter | None = None, keep: int = 4) -> list[dict]:
    """Of several starting points of a candidate (a threshold effect across its active
    range, ``candidates.MULTI_STARTS``), the ``keep`` to fit from: one simulation of
    every run per start, and ``keep`` fits instead of one per start.

    The cost at a start is a poor guide to where its fit ends: on plant mc-030 (a
    drive current limit of 2.56 A, thesis channels) the start at 1.5 A cost the most
    and was the only one whose fit found the limit (ΔBIC -680); with ``keep = 2`` the
    two cheapest starts were fitted and both ended with the limit out of reach.  So
    every declared start is fitted (each threshold effect declares four).

    From a start where the threshold is never reached the objective is the current
    model's (``current.chisqr``) and the data do not depend on the threshold: a flat
    start.  Of the starts where the effect acts (the MAP objective differs from the
    current model's), the ``keep`` with the lowest objective are fitted (the best fit
    is kept by the caller); when none acts, the lowest."""
    if len(starts) <= keep:
        return starts
    points = [spec.with_values(st).u0() for st in starts]
    w = float(getattr(current, "prior_weight", 0.0) or 0.0)
    costs = []
    for u, row in zip(points, simulate_runs(spec, points, runs, n_jobs, counter), strict=True):
        r = residual_vector(row, runs)
        if w:
            r = np.concatenate([r, prior_residuals(spec, u, w)])
        costs.append(float(r @ r) if all(sim is not None for sim in row) else math.inf)
    acting = [k for k, c in enumerate(costs)
              if math.isfinite(c) and abs(c - current.chisqr) > 1e-6 * max(current.chisqr, 1e-300)]
    pool = sorted(acting or range(len(starts)), key=lambda k: costs[k])
    return [starts[k] for k in sorted(pool[:keep])]


#: a nuisance further than this many prior standard deviations from what the lab
#: states is strained: the model without the missing effect leans on it
STRAINED_Z = 3.0


def strained_nuisances(current, priors: dict[str, tuple[float, float]]) -> dict[str, float]:
    """Nuisances with a prior that the current model has pushed onto a fit bound or
    further than ``STRAINED_Z`` prior standard deviations from the lab's value, each
    mapped to that value (the prior mean).

    A candidate fitted from the current model starts where such a nuisance has taken
    up the missing effect: a position transducer gain 6 sd low in place of a 4 % flow
    loss (plant mc-009), the speed monitor's gain in place of a by-pass (mc-005).
    Along the valley from that start to the candidate's optimum the data hardly
    change and only the prior pulls, and a nuisance on its bound is frozen by the
    trust-region's bound scaling: the candidate stays at its small start.  So a
    candidate is also started with these nuisances back at the lab's values, and the
    better fit is kept."""
    out = {}
    for key, (mean, sd) in priors.items():
        if key not in current.values or not sd or sd <= 0:
            continue
        if key in current.on_bound or abs(current.values[key] - mean) > STRAINED_Z * sd:
            out[key] = float(mean)
    return out


def released_nuisances(poorer, richer, priors: dict[str, tuple[float, float]]) -> dict[str, list[float]]:
    """Nuisances strained in the ``poorer`` fit (``strained_nuisances``) that the
    ``richer`` one brings back within ``STRAINED_Z`` prior standard deviations of what
    the lab states, off their bounds: ``key -> [z poorer, z richer]``.

    Such an effect cannot lower the held-out error: the nuisance predicted the held-out
    runs as well as the effect does (a 4 % flow loss and a position transducer reading
    4 % low give the same velocity; plant mc-015: ΔBIC -303 and 0.8 % held-out).  What
    tells them apart is the lab's calibration, so the diagnosis credits the effect by
    that prior and reports the nuisance as its rival (``_nuisance_rivals``)."""
    out = {}
    for key in strained_nuisances(poorer, priors):
        mean, sd = priors[key]
        if key in richer.values and key not in richer.on_bound:
            z_after = (richer.values[key] - mean) / sd
            if abs(z_after) <= STRAINED_Z:
                out[key] = [round((poorer.values[key] - mean) / sd, 2), round(z_after, 2)]
    return out


def _nuisance_rivals(best: dict, current, cur_summary: dict, step: int) -> list[dict]:
    """An effect added by the prior (``released_nuisances``) has the strained nuisance
    as its rival: the recorded channels do not separate them, the lab's stated
    accuracy does.  Both fits are reported (the nuisance's is the model before)."""
    out = []
    for key, (z_before, z_after) in (best.get("releases") or {}).items():
        out.append({
            "effects": [best["effect"], key],
            "against": "nuisance",
            "step": step,
            "reason": (f"{best['effect']} does as well on the held-out runs as {key} at {z_before:+.1f} "
                       f"prior standard deviations from what the lab states (held-out error "
                       f"{100 * best['validation_improvement']:.1f} % lower with it); with it, {key} is at "
                       f"{z_after:+.1f}: the recorded channels cannot separate them; the lab's stated "
                       f"calibration accuracy decides (ΔBIC {best['delta_bic']:.1f}, priors included)"),
            "fits": {best["effect"]: {"parameters": best["parameters"], "metrics": best["metrics"],
                                      "delta_bic": best["delta_bic"]},
                     key: {"parameters": {key: {"value": current.values[key],
                                                "stderr": current.stderr.get(key)}},
                           "metrics": cur_summary, "delta_bic": 0.0}},
        })
    return out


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
                           f"{100 * r['validation_improvement']:.0f} % lower) and the training data "
                           + (f"do not strongly prefer {best['effect']}" if d <= 0 else
                              f"prefer {r['effect']}, which predicts the held-out runs less well")
                           + f" (ΔBIC {d:+.1f} of {best['effect']} against {r['effect']}): "
                           "the recorded channels cannot separate them"),
                "fits": {x["effect"]: {"parameters": x["parameters"], "metrics": x["metrics"],
                                       "delta_bic": x["delta_bic"]} for x in (best, r)},
            })
    return out


def _explained_away(added: dict, passed: list[dict], now: list[dict], step: int,
                    known: list[dict]) -> list[dict]:
    """Candidates that passed the bar beside the one ``added`` at the step before and
    no longer pass once it is in (tried again at ``step``, rows ``now``): what they
    explained, it explains.  Whichever of the two the training data prefer, the
    recorded channels do not separate them (with rod pressure alone, seal friction's
    preload and A_C times a cracking-pressure shift lift the steady rod pressure alike,
    and friction's pressure term takes up the load dependence a gain error leaves: on
    plant mc-020, with a 15 % cracking shift and 1.9 N of friction, both passed at
    step 1 with 32 % and 22 % lower held-out error, friction was added, and the
    cracking shift then gave 0.1 %).  Both fits of the step before are reported.  A
    pair already named (``known``) is not repeated."""
    named = {frozenset(r["effects"]) for r in known}
    out = []
    for r in passed:
        if r is added or frozenset((added["effect"], r["effect"])) in named:
            continue
        again = next((x for x in now if x["effect"] == r["effect"]), None)
        if again is None or again.get("passes") or "validation_improvement" not in again:
            continue
        out.append({
            "effects": [added["effect"], r["effect"]],
            "step": step - 1,
            "reason": (f"both pass the bar at step {step - 1} (held-out error "
                       f"{100 * added['validation_improvement']:.0f} % and "
                       f"{100 * r['validation_improvement']:.0f} % lower), and with {added['effect']} in, "
                       f"{r['effect']} no longer does (held-out {100 * again['validation_improvement']:+.1f} %, "
                       f"ΔBIC {again['delta_bic']:+.1f}): what it explains, {added['effect']} explains; "
                       "the recorded channels cannot separate them"),
            "fits": {x["effect"]: {"parameters": x["parameters"], "metrics": x["metrics"],
                                   "delta_bic": x["delta_bic"]} for x in (added, r)},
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


def _run_rows(rows: list[dict], runs: list[RunData], plan: SplitPlan) -> list[dict]:
    """Per-run NRMSE of velocity and pressure, with the run's role (``train``: a
    selection run, fitted on; ``test``: in no choice)."""
    return [{"run": r.name, "split": plan.role(r), "velocity_nrmse": row["velocity_nrmse"],
             "pressure_nrmse": row["pressure_nrmse"]} for r, row in zip(runs, rows, strict=True)]


def _per_run(spec: ModelSpec, runs: list[RunData], plan: SplitPlan, n_jobs: int,
             counter: SimulationCounter | None = None) -> list[dict]:
    """Per-run NRMSE of a model on every run (selection and test)."""
    _, rows = _metrics(spec, runs, n_jobs, counter)
    return _run_rows(rows, runs, plan)


def _closest_words(closest: dict | None) -> str:
    if not closest:
        return "; no candidate effect of the registry lowers the held-out error"
    return (f"; the closest candidate, {closest['effect']}, lowers the held-out error by "
            f"{100 * closest['validation_improvement']:.0f} % but does not pass the bar "
            f"(ΔBIC {closest['delta_bic']:.1f}): it explains part of the pattern, not all of it")


def _traces(runs, base_sims, final_sims, plan: SplitPlan, bands: dict | None = None) -> list[dict]:
    """Measured and simulated signals of every run (for the overlay figures); ``split``
    is the run's role (``train``: fitted on, ``test``: in no choice); the final model's
    95 % prediction band (``prediction.trace_columns``) where ``bands`` has the run."""
    rows = []
    for run, b, f in zip(runs, base_sims, final_sims, strict=True):
        nan = np.full(run.t_s.size, np.nan)
        rows.append({
            "dataset": run.dataset, "run": run.name, "split": plan.role(run),
            "speed_command_rpm": run.speed_command_rpm, "load_N": run.load_N,
            "time_s": run.t_s, "velocity_m_s": run.velocity_m_s, "pressure_rod_Pa": run.pressure_Pa,
            "velocity_baseline_m_s": b[0] if b is not None else nan,
            "pressure_baseline_Pa": b[1] if b is not None else nan,
            "velocity_final_m_s": f[0] if f is not None else nan,
            "pressure_final_Pa": f[1] if f is not None else nan,
            **trace_columns((bands or {}).get(run.name)),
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
        # the residuals as recorded (censored samples 0), not the error model's weighting:
        # the autocorrelation is of the model's misfit (and the figures recompute it so)
        out.append((r.pressure_Pa - sim[1]) / r.p_scale * math.sqrt(r.t_s.size) * r.uncensored("pressure_rod"))
        out.append((r.velocity_m_s - sim[0]) / r.v_scale * math.sqrt(r.t_s.size) * r.uncensored("velocity"))
    return [np.asarray(x) for x in out]
