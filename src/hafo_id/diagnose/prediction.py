"""Prediction bands of the final model (issue #15 item 3).

The 95 % band of what the *record* would show if the final model were right: the
parameters' uncertainty propagated by sampling, plus the measurement noise.

1. **Parameter draws.**  ``N_DRAWS`` vectors from the fit's Laplace approximation in
   the fitted coordinates ``u`` (``log(value)`` for log-scaled parameters): the
   multivariate normal about the MAP optimum with the Laplace posterior's covariance
   (:func:`laplace_covariance`),

       C_u = (J_d^T J_d / (s^2 tau) + J_p^T J_p / w^2)^-1,   s^2 = r_d^T r_d / (N - k),

   ``J_d`` the data rows of the penalised objective's Jacobian, ``J_p`` its priors'
   rows (weight ``w``: each prior counts as its standard deviation says), ``tau`` the
   residuals' integrated autocorrelation time; with ``w^2 = s^2 tau`` it is the
   ``s^2 tau (J^T J)^-1`` of the fit's standard errors (``identify.transient.fit``).
   A parameter the objective does not depend on (a flat Jacobian column) is held at
   its fitted value; a draw outside a bound is put on the bound (a parameter fitted
   on its bound thus gets a one-sided spread, as its profile interval is one-sided).
   The generator is ``numpy.random.default_rng(SEED)``.
2. **Simulation** of every run (selection and test) at every draw, as the fit
   compares them (``transient.simulate_runs``: the fit's differentiator for the
   velocity, the draw's sensor gains).  A draw the solver cannot integrate is counted
   and reported (``n_failed``), and the band is made of the others; a simulation that
   returns non-finite values raises :class:`~hafo_id.identify.IdentificationError`.
3. **Observation noise.**  Each sample of a draw's simulation is the centre of a
   normal of the run's measurement noise: for velocity and rod pressure the noise
   level of ``transient.noise_floor`` (the larger of the robust white-noise level and
   the scatter about a quadratic over the steady tail; the velocity's through the
   Savitzky-Golay differentiator's noise gain); for the supply current and the cap
   pressure the per-sample uncertainty the fit weighs them with (``current_sigma_A``,
   ``pressure_cap_sigma_Pa``).  The band per sample is the 2.5 % and 97.5 % quantile
   of that mixture of normals (computed, not sampled: with zero noise it is the
   draws' empirical quantiles; with zero parameter spread it is the nominal
   simulation +- 1.96 sigma).
4. **Coverage**: the fraction of recorded samples inside the band, per run and per
   output; per split: ``train`` (the selection runs the final model was fitted on),
   ``test`` (in no choice) and ``validation``: each cross-validation fold's model
   (the final fit moved by one damped Gauss-Newton step of the fold's objective, as
   ``selection.cross_validate``, without its line search) with its own covariance
   (the fold's rows of ``J``), drawn and simulated on the fold's held-out runs.
   ``held_out`` pools test and validation samples.

The band is pointwise (per sample), not simultaneous: about 5 % of the samples of a
right model fall outside it, in runs (the residuals are autocorrelated).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.special import ndtr

from hafo_id.identify import IdentificationError
from hafo_id.identify.transient import RunData, SimulationCounter, noise_floor, simulate_runs

#: parameter vectors drawn per model
N_DRAWS = 100
#: seed of the draws (``numpy.random.default_rng``)
SEED = 15
#: central probability of the band
LEVEL = 0.95
#: outputs: (name, simulated element or extra key, measured attribute, trace unit suffix)
OUTPUTS = (
    ("velocity", 0, "velocity_m_s", "m_s"),
    ("pressure", 1, "pressure_Pa", "Pa"),
    ("current", "current_A", "current_A", "A"),
    ("pressure_cap", "pressure_cap_Pa", "pressure_cap_Pa", "Pa"),
)
#: damping of the fold models' Gauss-Newton step (as ``selection.cross_validate``)
FOLD_DAMPING = 1e-3


def n_data_rows(res) -> int:
    """Rows of a fit's residual vector that are data (the priors' penalty rows follow:
    one per free parameter with a prior when the fit weighed priors); censored samples
    are zero rows among them (``FitResult.n_data`` counts only the informative ones)."""
    n_prior = sum(1 for fp in res.spec.free if fp.hint.prior is not None) if res.prior_weight else 0
    return int(np.asarray(res.residuals).size) - n_prior


def laplace_covariance(res, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the fitted coordinates ``u`` at a fit's MAP optimum: the Laplace
    posterior of the data's likelihood and the priors,

        C_u = (J_d^T J_d / (s^2 tau) + J_p^T J_p / w^2)^-1,   s^2 = r_d^T r_d / (N - k),

    ``J_d`` the data rows of the Jacobian, ``J_p`` the priors' penalty rows (weight
    ``w = FitResult.prior_weight``, so ``J_p / w`` is the Jacobian of ``(x - mu) / sd``:
    each prior weighs as its own standard deviation says), ``N`` the informative rows.
    With ``w^2 = s^2 tau`` (a fit that set its own prior weight) this is
    ``s^2 tau (J^T J)^-1``, the covariance of ``transient.fit``'s standard errors.

    Parameters
    ----------
    res : FitResult
        The fit (its ``residuals`` and ``jacobian``: data rows, then the priors' rows).
    rows : ndarray of int, optional
        The data rows to use (a fold's training rows); default all.  The priors' rows
        are always used.

    Returns
    -------
    cov_u : ndarray, shape (k, k)
        Zero in the rows and columns of the parameters the objective does not depend
        on (a flat column of ``J``, prior rows included, as ``transient.fit``).
    live : ndarray of bool, shape (k,)
        The parameters with a non-flat Jacobian column.

    Raises
    ------
    IdentificationError
        The fit kept no residuals or Jacobian, or the information matrix is singular.
    """
    r, J = getattr(res, "residuals", None), getattr(res, "jacobian", None)
    if r is None or J is None:
        raise IdentificationError(
            "prediction band: the fit kept no residuals/Jacobian (FitResult.residuals, "
            ".jacobian) to take its covariance from"
        )
    n, k = n_data_rows(res), J.shape[1]
    data = np.arange(n) if rows is None else np.asarray(rows, dtype=int)
    Jd, Jp, rd = J[data], J[n:], r[data]
    live = np.any(
        np.abs(np.vstack([Jd, Jp])) > 1e-12, axis=0
    )  # as the fit: a prior's row makes it live
    informative = int(
        np.count_nonzero(np.any(Jd != 0.0, axis=1) | (rd != 0.0))
    )  # censored rows are zero
    s2tau = max(float(rd @ rd) / max(informative - k, 1) * float(res.tau_int), 1e-300)
    H = Jd[:, live].T @ Jd[:, live] / s2tau
    if Jp.shape[0]:
        H = H + Jp[:, live].T @ Jp[:, live] / float(res.prior_weight) ** 2
    cov = np.zeros((k, k))
    try:
        cl = np.linalg.inv(H)
    except np.linalg.LinAlgError as err:
        raise IdentificationError(
            f"prediction band: the information matrix of the fit is singular ({err}); "
            f"parameters {[fp.key for fp in res.spec.free]}"
        ) from None
    if not np.all(np.isfinite(cl)):
        raise IdentificationError("prediction band: non-finite covariance of the fit")
    cov[np.ix_(live, live)] = 0.5 * (cl + cl.T)
    return cov, live


