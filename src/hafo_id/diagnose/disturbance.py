"""Which balance: unknown-input (disturbance) estimation per balance of the circuit.

When no effect of the registry explains a residual, the question is *which equation*
is wrong.  Each balance ``b`` of the lift-test model (and each measurement equation)
gets an unknown input ``d_b(t)``, estimated from the records with its uncertainty,
and the balances are compared by how much of the residual their disturbance
explains for its one degree of freedom.

Balances (:data:`BALANCES`; :data:`UNITS`):

* ``piston_force`` [N]: an extra force on the piston, eq. 2.9,
  ``m dv/dt = p_R A_R - p_C A_C - F_L - b v - F_s + d``;
* ``rod_flow`` [m3/s]: an extra inflow into the rod chamber, eq. 2.20,
  ``V_R/E_R dp_R/dt = Q - Q_l - A_R v + d``;
* ``cap_flow`` [m3/s]: an extra inflow into the cap chamber (its continuity,
  ``V_C/E_C dp_C/dt = A_C v + Q_l - Q - Q_cv + Q_mk + d``);
* ``motor_torque`` [N m]: an extra torque on the shaft that accelerates it, eq. 2.12,
  ``J dw/dt = K_t i - T_f - T_p + d``.  When the recorded speed is the model's input
  the shaft's balance is not integrated: the torque then only changes the current the
  drive must deliver, ``i = (J dw/dt + T_f + T_p - d)/K_t``, and reaches the records
  through the supply-current output alone (skipped when the current is not modelled);
* ``pressure_measurement`` [Pa] (the rod-side transducer), ``position_measurement``
  [m], ``speed_measurement`` [rad/s], ``current_measurement`` [A]: an additive error of
  the reading.  With the recorded speed as the input a speed-reading error is an
  input error: the pump turns at ``w_rec - d``.

Method (per balance; :func:`estimate_disturbances`):

1. The fitted model is simulated for every run and linearised along its trajectory,
   ``dδx/dt = A(t) δx + e_b(t) d(t)``, with ``A`` the circuit's analytic Jacobian
   (:func:`hafo_id.circuit.rhs.make_circuit`) at the middle of each sample interval and
   ``e_b`` the balance's input column (``1/m``, ``E_R/V_R``, ``E_C/V_C``, ``1/J``, or
   ``-∂f/∂w`` for a speed-input error).  The measured channels (position, rod and cap
   pressure, supply current, motor speed where it is an output; never the
   Savitzky-Golay velocity) are ``y = y_sim + H(t) δx + h_d d + n``, ``H`` by the
   calibration gains and, for the current, finite differences of the fit's output
   equation (:class:`hafo_id.identify.transient.CurrentOutput`).
2. ``d`` is held over each sample interval (zero-order hold) and walks at random from
   sample to sample, ``d_k = d_(k-1) + w_k``, ``Var w_k = q Δt_k``; it starts from
   ``d_0 ~ N(0, q T)`` (``T``: the record's length), so that ``q = 0`` is exactly "no
   disturbance" and a constant offset costs no more than a drift.  The state and input
   are discretised exactly for that hold: ``[Φ Γ] `` from one matrix exponential
   of ``[[A, E], [0, 0]] Δt`` (``scipy.linalg.expm``; the model is stiff, no explicit
   step), the states scaled to O(1).
3. Measurement noise from the record's quiet parts
   (:func:`hafo_id.diagnose.residual_tests.quiet_segments`,
   :func:`~hafo_id.diagnose.residual_tests.fit_noise_model`): an AR(p) model per
   dataset and channel (BIC, ``p <= MAX_AR_ORDER``), carried as extra states of the
   filter (companion form, the channel's reading = model + its AR noise state): the
   pressure transducer's coloured noise is not mistaken for a disturbance, nor is it
   inflated into a white variance that would hide one.  Readings on a transducer's
   rail (voltage at or below zero) are missing, not zero.
4. A time-varying Kalman filter gives the innovation log-likelihood ``ℓ(q)``, summed
   over the runs (one ``q`` per balance); ``log10 q`` is searched on a grid and refined
   by a bounded 1-D search.  The test against ``q = 0``: ``LR = 2 (ℓ(q̂) - ℓ(0))``,
   whose null distribution is the boundary mixture ``½χ²₀ + ½χ²₁`` (Self & Liang 1987),
   ``p = ½ P(χ²₁ > LR)``; ``ΔBIC = LR - ln N`` (one hyperparameter, ``N`` readings).
5. A Rauch-Tung-Striebel smoother at ``q̂`` gives ``d̂(t)`` and its standard deviation,
   and the smoothed states for the term library (``RunDisturbance.signals``).
6. Nuisances in every model, with or without a disturbance: each channel's zero offset
   in each run (a constant, prior sd ``OFFSET_PRIOR_SD`` noise deviations: a
   calibration zero is not a missing term).  Readings on a DAQ rail are missing
   (:func:`_off_rail`).
7. :func:`locate_sequentially`: the best balance, then the best of the rest with the
   located disturbances carried at their fitted ``q``, Holm per step.

``docs/locating.md`` has the choices, what was measured and the limits.

Limits: the linearisation holds while the disturbance's effect on the trajectory is
small against the trajectory's own scale (a large missing term should be put in the
model, and the search repeated); a disturbance whose effect the end stops absorb
(a force while the piston rests on its stop) is not observable there, and its
``sd`` says so.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from hafo_id.circuit import layout as L

BALANCES = ("piston_force", "rod_flow", "cap_flow", "motor_torque", "pressure_measurement",
            "position_measurement", "speed_measurement", "current_measurement")
UNITS = {"piston_force": "N", "rod_flow": "m3/s", "cap_flow": "m3/s", "motor_torque": "N m",
         "pressure_measurement": "Pa", "position_measurement": "m", "speed_measurement": "rad/s",
         "current_measurement": "A"}
#: the equation each balance's disturbance enters (for the report)
EQUATIONS = {"piston_force": "eq. 2.9 (piston force balance)",
             "rod_flow": "eq. 2.20 (rod-chamber continuity)",
             "cap_flow": "cap-chamber continuity (eq. 2.20's counterpart)",
             "motor_torque": "eq. 2.12 (shaft torque balance)",
             "pressure_measurement": "rod-pressure transducer reading",
             "position_measurement": "potentiometer reading",
             "speed_measurement": "speed-monitor reading",
             "current_measurement": "supply-current reading"}
#: typical size of each disturbance: its unit in the filter (numerical scaling only)
D_SCALE = {"piston_force": 10.0, "rod_flow": 1e-7, "cap_flow": 1e-7, "motor_torque": 1e-3,
           "pressure_measurement": 1e4, "position_measurement": 1e-4, "speed_measurement": 1.0,
           "current_measurement": 1e-2}
#: the scale of each state in the filter (current A, speed rad/s, integrator V,
#: pressures Pa, position m, velocity m/s)
X_SCALE = np.array([1.0, 100.0, 10.0, 1e6, 1e6, 1e-2, 1e-2])
#: the simulated trajectory's sample rate at least (it is interpolated to the measured instants)
FINE_RATE_HZ = 2000.0
#: filter only the fitted window (from just before the command); False: the whole record,
#: whose rest before the command pins the channels' zero offsets
WINDOW_ONLY = False
#: readings within this many noise deviations of the rail's reading are censored too
RAIL_MARGIN_SD = 4.0
#: highest AR order of a channel's noise in the filter
MAX_AR_ORDER = 2
#: search range of log10 q (q in the balance's D_SCALE units squared per second)
LOG10_Q_RANGE = (-8.0, 6.0)
#: prior standard deviation of a channel's zero offset in a run, in noise standard deviations
OFFSET_PRIOR_SD = 100.0
#: default family-wise level of :func:`best_balance` (Holm over the balances tried)
ALPHA = 0.01

#: measured channels: name -> (column of RunData.measured, censoring column)
_CHANNELS = {"position": ("position_m", "position_V"),
             "pressure_rod": ("pressure_rod_Pa", "pressure_V"),
             "pressure_cap": ("pressure_cap_Pa", "pressure_cap_V"),
             "current": ("current_A", "current_A"),
             "motor_speed": ("motor_speed_rad_s", None)}
#: finite-difference steps of the current output's state derivatives (per state)
_FD_STEP = 1e-4 * X_SCALE


class DisturbanceError(RuntimeError):
    """A numerical failure of the disturbance estimation (with its context)."""


@dataclass
class RunDisturbance:
    """The smoothed disturbance of one balance in one run.

    Attributes
    ----------
    run : str
        Run id (``RunData.name``).
    t_s : ndarray
        Sample times [s]: every measured instant of the record (``WINDOW_ONLY``: of the
        fitted window only).
    value : ndarray
        Smoothed disturbance [``UNITS[balance]``].
    sd : ndarray
        Its standard deviation (same unit).
    signals : dict
        On the same grid, SI with units in the names: the smoothed states
        (``x_m``, ``v_m_s``, ``p_rod_Pa``, ``p_cap_Pa``, ``dp_Pa`` = p_cap - p_rod,
        ``omega_rad_s``: the model's speed, or the recorded one when it is the input),
        ``temperature_degC`` (the run's mean, when recorded), ``dp_rod_dt_Pa_s`` (the
        model's rod-pressure rate at the smoothed state) and the measured channels
        (``measured_x_m``, ``measured_p_rod_Pa``, ``measured_p_cap_Pa``,
        ``measured_current_A``, ``measured_omega_rad_s``, NaN where censored).
    """

    run: str
    t_s: np.ndarray
    value: np.ndarray
    sd: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class BalanceDisturbance:
    """One balance's disturbance over all runs and its test against none.

    Attributes
    ----------
    balance, unit : str
        The balance (:data:`BALANCES`) and its SI unit.
    runs : list of RunDisturbance
        Per run.
    q : float
        Fitted random-walk intensity [unit^2/s].
    loglik_gain : float
        Maximised innovation log-likelihood minus that at ``q = 0``.
    delta_bic : float
        ``2 loglik_gain - ln N`` (positive: the disturbance earns its hyperparameter).
    explained_fraction : float
        ``1 - SS(after)/SS(before)`` of the measured channels' residuals, each scaled
        by its noise and whitened by its AR model.
    p_value : float or None
        Likelihood-ratio test against ``q = 0`` (``½χ²₀ + ½χ²₁``).
    n_readings : int
        Scalar readings the likelihood is over.
    loglik : float
        The maximised log-likelihood.
    channels : list of str
        The measured channels used.
    note : str
        How the balance reaches the records.
    given : list of str
        Balances whose disturbances were carried (:func:`locate_sequentially`).
    """

    balance: str
    unit: str
    runs: list[RunDisturbance]
    q: float
    loglik_gain: float
    delta_bic: float
    explained_fraction: float
    p_value: float | None
    n_readings: int = 0
    loglik: float = 0.0
    channels: list[str] = field(default_factory=list)
    note: str = ""
    given: list[str] = field(default_factory=list)


@dataclass
class SkippedBalance:
    """A balance that was not estimated, and why."""

    balance: str
    reason: str


# ------------------------------------------------------------------ the filter (compiled)
@njit(cache=True, nogil=True)
def _kalman(F, Q1, Q0, q, P0, H, Y, V, R, smooth):
    """Time-varying Kalman filter (scalar sequential updates) and, with ``smooth``, the
    Rauch-Tung-Striebel smoother.

    ``z_k = F_k z_(k-1) + w_k``, ``Cov w_k = Q0_k + q Q1_k``; ``z_0 ~ N(0, P0)`` (P0 already
    holds q); reading ``j`` at ``k`` (where ``V[k, j]``): ``Y[k, j] = H[k, j] z_k + v``,
    ``Var v = R[j]``.  Returns (loglik, smoothed means, smoothed covariances' diagonal
    blocks as full matrices or an empty array).
    """
    n = F.shape[0]
    nz = F.shape[1]
    m = H.shape[1]
    z = np.zeros(nz)
    P = P0.copy()
    ll = 0.0
    if smooth:
        zp = np.zeros((n, nz))
        Pp = np.zeros((n, nz, nz))
        zf = np.zeros((n, nz))
        Pf = np.zeros((n, nz, nz))
    else:
        zp = np.zeros((1, nz))
        Pp = np.zeros((1, nz, nz))
        zf = np.zeros((1, nz))
        Pf = np.zeros((1, nz, nz))
    for k in range(n):
        if k > 0:
            z = F[k] @ z
            P = F[k] @ P @ F[k].T + Q0[k] + q * Q1[k]
            P = 0.5 * (P + P.T)
        if smooth:
            zp[k] = z
            Pp[k] = P
        for j in range(m):
            if not V[k, j]:
                continue
            h = H[k, j]
            ph = P @ h
            s = h @ ph + R[j]
            if not s > 0.0:
                return np.nan, zf, Pf
            innov = Y[k, j] - h @ z
            K = ph / s
            z = z + K * innov
            P = P - np.outer(K, ph)
            ll += -0.5 * (math.log(2.0 * math.pi * s) + innov * innov / s)
        P = 0.5 * (P + P.T)
        if smooth:
            zf[k] = z
            Pf[k] = P
    if not smooth:
        return ll, zf, Pf
    zs = zf.copy()
    Ps = Pf.copy()
    eye = np.eye(nz)
    for k in range(n - 2, -1, -1):
        Fk = F[k + 1]
        Pn = Pp[k + 1]
        reg = 1e-12 * (np.trace(Pn) / nz + 1e-300)
        # C = Pf F^T Pn^-1, by a solve with Pn (symmetric, regularised)
        C = np.linalg.solve(Pn + reg * eye, Fk @ Pf[k]).T
        zs[k] = zf[k] + C @ (zs[k + 1] - zp[k + 1])
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pn) @ C.T
        Ps[k] = 0.5 * (Ps[k] + Ps[k].T)
    return ll, zs, Ps


#: Padé (6, 6) coefficients of exp (Higham 2005, Table 2.1): c_j = (12-j)! 6! / (12! j! (6-j)!)
_PADE6 = np.array([1.0, 0.5, 5.0 / 44.0, 1.0 / 66.0, 1.0 / 792.0, 1.0 / 15840.0, 1.0 / 665280.0])


@njit(cache=True, nogil=True)
def _expm_batch(M):
    """``exp(M[k])`` for each k: scaling and squaring with a (6, 6) Padé approximant,
    the scaled matrix's 1-norm at most 1/2 (relative error below 1e-15; Moler & Van
    Loan 2003, method 3).  Stiff blocks (large ``|A dt|``) only add squarings."""
    n = M.shape[0]
    d = M.shape[1]
    out = np.empty_like(M)
    eye = np.eye(d)
    for k in range(n):
        A = M[k].copy()
        norm = 0.0
        for c in range(d):
            col = 0.0
            for r in range(d):
                col += abs(A[r, c])
            norm = max(norm, col)
        s = 0
        if norm > 0.5:
            s = int(math.ceil(math.log2(norm / 0.5)))
        A = A / (2.0**s)
        Num = _PADE6[0] * eye
        Den = _PADE6[0] * eye
        P = eye.copy()
        sign = 1.0
        for j in range(1, 7):
            P = P @ A
            sign = -sign
            Num = Num + _PADE6[j] * P
            Den = Den + sign * _PADE6[j] * P
        E = np.ascontiguousarray(np.linalg.solve(Den, Num))
        for _ in range(s):
            E = E @ E
        out[k] = E
    return out


# ------------------------------------------------------------------ per-run linearisation
@dataclass
class _Channel:
    name: str
    column: str
    sigma: float  # marginal sd of its noise [SI]
    phi: np.ndarray  # AR coefficients
    innov_var: float  # innovation variance in units of sigma^2
    stationary: np.ndarray  # stationary covariance of its AR states (units of sigma^2)


@dataclass
class _RunLin:
    """One run linearised along the fitted model's trajectory."""

    name: str
    t: np.ndarray  # (N,)
    active: np.ndarray  # indices of the states the filter carries
    phi: np.ndarray  # (N, na, na) state transition (scaled)
    gam: dict  # balance -> (N, na) input response over a sample (scaled)
    hx: np.ndarray  # (N, m, na) output matrix of the states (scaled, per channel sigma)
    hd: dict  # balance -> (N, m) direct effect of the (scaled) disturbance on the readings
    y: np.ndarray  # (N, m) residual / sigma
    valid: np.ndarray  # (N, m)
    channels: list  # of _Channel
    states: np.ndarray  # (N, 7) simulated states at t
    jac: np.ndarray  # (N, 7, 7) Jacobian at the samples (unscaled)
    dy: np.ndarray  # (N, 7) model rate at the simulated state
    measured: dict  # column -> (N,) measured (NaN where censored)
    temperature_degC: float | None
    speed_input: bool
    window_s: float


def _noise_channel(name, column, rail, mine_runs) -> _Channel | str:
    """The noise model of one channel from the runs of its dataset (one instrument
    records them all): an AR(p) model (BIC, ``p <= MAX_AR_ORDER``) of the rest before
    the command (:func:`hafo_id.diagnose.residual_tests.quiet_segments` without the
    tail: on a plant record the last 0.6 s hold the end of the stroke and the line's
    oscillations, not noise); where the rest is on a rail (the potentiometer at its
    zero) or too short, white noise of the level of the readings' second differences
    (robust, ``identify.transient._white_noise``)."""
    from hafo_id.diagnose import residual_tests as rt
    from hafo_id.identify.transient import _white_noise

    segs, white = [], []
    for r in mine_runs:
        if column not in r.measured:
            continue
        tf = np.asarray(r.t_full_s if r.t_full_s is not None else r.t_s, float)
        y = np.asarray(r.measured[column], float)
        valid = _uncensored(r, name, column)
        segs += rt.quiet_segments(tf, y, r.experiment.command_start_s, tail_s=0.0, valid=valid)
        for i, j in rt._stretches(valid & np.isfinite(y)):
            if j - i > 8:
                white.append(_white_noise(y[i:j]))
    try:
        model = rt.fit_noise_model(segs, MAX_AR_ORDER)
    except ValueError as exc:
        level = float(np.median(white)) if white else 0.0
        if not level > 0:
            return f"{name}: no noise model ({exc}; the readings' second differences give none either)"
        return _Channel(name, column, level, np.zeros(0), 1.0, np.zeros((0, 0)))
    p = model.order
    if p == 0:
        return _Channel(name, column, model.sigma, np.zeros(0), 1.0, np.zeros((0, 0)))
    from scipy.linalg import solve_discrete_lyapunov

    T = _companion(model.phi)
    G = np.zeros((p, p))
    G[0, 0] = model.sigma**2
    P = solve_discrete_lyapunov(T, G)
    g0 = float(P[0, 0])
    if not (g0 > 0 and np.all(np.isfinite(P))):
        return f"{name}: AR noise model {model.phi} is not stationary"
    sigma = math.sqrt(g0)
    return _Channel(name, column, sigma, model.phi.copy(), model.sigma**2 / g0, P / g0)


def _uncensored(run, name: str, column: str) -> np.ndarray:
    """Readings of a channel (at every instant of the record) not on a DAQ rail: the
    full-scale rail (:func:`hafo_id.io.censoring.rail_mask`) and, for a transducer whose
    record reads 0 V, the floor (a potentiometer at rest with a zero offset reads its
    noise clipped at 0 V); nor after the piston reached its end stop
    (``RunData.end_stop_s``), where the linearised circuit does not hold."""
    from hafo_id.io.censoring import after_end_stop, rail_mask

    rail = _CHANNELS[name][1]
    y = np.asarray(run.measured[column], float)
    ok = np.isfinite(y)
    tf = np.asarray(run.t_full_s if run.t_full_s is not None else run.t_s, float)
    if tf.size == y.size:
        ok &= ~after_end_stop(tf, getattr(run, "end_stop_s", None))
    if rail is not None and rail in run.measured:
        volts = np.asarray(run.measured[rail], float)
        ok &= ~rail_mask(volts) & (volts > 0.0)
    return ok


def _companion(phi: np.ndarray) -> np.ndarray:
    p = phi.size
    T = np.zeros((p, p))
    T[0, :] = phi
    if p > 1:
        T[1:, :-1] = np.eye(p - 1)
    return T


def _current_of(run, res):
    return np.asarray(run.current_output.supply_current_A(res), float)


class _ShiftedDrive:
    """A simulation result whose drive current is shifted by ``di`` (and the terminal
    voltage by ``R di``): the current output's response to an extra shaft torque when
    the speed is the input (``i = (J dw/dt + T_f + T_p - d)/K_t``)."""

    def __init__(self, res, di: float, resistance_ohm: float):
        self.res, self.di, self.r = res, di, resistance_ohm
        self.params = res.params

    def __getitem__(self, name):
        v = self.res[name]
        if name == "drive_current_A":
            return v + self.di
        if name == "motor_voltage_V":
            return v + self.r * self.di
        return v


def _linearise(run, res, params, gains, channels, balances, counter_rhs=None) -> _RunLin:
    """Linearise the fitted model of one run along its simulated trajectory ``res``."""
    from hafo_id.circuit.result import SimulationResult
    from hafo_id.circuit.rhs import circuit_for

    where = f"{run.dataset}/{run.name}"
    tf = np.asarray(run.t_full_s if run.t_full_s is not None else run.t_s, float)
    keep = tf >= (float(run.t_s[0]) - 1e-12 if WINDOW_ONLY else -np.inf)
    t = tf[keep]
    if t.size < 10:
        raise DisturbanceError(f"{where}: fewer than 10 samples in the fitted window")
    speed_in = run.experiment.speed_input is not None
    active = np.arange(3, 7) if speed_in else np.arange(7)
    na = active.size
    c = circuit_for(res.layout)
    pvec = res.pvec
    breaks = np.asarray(run.experiment.breakpoints_s(), float)

    def interp_states(tt):
        return np.stack([np.interp(tt, res.time_s, res.states[:, j]) for j in range(L.N_STATES)], axis=1)

    def region(tt):
        out = tt.copy()
        for b in breaks:
            out[np.abs(tt - b) <= 1e-12 * max(1.0, b)] = b + 1e-9
        return out

    X = interp_states(t)
    t_mid = 0.5 * (t[1:] + t[:-1])
    Xm = interp_states(t_mid)
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise DisturbanceError(f"{where}: the measured instants are not increasing")
    # Jacobians and derived signals at the interval midpoints and at the samples
    jac_m = np.empty((t_mid.size, 7, 7))
    aux_m = np.empty((t_mid.size, L.N_AUX))
    dy = np.empty(7)
    reg_m = region(t_mid)
    for k in range(t_mid.size):
        c.evaluate(t_mid[k], reg_m[k], Xm[k], pvec, dy, jac_m[k], aux_m[k])
    jac_s = np.empty((t.size, 7, 7))
    dy_s = np.empty((t.size, 7))
    reg_s = region(t)
    for k in range(t.size):
        c.evaluate(t[k], reg_s[k], X[k], pvec, dy_s[k], jac_s[k], None)
    if not (np.all(np.isfinite(jac_m)) and np.all(np.isfinite(aux_m)) and np.all(np.isfinite(jac_s))):
        raise DisturbanceError(f"{where}: the model's Jacobian is not finite along the fitted trajectory")
    S = X_SCALE[active]
    A = jac_m[:, active][:, :, active] * (1.0 / S)[None, :, None] * S[None, None, :]
    # the balances' input columns (unscaled, per unit disturbance), at the midpoints
    m_kg = pvec[L.P_MOVING_MASS_KG]
    jm = pvec[L.P_MOTOR_INERTIA_KG_M2]
    dyn = {}
    for b in balances:
        e = np.zeros((t_mid.size, 7))
        if b == "piston_force":
            e[:, 6] = 1.0 / m_kg
        elif b == "rod_flow":
            e[:, 3] = aux_m[:, L.A_BULK_MODULUS_ROD_PA] / aux_m[:, L.A_VOLUME_ROD_M3]
        elif b == "cap_flow":
            e[:, 4] = aux_m[:, L.A_BULK_MODULUS_CAP_PA] / aux_m[:, L.A_VOLUME_CAP_M3]
        elif b == "motor_torque" and not speed_in:
            e[:, 1] = 1.0 / jm
        elif b == "speed_measurement" and speed_in:
            # the pump turns at w_rec - d: the rates change by -df/dw d
            e[:, :] = -jac_m[:, :, 1]
            e[:, :3] = 0.0
        else:
            continue
        dyn[b] = e[:, active] * (D_SCALE[b] / S)[None, :]
    names = list(dyn)
    nb = len(names)
    M = np.zeros((t_mid.size, na + nb, na + nb))
    M[:, :na, :na] = A
    for j, b in enumerate(names):
        M[:, :na, na + j] = dyn[b]
    M *= dt[:, None, None]
    try:
        EM = _expm_batch(np.ascontiguousarray(M))
    except (ValueError, np.linalg.LinAlgError, OverflowError, ZeroDivisionError) as exc:
        raise DisturbanceError(f"{where}: matrix exponential of the linearised model failed: {exc}") from exc
    if not np.all(np.isfinite(EM)):
        bad = int(np.argmax(~np.all(np.isfinite(EM), axis=(1, 2))))
        raise DisturbanceError(f"{where}: the linearised model's transition over [{t[bad]:.4f}, "
                               f"{t[bad + 1]:.4f}] s is not finite (stiff Jacobian, |A dt| = "
                               f"{np.abs(M[bad]).max():.3g})")
    phi = np.concatenate([np.eye(na)[None], EM[:, :na, :na]])
    gam = {b: np.concatenate([np.zeros((1, na)), EM[:, :na, na + j]]) for j, b in enumerate(names)}
    # outputs at the samples
    grid = SimulationResult(t, np.ascontiguousarray(X), pvec, run.experiment, res.params, res.effects,
                            layout=res.layout)
    m = len(channels)
    hx = np.zeros((t.size, m, 7))
    hd = {b: np.zeros((t.size, m)) for b in BALANCES}
    y = np.zeros((t.size, m))
    valid = np.zeros((t.size, m), bool)
    measured = {}
    gx = 1.0 + gains.get("position_gain_error", 0.0)
    gp = 1.0 + gains.get("pressure_gain_error", 0.0)
    for j, ch in enumerate(channels):
        meas = np.asarray(run.measured[ch.column], float)[keep]
        ok = np.isfinite(meas) & _off_rail(run, ch, keep)
        if ch.name == "position":
            sim = gx * X[:, 5]
            hx[:, j, 5] = gx
            hd["position_measurement"][:, j] = 1.0
        elif ch.name == "pressure_rod":
            sim = gp * X[:, 3]
            hx[:, j, 3] = gp
            hd["pressure_measurement"][:, j] = 1.0
        elif ch.name == "pressure_cap":
            sim = X[:, 4].copy()
            hx[:, j, 4] = 1.0
        elif ch.name == "motor_speed":
            sim = X[:, 1].copy()
            hx[:, j, 1] = 1.0
            hd["speed_measurement"][:, j] = 1.0
        elif ch.name == "current":
            sim = _current_of(run, grid)
            for s in active:
                Xp = X.copy()
                Xp[:, s] += _FD_STEP[s]
                gp_res = SimulationResult(t, Xp, pvec, run.experiment, res.params, res.effects,
                                          layout=res.layout)
                hx[:, j, s] = (_current_of(run, gp_res) - sim) / _FD_STEP[s]
            hd["current_measurement"][:, j] = 1.0
            if speed_in:
                kt = pvec[L.P_MOTOR_TORQUE_CONSTANT_NM_A]
                di = 1e-4
                shifted = _current_of(run, _ShiftedDrive(grid, di, pvec[L.P_MOTOR_RESISTANCE_OHM]))
                # an accelerating torque d lowers the current the shaft needs by d / K_t
                hd["motor_torque"][:, j] = -(shifted - sim) / di / kt
                hd["speed_measurement"][:, j] = -hx[:, j, 1]
                hx[:, j, 1] = 0.0
        else:  # pragma: no cover - _CHANNELS is closed
            raise DisturbanceError(f"{where}: unknown channel {ch.name}")
        if not np.all(np.isfinite(sim)):
            raise DisturbanceError(f"{where}: the model's {ch.name} output is not finite")
        y[:, j] = np.where(ok, (meas - sim) / ch.sigma, 0.0)
        valid[:, j] = ok
        measured[ch.column] = np.where(ok, meas, np.nan)
        hx[:, j, :] /= ch.sigma
        for b in BALANCES:
            hd[b][:, j] *= D_SCALE[b] / ch.sigma
    if not np.all(np.isfinite(hx)):
        raise DisturbanceError(f"{where}: the output Jacobian is not finite")
    hx_s = hx[:, :, active] * S[None, None, :]
    return _RunLin(run.name, t, active, phi, gam, hx_s, hd, y, valid, channels, X, jac_s, dy_s, measured,
                   getattr(run, "temperature_degC", None), speed_in, float(t[-1] - t[0]))


def _off_rail(run, ch: _Channel, keep: np.ndarray) -> np.ndarray:
    """The readings of a channel the filter uses (at the instants ``keep``): not on a
    rail (:func:`_uncensored`), and, where the record touches the 0 V floor, none
    within ``RAIL_MARGIN_SD`` noise deviations of the floor's reading nor any before
    the last floor reading (the piston resting at its stop reads noise clipped at
    0 V: a reading above the floor there is a noise excursion picked for its size, a
    truncated, biased sample)."""
    rail = _CHANNELS[ch.name][1]
    meas = np.asarray(run.measured[ch.column], float)
    ok = _uncensored(run, ch.name, ch.column)
    if rail is not None and rail in run.measured:
        on = np.asarray(run.measured[rail], float) <= 0.0
        if on.any():
            level = float(np.median(meas[on]))
            ok &= np.abs(meas - level) > RAIL_MARGIN_SD * ch.sigma
            ok[:int(np.flatnonzero(on)[-1]) + 1] = False
    return ok[keep]


@dataclass
class _System:
    """The filter's matrices of one run and one balance."""

    F: np.ndarray
    Q1: np.ndarray
    Q0: np.ndarray
    P0_fixed: np.ndarray
    P0_q: np.ndarray
    H: np.ndarray
    Y: np.ndarray
    V: np.ndarray
    R: np.ndarray
    na: int
    ar_index: list  # per channel: index of its AR state or -1
    n_model: int = 0  # states before the noise states (δx, disturbances, offsets)


def _input_noise(lin: _RunLin, balance: str, at: int, nz: int) -> np.ndarray:
    """Covariance per unit q of a random-walk disturbance of ``balance`` at state
    ``at``: ``d_k = d_(k-1) + w_k``, and the held ``d_k`` drives the states over the
    interval, so the increment ``w_k`` enters them through ``Γ_k`` as well."""
    n, na = lin.phi.shape[0], lin.phi.shape[1]
    Q = np.zeros((n, nz, nz))
    g = lin.gam.get(balance)
    if g is not None:
        Q[:, :na, :na] = g[:, :, None] * g[:, None, :]
        Q[:, :na, at] = g
        Q[:, at, :na] = g
    Q[:, at, at] = 1.0
    dt = np.concatenate([[0.0], np.diff(lin.t)])
    return Q * dt[:, None, None]


def _system(lin: _RunLin, balance: str, given: tuple = ()) -> _System:
    """Augmented state ``[δx (scaled), d (scaled), given disturbances, zero offsets,
    AR noise states]``; ``given``: ``(balance, q_scaled)`` of disturbances already
    located, carried with their fitted intensity."""
    n, na = lin.phi.shape[0], lin.phi.shape[1]
    orders = [ch.phi.size for ch in lin.channels]
    m = len(lin.channels)
    nd = 1 + len(given)
    nz = na + nd + m + sum(orders)
    F = np.zeros((n, nz, nz))
    Q0 = np.zeros((n, nz, nz))
    P0_fixed = np.zeros((nz, nz))
    P0_q = np.zeros((nz, nz))
    H = np.zeros((n, m, nz))
    F[:, :na, :na] = lin.phi
    H[:, :, :na] = lin.hx
    for i, (b, q_b) in enumerate(((balance, None), *given)):
        at = na + i
        F[:, at, at] = 1.0
        if lin.gam.get(b) is not None:
            F[:, :na, at] = lin.gam[b]
        H[:, :, at] = lin.hd[b]
        if q_b is None:
            Q1 = _input_noise(lin, b, at, nz)
            P0_q[at, at] = lin.window_s
        else:
            Q0 += q_b * _input_noise(lin, b, at, nz)
            P0_fixed[at, at] = q_b * lin.window_s
    # each channel's zero offset in the run: a constant with a wide prior, in both the
    # model with the disturbance and the model without (a calibration zero is not a
    # missing term; the residual tests demean for the same reason)
    for j in range(m):
        F[:, na + nd + j, na + nd + j] = 1.0
        H[:, j, na + nd + j] = 1.0
        P0_fixed[na + nd + j, na + nd + j] = OFFSET_PRIOR_SD**2
    R = np.zeros(m)
    ar_index = []
    off = na + nd + m
    for j, ch in enumerate(lin.channels):
        p = ch.phi.size
        if p == 0:
            R[j] = 1.0
            ar_index.append(-1)
            continue
        T = _companion(ch.phi)
        F[:, off:off + p, off:off + p] = T
        Q0[:, off, off] += ch.innov_var
        P0_fixed[off:off + p, off:off + p] = ch.stationary
        H[:, j, off] = 1.0
        R[j] = 1e-8  # numerical floor (the AR state carries the noise)
        ar_index.append(off)
        off += p
    return _System(F, Q1, Q0, P0_fixed, P0_q, H, lin.y, lin.valid, R, na, ar_index, na + nd + m)


def _loglik(systems: list[_System], q: float) -> float:
    total = 0.0
    for s in systems:
        ll, _, _ = _kalman(s.F, s.Q1, s.Q0, q, s.P0_fixed + q * s.P0_q, s.H, s.Y, s.V, s.R, False)
        if not math.isfinite(ll):
            raise DisturbanceError(f"Kalman filter failed (non-positive innovation variance) at q = {q:.3g}")
        total += ll
    return total


def _fit_q(systems: list[_System]) -> tuple[float, float, float]:
    """``(q̂, ℓ(q̂), ℓ(0))`` in scaled units: a grid in log10 q, then a bounded search."""
    from scipy.optimize import minimize_scalar

    ll0 = _loglik(systems, 0.0)
    lo, hi = LOG10_Q_RANGE
    grid = np.arange(lo, hi + 1e-9, 2.0)
    vals = [_loglik(systems, 10.0**g) for g in grid]
    k = int(np.argmax(vals))
    a, b = max(lo, grid[k] - 2.0), min(hi, grid[k] + 2.0)
    res = minimize_scalar(lambda g: -_loglik(systems, 10.0**g), bounds=(a, b), method="bounded",
                          options={"xatol": 0.05})
    best_g, best_ll = (float(res.x), -float(res.fun)) if -float(res.fun) > vals[k] else (grid[k], vals[k])
    if best_ll <= ll0:
        return 0.0, ll0, ll0
    return 10.0**best_g, best_ll, ll0


# ------------------------------------------------------------------ public entry points
def reachable_balances(runs, balances=BALANCES) -> tuple[list[str], list[SkippedBalance]]:
    """The balances whose disturbance reaches a recorded channel of ``runs``, and the
    skipped ones with the reason.

    Parameters
    ----------
    runs : list of RunData
        The fitted runs.
    balances : sequence of str
        The balances asked for.

    Returns
    -------
    (list of str, list of SkippedBalance)
    """
    unknown = [b for b in balances if b not in BALANCES]
    if unknown:
        raise ValueError(f"unknown balance(s) {unknown}; the balances are {BALANCES}")
    speed_in = any(r.experiment.speed_input is not None for r in runs)
    has = {name: all(col in r.measured for r in runs) for name, (col, _) in _CHANNELS.items()}
    current = has["current"] and all(getattr(r, "current_output", None) is not None for r in runs)
    ok, skipped = [], []
    for b in balances:
        reason = None
        if b == "motor_torque" and speed_in and not current:
            reason = ("the recorded speed is the model's input, so the shaft's torque balance is not "
                      "integrated; an extra torque only changes the supply current, which is not "
                      "recorded or not modelled (no characterised motor and pump)")
        elif b == "pressure_measurement" and not has["pressure_rod"]:
            reason = "no rod-pressure channel"
        elif b == "position_measurement" and not has["position"]:
            reason = "no position channel"
        elif b == "speed_measurement" and not speed_in and not has["motor_speed"]:
            reason = "the motor speed is not recorded"
        elif b == "current_measurement" and not current:
            reason = ("the supply current is not recorded or not modelled (no characterised motor "
                      "and pump: the fit has no output equation of it)")
        if reason is None:
            ok.append(b)
        else:
            skipped.append(SkippedBalance(b, reason))
    return ok, skipped


def _note(balance: str, speed_in: bool) -> str:
    if balance == "motor_torque" and speed_in:
        return ("the recorded speed is the input: the extra torque reaches the records through the "
                "supply-current output only (the current the shaft's balance needs)")
    if balance == "speed_measurement" and speed_in:
        return "the recorded speed is the input: a reading error is an input error (the pump turns at w - d)"
    return f"{EQUATIONS[balance]}"


def _measured_channels(runs) -> list[tuple[str, str, str | None]]:
    speed_in = any(r.experiment.speed_input is not None for r in runs)
    out = []
    for name, (col, rail) in _CHANNELS.items():
        if not all(col in r.measured for r in runs):
            continue
        if name == "current" and not all(getattr(r, "current_output", None) is not None for r in runs):
            continue
        if name == "motor_speed" and speed_in:
            continue  # the input, not an output
        out.append((name, col, rail))
    return out


def estimate_disturbances(result, runs, *, n_jobs: int = 2, counter=None,
                          balances=BALANCES, given=()) -> list[BalanceDisturbance]:
    """Estimate a disturbance in each balance from the records, best first.

    Parameters
    ----------
    result : FitResult
        The diagnosis's final fit (``doc["_final_fit"][0]``); its ``spec`` at ``u``.
    runs : list of RunData
        The runs it was fitted on (``doc["_final_fit"][1]``), with their measured
        channels (``RunData.measured``).
    n_jobs : int
        Threads (the simulations and the balances' searches).
    counter : SimulationCounter, optional
        Advanced by the simulations run (one per run).
    balances : sequence of str
        The balances to try (:data:`BALANCES`); those whose disturbance reaches no
        recorded channel are skipped (:func:`reachable_balances`; the list is in the
        attribute ``skipped`` of the returned list).
    given : sequence of BalanceDisturbance
        Disturbances already located (:func:`locate_sequentially`): carried in every
        model, with and without the balance tried, at their fitted ``q``; their
        balances are not tried again.

    Returns
    -------
    list of BalanceDisturbance
        Sorted by ``delta_bic`` (largest first).  The returned list carries
        ``.skipped`` (list of :class:`SkippedBalance`) and ``.elapsed_s``.

    Raises
    ------
    DisturbanceError
        A simulation, the linearisation or the filter failed (with the run and time).
    ValueError
        No run has its measured channels, or an unknown balance.
    """
    import time

    t0 = time.perf_counter()
    prep = _prepare(result, runs, n_jobs, counter, balances)
    out = _estimate(prep, [b for b in prep.todo if b not in {g.balance for g in given}], given, n_jobs)
    out.elapsed_s = time.perf_counter() - t0
    return out


def locate_sequentially(result, runs, *, n_jobs: int = 2, counter=None, balances=BALANCES,
                        alpha: float = ALPHA, max_located: int = 3) -> list[BalanceDisturbance]:
    """The balances whose disturbances are significant one after another: the best
    balance (:func:`best_balance`), then, with its disturbance carried at its fitted
    intensity, the best of the remaining ones tested again (Holm over those tried at
    each step), until none is significant or ``max_located`` are found.

    A model error that shows in one channel only (a pressure transducer's lag) is
    then located even when a larger one elsewhere (a flow error the position
    integrates) explains more of the residual in the first step.

    Parameters
    ----------
    result, runs, n_jobs, counter, balances
        As for :func:`estimate_disturbances`.
    alpha : float
        Family-wise level of each step.
    max_located : int
        Most balances located.

    Returns
    -------
    list of BalanceDisturbance
        The located ones, each estimated again with all the others carried (its
        ``loglik_gain``, ``p_value`` and ``explained_fraction`` are over the model with
        them, ``given`` names them), largest gain first; empty: nothing located.
        ``.steps``: every forward step's full ranking;
        ``.skipped``, ``.elapsed_s`` as for :func:`estimate_disturbances`.
    """
    import time

    t0 = time.perf_counter()
    prep = _prepare(result, runs, n_jobs, counter, balances)
    located: list[BalanceDisturbance] = []
    steps = []
    while len(located) < max_located:
        todo = [b for b in prep.todo if b not in {g.balance for g in located}]
        if not todo:
            break
        found = _estimate(prep, todo, tuple(located), n_jobs)
        steps.append(found)
        best = best_balance(found, alpha)
        if best is None:
            break
        located.append(best)
    if len(located) > 1:
        # each located disturbance estimated again with all the others carried (one
        # backward pass): its gain is then what it adds to the others, and the list is
        # ordered by that (the forward order need not be the order of importance)
        again = []
        for i, f in enumerate(located):
            others = tuple(located[:i] + located[i + 1:])
            again.append(_estimate(prep, [f.balance], others, n_jobs)[0])
        located = sorted(again, key=lambda f: -f.loglik_gain)
    out = _Found(located)
    out.steps = steps
    out.skipped = steps[0].skipped if steps else []
    out.elapsed_s = time.perf_counter() - t0
    return out


@dataclass
class _Prepared:
    lins: list
    todo: list
    skipped: list
    params: object
    runs: list
    n_readings: int
    speed_in: bool


def _prepare(result, runs, n_jobs, counter, balances) -> _Prepared:
    runs = list(runs)
    if not runs:
        raise ValueError("estimate_disturbances: no runs")
    if not all(getattr(r, "measured", None) for r in runs):
        raise ValueError("estimate_disturbances needs the directly measured channels of every run "
                         "(RunData.measured, filled by prepare_runs); missing in "
                         + ", ".join(r.name for r in runs if not getattr(r, "measured", None)))
    todo, skipped = reachable_balances(runs, balances)
    spec, u = result.spec, np.asarray(result.u, float)
    params, _ = spec.realise(u)
    gains = spec.sensor(u)
    row = _simulate_fine(spec, u, runs, n_jobs, counter)
    failed = [r.name for r, c in zip(runs, row, strict=True) if c is None]
    if failed:
        raise DisturbanceError(f"the fitted model's simulation failed for run(s) {', '.join(failed)}")
    chan_spec = _measured_channels(runs)
    # noise models per dataset and channel (one instrument records all runs of a dataset)
    noise: dict = {}
    for ds in dict.fromkeys(r.dataset for r in runs):
        mine = [r for r in runs if r.dataset == ds]
        for name, col, rail in chan_spec:
            noise[(ds, name)] = _noise_channel(name, col, rail, mine)
    bad = {k: v for k, v in noise.items() if isinstance(v, str)}
    used = [name for name, _, _ in chan_spec if not any(k[1] == name for k in bad)]
    lins = []
    for r, c in zip(runs, row, strict=True):
        chans = [noise[(r.dataset, name)] for name in used]
        lins.append(_linearise(r, c[0], params, gains, chans, todo))
    skipped = skipped + [SkippedBalance(f"channel:{k[1]}", v) for k, v in bad.items()]
    return _Prepared(lins, todo, skipped, params, runs, int(sum(int(lin.valid.sum()) for lin in lins)),
                     any(lin.speed_input for lin in lins))


def _estimate(prep: _Prepared, todo: list, given: tuple, n_jobs: int) -> list[BalanceDisturbance]:
    """Every balance of ``todo`` tried, with the ``given`` disturbances carried."""
    from scipy import stats

    lins, params, runs = prep.lins, prep.params, prep.runs
    carried = tuple((g.balance, g.q / D_SCALE[g.balance] ** 2) for g in given)

    def corrected(lin: _RunLin, s: _System, zs: np.ndarray) -> float:
        """Whitened sum of squares of the readings less the correction of the filter's
        model states (states, disturbances, zero offsets; not the noise states)."""
        corr = np.einsum("kjz,kz->kj", s.H[:, :, :s.n_model], zs[:, :s.n_model])
        ss = 0.0
        for j, ch in enumerate(lin.channels):
            ok = lin.valid[:, j]
            w = _whiten(np.where(ok, lin.y[:, j] - corr[:, j], 0.0), ch.phi)
            ss += float(w @ w)
        return ss

    def smooth(s: _System, q_s: float, where: str):
        _, zs, Ps = _kalman(s.F, s.Q1, s.Q0, q_s, s.P0_fixed + q_s * s.P0_q, s.H, s.Y, s.V, s.R, True)
        if not (np.all(np.isfinite(zs)) and np.all(np.isfinite(Ps))):
            raise DisturbanceError(f"{where}: the smoother's estimate is not finite (q = {q_s:.3g})")
        return zs, Ps

    # the residual with the zero offsets (and the given disturbances) alone, q = 0: the
    # yardstick of explained_fraction
    ss_null = 0.0
    if todo:
        for lin in lins:
            s0 = _system(lin, todo[0], carried)
            zs0, _ = smooth(s0, 0.0, f"{lin.name}/no disturbance")
            ss_null += corrected(lin, s0, zs0)

    def one(balance: str) -> BalanceDisturbance:
        systems = [_system(lin, balance, carried) for lin in lins]
        q_s, ll, ll0 = _fit_q(systems)
        gain = max(ll - ll0, 0.0)
        lr = 2.0 * gain
        p = float(0.5 * stats.chi2.sf(lr, 1)) if lr > 0 else 1.0
        out_runs, ss1 = [], 0.0
        for lin, s in zip(lins, systems, strict=True):
            zs, Ps = smooth(s, q_s, f"{lin.name}/{balance}")
            na = s.na
            value = zs[:, na] * D_SCALE[balance]
            sd = np.sqrt(np.maximum(Ps[:, na, na], 0.0)) * D_SCALE[balance]
            ss1 += corrected(lin, s, zs)
            out_runs.append(RunDisturbance(lin.name, lin.t.copy(), value, sd,
                                           _signals(lin, zs[:, :na], params, runs, balance)))
        q = q_s * D_SCALE[balance] ** 2
        note = _note(balance, prep.speed_in)
        if given:
            note += "; with " + ", ".join(g.balance for g in given) + " carried"
        return BalanceDisturbance(balance, UNITS[balance], out_runs, float(q), float(gain),
                                  float(lr - math.log(max(prep.n_readings, 2))),
                                  float(1.0 - ss1 / ss_null) if ss_null > 0 else 0.0, p, prep.n_readings,
                                  float(ll), [ch.name for ch in lins[0].channels], note,
                                  [g.balance for g in given])

    workers = max(1, min(int(n_jobs), len(todo)))
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            found = list(pool.map(one, todo))
    else:
        found = [one(b) for b in todo]
    found.sort(key=lambda f: -f.delta_bic)
    out = _Found(found)
    out.skipped = list(prep.skipped)
    out.elapsed_s = 0.0
    return out


def _simulate_fine(spec, u, runs, n_jobs, counter):
    """The fitted model of each run on a grid of at least ``FINE_RATE_HZ`` (the states
    are interpolated to the measured instants: at the record's own rate the linear
    interpolation of a 2000 rpm pressure rise errs by tens of noise deviations), with
    the speed monitor's fitted gain on a recorded-speed input; ``None`` where the
    solver failed."""
    from hafo_id.circuit.simulation import simulate_batch
    from hafo_id.identify.transient import _speed_read_with_gain

    params, effects = spec.realise(u)
    gain = 1.0 + spec.sensor(u)["speed_gain_error"]
    exps = []
    for r in runs:
        e = _speed_read_with_gain(r.experiment, gain)
        factor = max(1, int(math.ceil(FINE_RATE_HZ / e.sample_rate_Hz)))
        exps.append(e.replace(sample_rate_Hz=e.sample_rate_Hz * factor, output_times_s=None))
    results = simulate_batch([params] * len(runs), exps, [effects or None] * len(runs), n_jobs=n_jobs,
                             raise_on_error=False)
    if counter is not None:
        counter.add(len(results))
    return [None if isinstance(res, Exception) else (res,) for res in results]


class _Found(list):
    """The list of :class:`BalanceDisturbance` with the skipped balances and the time."""

    skipped: list
    elapsed_s: float


def _whiten(x: np.ndarray, phi: np.ndarray) -> np.ndarray:
    from hafo_id.diagnose.residual_tests import ar_whiten

    return ar_whiten(x, phi) if phi.size else x


def _signals(lin: _RunLin, dz: np.ndarray, params, runs, balance) -> dict[str, np.ndarray]:
    """The smoothed states and the measured channels of one run on its grid."""
    X = lin.states.copy()
    X[:, lin.active] += dz * X_SCALE[lin.active][None, :]
    # the model's rod-pressure rate at the smoothed state: linearised about the simulation
    dx = X - lin.states
    rate = lin.dy[:, 3] + np.einsum("kj,kj->k", lin.jac[:, 3, :], dx)
    run = next(r for r in runs if r.name == lin.name)
    if lin.speed_input and "motor_speed_rad_s" in run.measured:
        tf = np.asarray(run.t_full_s, float)
        omega = np.interp(lin.t, tf, np.asarray(run.measured["motor_speed_rad_s"], float))
    else:
        omega = X[:, 1]
    sig = {"x_m": X[:, 5], "v_m_s": X[:, 6], "p_rod_Pa": X[:, 3], "p_cap_Pa": X[:, 4],
           "dp_Pa": X[:, 4] - X[:, 3], "omega_rad_s": omega, "dp_rod_dt_Pa_s": rate}
    if lin.temperature_degC is not None:
        sig["temperature_degC"] = np.full(lin.t.size, float(lin.temperature_degC))
    names = {"position_m": "measured_x_m", "pressure_rod_Pa": "measured_p_rod_Pa",
             "pressure_cap_Pa": "measured_p_cap_Pa", "current_A": "measured_current_A"}
    for col, key in names.items():
        if col in lin.measured:
            sig[key] = lin.measured[col]
    if "motor_speed_rad_s" in run.measured:
        tf = np.asarray(run.t_full_s, float)
        sig["measured_omega_rad_s"] = np.interp(lin.t, tf, np.asarray(run.measured["motor_speed_rad_s"], float))
    return sig


def best_balance(found: list[BalanceDisturbance], alpha: float = ALPHA) -> BalanceDisturbance | None:
    """The balance whose disturbance explains most of the residual for its degree of
    freedom, if it is significant.

    Parameters
    ----------
    found : list of BalanceDisturbance
        :func:`estimate_disturbances`' result.
    alpha : float
        Family-wise level over the balances tried (Holm's step-down procedure).

    Returns
    -------
    BalanceDisturbance or None
        The largest ``delta_bic`` among those whose Holm-adjusted p-value is below
        ``alpha`` and whose ``delta_bic`` is positive; ``None``: nothing located.
    """
    from hafo_id.diagnose.residual_tests import holm

    tried = [f for f in found if f.p_value is not None]
    if not tried:
        return None
    _, reject = holm([f.p_value for f in tried], alpha)
    ok = [f for f, r in zip(tried, reject, strict=True) if r and f.delta_bic > 0]
    return max(ok, key=lambda f: f.delta_bic) if ok else None


__all__ = ["ALPHA", "BALANCES", "BalanceDisturbance", "DisturbanceError", "EQUATIONS", "RunDisturbance",
           "SkippedBalance", "UNITS", "best_balance", "estimate_disturbances", "locate_sequentially",
           "reachable_balances"]
