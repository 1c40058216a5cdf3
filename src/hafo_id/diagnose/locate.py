"""Locate the missing term (issue #16 part 2): what the disturbance of a balance looks like.

:mod:`hafo_id.diagnose.disturbance` estimates, per balance of the circuit (eqs 2.9,
2.12, 2.20 and the cap-side continuity) and per measurement equation, an unknown
input d_b(t) with its standard deviation, and names the balance whose disturbance
explains the residual best for its degrees of freedom.  This module regresses that
disturbance on a library of candidate terms built from the model's states, the
inputs and the measured signals, keeps a sparse set of them, and says what the lab
is missing and where.

The regression (a documented equivalent of PySINDy's STLSQ, see ``docs/locating.md``)
-------------------------------------------------------------------------------
1. The library Θ (:func:`build_library`): every column on the disturbance's grid, in
   SI units; each column scaled to unit weighted RMS (weights w = 1/sd², the
   disturbance's own uncertainty) so that one threshold serves every term.
2. Sequential thresholded least squares (Brunton et al. 2016) with a small ridge
   (``RIDGE``, relative to the weighted Gram matrix's trace, as PySINDy's STLSQ
   ``alpha``) on a grid of thresholds λ: each λ gives a support.
3. The support is chosen by an information criterion: BIC with the effective sample
   size n_eff = Σ_runs N_r/τ_r (τ_r the integrated autocorrelation time, AR(1)
   equivalent, of the full library's residual in run r: the smoothed disturbance is strongly correlated, and
   a BIC on N samples would keep any term).  No term at all is one of the supports.
4. On the chosen support, weighted least squares with heteroscedasticity- and
   autocorrelation-consistent (Newey-West, per run: statsmodels ``hac-panel``)
   covariance, maxlags = min(ceil(5 τ_max), N_r - 1); a term whose 95 % interval contains zero is
   dropped (the weakest first) and the rest refitted.  The intervals are those of
   the final refit; each coefficient's variance is at least that of the disturbance
   estimate's own error (its sd, correlated over ``P/q``: :func:`error_time`, the
   sandwich :func:`_error_cov`).  A term that alone explains less than ``MIN_SHARE`` (5 %) of the
   weighted disturbance (not whitened: whitening hides a constant level) is dropped too
   (the smallest first): with thousands of
   samples many small terms are significant, and none of them is what is missing.

Nothing here is tuned to the tests: the thresholds, the criterion and the
significance level are stated constants.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)

#: the smoothing speed of sign(v): tanh(v / SIGN_V_SCALE_M_S) [m/s]. 2 mm/s is
#: about 2-5 % of the lifting speeds of the rig (40-120 mm/s), so the term is +-1
#: over a lift and differs from a constant only at lift-off and at the stop
SIGN_V_SCALE_M_S = 2e-3
#: delays [s] of the delayed copies of the rod pressure, as differences p(t - L) - p(t)
#: (a copy p(t - L) itself is collinear with p_rod).  The copies are of the smoothed
#: model state, not of the reading: the smoothed disturbance is linear in the readings,
#: so it shares their noise, and a regression on a noisy reading finds that noise (seen
#: on the plant: a 10 ms copy of the reading "explained" 65 % of a friction force)
DELAYS_S = (0.01, 0.03, 0.1)
#: ridge of the thresholding path, relative to the mean diagonal of the scaled Gram matrix
RIDGE = 1e-4
#: thresholds of the path, relative to the largest scaled coefficient of the full fit
N_THRESHOLDS = 40
#: largest AR(1) coefficient of the residual's transform (0.999: near-differencing)
PHI_MAX = 0.999
#: a term stays when it alone explains at least this share of the (weighted) disturbance:
#: a term below it is not what is missing, whatever its p-value
MIN_SHARE = 0.05
#: largest condition number of a support's (unit-norm) columns: two terms correlated
#: beyond 0.998 are not told apart
COND_MAX = 30.0
#: two-sided 95 % normal quantile
Z95 = 1.959963984540054
#: a term stays when its HAC 95 % interval excludes zero
ALPHA_TERM = 0.05

#: the balances' equations in words, for the lab
BALANCE_WORDS = {
    "piston_force": "the piston force balance (eq. 2.9)",
    "rod_flow": "the rod-side flow balance (continuity, eq. 2.20)",
    "cap_flow": "the cap-side flow balance (continuity)",
    "motor_torque": "the motor torque balance (eq. 2.12)",
    "pressure_measurement": "the rod-pressure measurement",
    "position_measurement": "the position measurement",
    "speed_measurement": "the motor-speed measurement",
    "current_measurement": "the supply-current measurement",
}
#: (balance, term key) -> the registry effect of that form (src/hafo_id/effects/)
REGISTRY_FORMS = {
    ("piston_force", "const"): "seal_friction",
    ("piston_force", "sign_v"): "seal_friction",
    ("piston_force", "v"): "seal_friction",
    ("piston_force", "p_rod"): "seal_friction",
    ("piston_force", "p_cap"): "seal_friction",
    ("piston_force", "dp"): "seal_friction",
    ("rod_flow", "dp"): "laminar_leakage",
    ("cap_flow", "dp"): "laminar_leakage",
    ("rod_flow", "omega"): "speed_proportional_flow_loss",
    ("cap_flow", "omega"): "speed_proportional_flow_loss",
    ("rod_flow", "dp_dt"): "entrained_air",
    ("cap_flow", "dp_dt"): "entrained_air",
    ("rod_flow", "dp_visc"): "laminar_leakage",
    ("cap_flow", "dp_visc"): "laminar_leakage",
    ("rod_flow", "dp_run"): "laminar_leakage",
    ("cap_flow", "dp_run"): "laminar_leakage",
}


@dataclass
class Term:
    """One candidate term of the library: its key, expression, unit and description."""

    key: str
    expression: str
    unit: str  # the term's own SI unit ("1": dimensionless)
    words: str  # what it stands for, physically


@dataclass
class Library:
    """The candidate terms (columns) on the stacked grid of the runs."""

    terms: list[Term]
    theta: np.ndarray  # (N, K)
    run_index: np.ndarray  # (N,) run number of each sample
    notes: list[str] = field(default_factory=list)

    def keys(self) -> list[str]:
        return [t.key for t in self.terms]


def coefficient_unit(balance_unit: str, term_unit: str) -> str:
    """Unit of a coefficient: the balance's unit over the term's (``N/(m/s)``)."""
    if term_unit in ("1", ""):
        return balance_unit
    return f"{balance_unit}/({term_unit})" if any(c in term_unit for c in " /*") else \
        f"{balance_unit}/{term_unit}"


def _delayed_difference(t_s: np.ndarray, y: np.ndarray, delay_s: float) -> np.ndarray:
    """y(t - L) - y(t), with y held at its first value before the record starts."""
    return np.interp(t_s - delay_s, t_s, y, left=y[0]) - y


#: balances whose library has the viscosity/temperature flow term (Δp/ν(T) or Δp × k_run)
FLOW_BALANCES = ("rod_flow", "cap_flow")
#: balances whose library has the delayed copies of the rod pressure (a reading's lag)
LAG_BALANCES = ("pressure_measurement", "position_measurement", "speed_measurement",
                "current_measurement")


def build_library(runs_signals: list[dict], *, viscosity=None, run_order: list[int] | None = None,
                  delays_s=DELAYS_S, balance: str | None = None) -> Library:
    """The candidate terms of every run, stacked.

    Parameters
    ----------
    runs_signals : list of dict
        Per run, ``RunDisturbance.signals`` plus ``t_s``: SI arrays on the disturbance's
        grid (``x_m``, ``v_m_s``, ``p_rod_Pa``, ``p_cap_Pa``, ``dp_Pa``, ``omega_rad_s``,
        ``dp_rod_dt_Pa_s``, optionally ``temperature_degC``).
    viscosity : callable, optional
        ν(T) [m²/s] of the oil (``components.fluid.viscosity_at_temperature_m2_s`` with
        the dataset's reference): with a recorded temperature, the laminar flow term
        Δp/ν(T) (a leak through a gap of fixed geometry, Hagen-Poiseuille).
    run_order : list of int, optional
        The runs' places in the recording order (0 = first): without a recorded
        temperature the oil's warming over the session is stood in for by Δp × k_run.
    delays_s : tuple of float
        Delays of the delayed copies of the (smoothed) rod pressure.
    balance : str, optional
        The balance the library is for: the terms that make sense there.  The flow term
        of a thinning oil (Δp/ν(T), Δp × k_run) only in a flow balance
        (:data:`FLOW_BALANCES`); the delayed copies only in a measurement equation
        (:data:`LAG_BALANCES`: a reading's lag; in a force balance a delayed pressure
        has no physical reading and fits the line's oscillation); None: every term.

    Returns
    -------
    Library
        Terms with units and the stacked (N, K) matrix; constant columns of a term
        (a signal the runs do not have, or that does not vary) are left out, said in
        ``notes``.
    """
    if not runs_signals:
        raise ValueError("build_library: no runs")
    has_T = all(np.isfinite(np.asarray(s.get("temperature_degC", np.nan), float)).all()
                and "temperature_degC" in s for s in runs_signals)
    has_pm = balance is None or balance in LAG_BALANCES  # copies of the smoothed p_rod (DELAYS_S)
    flow = balance is None or balance in FLOW_BALANCES
    order = run_order if run_order is not None else list(range(len(runs_signals)))
    terms = [Term("const", "1", "1", "a constant"),
             Term("sign_v", f"sign(v) [tanh(v/{SIGN_V_SCALE_M_S * 1e3:g} mm/s)]", "1",
                  "a constant that changes sign with the motion (Coulomb friction)"),
             Term("v", "v", "m/s", "a term proportional to the piston velocity (viscous)"),
             Term("v_abs_v", "|v|·v", "m2/s2", "a term quadratic in the velocity (turbulent, orifice)"),
             Term("p_rod", "p_rod", "Pa", "a term proportional to the rod-side pressure"),
             Term("p_cap", "p_cap", "Pa", "a term proportional to the cap-side pressure"),
             Term("dp", "Δp = p_cap - p_rod", "Pa", "a term proportional to the pressure difference across the piston"),
             Term("omega", "ω", "rad/s", "a term proportional to the motor and pump speed"),
             Term("dp_dt", "dp_rod/dt", "Pa/s",
                  "a term proportional to the rate of the rod pressure (a compliance, or a lag)")]
    if has_T:
        # about the runs' mean: a term in T alone would be a constant in disguise (the
        # recorded temperature is a run's mean and varies by a few kelvin at most)
        t_bar = float(np.mean([np.nanmean(np.asarray(s["temperature_degC"], float))
                               for s in runs_signals]))
        terms.append(Term("T", f"T - {t_bar:.1f} degC", "degC",
                          "a term proportional to the oil temperature's departure from its mean"))
        if viscosity is not None and flow:
            terms.append(Term("dp_visc", "Δp/ν(T)", "Pa s/m2",
                              "a laminar flow through a gap: Δp over the oil's viscosity at its temperature"))
    elif flow:
        terms.append(Term("dp_run", "Δp × k_run", "Pa",
                          "a conductance that grows run by run (k_run = 0, 1, ... in recording order): "
                          "the oil thinning as it warms, temperature not an input"))
    if has_pm:
        for L in delays_s:
            terms.append(Term(f"p_delay_{L * 1e3:g}ms", f"p_rod(t-{L * 1e3:g} ms) - p_rod(t)", "Pa",
                              f"the rod pressure delayed by {L * 1e3:g} ms (a lag)"))
    cols, idx = [], []
    for r, s in enumerate(runs_signals):
        t = np.asarray(s["t_s"], float)
        v = np.asarray(s["v_m_s"], float)
        dp = np.asarray(s.get("dp_Pa", np.asarray(s["p_cap_Pa"]) - np.asarray(s["p_rod_Pa"])), float)
        c = {"const": np.ones_like(t), "sign_v": np.tanh(v / SIGN_V_SCALE_M_S), "v": v,
             "v_abs_v": np.abs(v) * v, "p_rod": np.asarray(s["p_rod_Pa"], float),
             "p_cap": np.asarray(s["p_cap_Pa"], float), "dp": dp,
             "omega": np.asarray(s["omega_rad_s"], float),
             "dp_dt": np.asarray(s["dp_rod_dt_Pa_s"], float)}
        if has_T:
            T = np.asarray(s["temperature_degC"], float) * np.ones_like(t)
            c["T"] = T - t_bar
            if viscosity is not None and flow:
                c["dp_visc"] = dp / np.asarray(viscosity(T), float)
        elif flow:
            c["dp_run"] = dp * float(order[r])
        if has_pm:
            pm = np.asarray(s["p_rod_Pa"], float)
            for L in delays_s:
                c[f"p_delay_{L * 1e3:g}ms"] = _delayed_difference(t, pm, L)
        cols.append(np.column_stack([c[term.key] for term in terms]))
        idx.append(np.full(t.size, r))
    theta = np.vstack(cols)
    measured = [k for k, t in enumerate(terms) if t.key.startswith("p_delay_")]
    bad = [terms[k].key for k in range(theta.shape[1])
           if k not in measured and not np.isfinite(theta[:, k]).all()]
    if bad:  # a censored reading may leave a measured copy NaN (masked by the caller); a state may not
        raise ValueError(f"build_library: non-finite values in the terms {bad}")
    keep, notes = [], []
    for k, term in enumerate(terms):
        col = theta[np.isfinite(theta[:, k]), k]
        if col.size == 0:
            notes.append(f"{term.expression}: no finite value, left out")
            continue
        if term.key != "const" and np.ptp(col) <= 1e-12 * max(np.abs(col).max(), 1e-300):
            notes.append(f"{term.expression}: constant over the runs, left out (the constant stands for it)")
            continue
        keep.append(k)
    return Library([terms[k] for k in keep], theta[:, keep], np.concatenate(idx), notes)


def _wls(theta: np.ndarray, d: np.ndarray, w: np.ndarray, ridge: float = 0.0) -> np.ndarray:
    """Weighted (ridge) least squares by the normal equations (the columns are scaled to
    unit weighted RMS by the callers; a K x K solve instead of an N x K one)."""
    sw = np.sqrt(w)
    A, b = theta * sw[:, None], d * sw
    G = A.T @ A
    if ridge > 0:
        k = A.shape[1]
        G = G + ridge * np.trace(G) / max(k, 1) * np.eye(k)
    return np.linalg.lstsq(G, A.T @ b, rcond=None)[0]


def stlsq_path(theta_s: np.ndarray, d: np.ndarray, w: np.ndarray,
               n_thresholds: int = N_THRESHOLDS, ridge: float = RIDGE) -> list[tuple[int, ...]]:
    """The supports of sequential thresholded least squares over a grid of thresholds.

    ``theta_s`` has columns of unit weighted RMS.  For each threshold λ (log-spaced
    between 1e-3 and 1 times the largest |coefficient| of the full ridge fit), STLSQ
    iterates: zero the coefficients below λ, refit the rest (ridge ``ridge``), until
    the support no longer changes.  Returns the distinct supports (sorted column
    tuples), the empty one included.
    """
    k = theta_s.shape[1]
    full = _wls(theta_s, d, w, ridge)
    top = float(np.max(np.abs(full))) if k else 0.0
    supports = {()}
    if top <= 0:
        return [()]
    for lam in np.geomspace(1e-3 * top, top, n_thresholds):
        active = np.arange(k)
        xi = full.copy()
        for _ in range(k + 1):
            big = np.abs(xi) >= lam
            new = active[big]
            if new.size == 0:
                active = new
                break
            if new.size == active.size:
                break
            active = new
            xi = _wls(theta_s[:, active], d, w, ridge)
        supports.add(tuple(sorted(int(a) for a in active)))
    return sorted(supports, key=lambda s: (len(s), s))


def integrated_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time of a series as that of its AR(1) equivalent,
    τ = (1 + φ)/(1 - φ) with φ its lag-1 autocorrelation (at least 1, at most its length).

    A windowed sum of the autocorrelation (Sokal) underestimates τ badly when τ is a
    tenth of the record, as it is for a smoothed disturbance; the AR(1) form does not
    truncate."""
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    den = float(np.dot(x, x))
    if n < 4 or den <= 0:
        return 1.0
    phi = float(np.dot(x[1:], x[:-1]) / den)
    if phi <= 0:
        return 1.0
    return float(min((1 + phi) / max(1 - phi, 1e-12), n))


@dataclass
class Regression:
    """The sparse regression's outcome on one balance."""

    support: list[int]
    coefficients: np.ndarray  # SI (balance unit / term unit), on the support
    interval95: np.ndarray  # (len(support), 2)
    p_values: np.ndarray
    fitted: np.ndarray  # Θ ξ on the stacked grid
    explained_fraction: float  # 1 - RSS/SS of the whitened (Prais-Winsten) weighted problem
    n_eff: float
    tau: float
    bic: dict  # support (as term keys joined by "+") -> BIC_eff, the path's candidates
    dropped_insignificant: list[int]
    phi: dict = field(default_factory=dict)  # run -> AR(1) coefficient of the transform
    explained_fraction_plain: float = 0.0  # 1 - Σw(d - Θξ)²/Σw d², untransformed
    shares: dict = field(default_factory=dict)  # term key -> share of the whitened SS it alone explains
    n_used: int = 0  # samples the regression used (:func:`usable_samples`)
    used: np.ndarray | None = None  # which (on the full stacked grid)
    #: as ``explained_fraction``, each run predicted by the coefficients fitted on the
    #: other runs (leave one run out, on the same support); None with fewer than 2 runs
    explained_fraction_held_out: float | None = None


def _lag1(x: np.ndarray) -> float:
    x = np.asarray(x, float) - np.mean(x)
    den = float(np.dot(x, x))
    return float(np.dot(x[1:], x[:-1]) / den) if x.size > 3 and den > 0 else 0.0


def prais_winsten(a: np.ndarray, run_index: np.ndarray, phi: dict) -> np.ndarray:
    """The AR(1) (Prais-Winsten) transform per run: a*_0 = sqrt(1 - φ²) a_0,
    a*_t = a_t - φ a_{t-1}; ``a`` is (N,) or (N, K), stacked by ``run_index``."""
    out = np.empty_like(a, dtype=float)
    for r, f in phi.items():
        m = np.flatnonzero(run_index == r)
        x = a[m]
        y = np.empty_like(x, dtype=float)
        y[0] = math.sqrt(1.0 - f * f) * x[0]
        y[1:] = x[1:] - f * x[:-1]
        out[m] = y
    return out


def _error_cov(X: np.ndarray, w: np.ndarray, sd: np.ndarray, run_index: np.ndarray,
               t_s: np.ndarray, ell: np.ndarray) -> np.ndarray:
    """Covariance of weighted least-squares coefficients from an error with
    ``Cov e_ij = sd_i sd_j exp(-|t_i - t_j| / l)`` within a run (independent between
    runs): ``B⁻¹ (Σ_r Z_rᵀ C_r Z_r) B⁻¹`` with ``B = Xᵀ W X``, ``Z = W sd X``; ``C Z`` by
    a forward and a backward first-order recursion (O(N K), irregular times allowed)."""
    B = X.T @ (X * w[:, None])
    M = np.zeros_like(B)
    for r in np.unique(run_index):
        m = np.flatnonzero(run_index == r)
        z = X[m] * (w[m] * sd[m])[:, None]
        l_r = max(float(np.median(ell[m])), 1e-300)
        a = np.exp(-np.diff(t_s[m]) / l_r)
        f = z.copy()
        for i in range(1, m.size):
            f[i] += a[i - 1] * f[i - 1]
        g = np.zeros_like(z)
        for i in range(m.size - 2, -1, -1):
            g[i] = a[i] * (z[i + 1] + g[i + 1])
        M += z.T @ (f + g)
    Bi = np.linalg.pinv(B)
    return Bi @ M @ Bi


def sparse_regression(lib: Library, d: np.ndarray, sd: np.ndarray,
                      tau_e: np.ndarray | float = 1.0, t_s: np.ndarray | None = None) -> Regression:
    """Sparse weighted regression of a disturbance on the library (module docstring, steps 1-4).

    Parameters
    ----------
    lib : Library
        The candidate terms.
    d, sd : ndarray
        The stacked disturbance and its standard deviation (same grid as ``lib.theta``).
    tau_e : float or ndarray
        Correlation time of the estimate's own error (per sample or one for all), in the
        unit of ``t_s``: the error is taken as ``Cov e_ij = sd_i sd_j exp(-|t_i - t_j|/tau_e)``
        within a run (:func:`_error_cov`); each coefficient's variance is the larger of
        that and the residual's HAC variance (the residual shows the estimate's error
        where the smoother did not shrink it away; their sum would count it twice).
    t_s : ndarray, optional
        The samples' times (stacked like ``d``); default: their indices.

    Returns
    -------
    Regression
    """
    import statsmodels.api as sm

    d = np.asarray(d, float)
    sd = np.asarray(sd, float)
    if d.shape != (lib.theta.shape[0],) or sd.shape != d.shape:
        raise ValueError(f"sparse_regression: disturbance of shape {d.shape}, sd {sd.shape}, "
                         f"library of {lib.theta.shape[0]} samples")
    if not (np.isfinite(d).all() and np.isfinite(sd).all() and (sd > 0).all()):
        raise ValueError("sparse_regression: the disturbance or its sd is not finite and positive")
    from scipy.stats import norm

    w_abs = 1.0 / sd**2
    # the estimate's error's correlation time [s] per sample, and the samples' times
    ell = np.broadcast_to(np.asarray(tau_e, float), d.shape)
    t_s = np.arange(d.size, dtype=float) if t_s is None else np.asarray(t_s, float)
    w = w_abs / w_abs.mean()
    sw = np.sqrt(w)
    scale = np.sqrt((w[:, None] * lib.theta**2).sum(0) / w.sum())
    scale[scale <= 0] = 1.0
    runs = [int(r) for r in np.unique(lib.run_index)]
    # 1. the residual's AR(1) coefficient per run, from the full library's weighted residual
    #    (what no term explains), and the Prais-Winsten transform of the weighted problem
    ts_w = lib.theta / scale * sw[:, None]
    d_w = d * sw
    res_full = d_w - ts_w @ _wls(ts_w, d_w, np.ones_like(d), RIDGE)
    phi = {r: float(np.clip(_lag1(res_full[lib.run_index == r]), 0.0, PHI_MAX)) for r in runs}
    A = prais_winsten(ts_w, lib.run_index, phi)
    y = prais_winsten(d_w, lib.run_index, phi)
    one = np.ones_like(y)
    # 2. what correlation the transform leaves: the effective sample size of the BIC
    res_pw = y - A @ _wls(A, y, one, RIDGE)
    taus = {r: integrated_time(res_pw[lib.run_index == r]) for r in runs}
    n_eff = max(float(sum((lib.run_index == r).sum() / taus[r] for r in runs)), 2.0)
    tau_max = max(taus.values())
    ss0 = float(np.sum(y**2))

    def wrss(S):
        if not S:
            return ss0
        xi = _wls(A[:, list(S)], y, one)
        return float(np.sum((y - A[:, list(S)] @ xi) ** 2))

    def wrss_plain(S):
        if not S:
            return float(np.sum(d_w**2))
        xi = _wls(ts_w[:, list(S)], d_w, one)
        return float(np.sum((d_w - ts_w[:, list(S)] @ xi) ** 2))

    gram = ts_w.T @ ts_w
    norm_ = np.sqrt(np.maximum(np.diag(gram), 1e-300))
    corr = gram / np.outer(norm_, norm_)

    def cond(S):
        ev = np.linalg.eigvalsh(corr[np.ix_(list(S), list(S))])
        return float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    def admissible(S):
        """Near-collinear terms (p_rod, p_cap and Δp together; T and the constant when the
        oil's temperature hardly varies) are not determined separately: the term whose
        removal lowers the condition number most is dropped until it is <= COND_MAX; of
        removals within 1 % of the best, the later term of the library (the less simple:
        T before the constant, Δp/ν(T) before Δp)."""
        S = list(S)
        while len(S) > 1 and cond(S) > COND_MAX:
            c = [cond(S[:i] + S[i + 1:]) for i in range(len(S))]
            lo = min(c)
            S.pop(max(i for i in range(len(S)) if c[i] <= 1.01 * lo))
        return tuple(S)

    bic = {}
    best, best_bic = (), math.inf
    candidates = sorted({admissible(S) for S in stlsq_path(A, y, one)}, key=lambda S: (len(S), S))
    for S in candidates:
        b = n_eff * math.log(max(wrss(S), 1e-300) / y.size) + len(S) * math.log(n_eff)
        bic["+".join(lib.terms[k].key for k in S) or "(none)"] = b
        if b < best_bic - 1e-9:
            best, best_bic = S, b
    support = list(best)
    dropped = []
    n_max = int(max((lib.run_index == r).sum() for r in runs))
    maxlags = int(min(math.ceil(5 * tau_max), n_max - 1))
    ss_d = float(np.sum(w * d**2))
    while support:
        X = A[:, support]  # scaled columns (unit weighted RMS): the fit sees no scale
        sc = scale[support]
        fit = sm.OLS(y, X).fit(cov_type="hac-panel",
                               cov_kwds={"groups": lib.run_index, "maxlags": maxlags})
        coef = np.asarray(fit.params) / sc
        # the estimate's own error (d^ = d - e): Cov e_ij = sd_i sd_j exp(-|t_i - t_j|/l), its
        # sandwich over the weighted fit; the residual shows that error where the smoother
        # did not shrink it away: the larger of the two variances, not their sum
        var = np.maximum(np.diag(np.asarray(fit.cov_params())),
                         np.diag(_error_cov(lib.theta[:, support] / sc, w_abs, sd, lib.run_index,
                                            t_s, ell))) / sc**2
        se = np.sqrt(np.maximum(var, 0.0))
        ci = np.column_stack([coef - Z95 * se, coef + Z95 * se])
        p = 2.0 * norm.sf(np.abs(coef) / np.maximum(se, 1e-300))
        if not (np.isfinite(ci).all() and np.isfinite(p).all()):
            raise ValueError(f"sparse_regression: non-finite HAC intervals on {support}")
        bad = [i for i in range(len(support)) if p[i] > ALPHA_TERM]
        rss = float(np.sum((y - X @ (coef * sc)) ** 2))
        # the share each term alone explains, of the disturbance as it is (weighted, not
        # whitened: whitening hides a constant level, which only the run starts then carry)
        full_plain = wrss_plain(support)
        share = np.array([(wrss_plain(support[:i] + support[i + 1:]) - full_plain) / ss_d
                          for i in range(len(support))])
        small = [i for i in range(len(support)) if share[i] < MIN_SHARE]
        if not bad and not small:
            fitted = lib.theta[:, support] @ coef
            order = np.argsort(-share, kind="stable")  # the term that explains most first
            support, coef, ci, p = [support[i] for i in order], coef[order], ci[order], p[order]
            share = share[order]
            return Regression(support, coef, ci, p, fitted, float(1.0 - rss / ss0), n_eff, tau_max, bic,
                              dropped, phi, float(1.0 - np.sum(w * (d - fitted) ** 2) / ss_d),
                              {lib.terms[k].key: float(share[i]) for i, k in enumerate(support)},
                              explained_fraction_held_out=_held_out_fraction(A[:, support], y, lib.run_index,
                                                                             runs, ss0))
        worst = max(bad, key=lambda i: p[i]) if bad else min(small, key=lambda i: share[i])
        dropped.append(support.pop(worst))
    return Regression([], np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros_like(d), 0.0,
                      n_eff, tau_max, bic, dropped, phi, 0.0, {},
                      explained_fraction_held_out=0.0 if len(runs) > 1 else None)


def _held_out_fraction(X: np.ndarray, y: np.ndarray, run_index: np.ndarray, runs: list[int],
                       ss0: float) -> float | None:
    """``1 - Σ_r |y_r - X_r ξ_(-r)|² / Σ y²``: each run's (whitened) disturbance
    predicted by the coefficients fitted on the other runs (leave one run out).  A term
    that describes one run's peculiarity (its temperature, a zero shift) explains it
    in-sample and not here.  None with fewer than two runs."""
    if len(runs) < 2 or ss0 <= 0:
        return None
    rss = 0.0
    for r in runs:
        m = run_index == r
        xi = _wls(X[~m], y[~m], np.ones(int((~m).sum())))
        rss += float(np.sum((y[m] - X[m] @ xi) ** 2))
    return float(1.0 - rss / ss0)


# --------------------------------------------------------------------------- words


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def registry_status(effect: str, doc: dict | None) -> str:
    """What the diagnosis did with a registry effect: ``forced_out``, ``selected``,
    ``rejected`` (tried, not accepted) or ``not_tried``."""
    doc = doc or {}
    if effect in ((doc.get("settings") or {}).get("force_out") or []):
        return "forced_out"
    if effect in (doc.get("selected_effects") or []):
        return "selected"
    if any(c.get("effect") == effect for c in (doc.get("candidates") or [])):
        return "rejected"
    return "not_tried"


def _term_sentence(balance: str, term: Term, coef: float, ci, unit: str) -> str:
    rng = f"{_fmt(coef)} {unit} (95 % {_fmt(ci[0])} to {_fmt(ci[1])})"
    if balance == "pressure_measurement" and term.key == "dp_dt" and coef < 0:
        return (f"the reading lags the pressure by about {_fmt(-coef * 1e3)} ms (coefficient {rng}): "
                "a transducer or amplifier time constant")
    if balance == "pressure_measurement" and term.key.startswith("p_delay_") and coef > 0:
        lag_ms = float(term.key[len("p_delay_"):-2])  # p_m = p + a (p(t-L) - p(t)) ~ p - a L dp/dt
        return (f"the reading follows the pressure delayed ({term.expression}, coefficient {rng}): "
                f"a lag of about {_fmt(coef * lag_ms)} ms (95 % {_fmt(ci[0] * lag_ms)} to "
                f"{_fmt(ci[1] * lag_ms)} ms), a transducer or amplifier time constant")
    if balance in ("rod_flow", "cap_flow") and term.key == "dp_dt":
        return (f"a flow proportional to the rate of the rod pressure ({term.expression}, coefficient {rng}): "
                "a compliance the model lacks (gas in the oil), or a lag of the rod-pressure reading "
                "that the model can only follow this way")
    return f"{term.words} ({term.expression}, coefficient {rng})"


_LAG_KEYS = ("dp_dt", *(f"p_delay_{L * 1e3:g}ms" for L in DELAYS_S))


def reading_lag_s(balance: str, terms: list[dict]) -> float | None:
    """The lag of the rod-pressure reading [s] the located terms of the pressure
    measurement add up to, to first order in the delay: p_read = p - c dp/dt + Σ a_L
    (p(t - L) - p(t)) ~ p - (c' + Σ a_L L) dp/dt, so lag = -c (dp/dt) + Σ a_L L; None
    for another balance or without such a term."""
    if balance != "pressure_measurement":
        return None
    lag, hit = 0.0, False
    for t in terms:
        if t["key"] == "dp_dt":
            lag, hit = lag - t["coefficient"], True
        elif t["key"].startswith("p_delay_"):
            lag, hit = lag + t["coefficient"] * float(t["key"][len("p_delay_"):-2]) * 1e-3, True
    return lag if hit else None


def located_entry(bd, reg: Regression, lib: Library, doc: dict | None) -> dict:
    """The ``unexplained.located`` entry of one balance (outputs.md) plus the words,
    the registry match and the test figures."""
    terms = []
    matches = []
    for j, k in enumerate(reg.support):
        term = lib.terms[k]
        unit = coefficient_unit(bd.unit, term.unit)
        entry = {"expression": term.expression, "key": term.key,
                 "coefficient": float(reg.coefficients[j]), "unit": unit,
                 "interval95": [float(reg.interval95[j, 0]), float(reg.interval95[j, 1])],
                 "p_value": float(reg.p_values[j]), "share": reg.shares.get(term.key)}
        eff = REGISTRY_FORMS.get((bd.balance, term.key))
        if eff:
            st = registry_status(eff, doc)
            entry["matches_registry_effect"] = {"effect": eff, "search": st}
            matches.append((eff, st, term.expression))
        terms.append(entry)
    frac_res = (float(bd.explained_fraction) * reg.explained_fraction
                if bd.explained_fraction is not None else None)
    frac_held = (float(bd.explained_fraction) * reg.explained_fraction_held_out
                 if bd.explained_fraction is not None and reg.explained_fraction_held_out is not None
                 else None)
    lag = reading_lag_s(bd.balance, terms)
    where = BALANCE_WORDS.get(bd.balance, bd.balance)
    if terms:
        parts = [_term_sentence(bd.balance, lib.terms[k], reg.coefficients[j], reg.interval95[j],
                                coefficient_unit(bd.unit, lib.terms[k].unit))
                 for j, k in enumerate(reg.support)]
        words = (f"Something is missing in {where}: " + "; ".join(parts)
                 + f". These terms explain {100 * reg.explained_fraction:.0f} % of its disturbance")
        if frac_res is not None:
            words += f" (about {100 * frac_res:.0f} % of the residual)"
        words += "."
        if lag is not None and sum(1 for t in terms if t["key"] in _LAG_KEYS) > 1:
            words += (f" Together the lag terms read as a lag of the rod-pressure reading of about "
                      f"{_fmt(lag * 1e3)} ms (to first order: p_read = p - lag dp/dt).")
    else:
        words = (f"Something is missing in {where} (its disturbance explains "
                 f"{100 * (bd.explained_fraction or 0):.0f} % of the residual), but no term of the library "
                 "describes it significantly: its shape is in the report's figure.")
    seen = set()
    for eff, st, expr in matches:
        if eff in seen:
            continue
        seen.add(eff)
        how = {"forced_out": "which this diagnosis was told to leave out",
               "rejected": "which the search tried and rejected",
               "selected": "which the search selected: its fitted law does not cover all of it",
               "not_tried": "which the search did not try"}[st]
        words += f" The {expr} term has the form of the registry effect {eff}, {how}."
    return {"balance": bd.balance, "terms": terms,
            "explained_fraction": frac_res,
            "explained_fraction_held_out": frac_held,
            "disturbance_explained_fraction": reg.explained_fraction,
            "disturbance_explained_fraction_held_out": reg.explained_fraction_held_out,
            "disturbance_explained_fraction_plain": reg.explained_fraction_plain,
            "residual_explained_fraction": bd.explained_fraction,
            "unit": bd.unit,
            "words": words,
            "matches_registry_effect": sorted(seen),
            "reading_lag_s": lag,
            "p_value": bd.p_value, "delta_bic": bd.delta_bic, "loglik_gain": bd.loglik_gain,
            "q": bd.q,
            "regression": {"n_eff": reg.n_eff, "tau_samples": reg.tau, "n_used": reg.n_used,
                           "n_samples": int(sum(np.asarray(r.t_s).size for r in bd.runs)),
                           "dropped_insignificant": [lib.terms[k].key for k in reg.dropped_insignificant],
                           "library": [t.expression for t in lib.terms], "library_notes": lib.notes,
                           "rule": ("STLSQ path on the AR(1)-whitened weighted problem, BIC with n_eff = sum N/tau; "
                                    "kept: HAC 95 % interval excluding 0 and share >= 5 %")}}


def locate(bd, *, viscosity=None, doc: dict | None = None,
           run_order: list[int] | None = None) -> tuple[dict, Regression, Library]:
    """Regress one balance's disturbance on the library and word the outcome.

    Parameters
    ----------
    bd : BalanceDisturbance
        From :func:`hafo_id.diagnose.disturbance.estimate_disturbances`.
    viscosity : callable, optional
        ν(T) of the oil, for the Δp/ν(T) term (see :func:`build_library`).
    doc : dict, optional
        The diagnosis document (its settings, candidates, selected effects) for the
        registry matches.
    run_order : list of int, optional
        The runs' places in the recording order (see :func:`build_library`).

    Returns
    -------
    (dict, Regression, Library)
        The ``located`` entry, the regression, the library.
    """
    sigs = [{"t_s": r.t_s, **r.signals} for r in bd.runs]
    lib = build_library(sigs, viscosity=viscosity, run_order=run_order, balance=bd.balance)
    d = np.concatenate([np.asarray(r.value, float) for r in bd.runs])
    sd = np.concatenate([np.asarray(r.sd, float) for r in bd.runs])
    te = np.concatenate([error_time(r, bd.q) for r in bd.runs])  # [s]
    ts = np.concatenate([np.asarray(r.t_s, float) for r in bd.runs])
    use = usable_samples(bd, lib) & (sd > 0) & np.isfinite(sd) & np.isfinite(d)
    if bd.q <= 0 or not use.any():  # no disturbance (q = 0: d = 0 exactly), nothing to describe
        reg = Regression([], np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros_like(d), 0.0,
                         0.0, 0.0, {}, [], {}, 0.0, {}, 0, use)
        return located_entry(bd, reg, lib, doc), reg, lib
    if use.sum() < max(10, 2 * len(lib.terms)):
        raise ValueError(f"locate {bd.balance}: {int(use.sum())} usable samples of {use.size}")
    sub = Library(lib.terms, lib.theta[use], lib.run_index[use], lib.notes)
    reg = sparse_regression(sub, d[use], sd[use], te[use], ts[use])
    with np.errstate(invalid="ignore"):  # a masked sample's NaN term gives NaN: not fitted there
        reg.fitted = (lib.theta[:, reg.support] @ reg.coefficients if reg.support
                      else np.zeros_like(d))
    reg.n_used = int(use.sum())
    reg.used = use
    return located_entry(bd, reg, lib, doc), reg, lib


#: the piston is at rest below this model speed [m/s]: on a stop (whose reaction takes
#: any force) or held by static friction, eq. 2.9 does not fix the force there
REST_SPEED_M_S = 1e-4


def usable_samples(bd, lib: Library) -> np.ndarray:
    """The samples the regression uses: every term finite; every measured channel of
    the run present (a reading on a transducer's rail leaves the disturbance to its
    prior there); and for ``piston_force`` the piston moving (|v| >= ``REST_SPEED_M_S``:
    at rest a stop or static friction takes whatever force acts)."""
    use = np.isfinite(lib.theta).all(axis=1)
    parts = []
    for r in bd.runs:
        ok = np.ones(np.asarray(r.t_s).size, bool)
        for key, sig in r.signals.items():
            if key.startswith("measured_"):
                ok &= np.isfinite(np.asarray(sig, float))
        if bd.balance == "piston_force":
            ok &= np.abs(np.asarray(r.signals["v_m_s"], float)) >= REST_SPEED_M_S
        parts.append(ok)
    return use & np.concatenate(parts)


def error_time(run, q: float) -> np.ndarray:
    """Correlation time [s] of a smoothed random-walk disturbance's error: the time
    ``P/q`` in which the walk (intensity q) diffuses by its posterior variance P (sd²);
    the whole run when q = 0."""
    t = np.asarray(run.t_s, float)
    n = t.size
    span = float(t[-1] - t[0]) if n > 1 else 1.0
    if q <= 0 or n < 2:
        return np.full(n, max(span, 1e-9))
    dt = float(np.median(np.diff(t)))
    return np.clip(np.asarray(run.sd, float) ** 2 / q, dt, max(span, dt))


def disturbance_traces(bd, reg: Regression | None, lib: Library | None) -> list[dict]:
    """Per run: time, the disturbance, its sd and the fitted terms (for the traces file)."""
    rows = []
    off = 0
    for r in bd.runs:
        n = r.t_s.size
        fitted = reg.fitted[off:off + n] if reg is not None else np.full(n, np.nan)
        used = (reg.used[off:off + n] if reg is not None and reg.used is not None
                else np.ones(n, bool))
        off += n
        rows.append({"run": r.run, "time_s": np.asarray(r.t_s, float),
                     "disturbance_balance": bd.balance, "disturbance_unit": bd.unit,
                     "disturbance": np.asarray(r.value, float), "disturbance_sd": np.asarray(r.sd, float),
                     "disturbance_fitted": np.asarray(fitted, float),
                     "disturbance_used": np.asarray(used, bool)})
    return rows


def _viscosity_law(ds):
    """ν(T) of the dataset's oil by the raw-data contract's law (as
    ``identify.transient.run_viscosity_m2_s``), or None without a dataset."""
    if ds is None:
        return None
    from hafo_id.components.fluid import viscosity_at_temperature_m2_s
    from hafo_id.io.contract import lift_option

    nu_ref = ((getattr(ds, "metadata_si", None) or {}).get("fluid") or {}).get("viscosity_m2_s")
    if nu_ref is None:
        from hafo_id.parameters import load_parameters

        nu_ref = load_parameters("prototype").fluid_viscosity_m2_s
    meta = getattr(ds, "metadata", None) or {}
    t_ref = lift_option(meta, "fluid.reference_temperature_degC")
    coeff = lift_option(meta, "fluid.viscosity_temperature_coeff_per_K")
    return lambda T: viscosity_at_temperature_m2_s(T, float(nu_ref), t_ref, coeff)


def _run_order(ds, bd) -> list[int] | None:
    """The runs' places in the dataset's recording order (its ``runs`` list)."""
    names = [getattr(r, "name", None) for r in (getattr(ds, "runs", None) or [])]
    if not names:
        return None
    try:
        return [names.index(r.run) for r in bd.runs]
    except ValueError:
        return None


def ranked_order(located: list[dict]) -> list[int]:
    """The order in which the located balances are named (indices into ``located``):
    by the share of the residual that their located terms explain
    (``explained_fraction``: a few physical terms, each with its coefficient and
    interval), the disturbance's log-likelihood gain breaking ties; a balance whose
    disturbance no term of the library describes comes after every one that a term
    does.

    Why not by the gain alone: the gain is that of a random-walk disturbance, which
    follows any residual the balance can reach, and counts its freedom as one
    hyperparameter.  On a plant that is richer than the model every balance's
    disturbance is significant by thousands of log-likelihood units (docs/locating.md),
    and the largest gain goes to the balance whose disturbance the smoother can bend
    most cheaply, not to the one a physical term describes.  The terms' share is the
    residual explained for the degrees of freedom actually used (the terms kept by
    the sparse regression), which is what item 2 of issue #16 asks for."""
    return sorted(range(len(located)),
                  key=lambda i: (-(located[i].get("explained_fraction") or 0.0),
                                 -(located[i].get("loglik_gain") or 0.0)))


def material_share(doc: dict | None) -> float:
    """The share of the residual a located term must explain on runs it was not fitted
    on to be reported as missing: what lowers the residual's RMS by the registry's bar
    (``diagnosis.min_improvement``, 10 %: a registry effect must lower the held-out error
    by as much), ``1 - (1 - bar)²`` = 0.19."""
    from hafo_id.diagnose.selection import Settings  # the selection's default bar, where doc states none

    bar = float(((doc or {}).get("settings") or {}).get("min_improvement", Settings.min_improvement))
    return 1.0 - (1.0 - bar) ** 2


def mark_material(entry: dict, share_min: float) -> dict:
    """Add ``material`` to a located entry (in place): its terms explain at least
    ``share_min`` of the residual on held-out runs (in-sample with one run)."""
    held = entry.get("explained_fraction_held_out")
    used = held if held is not None else entry.get("explained_fraction")
    entry["material"] = bool(entry["terms"]) and used is not None and used >= share_min
    if not entry["material"]:
        how = (f"its terms explain {100 * max(used or 0.0, 0.0):.0f} % of the residual on runs they were not "
               f"fitted on" if entry["terms"] else "no term of the library describes it")
        entry["words"] = (
            f"Not reported as missing: {how}, under the {100 * share_min:.0f} % that lowers the residual as much "
            "as a registry effect must lower the held-out error. Its disturbance is significant against the "
            "instruments' noise, which every balance's is on a rig the model does not describe exactly. "
            + entry["words"])
    return entry


def locate_block(final_fit, doc: dict | None, ds, n_jobs: int = 2, *, alpha: float = 0.01,
                 share_min: float | None = None) -> dict:
    """``diagnosis.json``'s ``unexplained.located`` for the diagnosis's final fit (issue #16).

    Parameters
    ----------
    final_fit : (FitResult, list of RunData) or None
        The final model's fit and the runs it was fitted on (``doc["_final_fit"]``).
    doc : dict
        The diagnosis document (for the registry matches: settings, candidates).
    ds : Dataset
        The lift dataset (its oil's viscosity law).
    n_jobs : int
        Simulation threads of the disturbance estimation.
    alpha : float
        Family-wise level of :func:`hafo_id.diagnose.disturbance.best_balance`.
    share_min : float, optional
        The materiality bar (:func:`material_share` of ``doc`` when None).

    Returns
    -------
    dict
        ``located`` (the material ones, :func:`mark_material`, of the balances
        :func:`hafo_id.diagnose.disturbance.locate_sequentially` locates, in the order
        they are named: :func:`ranked_order`; ``step``: the place of each in the
        sequential location; empty when no balance's disturbance is significant or none
        is material), ``below_bar`` (the significant ones that are not material, same
        order) and ``material_share`` (the bar),
        ``balances`` (every balance tried in the first step: q, log-likelihood gain,
        ΔBIC, p-value, explained fraction; ``balances_by_step``: every step's),
        ``locate_cost`` (seconds) and ``_traces`` (the first located balance's per-run
        disturbance rows for the traces file; the stage pops it).  When the estimation
        fails, ``located`` is None and ``locate_error`` says why (the diagnosis stands).
    """
    if final_fit is None:
        return {}
    from hafo_id.diagnose import disturbance as dist

    t0 = time.perf_counter()
    result, runs = final_fit
    try:
        # the best balance, then the best of the rest with it carried (Holm per step)
        found = dist.locate_sequentially(result, runs, n_jobs=n_jobs, alpha=alpha)
        steps = getattr(found, "steps", None) or [list(found)]
        tried = [[{"balance": b.balance, "unit": b.unit, "q": b.q, "loglik_gain": b.loglik_gain,
                   "delta_bic": b.delta_bic, "explained_fraction": b.explained_fraction,
                   "p_value": b.p_value} for b in step] for step in steps]
        done = []
        for i, bd in enumerate(found):
            entry, reg, lib = locate(bd, viscosity=_viscosity_law(ds), doc=doc,
                                     run_order=_run_order(ds, bd))
            entry["step"] = i + 1
            done.append((entry, (bd, reg, lib)))
        done = [done[i] for i in ranked_order([e for e, _ in done])]
        share_min = material_share(doc) if share_min is None else share_min
        for e, _ in done:
            mark_material(e, share_min)
        below = [e for e, _ in done if not e["material"]]
        done = [(e, x) for e, x in done if e["material"]]
        located = [e for e, _ in done]
        # the traces carry the first located balance (the report's figure)
        traces = disturbance_traces(*done[0][1]) if done else []
    except (ValueError, np.linalg.LinAlgError, RuntimeError, ArithmeticError) as exc:
        msg = f"dataset {getattr(ds, 'id', '?')}: locating the missing term failed: {exc}"
        log.warning(msg)
        return {"located": None, "locate_error": msg, "_traces": []}
    return {"located": located, "below_bar": below, "material_share": share_min,
            "balances": tried[0] if tried else [], "balances_by_step": tried,
            "locate_cost": {"seconds": time.perf_counter() - t0,
                            "disturbance_seconds": getattr(found, "elapsed_s", None)},
            "_traces": traces}


def merge_traces(traces: list[dict], rows: list[dict]) -> None:
    """Add the located disturbance of each run to its row of the traces file (in place).

    The columns ``disturbance`` [its balance's unit], ``disturbance_sd``,
    ``disturbance_fitted`` (the located terms) and ``disturbance_used`` (the sample
    took part in the regression, :func:`usable_samples`), plus ``disturbance_balance`` and
    ``disturbance_unit``, on the row's ``time_s`` (interpolated where the
    disturbance's grid is another; NaN outside it and for runs the final model was
    not fitted on).
    """
    by_run = {r["run"]: r for r in rows}
    for tr in traces:
        got = by_run.get(tr.get("run"))
        if got is None:
            continue
        t = np.asarray(tr["time_s"], float)
        same = got["time_s"].shape == t.shape and np.allclose(got["time_s"], t)
        for key in ("disturbance", "disturbance_sd", "disturbance_fitted", "disturbance_used"):
            src = np.asarray(got[key], float)
            val = src if same else np.interp(t, got["time_s"], src, left=np.nan, right=np.nan)
            tr[key] = (val > 0.5) if key == "disturbance_used" else val
        tr["disturbance_balance"] = got["disturbance_balance"]
        tr["disturbance_unit"] = got["disturbance_unit"]
