"""Residual tests with a known size: prewhitened portmanteau and input cross-correlation.

The velocity the fit compares is the 25-sample Savitzky-Golay derivative of the
position, and the rod-pressure transducer's noise is coloured: the output-error
residual of a *correct* model is then far from white (white position noise through
that differentiator has a lag-1 autocorrelation of 0.88), and a Ljung-Box test on it
rejects every model.  Here the tests are made on what the instruments measure
directly, with the noise's own colour taken out first:

1. **Residuals of the measured channels**: position (measured - simulated, the
   simulated one through the fitted position gain), rod pressure (through the fitted
   pressure gain) and, where recorded, cap pressure and the drive's supply current
   (through the fit's output equation of it, ``RunData.current_output``).  Never
   the filtered velocity.
2. **Noise model per run and channel** from the record's *quiet parts*: the rig at
   rest before the command (the mean removed) and the steady tail (the last
   ``TAIL_S`` seconds, a quadratic removed, as :func:`hafo_id.identify.transient.
   noise_floor` does).  An AR(p) model, ``n_t = sum_i phi_i n_(t-i) + a_t``, by
   Yule-Walker on the autocovariances pooled over both parts of every run of the
   dataset (one instrument records them all; the detrending's bias removed), by
   Levinson-Durbin, the order by an information criterion ``N ln sigma_p^2 + c p``
   (Brockwell & Davis 2016, §5.1.1, §5.5.2).  BIC (``c = ln N``) by default: AIC
   (``c = 2``) picks a spurious order for a white series in about 30 % of records,
   and whitening by those coefficients doubled the Ljung-Box size (measured, 2.7 %
   against 1 %).  The noise model is the instrument's, estimated on the record
   alone, never on the residual: a model error cannot be absorbed into it.
3. **Phases** of each run, from the measured signals: *start* (the fitted window's
   start, just before the command, until the piston moves), *rise* (until both the
   velocity and the rod pressure first reach 90 % of their steady change) and
   *plateau* (the rest).  In each phase the residual is demeaned (a steady offset is
   a calibration zero, not structure) and filtered by the noise model,
   ``e_t = r_t - sum_i phi_i r_(t-i)``; for a correct model ``e`` is white.
4. **Autocorrelation**: the normalised ACF of ``e`` with its 99 % band
   ``±2.58/sqrt(N)``, and the Ljung-Box statistic
   ``Q = N (N + 2) sum_(k=1..h) rho_k^2 / (N - k) ~ chi^2(h)`` (Ljung & Box 1978;
   statsmodels' ``acorr_ljungbox``), ``h = max(2, min(10, N // 10))`` (more lags
   in a short phase make the test oversized: 2.2 % at 1 % for ``N = 40, h = 8``).
5. **Input-residual cross-correlation** (Ljung 1999, §16.6): against the inputs that
   vary within a run — the command step (in the start phase, which holds it) and the
   recorded motor speed (start and rise) — each differenced and whitened by its own
   AR model, so that its lags are independent.  ``r(tau)`` for
   ``tau = -M..M`` (statsmodels' ``ccf``; positive ``tau``: the residual lags the
   input), each against ``±z/sqrt(N)``, and ``S = N sum r(tau)^2 ~ chi^2(2 M + 1)``
   when ``e`` is white and independent of the input.
6. **The fit's own estimation error taken out** (``adjust_for_fit``, the default).
   The fitted parameters are an estimate: at the optimum of the fit's objective (the
   filtered velocity and the rod pressure over their spreads) they differ from the
   truth by their uncertainty, and the model's position then drifts from the record
   by a smooth trend that the position's tiny noise shows plainly, though the fit's
   own data cannot tell it.  On records the model makes itself with its exact
   structure fitted, the position's plateau test rejected 10 % of runs at 1 % and the
   family 8 of 20 records.  The residual autocorrelations of an estimated model have
   to allow for the estimation (Box & Pierce 1970; Li 1992 for nonlinear models): here
   the simulated channels are moved by the one linearised parameter correction that
   best explains the whitened residuals of every tested segment together (the
   Gauss-Newton step on the tested channels, each whitened by its noise model and
   over its innovation sd; sensitivities by forward differences, one simulation of
   every run per free parameter), and the tests are made on what is left.  ``k``
   parameters over thousands of samples cost the tests little power against a
   missing mechanism, unless a change of the model's own parameters mimics it, and
   then the residual cannot show it anyway.
7. **Family-wise error** of all tests of one model on one dataset controlled by
   Holm's step-down procedure (Holm 1979; statsmodels' ``multipletests``) at
   ``ALPHA``: "structure remains" is said only when a Holm-adjusted p is below it.

Size and power of the whole procedure are measured by
``benchmarks/bench_residual_tests.py`` (records the model makes itself, and plant
records with a mechanism left out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hafo_id.identify import IdentificationError

#: family-wise level of the residual tests of one diagnosis (Holm)
ALPHA = 0.01
#: z of the per-lag 99 % band of a white sequence's auto- and cross-correlation
BAND_Z = 2.5758
#: length of the steady tail used for the noise model (s), as ``noise_floor``
TAIL_S = 0.6
#: highest AR order the noise model may take
MAX_AR_ORDER = 6
#: largest Ljung-Box lag, and the fewest whitened samples a phase must have to be tested
MAX_LB_LAGS = 10
MIN_PHASE_SAMPLES = 12
#: largest cross-correlation lag (samples, either side)
MAX_CCF_LAG = 5
#: fraction of the steady change that ends the rise phase
PLATEAU_FRACTION = 0.9
PHASES = ("start", "rise", "plateau")

#: residual channels: name -> (measured column of ``RunData.measured``, simulated signal,
#: the column whose reading at or below zero is censored: a transducer's voltage on the
#: DAQ's lower rail, a supply current clipped at zero)
CHANNELS = {
    "position": ("position_m", "position_m", "position_V"),
    "pressure_rod": ("pressure_rod_Pa", "pressure_rod_Pa", "pressure_V"),
    "pressure_cap": ("pressure_cap_Pa", "pressure_cap_Pa", "pressure_cap_V"),
    "current": ("current_A", "supply_current_A", "current_A"),
}
#: within-run varying inputs the residual is cross-correlated with, and the phases
#: in which they vary (the command is a step: only the start phase holds it)
INPUTS = {"command": ("start",), "motor_speed": ("start", "rise")}


# ------------------------------------------------------------------ noise model
@dataclass
class NoiseModel:
    """AR(p) noise model ``n_t = sum_i phi_i n_(t-i) + a_t`` (``phi`` of length p).

    ``sigma``: standard deviation of the innovation ``a``; ``n``: samples it was
    estimated on (degrees of freedom); ``ic``: the information criterion of orders
    0..max (the chosen one is the smallest).
    """

    phi: np.ndarray
    sigma: float
    n: int
    ic: list[float]

    @property
    def order(self) -> int:
        return int(self.phi.size)

    def whiten(self, x: np.ndarray) -> np.ndarray:
        """``e_t = x_t - sum_i phi_i x_(t-i)`` for ``t >= p`` (length ``len(x) - p``)."""
        return ar_whiten(x, self.phi)

    def doc(self) -> dict:
        return {"order": self.order, "phi": [float(v) for v in self.phi], "sigma": self.sigma,
                "n": self.n}


def ar_whiten(x: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Filter ``x`` by the AR polynomial ``1 - sum_i phi_i B^i``; the first ``p``
    samples (without a full history) are dropped."""
    x = np.asarray(x, float)
    p = len(phi)
    if x.size <= p:
        return np.empty(0)
    e = x[p:].copy()
    for i, c in enumerate(phi, start=1):
        e -= c * x[p - i:x.size - i]
    return e


