"""The diagnosis's error model: one residual variance per run, output and phase.

A lift run's model error is not alike over the run.  On a plant the pressure rise
after the command rings and lags in ways no registry effect describes sample by
sample (the load's mass on the oil column rings near the sampling rate, a poppet
chatters); during the plateau the same model sits within a few noise deviations
of the record.  A least-squares fit with one variance for every sample weighs the
rise's misfit, tens of noise deviations over a few dozen samples, above the whole
plateau, so every comparison of the diagnosis is decided by how a candidate
changes the rise, and a mechanism the plateau shows plainly (seal friction: the
rod pressure, the cap pressure and the supply current all shift by a constant)
goes unseen.

The remedy is the feasible generalised least squares of a block-heteroscedastic
error model (Seber & Wild, *Nonlinear Regression*, sec. 2.8; Ljung, *System
Identification*, sec. 7.3 on weighting): each block ``k`` (a run's output in one
phase, :func:`hafo_id.diagnose.residual_tests.run_phases`: start, rise, plateau) has
its own standard deviation, estimated once from the baseline fit's residuals,

    s_k = max(rms_k, noise_k),

never below the block's measurement noise, and every sample of the block is
weighed by ``1 / s_k``.  Maximum likelihood with a variance per block concentrates
to ``sum_k N_k log SSE_k``: each block then counts by its samples, not by the size
of its misfit, and the fixed weights are that objective's Gauss-Newton weighting
at the baseline.  The weights are fixed for the whole diagnosis (every candidate,
fold and backward step is judged on one objective, like the priors' weight) and
normalised so that the baseline's sum of squares is unchanged.

A block with fewer than ``MIN_BLOCK_SAMPLES`` uncensored samples takes its output's
whole-run value.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

#: fewest uncensored samples in a block for its own variance
MIN_BLOCK_SAMPLES = 12


def _blocks_of(run) -> list[tuple[str, np.ndarray]]:
    """``(output, rows)`` of a run's residual vector, in ``residual_vector`` order."""
    n = run.t_s.size
    return [(o, np.arange(k * n, (k + 1) * n)) for k, o in enumerate(run.outputs)]


def noise_in_residual_units(run) -> dict[str, float]:
    """Each output's measurement noise in the units of its ``residual_vector`` rows:
    velocity and rod pressure over their spread, an extra output (already over its
    uncertainty per sample) the run's ``extra_weight``."""
    from hafo_id.identify.transient import noise_floor

    nf = noise_floor(run)
    out = {"velocity": nf["velocity_sd_m_s"] / run.v_scale, "pressure_rod": nf["pressure_sd_Pa"] / run.p_scale}
    for o in run.outputs:
        out.setdefault(o, run.extra_weight)
    return out


def phase_weights(residuals: np.ndarray, runs: list) -> list[dict[str, np.ndarray]]:
    """Per run, per output, the weight of each sample (see the module docstring),
    from the data residual rows ``residuals`` of a fit on ``runs`` (``residual_vector``
    order; censored rows are 0 and take no part)."""
    from hafo_id.diagnose.residual_tests import run_phases

    r = np.asarray(residuals, dtype=float)
    n_rows = sum(len(run.outputs) * run.t_s.size for run in runs)
    if n_rows != r.size:
        raise ValueError(f"{r.size} residual rows for runs with {n_rows}")
    out, scaled, raw = [], 0.0, 0.0
    offset = 0
    for run in runs:
        t = run.t_s
        noise = noise_in_residual_units(run)
        phases = run_phases(run)
        mine: dict[str, np.ndarray] = {}
        for output, rows in _blocks_of(run):
            e = r[offset + rows]
            valid = run.valid.get(output, np.ones(t.size, bool))
            w = np.zeros(t.size)
            whole = e[valid]
            s_run = max(float(np.sqrt(np.mean(whole**2))) if whole.size else 0.0, noise[output], 1e-300)
            for lo, hi in phases.values():
                block = (t >= lo) & (t < hi)
                ok = block & valid
                s_k = (max(float(np.sqrt(np.mean(e[ok] ** 2))), noise[output], 1e-300)
                       if ok.sum() >= MIN_BLOCK_SAMPLES else s_run)
                w[block] = 1.0 / s_k
            mine[output] = w
            scaled += float(np.sum((e * w) ** 2))
            raw += float(np.sum(e**2))
        out.append(mine)
        offset += len(run.outputs) * t.size
    c = math.sqrt(raw / scaled) if scaled > 0 else 1.0
    return [{o: c * w for o, w in mine.items()} for mine in out]


def weighted_runs(residuals: np.ndarray, runs: list) -> list:
    """Copies of ``runs`` that carry the error model's weights (``RunData.error_weight``)."""
    return [replace(run, error_weight=w) for run, w in zip(runs, phase_weights(residuals, runs), strict=True)]


def reweighted(residuals: np.ndarray, runs: list) -> np.ndarray:
    """Data residual rows computed without the error model (``residual_vector`` order),
    times the weights ``runs`` carry: the rows the weighted runs give at that point."""
    w = [np.broadcast_to(run.weight(o), run.t_s.shape) for run in runs for o in run.outputs]
    return np.asarray(residuals, dtype=float) * np.concatenate(w)


def carried_weights(weighted: list, runs: list) -> list:
    """Copies of ``runs`` that carry the error model's weights of ``weighted`` (the same
    runs, by name, of another record of the same protocol: the advice check's new
    record, ``benchmark_advice``), so that a fit on them is judged on the same
    objective.  A weight is a constant per phase, taken at each instant of the new
    record from the latest instant of the weighted run at or before it.

    Raises ``ValueError`` when a run of ``runs`` has no weighted run of its name."""
    by_name = {r.name: r for r in weighted}
    out = []
    for run in runs:
        src = by_name.get(run.name)
        if src is None:
            raise ValueError(f"run {run.name!r}: no weighted run of that name to take the error model's weights from")
        idx = np.clip(np.searchsorted(src.t_s, run.t_s, side="right") - 1, 0, src.t_s.size - 1)
        out.append(replace(run, error_weight={o: np.asarray(w, dtype=float)[idx] for o, w in src.error_weight.items()}))
    return out


def weighted_objective(baseline, runs: list) -> tuple[list, float | None]:
    """The diagnosis's objective from its unweighted baseline fit ``baseline`` (a
    ``FitResult`` on ``runs``): the runs with the phase weights of its residuals
    (``weighted_runs``), and the priors' weight at that point on those weighted rows
    (``transient._prior_weight``; ``None`` when the fit has no prior).  One function
    for :func:`hafo_id.diagnose.selection.diagnose` and for the rebuild of its final
    fit (``benchmark_advice.rebuilt_final_fit``), so both judge on one objective."""
    from hafo_id.identify.transient import _prior_weight

    r_base = np.asarray(baseline.residuals[:sum(r.n_residuals for r in runs)], dtype=float)
    weighted = weighted_runs(r_base, runs)
    prior_weight = _prior_weight(reweighted(r_base, weighted), weighted) if baseline.prior_weight > 0 else None
    return weighted, prior_weight