def draw_parameters(
    spec, u: np.ndarray, cov_u: np.ndarray, n_draws: int = N_DRAWS, seed: int = SEED
) -> np.ndarray:
    """``n_draws`` points of ``N(u, cov_u)`` in the fitted coordinates, each
    coordinate put on its bound where a draw falls outside (``Parameter.bounds_u``).

    Returns an array of shape ``(n_draws, k)``."""
    u = np.asarray(u, dtype=float)
    w, V = np.linalg.eigh(cov_u)
    root = V * np.sqrt(np.clip(w, 0.0, None))
    z = np.random.default_rng(seed).standard_normal((n_draws, u.size))
    lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
    return np.clip(u + z @ root.T, lo, hi)


def mixture_quantiles(
    centres: np.ndarray, sigma, level: float = LEVEL, iterations: int = 60
) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample lower and upper quantile (``(1 -+ level) / 2``) of the equal-weight
    mixture of normals ``N(centres[k, j], sigma[j]^2)`` over ``k``.

    Parameters
    ----------
    centres : ndarray, shape (K, n)
        The draws' simulations at ``n`` samples.
    sigma : float or ndarray, shape (n,)
        The observation noise's standard deviation per sample (0: the draws'
        empirical quantiles, ``numpy.quantile``'s linear rule).
    """
    c = np.asarray(centres, dtype=float)
    s = np.broadcast_to(np.asarray(sigma, dtype=float), c.shape[1:]).copy()
    a = (1.0 - level) / 2.0
    lo_q, hi_q = np.quantile(c, [a, 1.0 - a], axis=0)
    noisy = s > 0
    if not np.any(noisy):
        return lo_q, hi_q
    cn, sn = c[:, noisy], s[noisy]
    out = []
    for q in (a, 1.0 - a):
        left = cn.min(axis=0) - 8.0 * sn
        right = cn.max(axis=0) + 8.0 * sn
        for _ in range(iterations):
            mid = 0.5 * (left + right)
            below = ndtr((mid - cn) / sn).mean(axis=0) < q
            left = np.where(below, mid, left)
            right = np.where(below, right, mid)
        out.append(0.5 * (left + right))
    lo, hi = lo_q.copy(), hi_q.copy()
    lo[noisy], hi[noisy] = out
    return lo, hi


def noise_sd(run: RunData) -> dict[str, np.ndarray | float]:
    """The observation noise of a run per output: velocity [m/s] and rod pressure [Pa]
    from ``transient.noise_floor`` (its NRMSE times the signal's spread over
    ``sqrt(N)``); current [A] and cap pressure [Pa] the fit's per-sample sigma."""
    floor = noise_floor(run)
    out: dict[str, np.ndarray | float] = {
        "velocity": floor["velocity_sd_m_s"],
        "pressure": floor["pressure_sd_Pa"],
    }
    if run.current_A is not None:
        out["current"] = np.asarray(run.current_sigma_A, dtype=float)
    if run.pressure_cap_Pa is not None:
        out["pressure_cap"] = np.asarray(run.pressure_cap_sigma_Pa, dtype=float)
    return out