def _residual_maker(n: int, degree: int) -> np.ndarray:
    """``M = I - X (X^T X)^-1 X^T`` of a polynomial of ``degree`` in time (n x n)."""
    x = np.vander(np.linspace(-1.0, 1.0, n), degree + 1)
    return np.eye(n) - x @ np.linalg.pinv(x)


def pooled_autocovariance(segments: list[tuple[np.ndarray, int]], max_lag: int) -> tuple[np.ndarray, int]:
    """Autocovariance ``gamma_0..gamma_max_lag`` of the noise in ``segments``, each
    ``(y, degree)``: a quiet stretch of a signal and the degree of the polynomial in
    time it is detrended by.  Products are summed within segments (never across an
    edge) and the detrending's bias removed: the lagged sums
    ``C_k = sum_s sum_t e_t e_(t+k)`` of the detrended ``e = M y`` have expectation
    ``sum_j gamma_j sum_s tr(M_s S_k M_s T_j)`` (``S_k``: the k-th shift, ``T_j``:
    ones at distance j), solved for ``gamma`` on the assumption that the noise's
    autocovariance beyond ``max_lag`` is negligible.  Short segments detrended by a
    quadratic would otherwise make white noise look anti-correlated.

    Returns the autocovariance and the number of samples less the trend's
    parameters (the degrees of freedom).
    """
    a = np.zeros((max_lag + 1, max_lag + 1))
    c = np.zeros(max_lag + 1)
    dof = 0
    for y, degree in segments:
        y = np.asarray(y, float)
        n = y.size
        if n <= degree + 1 + max_lag:
            continue
        m = _residual_maker(n, degree)
        e = m @ y
        dof += n - degree - 1
        for k in range(max_lag + 1):
            c[k] += float(e[:n - k] @ e[k:])
            b = m @ np.eye(n, k=k) @ m
            a[k, 0] += float(np.trace(b))
            for j in range(1, max_lag + 1):
                a[k, j] += float(np.sum(np.diagonal(b, j)) + np.sum(np.diagonal(b, -j)))
    if dof == 0:
        raise ValueError("no quiet segment long enough to estimate the noise's autocovariance")
    return np.linalg.solve(a, c), dof


