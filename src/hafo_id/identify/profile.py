"""Profile-likelihood 95 % intervals of fitted parameters, one-sided at bounds.

The transient fit (``identify.transient.fit``) minimises a sum of squares
``S(u) = ||r(u)||²`` of scaled residuals (velocity and rod pressure of every run,
plus the priors' penalty rows: a MAP objective) over the fitted coordinates ``u``
(``log`` of a log-scaled parameter).  Its Gauss–Newton standard errors are the
curvature of ``S`` at the optimum: symmetric in ``u``, blind to the bounds, and
exact only for a model linear in ``u``.  The profile of parameter ``k``,

    S_p(t) = min { S(u) : u_k = t },

re-optimises every other parameter at each value ``t`` and so follows the
objective's real shape: it is asymmetric where the model is not linear, it is
taken in ``u`` (log space where the fit is log-scaled, so the interval is
asymmetric in value space), and it stops at the parameter's bound.

Threshold, with autocorrelated residuals.  Write the data residuals as
``e_i`` of variance ``σ²`` (in the scaled units of ``r``) with an integrated
autocorrelation time ``τ`` (samples).  Near the optimum ``S_p(t) - S_min ≈
(t - û_k)² / [(JᵀJ)⁻¹]_kk``, and the estimate's variance is
``Var û_k = σ² τ [(JᵀJ)⁻¹]_kk``: the score ``Jᵀe`` sums ``N`` correlated terms
whose variance is ``τ σ² JᵀJ`` (the sandwich covariance for sensitivities that
vary slowly against the correlation length; the same effective sample size
``N / τ`` that ``transient.pooled_tau`` gives the fit's covariance).  Hence

    D(t) = (S_p(t) - S_min) / (s² τ)  ~  χ²₁,

with ``s² = ||r_data||² / (N - p)`` the fit's noise variance estimate and ``τ``
the fit's ``tau_int``; the 95 % interval is ``{t : D(t) <= 3.84}``
(``χ²₁(0.95)``).  The priors' rows enter ``S`` as ``w² z²`` with
``w² = s₀² τ₀`` (``transient._prior_weight``), so in ``D`` a prior counts as
``z²``: one Gaussian observation, as it should.  For a linear model with Gaussian
noise and ``τ = 1`` the interval is exactly ``û_k ± 1.96 s sqrt([(JᵀJ)⁻¹]_kk)``
(tests/test_profile.py).  Treating the residuals as independent (``τ = 1``)
would shrink every interval by ``sqrt(τ)``.

Algorithm (per side of each profiled parameter): step ``t`` away from ``û_k``,
first by the Gauss–Newton standard error in ``u``, then by steps predicted from
the curvature seen so far so that the next point lands just past the threshold
(growth 1.5–4x a step); at each ``t`` re-optimise the others with scipy's
``least_squares`` (trust-region reflective within their bounds, a few evaluations,
one Jacobian per point).  The diagnosis takes that Jacobian by Broyden's rank-one
(secant) update along the side's walk, from the forward-difference Jacobian at the
centre (``broyden``): ``p - 1`` evaluations saved at every point.  On the reference
lift test's final fit (8 free parameters, 6 profiled) that halved the evaluations
(826 -> 427), and its ends lay closer to those of a costlier profile (forward
differences, ``max_nfev`` 20: 1720 evaluations) than forward differences at every
point did: median 1 % of the interval's width away (forward differences 4 %), the
furthest end 11 % (11 %).  Two warm
starts are evaluated together and the better one taken: the previous point's
others, and those shifted by the linear prediction ``-(H_oo)⁻¹ H_ok Δt`` of the
conditional optimum (``H = JᵀJ`` at the optimum; coordinates on a bound at the
optimum are held there in the prediction and in the local curvature, the
constrained problem's active set).  Every point tried has ``u_k = t``, so an
unconverged inner fit can only make an interval narrower, never wider.  Once a
point is past the threshold, the crossing is found with ``brentq`` on a monotone
(PCHIP) interpolation of the signed root ``sqrt(D)`` (linear in ``t`` for a linear
model), refined by profiling at that crossing until ``D`` there is within
``tol_dev`` of the threshold (a few points; more where the optimum is on a bound
and ``sqrt(D)`` starts as a square root).  A side whose profile stays below the
threshold up to the parameter's bound is ``None``: the data do not
exclude the bound (one-sided interval; a parameter whose optimum sits on its bound
gets that side ``None`` without any evaluation).  A fit stopped by its evaluation
budget is not at its optimum: every coordinate is re-optimised first (a few
trust-region steps), and where that lowers ``D`` by more than 0.01 the profiles are
taken about the re-optimised point, with a note (otherwise every profile would start
above its own minimum and every interval would shrink).  A profile point that still
beats it becomes the reference ``S_min`` of every interval, with a note.

Why not pyPESTO: it installs on Python 3.11 here (0.7.0, with h5py, pandas,
seaborn and matplotlib), and its ``profile.parameter_profile`` with
``ProfileOptions`` and ``calculate_approximate_ci`` does the same walk.  But it
profiles a negative log-likelihood with general-purpose optimisers of its own;
the τ-correction would have to be folded into the objective's scale, the
least-squares structure (a Jacobian, warm-started trust-region steps of a few
simulations each) set up again through its objective classes, and the bound case
read back out of its result object.  The ~250 lines here reuse the fit's own
residual function and optimiser, and cost one dependency less.

Runs that disagree (a model that is not the plant).  ``τ`` and the profile measure
the noise.  Where the model is mis-specified the runs want different parameter
values, by more than the noise allows, and an interval built from the noise alone
is too narrow (on the Monte-Carlo benchmark at 4d10ec9, 5 of 35 intervals covered
the plant's value).  ``robust_thresholds`` estimates the score's variance from the
runs themselves (runs as clusters: independent between runs, any correlation
within), and each profile's threshold becomes the wider of ``χ²₁(0.95)`` and the
cluster-robust ``c_k F₀.₉₅(1, G−1)`` (the adjusted profile likelihood of Chandler &
Bate 2007).  It widens an interval; it cannot move it: a bias common to every run
stays a bias.  ``block_bootstrap`` (runs resampled, refits) is the costlier
cross-check on the reference data (docs/closing-the-loop.md, "Intervals").

A profile that finds the objective lower than the point profiled about by more than
the threshold hands that point back (``Profile.lowest_u``); the diagnosis then fits
again from it and profiles again (``converged_with_intervals``) rather than give no
interval (at 4d10ec9, 180 of 321 profiled parameters of the benchmark had none
for that reason).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq, least_squares

from hafo_id.identify import IdentificationError

log = logging.getLogger(__name__)

#: χ²₁ 0.95 quantile: the rise of the scaled profile that bounds a 95 % interval
CHI2_1_95 = 3.841458820694124

#: a first step of one local standard error that raises D by more than this many
#: thresholds means a non-smooth objective (a switching effect): no interval is given
ROUGH = 10.0

#: a batched residual function: points ``u`` -> residual vectors (one simulation batch)
Residuals = Callable[[list[np.ndarray]], list[np.ndarray]]


@dataclass
class Profile:
    """One parameter's profile and its interval in the fitted coordinate ``u``.

    ``low_u`` / ``high_u``: the interval's ends, ``None`` on a side where the
    profile stays below the threshold up to the bound.  ``points``: ``(t, S_p(t))``
    of every profiled point, the optimum included.
    """

    index: int
    u_hat: float
    low_u: float | None
    high_u: float | None
    points: list[tuple[float, float]]
    n_evaluations: int
    notes: list[str] = field(default_factory=list)
    #: the objective jumped where it should have risen by about 1: no interval
    rough: bool = False
    #: the rise of ``D`` that bounds this interval: ``threshold``, or the wider
    #: cluster-robust one (``robust_thresholds``)
    threshold: float = CHI2_1_95
    #: the lowest point any profile found, where it is lower than the point profiled
    #: about by more than ``threshold`` (the fit is not at its optimum); else ``None``
    lowest_u: np.ndarray | None = None


class _Objective:
    """Cached, counted residual function with a batched forward-difference Jacobian."""

    def __init__(self, residuals: Residuals, lower: np.ndarray, upper: np.ndarray, fd_step: float):
        self.residuals, self.lower, self.upper, self.h = residuals, lower, upper, fd_step
        self.cache: dict[bytes, np.ndarray] = {}
        self.n = 0

    def many(self, us: list[np.ndarray]) -> list[np.ndarray]:
        todo = [u for u in us if u.tobytes() not in self.cache]
        if todo:
            for u, r in zip(todo, self.residuals(todo), strict=True):
                r = np.asarray(r, dtype=float)
                if not np.all(np.isfinite(r)):
                    raise IdentificationError(f"profile: non-finite residuals at u = {u.tolist()}")
                self.cache[u.tobytes()] = r
            self.n += len(todo)
        return [self.cache[u.tobytes()] for u in us]

    def one(self, u: np.ndarray) -> np.ndarray:
        return self.many([np.asarray(u, dtype=float)])[0]

    def jac(self, u: np.ndarray, cols: Sequence[int]) -> np.ndarray:
        """Forward differences (backward at an upper bound) in the columns ``cols``."""
        pts, steps = [], []
        for j in cols:
            step = self.h if u[j] + self.h <= self.upper[j] else -self.h
            uj = u.copy()
            uj[j] += step
            pts.append(uj)
            steps.append(step)
        f0 = self.one(u)
        rows = self.many(pts)
        return (
            np.column_stack([(r - f0) / s for r, s in zip(rows, steps, strict=True)])
            if cols
            else np.empty((f0.size, 0))
        )


def scaled_deviance_unit(r_data: np.ndarray, n_params: int, tau: float, n_data: int | None = None) -> float:
    """``s² τ``: the unit in which a rise of the objective is a χ² (module docstring).
    ``n_data``: the informative rows among ``r_data`` (fewer when samples censored by a
    DAQ rail are 0 rows); default all."""
    n = r_data.size if n_data is None else int(n_data)
    s2 = float(r_data @ r_data) / max(n - n_params, 1)
    if not (s2 > 0 and math.isfinite(s2) and tau >= 1.0):
        raise IdentificationError(f"profile: noise variance {s2!r} or tau {tau!r} unusable")
    return s2 * float(tau)


def profile_intervals(
    residuals: Residuals,
    u_hat: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    indices: Sequence[int],
    unit: float | Callable[[np.ndarray], float],
    *,
    fd_step: float = 1e-3,
    max_nfev: int = 10,
    max_points: int = 12,
    max_refine: int = 6,
    tol_dev: float = 1e-4,
    threshold: float = CHI2_1_95,
    clusters: Sequence[slice] | None = None,
    broyden: bool = False,
) -> list[Profile]:
    """Profile-likelihood intervals of the coordinates ``indices`` (module docstring).

    Parameters
    ----------
    residuals : callable
        Batched residual function, ``[u, ...] -> [r(u), ...]``; ``S = r @ r``.
    u_hat : array
        The fit's optimum in the fitted coordinates.
    lower, upper : array
        Bounds of every coordinate (``±inf`` allowed).
    indices : sequence of int
        The coordinates to profile.
    unit : float or callable
        ``s² τ`` (``scaled_deviance_unit``): ``D = ΔS / unit`` is compared with
        ``threshold``; a callable gets the residuals at ``u_hat`` and returns it.
    fd_step, max_nfev, max_points : optional
        Forward-difference step in ``u``; evaluation budget of each inner fit;
        points per side before giving up (the side is then ``None``, with a note).
    max_refine, tol_dev : optional
        Profiled points at the interpolated crossing, at most, until ``D`` there is
        within ``tol_dev`` of ``threshold``.
    threshold : float
        ``χ²₁(0.95)`` by default.
    clusters : sequence of slice, optional
        Row blocks of ``r`` whose residuals are independent of each other's (the
        runs), the rows after the last (priors' penalty rows) excepted.  Given, each
        interval is the wider of the model-based one and the cluster-robust one
        (``robust_thresholds``).
    broyden : bool
        The inner fits' Jacobian by rank-one Broyden updates along each side's walk,
        from the forward-difference Jacobian at the centre, instead of forward
        differences at every point (``p - 1`` evaluations a point saved).

    Returns
    -------
    list of Profile
        One per index, in order.  Once a point lower than the centre by more than
        ``threshold`` is found no further point is profiled: no profile is then an
        interval of the centre (each says so and carries the lowest point).
    """
    u_hat = np.asarray(u_hat, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    obj = _Objective(residuals, lower, upper, fd_step)
    r_hat = obj.one(u_hat)
    s_hat = float(r_hat @ r_hat)
    unit = float(unit(r_hat)) if callable(unit) else float(unit)
    # a fit stopped by its budget is not at the optimum: re-optimise every coordinate
    # first (Jacobian at the fit's point), and profile about that point
    J = obj.jac(u_hat, range(u_hat.size))
    centre, s_c, polished = u_hat, s_hat, []
    pol = least_squares(lambda x: obj.one(x), u_hat, jac=lambda x: J, bounds=(lower, upper),
                        method="trf", x_scale="jac", max_nfev=max_nfev, xtol=1e-10, ftol=1e-10,
                        gtol=1e-10)
    r_pol = obj.one(pol.x)
    if (s_hat - float(r_pol @ r_pol)) / unit > 0.01:
        centre, s_c = pol.x, float(r_pol @ r_pol)
        J = obj.jac(centre, range(u_hat.size))
        polished = [f"the fit had not converged: profiled about a re-optimised point "
                    f"(ΔS / s²τ = {(s_c - s_hat) / unit:.2f})"]
    walker = _Walker(obj, centre, unit, s_c, s_c, threshold, max_nfev, max_points, max_refine,
                     tol_dev, jac_centre=J if broyden else None, stop_below=threshold)
    H = J.T @ J
    # coordinates on a bound at the optimum stay there to first order: the predictor
    # and the local curvature hold them (the constrained problem's active set)
    active = {j for j in range(u_hat.size) if _on_bound(centre[j], lower[j], upper[j])}
    thresholds, robust_notes = dict.fromkeys(indices, threshold), {}
    if clusters is not None:
        free_all = [j for j in range(u_hat.size) if j not in active]
        thresholds, robust_notes = robust_thresholds(J, obj.one(centre), clusters, unit, free_all,
                                                     indices, threshold)
    walks = []
    for k in indices:
        walker.threshold = thresholds[k]
        n0 = obj.n
        others = [j for j in range(u_hat.size) if j != k]
        free = [j for j in others if j not in active]
        # linear prediction of the conditional optimum's shift per unit step of u_k
        slope = np.zeros(len(others))
        hkk = H[k, k]
        if free:
            s_free = -np.linalg.lstsq(H[np.ix_(free, free)], H[free, k], rcond=1e-10)[0]
            slope[[others.index(j) for j in free]] = s_free
            hkk += float(H[k, free] @ s_free)
        sd = math.sqrt(unit / hkk) if hkk > 1e-300 else math.inf
        notes: list[str] = list(polished) + robust_notes.get(k, [])
        sides = {d: walker.walk(k, d, others, slope, sd, notes) for d in (-1.0, 1.0)}
        walks.append((k, sides, notes, obj.n - n0))
    profiles = []
    for k, sides, notes, n_eval in walks:
        if (s_c - walker.s_ref) / unit > 0.01:
            notes.append(f"a profile found a lower objective than the point profiled about "
                         f"(ΔS / s²τ = {(walker.s_ref - s_c) / unit:.2f}): intervals from the "
                         "lowest")
        ends = {d: _crossing(centre[k], pts, walker.s_ref, unit, thresholds[k]) if hit else None
                for d, (pts, hit) in sides.items()}
        rough = any(hit is None for _, hit in sides.values())
        lowest = None
        if walker.beaten:  # lower than the centre by more than the threshold
            lowest = walker.u_ref.copy()
            # the point profiled about is not near an optimum (a point lower by more than
            # the interval's own threshold exists): the profile is not an interval of it
            notes.append("the fit is not at its optimum (a profile found the objective lower by "
                         f"{(s_c - walker.s_ref) / unit:.2f} s²τ, more than the threshold "
                         f"{threshold:.2f}): no interval")
            rough = True
        pts_all = {(t, s) for pts, _ in sides.values() for t, s in pts}
        pts_all = sorted(pts_all | {(centre[k], s_c)})
        profiles.append(Profile(k, float(centre[k]), ends[-1.0], ends[1.0], pts_all, n_eval, notes,
                                rough, thresholds[k], lowest))
    return profiles


def row_blocks(sizes: Sequence[int]) -> list[slice]:
    """Consecutive row blocks of the given sizes (one per run): the clusters of
    ``robust_thresholds``."""
    edges = np.cumsum([0, *sizes])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def robust_thresholds(
    J: np.ndarray,
    r: np.ndarray,
    clusters: Sequence[slice],
    unit: float,
    free: Sequence[int],
    indices: Sequence[int],
    threshold: float = CHI2_1_95,
) -> tuple[dict[int, float], dict[int, list[str]]]:
    """Per profiled coordinate, the rise of ``D`` that bounds a 95 % interval robust
    to a model that is not the plant's: the wider of the model-based threshold and the
    cluster-robust (adjusted profile likelihood) one.

    Runs as clusters.  ``D = ΔS / (s² τ)`` is χ²₁ when the model is right: the score
    ``Jᵀe`` then has the variance ``s² τ JᵀJ``.  When the model is wrong, the runs
    disagree about the parameters by more than the noise, and the score's variance is
    larger: estimated without a model of it by the clusters' scores ``g_c = J_cᵀ r_c``
    (independent between runs, any correlation within),

        M = G/(G−1) Σ_c g_c g_cᵀ + s² τ J_pᵀ J_p,
        V_rob = H⁻¹ M H⁻¹,   V_model = s² τ H⁻¹,   H = JᵀJ

    over the coordinates off their bounds (``free``), the priors' penalty rows ``J_p``
    (after the last cluster) counted as the Gaussian observations they are.  The
    profile of ``u_k`` rescaled by ``c_k = [V_rob]_kk / [V_model]_kk`` is again χ²₁
    asymptotically (Chandler & Bate 2007, Biometrika 94:167, the adjusted profile of
    an independence likelihood); with G clusters the reference is ``F(1, G−1)``, as
    for a cluster-robust t (Cameron & Miller 2015, J. Human Resources 50:317).  The
    threshold is ``max(threshold, c_k F₀.₉₅(1, G−1))``: never narrower than the
    model-based one, because the sum of ``G`` scores has rank at most ``G − 1`` and,
    with fewer runs than parameters, is blind in some directions.

    Returns ``({k: threshold_k}, {k: notes})``; fewer than 3 clusters: the
    model-based threshold, with a note.
    """
    from scipy.stats import f as f_dist

    out = dict.fromkeys(indices, float(threshold))
    notes: dict[int, list[str]] = {k: [] for k in indices}
    G = len(clusters)
    if G < 3:
        for k in indices:
            notes[k].append(f"{G} runs: too few for a run-to-run (cluster-robust) check of the interval")
        return out, notes
    free = list(free)
    pos = {j: i for i, j in enumerate(free)}
    Jf = J[:, free]
    try:
        Hi = np.linalg.inv(Jf.T @ Jf)
    except np.linalg.LinAlgError:
        for k in indices:
            notes[k].append("singular information: no cluster-robust check of the interval")
        return out, notes
    end = max(c.stop for c in clusters)
    meat = np.zeros((len(free), len(free)))
    for c in clusters:
        g = Jf[c].T @ r[c]
        meat += np.outer(g, g)
    meat *= G / (G - 1)
    Jp = Jf[end:]
    meat += unit * (Jp.T @ Jp)
    v_rob = Hi @ meat @ Hi
    f95 = float(f_dist.ppf(0.95, 1, G - 1))
    for k in indices:
        if k not in pos:
            continue  # on its bound: its sides are not profiled past it
        i = pos[k]
        c_k = float(v_rob[i, i] / (unit * Hi[i, i])) if Hi[i, i] > 0 else math.nan
        if not math.isfinite(c_k):
            notes[k].append("no cluster-robust check of the interval (non-finite variance)")
            continue
        robust = c_k * f95
        if robust > threshold:
            out[k] = robust
            notes[k].append(
                f"run-to-run check ({G} runs as clusters, F(1, {G - 1})): the runs scatter "
                f"{math.sqrt(c_k):.2g} times as much as the noise explains; the interval is the "
                f"cluster-robust one (D <= {robust:.3g} instead of {threshold:.3g})")
    return out, notes


def _bound_tol(x: float, lo: float, hi: float) -> float:
    """The fit's on-bound test: within 1e-6 of the bounds' span (at least of 1)."""
    width = hi - lo
    return 1e-6 * max(1.0, width if math.isfinite(width) else abs(x))


def _on_bound(x: float, lo: float, hi: float) -> bool:
    tol = _bound_tol(x, lo, hi)
    return x - lo <= tol or hi - x <= tol


@dataclass
class _Walker:
    """The state one profile walk shares with the others: the objective, the point
    profiled about (``u_hat``, objective ``s_centre``), the unit ``s² τ`` and the
    reference ``S_min`` (``s_ref``, lowered if a profile beats it)."""

    obj: _Objective
    u_hat: np.ndarray
    unit: float
    s_centre: float
    s_ref: float
    threshold: float
    max_nfev: int
    max_points: int
    max_refine: int
    tol_dev: float
    #: the point of ``s_ref`` (the centre until a profile beats it)
    u_ref: np.ndarray | None = None
    #: the Jacobian at the centre (every column), the start of each side's Broyden
    #: chain; ``None``: a forward-difference Jacobian at every point instead
    jac_centre: np.ndarray | None = None
    #: stop walking once a point is lower than the centre by more than this many
    #: ``s² τ`` (the profiles are then not intervals of the centre); ``None``: never
    stop_below: float | None = None

    def __post_init__(self):
        if self.u_ref is None:
            self.u_ref = np.asarray(self.u_hat, dtype=float).copy()
        self._chain: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def beaten(self) -> bool:
        """A point lower than the centre by more than ``stop_below`` has been found."""
        return self.stop_below is not None and (self.s_centre - self.s_ref) / self.unit > self.stop_below

    def start_side(self) -> None:
        """A side's walk starts from the centre: its Broyden chain restarts at ``jac_centre``."""
        if self.jac_centre is not None:
            self._chain = (self.u_hat.copy(), self.obj.one(self.u_hat), self.jac_centre.copy())

    def _jacobian(self, u: np.ndarray, others) -> np.ndarray:
        """The Jacobian at ``u`` in the columns ``others``: a rank-one (good) Broyden
        update of the chain's last Jacobian along the step to ``u`` (the secant is
        exact along it), or forward differences without a chain."""
        if self._chain is None:
            return self.obj.jac(u, others)
        self._advance(u)
        return self._chain[2][:, others]

    def _advance(self, u: np.ndarray) -> None:
        if self._chain is None:
            return
        u_last, r_last, J = self._chain
        du = u - u_last
        nn = float(du @ du)
        if nn > 0.0:
            r = self.obj.one(u)
            J = J + np.outer(r - r_last - J @ du, du / nn)
            self._chain = (u.copy(), r, J)

    def walk(self, k, d, others, slope, sd, notes) -> tuple[list[tuple[float, float]], bool | None]:
        """Profile points along one side of ``u_k``; ``(points, crossed)``, crossed
        ``None`` where the objective is not smooth enough for a profile."""
        lo, hi = self.obj.lower[k], self.obj.upper[k]
        bound = hi if d > 0 else lo
        span = abs(bound - self.u_hat[k])
        if span <= _bound_tol(self.u_hat[k], lo, hi):
            return [], False  # the optimum sits on this bound: one-sided, without a look
        dist = min(sd if math.isfinite(sd) and sd > 0 else 0.1 * min(span, 10.0), span)
        pts: list[tuple[float, float]] = [(float(self.u_hat[k]), self.s_centre)]
        u_prev = self.u_hat.copy()
        self.start_side()
        for _ in range(self.max_points):
            if self.beaten:
                return pts, False  # discarded: the fit is made again from the lower point
            at_bound = dist >= span * (1 - 1e-12)
            t = float(bound) if at_bound else float(self.u_hat[k] + d * dist)
            u_prev, s = self.inner(u_prev, k, t, others, slope)
            pts.append((t, s))
            dev = (s - self.s_ref) / self.unit
            first = len(pts) == 2 and math.isfinite(sd) and dist <= 1.01 * sd
            if first and dev > ROUGH * self.threshold:
                # a step of one local standard error should raise D by about 1
                notes.append(f"u[{k}] side {d:+.0f}: D rose to {dev:.3g} over one local standard "
                             f"error ({dist:.3g} in u): the objective is not smooth here; "
                             "no interval")
                return pts, None
            if dev >= self.threshold:
                # refine: profile at the interpolated crossing until D there is the threshold
                for _ in range(self.max_refine):
                    t_hit = _crossing(self.u_hat[k], pts, self.s_ref, self.unit, self.threshold)
                    _, s_hit = self.inner(u_prev, k, t_hit, others, slope)
                    pts.append((t_hit, s_hit))
                    if abs((s_hit - self.s_ref) / self.unit - self.threshold) <= self.tol_dev:
                        break
                return pts, True
            if at_bound:
                return pts, False
            c = dev / dist**2
            step = math.sqrt(1.25 * self.threshold / c) if c > 0 else 4 * dist
            dist = min(min(max(step, 1.5 * dist), 4 * dist), span)
        notes.append(f"u[{k}] side {d:+.0f}: below the threshold after {self.max_points} points "
                     f"(up to u = {pts[-1][0]:.4g}); taken as one-sided")
        return pts, False

    def inner(self, u_prev, k, t, others, slope) -> tuple[np.ndarray, float]:
        """``S_p(t)``: minimise over the other coordinates with ``u_k = t``; (u, S).

        Two starts, evaluated together: the previous point's others, and those shifted
        by the linear predictor; the better one starts a trust-region fit with one
        Jacobian (taken there: forward differences, or the walk's Broyden update,
        ``_jacobian``) for its iterations.  Every point it
        tries has ``u_k = t``, so the lowest is an upper bound of ``S_p(t)``."""
        obj = self.obj
        plain = u_prev.copy()
        plain[k] = t
        if not others:
            r = obj.one(plain)
            return plain, self._lower(float(r @ r), plain)
        shifted = plain.copy()
        shifted[others] = np.clip(plain[others] + slope * (t - u_prev[k]), obj.lower[others],
                                  obj.upper[others])
        ra, rb = obj.many([plain, shifted])
        u0 = plain if ra @ ra <= rb @ rb else shifted
        J = self._jacobian(u0, others)

        def full(x):
            u = u0.copy()
            u[others] = x
            return u

        res = least_squares(lambda x: obj.one(full(x)), u0[others], jac=lambda x: J,
                            bounds=(obj.lower[others], obj.upper[others]), method="trf",
                            x_scale="jac", max_nfev=self.max_nfev, xtol=1e-10, ftol=1e-10,
                            gtol=1e-10)
        best = min((u0, full(res.x)), key=lambda u: float(obj.one(u) @ obj.one(u)))
        self._advance(best)
        r = obj.one(best)
        return best, self._lower(float(r @ r), best)

    def _lower(self, s: float, u: np.ndarray) -> float:
        if s < self.s_ref:
            self.s_ref, self.u_ref = s, np.asarray(u, dtype=float).copy()
        return s


def _crossing(u_hat_k, pts, s_ref, unit, threshold) -> float:
    """``t`` where ``sqrt(D)`` crosses ``sqrt(threshold)``: brentq on a PCHIP of the points."""
    dist = np.array([abs(t - u_hat_k) for t, _ in pts])
    order = np.argsort(dist, kind="stable")
    dist, z = dist[order], np.sqrt(np.maximum([(pts[i][1] - s_ref) / unit for i in order], 0.0))
    z = np.maximum.accumulate(z)  # the profile is non-decreasing away from the optimum
    keep = np.concatenate([[True], np.diff(dist) > 0])
    dist, z = dist[keep], z[keep]
    zc = math.sqrt(threshold)
    hit = int(np.argmax(z >= zc))
    if z[hit] < zc:
        raise IdentificationError("profile: no point past the threshold to bracket the crossing")
    if hit == 0:
        return float(u_hat_k)
    a, b = dist[hit - 1], dist[hit]
    if z[hit] - z[hit - 1] <= 0:
        x = b
    else:
        f = (
            PchipInterpolator(dist, z - zc)
            if dist.size > 2
            else (lambda s: np.interp(s, dist, z - zc))
        )
        x = b if f(a) >= 0 else brentq(lambda s: float(f(s)), a, b, xtol=1e-12 * max(1.0, b))
    sign = 1.0 if pts[order[-1]][0] >= u_hat_k else -1.0
    return float(u_hat_k + sign * x)


# ----------------------------------------------------------------------------- transient fits


def fit_intervals(
    result,
    runs,
    keys: Sequence[str],
    n_jobs: int = 2,
    counter=None,
    max_nfev: int = 6,
    max_points: int = 10,
    robust: bool = True,
    broyden: bool = True,
) -> dict[str, dict]:
    """95 % profile-likelihood intervals of parameters ``keys`` of a transient fit.

    Parameters
    ----------
    result : transient.FitResult
        The fit; its objective is rebuilt with ``transient.penalised_residuals``
        and ``result.prior_weight``, its unit ``s² τ`` from the data residuals at
        ``result.u`` and ``result.tau_int`` (module docstring).
    runs : list of RunData
        The runs the fit was made on.
    keys : sequence of str
        Free-parameter keys (``<effect>.<name>`` or a model parameter's name).
    n_jobs, counter : optional
        Simulation processes; a ``SimulationCounter`` advanced by the simulations.
    max_nfev, max_points : optional
        Inner-fit budget and points per side (``profile_intervals``).
    robust : bool
        Widen an interval to the cluster-robust one, the runs as clusters, where the
        runs disagree by more than the noise (``robust_thresholds``).
    broyden : bool
        Inner fits with the walk's Broyden-updated Jacobian (``profile_intervals``).

    Returns
    -------
    dict
        ``key -> {"interval95": [low, high], "n_evaluations", "notes", "threshold",
        "lowest_values"}`` in the parameter's unit; a side is ``None`` where the
        profile reaches the bound; ``interval95`` is ``None`` where the objective is
        not smooth enough for a profile (``ROUGH``) or the fit is not at its optimum
        (the notes say so; ``lowest_values`` is then the lowest point found, every
        free parameter's value, else ``None``).
    """
    from hafo_id.identify.transient import penalised_residuals

    spec = result.spec
    index = {fp.key: j for j, fp in enumerate(spec.free)}
    missing = [k for k in keys if k not in index]
    if missing:
        raise IdentificationError(
            f"profile: {missing} are not free parameters of the fit (free: {sorted(index)})"
        )
    lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
    u_hat = np.clip(np.asarray(result.u, dtype=float), lo, hi)
    n_data, n_par = result.n_data, u_hat.size
    n_rows = sum(r.n_residuals for r in runs)
    clusters = row_blocks([run.n_residuals for run in runs])  # residual_vector's layout

    def residuals(us):
        return penalised_residuals(spec, runs, us, result.prior_weight, n_jobs, counter)

    t0 = time.perf_counter()
    profiles = profile_intervals(
        residuals,
        u_hat,
        lo,
        hi,
        [index[k] for k in keys],
        lambda r: scaled_deviance_unit(r[:n_rows], n_par, result.tau_int, n_data),
        max_nfev=max_nfev,
        max_points=max_points,
        max_refine=3,
        tol_dev=0.02,
        clusters=clusters if robust else None,
        broyden=broyden,
    )
    out = {}
    for key, prof in zip(keys, profiles, strict=True):
        fp = spec.free[prof.index]
        ends = [None if x is None else float(fp.from_u(x)) for x in (prof.low_u, prof.high_u)]
        if prof.rough:
            ends = None  # not estimated (the notes say why), never a made-up number
        out[key] = {
            "interval95": ends,
            "n_evaluations": prof.n_evaluations,
            "notes": list(prof.notes),
            "threshold": prof.threshold,
            "lowest_values": None if prof.lowest_u is None
            else {f.key: float(f.from_u(x)) for f, x in zip(spec.free, prof.lowest_u, strict=True)},
        }
    log.info(
        "profile intervals of %d parameters: %d objective evaluations, %.1f s",
        len(keys),
        sum(v["n_evaluations"] for v in out.values()),
        time.perf_counter() - t0,
    )
    return out


def interval_keys(result, effects: Sequence[str]) -> list[str]:
    """What the diagnosis gives intervals for: the parameters of ``effects`` and every
    nuisance that carries a prior."""
    return [fp.key for fp in result.spec.free if fp.effect in set(effects) or fp.hint.prior is not None]


def _doc_with(result, ivs: dict) -> dict:
    doc = result.parameters_doc()
    for key, iv in ivs.items():
        doc[key]["interval95"] = iv["interval95"]
        if iv["notes"]:
            doc[key]["interval_notes"] = iv["notes"]
    return doc


def parameters_with_intervals(
    result, runs, effects: Sequence[str], n_jobs: int = 2, counter=None
) -> dict:
    """``result.parameters_doc()`` with ``interval95`` (``fit_intervals``) on the
    parameters of ``effects`` and the nuisances with priors; notes of a profile, if
    any, as ``interval_notes``."""
    return _doc_with(result, fit_intervals(result, runs, interval_keys(result, effects), n_jobs, counter))


def converged_with_intervals(
    result, runs, effects: Sequence[str], refit, n_jobs: int = 2, counter=None, max_restarts: int = 2
):
    """The fit at its optimum and its parameters with intervals: ``(result, doc)``.

    A profile that finds the objective lower than the fit's by more than the
    interval's own threshold shows that the fit is not at its optimum, and its
    profiles are not intervals of any optimum.  Then the fit is made again from the
    lowest point found (``refit(spec)``: the caller's fit, with its runs, priors and
    prior weight) and profiled again, at most ``max_restarts`` times; the fit that
    comes back is the one the intervals are about, so the caller reports it.  A
    restart that does not lower the objective ends the loop (the notes keep "no
    interval").
    """
    keys = interval_keys(result, effects)
    ivs = fit_intervals(result, runs, keys, n_jobs, counter)
    for attempt in range(max_restarts):
        lowest = next((iv["lowest_values"] for iv in ivs.values() if iv["lowest_values"]), None)
        if lowest is None:
            break
        again = refit(result.spec.with_values(lowest))
        if not again.chisqr < result.chisqr:
            break
        log.info("profile found a lower objective: refitted from there (restart %d), %.6g -> %.6g",
                 attempt + 1, result.chisqr, again.chisqr)
        result = again
        ivs = fit_intervals(result, runs, keys, n_jobs, counter)
        note = (f"restart {attempt + 1}: the fit was made again from a lower point a profile found")
        for iv in ivs.values():
            iv["notes"].insert(0, note)
    return result, _doc_with(result, ivs)


def block_bootstrap(
    result,
    runs,
    keys: Sequence[str],
    n_boot: int = 40,
    seed: int = 0,
    max_nfev: int = 20,
    n_jobs: int = 2,
    counter=None,
) -> dict[str, dict]:
    """Cross-check of the profile intervals: a block bootstrap over runs.

    Each replicate draws ``len(runs)`` runs with replacement (a run is one block:
    its residuals are correlated within, independent between runs), refits from the
    fit's optimum (``transient.fit``, priors kept), and the 2.5 / 97.5 % percentiles
    of the refitted values are the interval.  Costly (``n_boot`` fits): for the
    reference data, not the pipeline.  With few runs it is crude: a replicate may
    miss a load or a speed altogether.

    Returns
    -------
    dict
        ``key -> {"interval95", "median", "n", "failed"}`` in the parameter's unit.
    """
    from hafo_id.identify.transient import fit

    rng = np.random.default_rng(seed)
    draws: dict[str, list[float]] = {k: [] for k in keys}
    failed = 0
    for _ in range(n_boot):
        sample = [runs[i] for i in rng.integers(0, len(runs), len(runs))]
        try:
            res = fit(result.spec, sample, max_nfev, n_jobs, simulations=counter)
        except IdentificationError as exc:
            failed += 1
            log.warning("bootstrap replicate failed: %s", exc)
            continue
        for k in keys:
            draws[k].append(res.values[k])
    out = {}
    for k, v in draws.items():
        if len(v) < 10:
            raise IdentificationError(f"bootstrap: only {len(v)} of {n_boot} replicates fitted")
        out[k] = {
            "interval95": [float(np.quantile(v, 0.025)), float(np.quantile(v, 0.975))],
            "median": float(np.median(v)),
            "n": len(v),
            "failed": failed,
        }
    return out


def grouped_jackknife(
    value: float,
    fold_values: dict[str, float],
    log_scale: bool = False,
    profile95: Sequence[float | None] | None = None,
) -> dict | None:
    """A grouped (delete-one-operating-point) jackknife of a fitted parameter, from the
    cross-validation's fold refits, and the interval it gives.

    ``fold_values``: fold name -> the parameter's value refitted without that fold's
    runs (``selection.cross_validate``'s ``fold_values``; names ``"load 356 N"``,
    ``"speed 800 rpm"``: the first word is the fold's family).  In the fitted
    coordinate ``u`` (``log`` where ``log_scale``), each family of ``g`` folds gives the
    delete-a-group jackknife variance (Efron & Stein 1981; Shao & Tu 1995, §2.1)

        V_f = (g − 1)/g Σ_i (u_(i) − ū)²,

    and the families, two directions in which the operating points were sampled, add:
    ``V = Σ_f V_f`` with ``Σ_f (g_f − 1)`` degrees of freedom, the reference for the
    interval ``û ± t_0.975(df) √V``.  Unlike the profile (noise about a model taken as
    right) and the cluster-robust threshold (its linearisation at the optimum, runs as
    clusters), the refits move with the model's misfit at each operating point and
    with the fit's non-linearity; with three loads and three speeds there are four
    degrees of freedom, so the t quantile (2.78) is what keeps it honest.

    Returns ``None`` without a family of two folds or more; else ``{"se_u", "df",
    "scale", "by_family" (√V_f), "interval95", "union95"}``: ``union95`` is, per side,
    the wider of ``profile95`` (a side ``None``: open to the bound, kept open) and the
    jackknife's; without ``profile95`` it is the jackknife's."""
    from scipy.stats import t as t_dist

    vals = [float(v) for v in fold_values.values()]
    log_scale = bool(log_scale) and value > 0 and all(v > 0 for v in vals)
    to_u = math.log if log_scale else float
    from_u = math.exp if log_scale else float
    families: dict[str, list[float]] = {}
    for name, v in fold_values.items():
        families.setdefault(str(name).split(" ", 1)[0], []).append(to_u(float(v)))
    var, df, by = 0.0, 0, {}
    for fam, us in families.items():
        g = len(us)
        if g < 2:
            continue
        u = np.asarray(us)
        v_f = (g - 1) / g * float(np.sum((u - u.mean()) ** 2))
        var, df, by[fam] = var + v_f, df + g - 1, math.sqrt(v_f)
    if df == 0:
        return None
    se = math.sqrt(var)
    half = float(t_dist.ppf(0.975, df)) * se
    u0 = to_u(float(value))
    jk = [from_u(u0 - half), from_u(u0 + half)]
    if profile95 is None:
        union = list(jk)
    else:
        lo, hi = profile95
        union = [None if lo is None else min(float(lo), jk[0]), None if hi is None else max(float(hi), jk[1])]
    return {"se_u": se, "df": df, "scale": "log" if log_scale else "linear", "by_family": by,
            "interval95": jk, "union95": union}


def parameter_jackknife(key: str, value: float | None, fold_values: dict[str, dict[str, float]],
                        log_scale: bool = False, profile95: Sequence[float | None] | None = None) -> dict | None:
    """:func:`grouped_jackknife` of parameter ``key`` from the folds' refits as the
    diagnosis records them (``final.fold_values``: fold name -> {key: value});
    ``None`` when no fold refitted it or ``value`` is unknown."""
    values = {fold: vals[key] for fold, vals in fold_values.items() if key in (vals or {})}
    if not values or value is None:
        return None
    return grouped_jackknife(float(value), values, log_scale, profile95)