def _measured(run: RunData, attr: str):
    return getattr(run, attr, None)


def _simulated(sim, key):
    return sim[key] if isinstance(key, int) else getattr(sim, "extra", {}).get(key)


def run_bands(
    spec,
    points: np.ndarray,
    runs: list[RunData],
    n_jobs: int = 2,
    counter: SimulationCounter | None = None,
    with_noise: bool = True,
    where: str = "final model",
) -> list[dict]:
    """The band of each run from the simulations at ``points`` (draws in ``u``).

    Returns per run ``{"run", "n_failed", "bands": {output: (lo, hi)},
    "parameters_only": {output: (lo, hi)}, "noise_sd": {output: sd}}``.

    Raises
    ------
    IdentificationError
        A simulation returned non-finite values, or every draw of a run failed.
    """
    grid = simulate_runs(spec, [np.asarray(p) for p in points], runs, n_jobs, counter)
    out = []
    for j, run in enumerate(runs):
        sims = [(k, row[j]) for k, row in enumerate(grid) if row[j] is not None]
        n_failed = len(grid) - len(sims)
        if not sims:
            raise IdentificationError(
                f"prediction band ({where}): every one of the {len(grid)} parameter draws "
                f"failed to integrate on {run.dataset}/{run.name}"
            )
        noise = noise_sd(run)
        bands, par_only = {}, {}
        for name, key, attr, _ in OUTPUTS:
            if _measured(run, attr) is None:
                continue
            c = np.vstack([_simulated(s, key) for _, s in sims])
            bad = ~np.all(np.isfinite(c), axis=1)
            if np.any(bad):
                k = sims[int(np.flatnonzero(bad)[0])][0]
                raise IdentificationError(
                    f"prediction band ({where}): the {name} of {run.dataset}/{run.name} is not "
                    f"finite at parameter draw {k} ({spec.values(points[k])})"
                )
            par_only[name] = mixture_quantiles(c, 0.0)
            bands[name] = mixture_quantiles(c, noise[name] if with_noise else 0.0)
        out.append(
            {
                "run": run.name,
                "n_failed": n_failed,
                "bands": bands,
                "parameters_only": par_only,
                "noise_sd": noise,
            }
        )
    return out


#: output -> its name in ``RunData.valid`` (the samples a DAQ rail did not censor)
VALID_KEY = {"velocity": "velocity", "pressure": "pressure_rod", "pressure_cap": "pressure_cap"}