def levinson_durbin(c: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Yule-Walker AR fits of every order 0..len(c)-1 from autocovariances ``c``:
    ``[(phi_p, sigma2_p)]`` (Levinson-Durbin recursion, Brockwell & Davis 2016,
    Prop. 2.5.1); stops at the first order the sequence is not positive definite
    for (``|phi_pp| >= 1``)."""
    out = [(np.zeros(0), float(c[0]))]
    phi = np.zeros(0)
    v = float(c[0])
    for p in range(1, len(c)):
        k = (c[p] - float(phi @ c[p - 1:0:-1])) / v
        if not abs(k) < 1.0:
            break
        phi = np.concatenate([phi - k * phi[::-1], [k]])
        v = v * (1.0 - k * k)
        out.append((phi.copy(), float(v)))
    return out


def fit_noise_model(segments: list[tuple[np.ndarray, int]], max_order: int = MAX_AR_ORDER,
                    criterion: str = "bic") -> NoiseModel:
    """AR noise model of the quiet ``segments`` ``(y, degree)`` of one channel:
    Yule-Walker on their pooled, detrending-corrected autocovariance
    (:func:`pooled_autocovariance`), the order minimising ``N ln sigma_p^2 + c p``:
    ``criterion`` ``"bic"`` (``c = ln N``) or ``"aic"`` (``c = 2``) (Brockwell &
    Davis 2016, §5.5.2).

    Raises
    ------
    ValueError
        Fewer than ``4 (max_order + 1)`` degrees of freedom, or a constant signal (no
        noise to model: e.g. a channel quantised to one level, or on its rail).
    """
    if not segments:
        raise ValueError("no quiet segments to estimate a noise model from")
    if all(np.ptp(np.asarray(y, float)) == 0 for y, _ in segments):
        raise ValueError("the quiet parts are constant: no noise to model")
    c, n = pooled_autocovariance(segments, max_order)
    if n < 4 * (max_order + 1):
        raise ValueError(f"{n} quiet samples are too few for an AR noise model up to order {max_order}")
    if not c[0] > 0:
        raise ValueError("the quiet parts are constant: no noise to model")
    fits = levinson_durbin(c)
    if criterion not in ("aic", "bic"):
        raise ValueError(f"criterion {criterion!r}: 'aic' or 'bic'")
    pen = 2.0 if criterion == "aic" else math.log(n)
    ic = [n * math.log(max(s2, 1e-300)) + pen * len(phi) for phi, s2 in fits]
    best = int(np.argmin(ic))
    phi, s2 = fits[best]
    return NoiseModel(phi, math.sqrt(max(s2, 0.0)), n, ic)


def _stretches(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(i, j)]``: the maximal runs ``mask[i:j]`` of True."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def quiet_segments(t_s: np.ndarray, y: np.ndarray, command_s: float, tail_s: float = TAIL_S,
                   valid: np.ndarray | None = None) -> list[tuple[np.ndarray, int]]:
    """The quiet parts of a measured signal, ``(y, degree)``: before the command
    (degree 0: the rig is at rest) and the last ``tail_s`` (degree 2: the piston
    moves at a steady speed), each cut to its stretches of ``valid`` (uncensored)
    samples."""
    t_s, y = np.asarray(t_s, float), np.asarray(y, float)
    valid = np.ones(t_s.size, bool) if valid is None else np.asarray(valid, bool)
    pre = t_s < command_s
    tail = (t_s >= t_s[-1] - tail_s) & ~pre
    out = []
    for part, degree in ((pre, 0), (tail, 2)):
        for i, j in _stretches(part & valid):
            if j - i >= 8 and np.ptp(y[i:j]) > 0:
                out.append((y[i:j], degree))
    return out


# ------------------------------------------------------------------ statistics
def ljung_box(e: np.ndarray, lags: int, model_df: int = 0) -> tuple[float, float]:
    """Ljung-Box ``Q`` over lags 1..``lags`` and its ``chi^2(lags - model_df)``
    p-value (statsmodels' ``acorr_ljungbox``; the series is demeaned there);
    ``model_df``: AR coefficients estimated on the same samples."""
    from statsmodels.stats.diagnostic import acorr_ljungbox

    res = acorr_ljungbox(np.asarray(e, float), lags=[int(lags)], model_df=int(model_df), return_df=True)
    return float(res["lb_stat"].iloc[0]), float(res["lb_pvalue"].iloc[0])


def normalised_acf(e: np.ndarray, max_lag: int) -> np.ndarray:
    """``rho_k`` for k = 1..max_lag (demeaned, biased: statsmodels' ``acf``)."""
    from statsmodels.tsa.stattools import acf

    return np.asarray(acf(np.asarray(e, float), nlags=int(max_lag), fft=False, adjusted=False))[1:]


def cross_correlation(e: np.ndarray, w: np.ndarray, max_lag: int) -> np.ndarray:
    """``r(tau) = corr(e_(t+tau), w_t)`` for tau = -max_lag..max_lag (statsmodels'
    ``ccf``, biased); positive tau: ``e`` lags ``w``."""
    from statsmodels.tsa.stattools import ccf

    e, w = np.asarray(e, float), np.asarray(w, float)
    m = int(max_lag) + 1
    pos = np.asarray(ccf(e, w, adjusted=False, fft=False, nlags=m))
    neg = np.asarray(ccf(w, e, adjusted=False, fft=False, nlags=m))
    return np.concatenate([neg[:0:-1], pos])


def cross_correlation_test(e: np.ndarray, w: np.ndarray, max_lag: int) -> dict:
    """Ljung's cross-correlation test of a white residual ``e`` against a whitened
    input ``w``: ``S = N sum_tau r(tau)^2 ~ chi^2(2 max_lag + 1)``, and the lags whose
    ``|r|`` is outside the band ``BAND_Z / sqrt(N)``."""
    from scipy import stats

    n = int(np.asarray(e).size)
    r = cross_correlation(e, w, max_lag)
    s = float(n * np.sum(r**2))
    df = 2 * int(max_lag) + 1
    band = BAND_Z / math.sqrt(n)
    lags = np.arange(-max_lag, max_lag + 1)
    return {"statistic": s, "df": df, "p": float(stats.chi2.sf(s, df)), "ccf": r.tolist(),
            "band": band, "lags_outside_band": lags[np.abs(r) > band].tolist()}


def holm(pvalues, alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """Holm's step-down adjusted p-values and rejections at family-wise ``alpha``:
    sorted ascending, ``p~_(i) = max_(j<=i) min(1, (m - j + 1) p_(j))`` (statsmodels'
    ``multipletests(method="holm")``)."""
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(pvalues, float)
    if p.size == 0:
        return np.zeros(0), np.zeros(0, bool)
    reject, adj, _, _ = multipletests(p, alpha=alpha, method="holm")
    return np.asarray(adj, float), np.asarray(reject, bool)


# ------------------------------------------------------------------ phases, signals
def run_phases(run) -> dict[str, tuple[float, float]]:
    """``{phase: (t_from, t_to)}`` of a run from its measured signals (half-open).

    *start*: from the fitted window's start to the first instant after the command
    at which the measured position has left its rest value by six noise standard
    deviations; *rise*: from there until both the measured velocity and the rod
    pressure have first reached ``PLATEAU_FRACTION`` of their change from rest to
    steady (the mean of the last 0.5 s of its uncensored samples, ``RunData.valid``);
    *plateau*: the rest of the record.
    """
    t = np.asarray(run.t_s, float)
    t_cmd = float(run.experiment.command_start_s)
    valid = getattr(run, "valid", None) or {}

    def tail_of(output: str) -> np.ndarray:
        m = valid.get(output)
        m = np.ones(t.size, bool) if m is None or not np.any(m) else np.asarray(m, bool)
        return m & (t >= t[m][-1] - 0.5)

    tail = tail_of("velocity")
    after = t >= t_cmd
    v, p = np.asarray(run.velocity_m_s, float), np.asarray(run.pressure_Pa, float)
    x = run.measured.get("position_m") if getattr(run, "measured", None) else None
    if x is not None:
        tf = np.asarray(run.t_full_s, float)
        pre = tf < t_cmd
        x_rest = float(np.median(x[pre])) if pre.any() else float(x[0])
        sd = max(float(run.position_noise_m), 1e-7)
        moved = np.flatnonzero((tf >= t_cmd) & (np.abs(np.asarray(x) - x_rest) > 6 * sd))
        t_move = float(tf[moved[0]]) if moved.size else float(t[-1])
    else:
        v_ss = float(np.mean(v[tail]))
        moved = np.flatnonzero(after & (np.abs(v) > 0.1 * abs(v_ss)))
        t_move = float(t[moved[0]]) if moved.size else float(t[-1])
    t_plat = t_move
    for y, output in ((v, "velocity"), (p, "pressure_rod")):
        rest = float(np.mean(y[~after])) if (~after).any() else float(y[0])
        change = float(np.mean(y[tail_of(output)])) - rest
        reached = np.flatnonzero((t >= t_move) & ((y - rest) * np.sign(change) >= PLATEAU_FRACTION * abs(change)))
        if reached.size:
            t_plat = max(t_plat, float(t[reached[0]]))
    end = float(t[-1]) + 1.0
    return {"start": (float(t[0]), t_move), "rise": (t_move, t_plat), "plateau": (t_plat, end)}


def simulate_channels(spec, runs, n_jobs: int = 2, counter=None) -> list[dict[str, np.ndarray] | None]:
    """The model's directly measurable signals at every measured instant of each
    run (``RunData.t_full_s``): position and rod pressure through the fitted
    calibration gains, cap pressure, and the supply current through the run's
    ``current_output`` (the fit's output equation; no current without it); ``None``
    where the solver failed (as :func:`hafo_id.identify.transient.simulate_runs`)."""
    from hafo_id.circuit.simulation import simulate_batch

    u = spec.u0()
    params, effects = spec.realise(u)
    gains = spec.sensor(u)
    results = simulate_batch([params] * len(runs), [r.experiment for r in runs],
                             [effects or None] * len(runs), n_jobs=n_jobs, raise_on_error=False)
    if counter is not None:
        counter.add(len(results))
    gain = {"position_m": 1.0 + gains["position_gain_error"],
            "pressure_rod_Pa": 1.0 + gains["pressure_gain_error"]}
    out = []
    for run, res in zip(runs, results, strict=True):
        if isinstance(res, Exception):
            out.append(None)
            continue
        tf = run.t_full_s if run.t_full_s is not None else run.t_s
        sig = {}
        for measured, simulated, _ in CHANNELS.values():
            if measured not in run.measured:
                continue
            if measured == "current_A":
                # the fit's own output equation of the supply current (the characterised
                # parts); without it the diagnosis does not model the current
                if getattr(run, "current_output", None) is None:
                    continue
                y = run.current_output.supply_current_A(res)
            else:
                y = res[simulated]
            sig[measured] = gain.get(simulated, 1.0) * np.interp(tf, res.time_s, y)
        out.append(sig)
    return out


def _whitened_input(name: str, run, tf: np.ndarray, lo: int, hi: int) -> np.ndarray | None:
    """The input ``name`` over the samples ``lo:hi`` (length ``hi - lo``): differenced
    (the inputs are step-like), whitened by its own AR model (BIC), NaN where that
    leaves no value; ``None`` if it does not vary there."""
    if name == "command":
        u = np.where(tf >= run.experiment.command_start_s, run.experiment.speed_command_rad_s, 0.0)
    else:
        u = run.measured.get("motor_speed_rad_s")
        if u is None:
            return None
        u = np.asarray(u, float)
    du = np.diff(u[lo:hi])
    du = du - du.mean()
    if du.size < MIN_PHASE_SAMPLES or float(du @ du) == 0.0:
        return None
    try:
        model = fit_noise_model([(du, 0)], max(0, min(MAX_AR_ORDER, du.size // 8 - 1)))
    except ValueError:
        return None
    return np.concatenate([np.full(1 + model.order, np.nan), model.whiten(du)])


def _censored(run, column: str) -> np.ndarray:
    """Samples of a voltage channel that carry no noise to model: on a DAQ rail
    (:func:`hafo_id.io.censoring.rail_mask`), at the 0 V floor, which clips the noise,
    or after the piston reached its end stop (``RunData.end_stop_s``)."""
    from hafo_id.io.censoring import after_end_stop, rail_mask

    tf = np.asarray(run.t_full_s if run.t_full_s is not None else run.t_s, float)
    stop = after_end_stop(tf, getattr(run, "end_stop_s", None))
    x = run.measured.get(column)
    if x is None:
        return stop
    x = np.asarray(x, float)
    return (x <= 0.0) | rail_mask(x) | stop


def noise_models(runs) -> dict[tuple[str, str], NoiseModel | str]:
    """``{(dataset, channel): NoiseModel}`` from the quiet parts of every run of each
    dataset (one instrument records them all), or the reason there is none."""
    out: dict = {}
    for ds in dict.fromkeys(r.dataset for r in runs):
        mine = [r for r in runs if r.dataset == ds]
        for channel, (measured, _, rail) in CHANNELS.items():
            segs = []
            for r in mine:
                if measured in r.measured:
                    tf = np.asarray(r.t_full_s if r.t_full_s is not None else r.t_s, float)
                    segs += quiet_segments(tf, r.measured[measured], r.experiment.command_start_s,
                                           valid=~_censored(r, rail))
            if not any(measured in r.measured for r in mine):
                continue
            try:
                out[(ds, channel)] = fit_noise_model(segs)
            except ValueError as exc:
                out[(ds, channel)] = f"{ds}/{channel}: {exc}"
    return out


def _phase_segments(run, tf: np.ndarray, phases: dict, rail: str) -> dict[str, tuple[int, int]]:
    """Per phase, the ``(lo, hi)`` samples tested: the phase's last stretch of
    uncensored samples of the channel whose censoring column is ``rail`` (a rail is
    met at rest)."""
    valid = ~_censored(run, rail)
    out = {}
    for phase in PHASES:
        t_lo, t_hi = phases[phase]
        stretches = _stretches((tf >= t_lo) & (tf < t_hi) & valid)
        out[phase] = stretches[-1] if stretches else (0, 0)
    return out


def fit_adjustment(spec, runs, sims: list, models: dict, n_jobs: int = 2, counter=None,
                   step_u: float = 1e-3) -> tuple[list, dict]:
    """The simulated channels moved by the linearised parameter correction that best
    explains the whitened residuals of every tested segment (module docstring, item 6):
    ``(adjusted sims, doc)``.

    For each free parameter ``j`` of ``spec`` the channels are simulated at ``u + h e_j``
    (``h = step_u`` in the fitted coordinate, backwards at an upper bound); the
    segments of :func:`run_tests` (per run, channel and phase) give, demeaned and
    whitened by the channel's noise model over its innovation sd, the residual rows
    ``e`` and sensitivity rows ``E``; ``delta = argmin |e - E delta|`` (least squares,
    rank-revealing); the adjusted signal is ``sim + sum_j delta_j d sim / d u_j``.  A
    parameter whose stepped simulation fails, or that moves no tested sample, is left
    out (``doc["left_out"]``).  ``doc``: ``delta`` per parameter (fitted coordinates),
    the residual rows' sum of squares before and after, the rank."""
    u = spec.u0()
    free = list(spec.free)
    doc: dict = {"parameters": [fp.key for fp in free], "left_out": {}, "n_simulations": 0}
    if not free:
        return sims, {**doc, "delta": {}, "rank": 0}
    cols: list[list | None] = []
    steps = []
    for j, fp in enumerate(free):
        lo_u, hi_u = fp.bounds_u()
        h = step_u if u[j] + step_u <= hi_u else -step_u
        steps.append(h)
        uj = u.copy()
        uj[j] += h
        stepped = simulate_channels(spec.with_values(spec.values(uj)), runs, n_jobs, counter)
        doc["n_simulations"] += len(runs)
        if any(sj is None for sj, s0 in zip(stepped, sims, strict=True) if s0 is not None):
            doc["left_out"][fp.key] = "the stepped simulation failed"
            cols.append(None)
            continue
        cols.append(stepped)
    e_rows, E_rows = [], []
    for i, (run, sim) in enumerate(zip(runs, sims, strict=True)):
        if sim is None:
            continue
        tf = np.asarray(run.t_full_s if run.t_full_s is not None else run.t_s, float)
        phases = run_phases(run)
        for channel, (measured, _, rail) in CHANNELS.items():
            model = models.get((run.dataset, channel))
            if measured not in run.measured or measured not in sim or not isinstance(model, NoiseModel):
                continue
            r = np.asarray(run.measured[measured], float) - sim[measured]
            scale = model.sigma if model.sigma > 0 else 1.0
            for lo, hi in _phase_segments(run, tf, phases, rail).values():
                seg = r[lo:hi]
                if seg.size - model.order < MIN_PHASE_SAMPLES:
                    continue
                e_rows.append(model.whiten(seg - seg.mean()) / scale)
                block = np.zeros((e_rows[-1].size, len(free)))
                for j, stepped in enumerate(cols):
                    if stepped is None:
                        continue
                    d = (stepped[i][measured][lo:hi] - sim[measured][lo:hi]) / steps[j]
                    block[:, j] = model.whiten(d - d.mean()) / scale
                E_rows.append(block)
    if not e_rows:
        return sims, {**doc, "delta": {}, "rank": 0}
    e, E = np.concatenate(e_rows), np.vstack(E_rows)
    moving = np.flatnonzero(np.any(E != 0.0, axis=0))
    for j in range(len(free)):
        if cols[j] is not None and j not in set(moving.tolist()):
            doc["left_out"][free[j].key] = "moves no tested sample"
    delta = np.zeros(len(free))
    rank = 0
    if moving.size:
        sol, _, rank, _ = np.linalg.lstsq(E[:, moving], e, rcond=None)
        delta[moving] = sol
    after = e - E @ delta
    adjusted = []
    for i, sim in enumerate(sims):
        if sim is None:
            adjusted.append(None)
            continue
        out = dict(sim)
        for measured in sim:
            corr = np.zeros_like(np.asarray(sim[measured], float))
            for j, stepped in enumerate(cols):
                if stepped is not None and delta[j] != 0.0:
                    corr += delta[j] * (stepped[i][measured] - sim[measured]) / steps[j]
            out[measured] = np.asarray(sim[measured], float) + corr
        adjusted.append(out)
    doc.update({"delta": {fp.key: float(dj) for fp, dj in zip(free, delta, strict=True)}, "rank": int(rank),
                "rows": int(e.size), "sum_of_squares": [float(e @ e), float(after @ after)]})
    return adjusted, doc


def run_tests(run, sim: dict[str, np.ndarray], models: dict) -> list[dict]:
    """Every residual test of one run (unadjusted p-values)."""
    tf = np.asarray(run.t_full_s if run.t_full_s is not None else run.t_s, float)
    phases = run_phases(run)
    tests = []
    for channel, (measured, _, rail) in CHANNELS.items():
        model = models.get((run.dataset, channel))
        if measured not in run.measured or measured not in sim or not isinstance(model, NoiseModel):
            continue
        r = np.asarray(run.measured[measured], float) - sim[measured]
        for phase, (lo, hi) in _phase_segments(run, tf, phases, rail).items():
            base = {"run": run.name, "channel": channel, "phase": phase}
            seg = r[lo:hi]
            e = model.whiten(seg - seg.mean()) if seg.size else np.empty(0)
            if e.size < MIN_PHASE_SAMPLES:
                tests.append({**base, "test": "ljung_box", "n": int(e.size),
                              "skipped": f"{e.size} whitened samples in the phase (fewer than "
                                         f"{MIN_PHASE_SAMPLES})"})
                continue
            h = max(2, min(MAX_LB_LAGS, e.size // 10))
            q, p = ljung_box(e, h)
            rho = normalised_acf(e, h)
            band = BAND_Z / math.sqrt(e.size)
            tests.append({**base, "test": "ljung_box", "t_from_s": float(tf[lo]), "n": int(e.size),
                          "lags": h, "statistic": q, "df": h, "p": p, "acf": rho.tolist(), "band": band,
                          "lags_outside_band": (np.flatnonzero(np.abs(rho) > band) + 1).tolist()})
            full_e = np.concatenate([np.full(model.order, np.nan), e])
            for name, in_phases in INPUTS.items():
                if phase not in in_phases:
                    continue
                w = _whitened_input(name, run, tf, lo, hi)
                if w is None:
                    continue
                ok = np.isfinite(w) & np.isfinite(full_e)
                m = min(MAX_CCF_LAG, int(ok.sum()) // 4)
                if ok.sum() < MIN_PHASE_SAMPLES or m < 1 or np.std(w[ok]) == 0:
                    continue
                res = cross_correlation_test(full_e[ok], w[ok], m)
                tests.append({**base, "test": f"ccf:{name}", "n": int(ok.sum()), "lags": m, **res})
    return tests


def residual_tests(spec, runs, n_jobs: int = 2, counter=None, alpha: float = ALPHA,
                   sims: list | None = None, adjust_for_fit: bool = True) -> dict:
    """The residual tests of a model (``ModelSpec`` at its values) on ``runs``,
    Holm-controlled over the whole family at ``alpha``.

    Returns the block for ``diagnosis.json``: ``tests`` (each with statistic, df,
    p, Holm-adjusted p and decision), ``noise_models`` per dataset and channel,
    ``whiteness_p`` (the smallest Holm-adjusted p of the autocorrelation tests: the
    family-wise level at which whiteness is rejected), ``cross_correlation_p`` (the
    same for the input cross-correlations), ``structure_remains`` (a test rejects)
    and ``rejected`` (which).  ``sims``: the output of :func:`simulate_channels`, to
    avoid simulating again.  ``adjust_for_fit``: test what is left after the fit's
    linearised estimation error (module docstring, item 6; :func:`fit_adjustment`,
    ``fit_adjustment`` in the block); ``False`` tests the model exactly at its values
    (the size at true parameters).

    Raises
    ------
    IdentificationError
        No run has its measured channels stored (``RunData.measured`` empty).
    """
    if not any(getattr(r, "measured", None) for r in runs):
        raise IdentificationError(
            "residual tests need the directly measured channels of the runs "
            "(RunData.measured, filled by prepare_runs); none of "
            f"{', '.join(r.name for r in runs)} has them")
    sims = sims if sims is not None else simulate_channels(spec, runs, n_jobs, counter)
    models = noise_models(runs)
    adjustment = None
    if adjust_for_fit:
        sims, adjustment = fit_adjustment(spec, runs, sims, models, n_jobs, counter)
    tests, failed = [], []
    for run, sim in zip(runs, sims, strict=True):
        if sim is None:
            failed.append(run.name)
            continue
        tests += run_tests(run, sim, models)
    done = [t for t in tests if "p" in t]
    adj, rej = holm([t["p"] for t in done], alpha)
    for t, a, r in zip(done, adj, rej, strict=True):
        t["p_holm"] = float(a)
        t["reject"] = bool(r)

    def smallest(autocorrelation: bool):
        ps = [t["p_holm"] for t in done if (t["test"] == "ljung_box") == autocorrelation]
        return float(min(ps)) if ps else None

    rejected = [f"{t['run']}/{t['channel']}/{t['phase']}/{t['test']}" for t in done if t["reject"]]
    outside = sum(len(t["lags_outside_band"]) for t in done if t["test"] == "ljung_box")
    lags = sum(t["lags"] for t in done if t["test"] == "ljung_box")
    return {
        "method": ("residuals of the directly measured channels, prewhitened by an AR(p) noise model "
                   "of the record's quiet parts (BIC), per phase (start, rise, plateau): Ljung-Box, "
                   "and Ljung's cross-correlation with the whitened command step and motor speed; "
                   + ("after the fit's linearised estimation error is taken out; " if adjust_for_fit else "")
                   + f"Holm over the family at {alpha:g}"),
        "fit_adjustment": adjustment,
        "alpha": alpha,
        "whiteness_p": smallest(True),
        "cross_correlation_p": smallest(False),
        "structure_remains": bool(rej.any()),
        "n_tests": len(done),
        "n_rejected": int(rej.sum()),
        "rejected": rejected,
        "fraction_outside_band": outside / lags if lags else None,
        "solver_failed": failed,
        "noise_models": {f"{ds}/{ch}": (m.doc() if isinstance(m, NoiseModel) else {"error": m})
                         for (ds, ch), m in models.items()},
        "tests": tests,
    }


def residual_block(spec, runs, n_jobs: int = 2, counter=None, alpha: float = ALPHA) -> dict:
    """The residual tests' entries of a ``diagnosis.json`` residual block:
    ``whiteness_p``, ``cross_correlation_p``, ``structure_remains``, ``rejected`` and
    the whole of :func:`residual_tests` as ``prewhitened``.  Runs without their
    measured channels (synthetic ``RunData``) give ``None`` entries and the reason,
    never a p-value made up."""
    try:
        block = residual_tests(spec, runs, n_jobs, counter, alpha)
    except IdentificationError as exc:
        return {"whiteness_p": None, "cross_correlation_p": None, "structure_remains": None,
                "rejected": [], "prewhitened": {"error": str(exc)}}
    return {"whiteness_p": block["whiteness_p"], "cross_correlation_p": block["cross_correlation_p"],
            "structure_remains": block["structure_remains"], "rejected": block["rejected"],
            "prewhitened": block}