def _inside(run: RunData, band: dict) -> dict[str, tuple[int, int]]:
    """Per output ``(samples inside, samples)``, over the samples that count (a reading
    censored by a DAQ rail, ``RunData.valid``, is not a measurement and is left out)."""
    out = {}
    valid = getattr(run, "valid", None) or {}
    for name, _, attr, _ in OUTPUTS:
        if name in band:
            y = np.asarray(_measured(run, attr), dtype=float)
            lo, hi = band[name]
            keep = valid.get(VALID_KEY.get(name, name))
            keep = np.ones(y.size, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
            out[name] = (int(np.sum((y >= lo) & (y <= hi) & keep)), int(np.sum(keep)))
    return out


def _pool(rows: list[dict], key: str) -> dict:
    tot: dict[str, list[int]] = {}
    for r in rows:
        for name, (k, n) in r[key].items():
            t = tot.setdefault(name, [0, 0])
            t[0] += k
            t[1] += n
    return {
        name: {"fraction": k / n if n else None, "inside": k, "n_samples": n}
        for name, (k, n) in tot.items()
    }


def _fold_model(res, fold, selection: list[RunData]) -> tuple[np.ndarray, np.ndarray]:
    """A fold's model (``u`` after one damped Gauss-Newton step of its objective from
    the final fit, projected on the bounds) and its covariance (its rows of ``J``)."""
    sizes = [r.n_residuals for r in selection]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    index = {r.name: k for k, r in enumerate(selection)}
    rows = np.concatenate(
        [np.arange(offsets[index[r.name]], offsets[index[r.name] + 1]) for r in fold.train]
    )
    n = n_data_rows(res)
    J = np.vstack([res.jacobian[rows], res.jacobian[n:]])
    r = np.concatenate([res.residuals[rows], res.residuals[n:]])
    A = J.T @ J
    A = A + FOLD_DAMPING * np.diag(
        np.maximum(np.diag(A), 1e-12 * max(float(np.max(np.diag(A))), 1e-300))
    )
    du = np.linalg.solve(A, -J.T @ r)
    lo, hi = np.array([fp.bounds_u() for fp in res.spec.free]).T
    u = np.clip(np.asarray(res.u, dtype=float) + du, lo, hi)
    cov, _ = laplace_covariance(res, rows)
    return u, cov


def prediction_bands(
    res,
    selection: list[RunData],
    runs: list[RunData],
    role,
    folds=(),
    n_jobs: int = 2,
    counter: SimulationCounter | None = None,
    n_draws: int = N_DRAWS,
    seed: int = SEED,
) -> dict:
    """The final model's 95 % prediction band on every run, and its coverage.

    Parameters
    ----------
    res : FitResult
        The final fit (on ``selection``).
    selection : list of RunData
        The runs ``res`` was fitted on, in the fit's order.
    runs : list of RunData
        Every run to draw the band on (selection and test).
    role : callable
        ``run -> "train" | "test"`` (``SplitPlan.role``).
    folds : sequence of Fold
        The selection's cross-validation folds (their held-out runs get the fold
        model's band: the ``validation`` split); empty for none.
    n_draws, seed : int
        Parameter vectors drawn per model, and the generator's seed.

    Returns
    -------
    dict
        ``traces``: run name -> ``{output: (lo, hi)}`` of the final model; ``doc``:
        ``diagnosis.json`` ``final.prediction_band`` (method, draws, what the band
        contains, coverage per split and output, per run, failures, cost).

    Raises
    ------
    IdentificationError
        Non-finite simulations, or every draw of a run failed (see :func:`run_bands`).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    n0 = counter.n if counter is not None else 0
    cov, live = laplace_covariance(res)
    points = draw_parameters(res.spec, res.u, cov, n_draws, seed)
    final = run_bands(res.spec, points, runs, n_jobs, counter)
    per_run, n_failed = [], 0
    for run, b in zip(runs, final, strict=True):
        n_failed += b["n_failed"]
        per_run.append(
            {
                "run": run.name,
                "split": role(run),
                "model": "final",
                "n_failed": b["n_failed"],
                "inside": _inside(run, b["bands"]),
                "inside_parameters_only": _inside(run, b["parameters_only"]),
                "noise_sd": {
                    k: (float(np.median(v)) if np.ndim(v) else float(v))
                    for k, v in b["noise_sd"].items()
                },
            }
        )
    for fold in folds:
        u_f, cov_f = _fold_model(res, fold, selection)
        pts = draw_parameters(res.spec, u_f, cov_f, n_draws, seed)
        for run, b in zip(
            fold.held,
            run_bands(res.spec, pts, fold.held, n_jobs, counter, where=f"fold {fold.name}"),
            strict=True,
        ):
            n_failed += b["n_failed"]
            per_run.append(
                {
                    "run": run.name,
                    "split": "validation",
                    "model": f"fold {fold.name}",
                    "n_failed": b["n_failed"],
                    "inside": _inside(run, b["bands"]),
                    "inside_parameters_only": _inside(run, b["parameters_only"]),
                }
            )
    coverage = {}
    for split, members in (
        ("train", ("train",)),
        ("test", ("test",)),
        ("validation", ("validation",)),
        ("held_out", ("test", "validation")),
    ):
        rows = [r for r in per_run if r["split"] in members]
        if rows:
            coverage[split] = {
                "runs": len(rows),
                **_pool(rows, "inside"),
                "parameters_only": _pool(rows, "inside_parameters_only"),
            }
    for r in per_run:
        r["fraction_inside"] = {k: i / n if n else None for k, (i, n) in r.pop("inside").items()}
        r["fraction_inside_parameters_only"] = {
            k: i / n if n else None for k, (i, n) in r.pop("inside_parameters_only").items()
        }
    n_sims = (counter.n - n0) if counter is not None else None
    doc = {
        "method": (
            f"{n_draws} parameter vectors drawn (numpy default_rng seed {seed}) from the Laplace "
            "approximation of the MAP fit in the fitted coordinates (log of log-scaled "
            "parameters): "
            "N(u, (J_d^T J_d / (s^2 tau) + J_p^T J_p / w^2)^-1), the priors at their own standard "
            "deviations, draws outside a bound put on it, "
            "flat parameters held; every run simulated at every draw; per sample the 2.5/97.5 % "
            "quantiles of the draws' simulations each widened by a normal of the run's measurement "
            "noise (mixture quantiles)"
        ),
        "contains": (
            "a new record of the run, sample by sample, with 95 % probability if the final model's "
            "structure is right: parameter uncertainty (Gauss-Newton/Laplace, tau-scaled) plus "
            "measurement noise (velocity and rod pressure: transient.noise_floor's level; current "
            "and cap pressure: the fit's per-sample sigma); pointwise, not simultaneous; not the "
            "calibration offsets or drift of the transducers, nor model-structure error"
        ),
        "validation": (
            "each cross-validation fold's model (the final fit moved by one damped Gauss-Newton "
            "step of the fold's objective, no line search) with the covariance of its rows, drawn "
            "and simulated on the fold's held-out runs"
        ),
        "level": LEVEL,
        "n_draws": n_draws,
        "seed": seed,
        "n_failed": n_failed,
        "n_parameters_drawn": int(np.sum(live)),
        "parameter_sd_u": {
            fp.key: float(math.sqrt(cov[j, j])) for j, fp in enumerate(res.spec.free)
        },
        "coverage": coverage,
        "held_out_fraction": (
            {
                k: v["fraction"]
                for k, v in coverage["held_out"].items()
                if isinstance(v, dict) and "fraction" in v
            }
            if "held_out" in coverage
            else None
        ),
        "per_run": per_run,
        "n_simulations": n_sims,
        "elapsed_s": time.perf_counter() - t0,
        # the process's CPU time (every thread of the batch integrator): on shared cores
        # the wall time above depends on the other jobs, this does not
        "cpu_s": time.process_time() - c0,
    }
    return {
        "traces": {run.name: b["bands"] for run, b in zip(runs, final, strict=True)},
        "doc": doc,
    }


def trace_columns(bands: dict | None) -> dict[str, np.ndarray]:
    """Band columns of a run's traces (``velocity_band_lo_m_s``, ``velocity_band_hi_m_s``,
    ``pressure_band_lo_Pa``, ``pressure_band_hi_Pa``) from a run's ``traces`` entry of
    :func:`prediction_bands`; empty without a band."""
    out = {}
    for name, _, _, unit in OUTPUTS[:2]:
        if bands and name in bands:
            lo, hi = bands[name]
            out[f"{name}_band_lo_{unit}"] = np.asarray(lo, dtype=float)
            out[f"{name}_band_hi_{unit}"] = np.asarray(hi, dtype=float)
    return out
