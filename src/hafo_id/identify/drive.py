"""The drive identified on its own, against the recorded motor speed (issue #14).

When a lift record carries the speed monitor, the hydraulic model is driven by the
recorded speed (:mod:`hafo_id.identify.speed_input`) and the drive — speed
controller, current limit, motor — is identified separately, against the same
channel.  The drive model is the thesis's (eqs 2.11–2.12 with the PI loop of §2.4.1,
supply saturation and the optional current limit of effect ``motor_torque_limit``;
the kernels of :mod:`hafo_id.components.motor`), loaded by the pump's torque

``T_pump(t) = D_p Δp_pump(t) / η_mech``  (eq. 2.16)

where ``Δp_pump(t)`` is a given series: the pump's pressure difference from the
hydraulic fit (it includes the pipe's drop, which the rod transducer does not see),
or the measured rod-minus-cap pressure.  The series enters as a table
(:mod:`hafo_id.circuit.recorded_input`).

Two architectures (:data:`ARCHITECTURES`), of the same number of parameters:

- ``"voltage"``: the thesis's PI commanding the motor voltage (eqs 2.11-2.12), its
  current limit a proportional cut-back of that voltage (``motor_torque_limit``);
- ``"current"``: a speed PI cascaded on a current loop, as in the servo amplifiers
  such motors are sold with.  The PI (gains in A s/rad and A/rad) commands a current,
  clamped at the limit ``I_lim`` and at what the supply can push at the speed,
  ``(V_s - K_b w) / R``; the current follows the command with the winding's time
  constant ``L/R`` (the inner loop is at least that fast); the integrator has
  back-calculation anti-windup, ``dz/dt = K_I e + K_aw (i_ref - i_PI)``.

The thesis's "P 0.09, I 0.75" states no units, and either reading is a drive that
exists; a limit fitted in the wrong one is biased, since the two saturate
differently.  :func:`identify_drive` fits both and keeps the one of the lower BIC.

States ``[i, w, z]`` (motor current, speed, PI integral term); the electrical time
constant ``L/R`` (≈ 0.7 ms) is far below the 10-ms sampling, so the system is stiff and
is integrated by the project's compiled RODAS4 (:func:`hafo_id.solvers.make_rodas4`)
with the analytic Jacobian below.

The fit (:func:`fit_drive`) is least squares on the speed residual, scaled by the
monitor's noise, with the PI gains free (log-scaled) and, as a candidate, the
current limit; it is chosen by ΔBIC with the effective number of samples of
autocorrelated residuals (``n / τ``).  Threshold effects start from several points
across their active range (a start where the limit is never reached is flat).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from hafo_id._jit import kernel
from hafo_id.circuit.recorded_input import table_input
from hafo_id.components.motor import (
    cascade_current_reference_A,
    current_rate_A_s,
    drive_voltage_V,
    friction_torque_Nm,
    integrator_rate_V_s,
    pi_controller_output_V,
    speed_rate_rad_s2,
)
from hafo_id.components.pump import pump_torque_characterised_Nm
from hafo_id.effects import get_effect
from hafo_id.identify import IdentificationError, bound_flag
from hafo_id.identify.profile import profile_intervals, row_blocks
from hafo_id.parameters.spec import SPEC_BY_NAME

# ---- parameter vector of the drive problem
D_RESISTANCE_OHM = 0
D_INDUCTANCE_H = 1
D_BACK_EMF_V_S_RAD = 2
D_TORQUE_CONSTANT_NM_A = 3
D_INERTIA_KG_M2 = 4
D_FRICTION_TORQUE_NM = 5
D_FRICTION_SPEED_SCALE_RAD_S = 6
D_KP_V_S_RAD = 7
D_KI_V_RAD = 8
D_ANTIWINDUP_1_S = 9
D_SATURATION_SMOOTHING_V = 10
D_SUPPLY_VOLTAGE_V = 11
D_LIMIT_ON = 12
D_LIMIT_A = 13
D_LIMIT_GAIN_V_A = 14
D_LIMIT_SMOOTHING_A = 15
D_COMMAND_RAD_S = 16
D_COMMAND_START_S = 17
D_TORQUE_PER_PA_M3 = 18
#: the characterised pump's torque law (``components.pump.pump_torque_characterised_Nm``)
#: in place of ``D_TORQUE_PER_PA_M3`` when ``D_PUMP_LAW_ON`` is 1
D_PUMP_LAW_ON = 19
D_PUMP_COULOMB_NM = 20
D_PUMP_VISCOUS_NM_S_RAD = 21
D_PUMP_FRICTION_INF = 22
D_PUMP_FRICTION_STRIBECK = 23
D_PUMP_STRIBECK_SPEED_RAD_S = 24
D_PUMP_DISPLACEMENT_M3_RAD = 25
N_DRIVE = 26  # the load table follows

#: parameters of :class:`hafo_id.parameters.Parameters` the drive problem reads
_FROM_PARAMETERS = {
    D_RESISTANCE_OHM: "motor_resistance_ohm", D_INDUCTANCE_H: "motor_inductance_H",
    D_TORQUE_CONSTANT_NM_A: "motor_torque_constant_Nm_A", D_INERTIA_KG_M2: "motor_inertia_kg_m2",
    D_FRICTION_TORQUE_NM: "motor_friction_torque_Nm",
    D_FRICTION_SPEED_SCALE_RAD_S: "motor_friction_speed_scale_rad_s",
    D_KP_V_S_RAD: "controller_kp_V_s_rad", D_KI_V_RAD: "controller_ki_V_rad",
    D_ANTIWINDUP_1_S: "controller_antiwindup_gain_1_s",
    D_SATURATION_SMOOTHING_V: "controller_saturation_smoothing_V", D_SUPPLY_VOLTAGE_V: "supply_voltage_V",
}
#: the current limiter's gain and corner when the limit is on (effect motor_torque_limit's values)
LIMIT_GAIN_V_A = 10.0
LIMIT_SMOOTHING_A = 0.05
#: a fitted limit counts as reached when the peak current comes within this of it
#: (the limiter's smoothed corner starts acting a few corner widths below i_max)
LIMIT_REACHED_MARGIN_A = 3 * LIMIT_SMOOTHING_A


@kernel
def _speed_rows(jac, dfdt, kt, jm, dtf, c, ddp):
    """The speed equation's Jacobian row and ``df/dt`` (eq. 2.12, either architecture;
    only the load table depends on time).  ``dtf``: d(drag + load torque)/dw; ``c``:
    d(load torque)/d dp."""
    jac[1, 0] = kt / jm
    jac[1, 1] = -dtf / jm
    jac[1, 2] = 0.0
    dfdt[0] = 0.0
    dfdt[1] = -c * ddp / jm
    dfdt[2] = 0.0


@kernel
def _load_torque(w, dp, p):
    """The pump's shaft torque at speed ``w`` and pressure difference ``dp``: eq. (2.16)
    with the nominal ``eta_mech``, or the characterised pump's law.  Returns
    ``(T, dT/dw, dT/d dp)``."""
    if p[D_PUMP_LAW_ON] > 0.5:
        return pump_torque_characterised_Nm(dp, w, p[D_PUMP_DISPLACEMENT_M3_RAD], p[D_PUMP_COULOMB_NM],
                                            p[D_PUMP_VISCOUS_NM_S_RAD], p[D_PUMP_FRICTION_INF],
                                            p[D_PUMP_FRICTION_STRIBECK], p[D_PUMP_STRIBECK_SPEED_RAD_S],
                                            p[D_FRICTION_SPEED_SCALE_RAD_S])
    c = p[D_TORQUE_PER_PA_M3]
    return c * dp, 0.0, c


@kernel
def _drive(t, t_seg, y, p, dy, jac, dfdt):
    i = y[0]
    w = y[1]
    z = y[2]
    wc = p[D_COMMAND_RAD_S] if t_seg >= p[D_COMMAND_START_S] else 0.0
    kp = p[D_KP_V_S_RAD]
    ki = p[D_KI_V_RAD]
    kaw = p[D_ANTIWINDUP_1_S]
    res = p[D_RESISTANCE_OHM]
    ind = p[D_INDUCTANCE_H]
    kb = p[D_BACK_EMF_V_S_RAD]
    kt = p[D_TORQUE_CONSTANT_NM_A]
    jm = p[D_INERTIA_KG_M2]
    e = wc - w
    u = pi_controller_output_V(e, z, kp)
    volt, dv_du, dv_di = drive_voltage_V(u, i, p[D_SUPPLY_VOLTAGE_V], p[D_SATURATION_SMOOTHING_V],
                                         p[D_LIMIT_ON], p[D_LIMIT_A], p[D_LIMIT_GAIN_V_A], p[D_LIMIT_SMOOTHING_A])
    dp, ddp, _ = table_input(t, p, N_DRIVE)
    tl, dtl_dw, dtl_ddp = _load_torque(w, dp, p)
    tf, dtf = friction_torque_Nm(w, p[D_FRICTION_TORQUE_NM], p[D_FRICTION_SPEED_SCALE_RAD_S])
    dy[0] = current_rate_A_s(volt, w, i, res, ind, kb)
    dy[1] = speed_rate_rad_s2(i, tf, tl, kt, jm)
    dy[2] = integrator_rate_V_s(e, u, volt, ki, kaw)
    if jac is not None:
        dv_dw = -dv_du * kp
        jac[0, 0] = (dv_di - res) / ind
        jac[0, 1] = (dv_dw - kb) / ind
        jac[0, 2] = dv_du / ind
        _speed_rows(jac, dfdt, kt, jm, dtf + dtl_dw, dtl_ddp, ddp)
        jac[2, 0] = kaw * dv_di
        jac[2, 1] = -ki + kaw * (dv_dw + kp)
        jac[2, 2] = kaw * (dv_du - 1.0)


@kernel
def drive_rhs(t, t_seg, y, p, dy):
    """``dy = f(t, y; p)`` of the drive problem (the integrator's ``fun``)."""
    _drive(t, t_seg, y, p, dy, None, None)


@kernel
def drive_jacobian(t, t_seg, y, p, dy, dfdy, dfdt):
    """``f``, ``df/dy`` and ``df/dt`` of the drive problem (the integrator's ``jac``)."""
    _drive(t, t_seg, y, p, dy, dfdy, dfdt)


@kernel
def _drive_current_mode(t, t_seg, y, p, dy, jac, dfdt):
    i = y[0]
    w = y[1]
    z = y[2]
    wc = p[D_COMMAND_RAD_S] if t_seg >= p[D_COMMAND_START_S] else 0.0
    kp = p[D_KP_V_S_RAD]  # A s/rad in this architecture
    ki = p[D_KI_V_RAD]  # A/rad
    kaw = p[D_ANTIWINDUP_1_S]
    res = p[D_RESISTANCE_OHM]
    kb = p[D_BACK_EMF_V_S_RAD]
    kt = p[D_TORQUE_CONSTANT_NM_A]
    jm = p[D_INERTIA_KG_M2]
    tau_c = p[D_INDUCTANCE_H] / res  # the current loop: no slower than the winding's L/R
    e = wc - w
    # the PI's current, clamped at the limit and at what the supply can push at this speed
    i_ref, i_pi, dr_dpi, dr_dw = cascade_current_reference_A(e, z, kp, w, p[D_SUPPLY_VOLTAGE_V], kb, res,
                                                             p[D_LIMIT_ON], p[D_LIMIT_A], p[D_LIMIT_SMOOTHING_A])
    dp, ddp, _ = table_input(t, p, N_DRIVE)
    tl, dtl_dw, dtl_ddp = _load_torque(w, dp, p)
    tf, dtf = friction_torque_Nm(w, p[D_FRICTION_TORQUE_NM], p[D_FRICTION_SPEED_SCALE_RAD_S])
    dy[0] = (i_ref - i) / tau_c
    dy[1] = speed_rate_rad_s2(i, tf, tl, kt, jm)
    dy[2] = ki * e + kaw * (i_ref - i_pi)
    if jac is not None:
        jac[0, 0] = -1.0 / tau_c
        jac[0, 1] = dr_dw / tau_c
        jac[0, 2] = dr_dpi / tau_c
        _speed_rows(jac, dfdt, kt, jm, dtf + dtl_dw, dtl_ddp, ddp)
        jac[2, 0] = 0.0
        jac[2, 1] = -ki + kaw * (dr_dw + kp)
        jac[2, 2] = kaw * (dr_dpi - 1.0)


@kernel
def drive_rhs_current_mode(t, t_seg, y, p, dy):
    """``dy = f(t, y; p)`` of the cascaded (current-mode) drive."""
    _drive_current_mode(t, t_seg, y, p, dy, None, None)


@kernel
def drive_jacobian_current_mode(t, t_seg, y, p, dy, dfdy, dfdt):
    """``f``, ``df/dy`` and ``df/dt`` of the cascaded (current-mode) drive."""
    _drive_current_mode(t, t_seg, y, p, dy, dfdy, dfdt)


#: the drive's architectures (see the module docstring)
ARCHITECTURES = ("voltage", "current")


@cache
def drive_integrator(architecture: str = "voltage"):
    """The compiled RODAS4 of the drive problem of one architecture (built once per
    process): ``"voltage"`` (the thesis's PI commanding the voltage) or ``"current"``
    (the PI commanding a clamped current that an inner loop tracks)."""
    from hafo_id.solvers import make_rodas4

    if architecture == "voltage":
        return make_rodas4(drive_rhs, drive_jacobian, 3)
    if architecture == "current":
        return make_rodas4(drive_rhs_current_mode, drive_jacobian_current_mode, 3)
    raise ValueError(f"unknown drive architecture {architecture!r} (one of {ARCHITECTURES})")


class DriveIdentificationError(RuntimeError):
    """The drive could not be simulated or fitted; the message names the run."""


@dataclass
class DriveRun:
    """One run's data for the drive fit.

    Attributes
    ----------
    name : str
        ``dataset/run``, for messages.
    t_s, speed_rad_s : ndarray
        Sample instants and the monitor's reading.
    speed_command_rad_s, command_start_s : float
        The command (a step).
    pump_dp_table : ndarray
        The pump's pressure difference [Pa] as a table
        (:mod:`hafo_id.circuit.recorded_input`); :meth:`from_series` smooths a series.
    noise_rad_s : float
        The monitor's noise (standard deviation) used to scale the residual.
    load_torque_terms : tuple of 5 floats, optional
        The characterised pump's torque law at the run's oil
        (``components.pump.pump_torque_characterised_Nm``): Coulomb drag [N m],
        viscous drag [N m s/rad] (the pump's at the run's viscosity plus the motor
        stage's), ``f_inf``, ``f_s`` and ``w_s`` [rad/s].  ``None``: eq. (2.16) with the
        nominal ``eta_mech`` of the parameter set.
    """

    name: str
    t_s: np.ndarray
    speed_rad_s: np.ndarray
    speed_command_rad_s: float
    command_start_s: float
    pump_dp_table: np.ndarray
    noise_rad_s: float = 0.3
    load_torque_terms: tuple[float, float, float, float, float] | None = None

    @classmethod
    def from_series(cls, name: str, t_s, speed_rad_s, speed_command_rad_s: float, command_start_s: float,
                    pump_dp_Pa, noise_rad_s: float = 0.3,
                    load_torque_terms: tuple[float, float, float, float, float] | None = None) -> DriveRun:
        """A run whose pump pressure difference is a sampled series (measured or simulated
        at ``t_s``), smoothed into the load table like the speed record
        (:func:`hafo_id.identify.speed_input.smoothed_speed_input`)."""
        from hafo_id.identify.speed_input import smoothed_speed_input

        t = np.asarray(t_s, dtype=float)
        load = smoothed_speed_input(t, np.asarray(pump_dp_Pa, dtype=float), command_start_s,
                                    where=f"{name} (pump pressure difference)")
        return cls(name, t, np.asarray(speed_rad_s, dtype=float), float(speed_command_rad_s),
                   float(command_start_s), load.table(), float(noise_rad_s),
                   None if load_torque_terms is None else tuple(float(x) for x in load_torque_terms))


def drive_vector(params, run: DriveRun, current_limit_A: float | None = None,
                 changes: dict[str, float] | None = None, gains: tuple[float, float] | None = None) -> np.ndarray:
    """The drive problem's parameter vector for ``params`` (a
    :class:`~hafo_id.parameters.Parameters`), one run, and an optional current limit.
    ``gains``: the PI's ``(K_P, K_I)`` in the architecture's own units (V s/rad and
    V/rad commanding the voltage, A s/rad and A/rad commanding the current) in place of
    the hardware set's."""
    base = params.replace(**changes) if changes else params
    p = np.zeros(N_DRIVE)
    for idx, name in _FROM_PARAMETERS.items():
        p[idx] = float(getattr(base, name))
    if gains is not None:
        p[D_KP_V_S_RAD], p[D_KI_V_RAD] = float(gains[0]), float(gains[1])
    p[D_BACK_EMF_V_S_RAD] = 1.0 / base.motor_speed_constant_rad_s_V
    eta_mech = base.pump_total_efficiency / base.pump_volumetric_efficiency
    p[D_TORQUE_PER_PA_M3] = base.pump_displacement_m3_rad / eta_mech
    if run.load_torque_terms is not None:
        p[D_PUMP_LAW_ON] = 1.0
        (p[D_PUMP_COULOMB_NM], p[D_PUMP_VISCOUS_NM_S_RAD], p[D_PUMP_FRICTION_INF], p[D_PUMP_FRICTION_STRIBECK],
         p[D_PUMP_STRIBECK_SPEED_RAD_S]) = run.load_torque_terms
        p[D_PUMP_DISPLACEMENT_M3_RAD] = base.pump_displacement_m3_rad
    p[D_LIMIT_ON] = 0.0 if current_limit_A is None else 1.0
    p[D_LIMIT_A] = 1e9 if current_limit_A is None else float(current_limit_A)
    p[D_LIMIT_GAIN_V_A] = LIMIT_GAIN_V_A
    p[D_LIMIT_SMOOTHING_A] = LIMIT_SMOOTHING_A
    p[D_COMMAND_RAD_S] = run.speed_command_rad_s
    p[D_COMMAND_START_S] = run.command_start_s
    return np.concatenate([p, run.pump_dp_table])


def simulate_drive(pvec: np.ndarray, run: DriveRun, rtol: float = 1e-5, architecture: str = "voltage") -> np.ndarray:
    """States ``[i, w, z]`` at the run's sample instants (from rest), for the drive of
    ``architecture`` (:data:`ARCHITECTURES`; ``z`` in V or A).

    Raises
    ------
    DriveIdentificationError
        When the integrator fails; the message names the run and the time.
    """
    from hafo_id.solvers import STATUS_TEXT

    integ = drive_integrator(architecture).integrate
    t = np.asarray(run.t_s, dtype=float)
    out = np.empty((t.size, 3))
    info = np.zeros(5, dtype=np.int64)
    fail = np.empty(3)
    breaks = np.array([run.command_start_s]) if t[0] < run.command_start_s < t[-1] else np.empty(0)
    atol = rtol * np.array([1.0, 100.0, 10.0])
    t_fail = integ(pvec, np.zeros(3), t, breaks, float(rtol), atol, 1e-5, 200_000, out, info, fail)
    if info[0] != 0 or not np.all(np.isfinite(out)):
        raise DriveIdentificationError(
            f"{run.name}: drive simulation ({architecture} mode) failed at t = {t_fail:.4g} s "
            f"({STATUS_TEXT.get(int(info[0]), 'non-finite state')}; state i, w, z = {fail.tolist()})")
    return out


@dataclass
class DriveFit:
    """Result of :func:`fit_drive`.

    ``values``/``stderr`` are keyed by parameter name (SI); ``bic`` uses the effective
    number of samples ``n / tau``; ``current_limit`` says whether the limit was fitted.
    """

    values: dict[str, float]
    stderr: dict[str, float | None]
    units: dict[str, str]
    chisqr: float
    n_data: int
    tau: float
    bic: float
    nfev: int
    success: bool
    current_limit: bool
    flags: list[str] = field(default_factory=list)
    rms_rad_s: float = float("nan")
    #: the highest motor current the fitted drive draws over the runs [A]: with a
    #: limit, whether the limit is ever reached (``limit_reached``)
    peak_current_A: float = float("nan")
    #: 95 % profile-likelihood intervals (taken in the log-scaled coordinates) of the
    #: current limit, the wider of the model-based one (τ) and the cluster-robust one,
    #: the runs as clusters (:func:`hafo_id.identify.profile.profile_intervals`); a side
    #: ``None`` where the profile reaches the bound; ``None`` where not estimated
    interval95: dict[str, list[float | None] | None] = field(default_factory=dict)
    interval_notes: dict[str, list[str]] = field(default_factory=dict)
    #: the drive's architecture (:data:`ARCHITECTURES`): what its PI commands
    architecture: str = "voltage"

    @property
    def limit_reached(self) -> bool:
        """Does the fitted current limit act anywhere in the runs?  A limit above the
        highest current drawn changes nothing: its fit is the fit without it."""
        if not self.current_limit:
            return False
        return bool(self.peak_current_A >= self.values["current_limit_A"] - LIMIT_REACHED_MARGIN_A)


#: what the drive fit varies (log-scaled, within the drive fit's own bounds; it starts
#: the gains from the hardware set's values, the limit from ``limit_starts_A``): the PI
#: gains, and as a candidate effect ``motor_torque_limit``'s current limit
_GAINS = (SPEC_BY_NAME["controller_kp_V_s_rad"].varied(lower=1e-3, upper=10.0),
          SPEC_BY_NAME["controller_ki_V_rad"].varied(lower=1e-3, upper=100.0))
_LIMIT = get_effect("motor_torque_limit").parameters[0].varied(lower=0.2, upper=60.0)


@dataclass(frozen=True)
class _Gain:
    """A PI gain of the cascaded drive (no hardware-set entry: its units differ)."""

    name: str
    unit: str
    lower: float
    upper: float


#: the cascaded drive's PI gains, commanding the current (bounds a decade beyond what
#: a 0.5-ohm motor's voltage-mode gains divided by its resistance give)
_GAINS_CURRENT = (_Gain("controller_kp_A_s_rad", "A s/rad", 1e-4, 20.0),
                  _Gain("controller_ki_A_rad", "A/rad", 1e-4, 200.0))
_GAINS_BY_ARCHITECTURE = {"voltage": _GAINS, "current": _GAINS_CURRENT}


#: least BIC fall (effective samples) for which the drive's current limit is kept
MIN_DELTA_BIC = 10.0


def _gains(values, architecture: str = "voltage") -> dict[str, float]:
    """The PI gains of ``values`` (a fit's values, or the hardware set's Parameters).

    The hardware set has voltage-mode gains only; the cascaded drive's are taken from
    them: at stall a voltage ``u`` drives the current ``u / R``, so ``K / R`` is the
    current-mode gain of the same stiffness there (a start, not a claim)."""
    if isinstance(values, dict):
        return {g.name: float(values[g.name]) for g in _GAINS_BY_ARCHITECTURE[architecture]}
    volt = {fp.name: float(getattr(values, fp.name)) for fp in _GAINS}
    if architecture == "voltage":
        return volt
    r = float(values.motor_resistance_ohm)
    return {g.name: v / r for g, v in zip(_GAINS_CURRENT, volt.values(), strict=True)}


def _tau(r: np.ndarray) -> float:
    """Integrated autocorrelation time of a residual series (samples; >= 1),
    summed up to the first non-positive autocorrelation."""
    r = r - r.mean()
    den = float(r @ r)
    if den <= 0 or r.size < 4:
        return 1.0
    tau = 1.0
    for k in range(1, min(r.size // 4, 200)):
        rho = float(r[:-k] @ r[k:]) / den
        if rho <= 0:
            break
        tau += 2.0 * rho
    return tau


def fit_drive(params, runs: list[DriveRun], current_limit: bool = False,
              limit_starts_A=(1.5, 2.5, 3.5, 5.0), max_nfev: int = 60,
              gain_starts: list[dict[str, float]] | None = None, architecture: str = "voltage") -> DriveFit:
    """Fit the PI gains (and, with ``current_limit``, the current limit) to the
    recorded speed of ``runs``.

    Parameters
    ----------
    params : Parameters
        The hardware set (motor, drive, pump efficiencies from their stages).
    runs : list of DriveRun
    current_limit : bool
        Also fit effect ``motor_torque_limit``'s current limit, from each of
        ``limit_starts_A`` (the best start is kept).
    max_nfev : int
        Budget of residual evaluations per start.
    gain_starts : list of dict, optional
        Starting PI gains (``controller_kp_V_s_rad``, ``controller_ki_V_rad``; for the
        cascaded drive ``controller_kp_A_s_rad``, ``controller_ki_A_rad``); by default
        the hardware set's (:func:`_gains`).  Every one is tried (with every limit start).
    architecture : str
        What the PI commands (:data:`ARCHITECTURES`): ``"voltage"`` (eqs 2.11-2.12) or
        ``"current"`` (the cascade).

    Returns
    -------
    DriveFit
    """
    from scipy.optimize import least_squares

    gains = _GAINS_BY_ARCHITECTURE[architecture]
    free = [*gains, _LIMIT] if current_limit else list(gains)
    names = [fp.name for fp in free]
    units = {fp.name: fp.unit for fp in free}
    lo = np.log([fp.lower for fp in free])
    hi = np.log([fp.upper for fp in free])
    gain_starts = gain_starts or [_gains(params, architecture)]

    def states(x):
        kp, ki = math.exp(x[0]), math.exp(x[1])
        lim = math.exp(x[2]) if current_limit else None
        return [simulate_drive(drive_vector(params, run, lim, gains=(kp, ki)), run, architecture=architecture)
                for run in runs]

    def residual(x):
        return np.concatenate([(y[:, 1] - run.speed_rad_s) / run.noise_rad_s
                               for y, run in zip(states(x), runs, strict=True)])

    bases = [[float(g[fp.name]) for fp in gains] for g in gain_starts]
    starts = ([np.log(b + [s]) for b in bases for s in limit_starts_A] if current_limit
              else [np.log(b) for b in bases])
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        res = least_squares(residual, x0, bounds=(lo, hi), x_scale=1.0, diff_step=1e-4, max_nfev=max_nfev)
        if best is None or res.cost < best.cost:
            best = res
    r = best.fun
    n = r.size
    tau = float(np.mean([_tau(part) for part in np.split(r, np.cumsum([run.t_s.size for run in runs])[:-1])]))
    chisqr = float(r @ r)
    k = len(names)
    n_eff = n / tau
    sigma2 = chisqr / max(n - k, 1)
    bic = n_eff * math.log(chisqr / n) + k * math.log(n_eff)
    values = {nm: float(math.exp(v)) for nm, v in zip(names, best.x, strict=True)}
    stderr: dict[str, float | None] = dict.fromkeys(names)
    intervals: dict[str, list[float | None] | None] = {}
    iv_notes: dict[str, list[str]] = {}
    flags = []
    try:
        jac = best.jac
        cov = np.linalg.inv(jac.T @ jac) * sigma2 * tau
        for j, nm in enumerate(names):
            if cov[j, j] > 0:
                stderr[nm] = float(values[nm] * math.sqrt(cov[j, j]))
    except np.linalg.LinAlgError:
        flags.append("the speed record does not determine the drive's parameters (singular information)")
    for j, nm in enumerate(names):
        side = "lower" if best.x[j] <= lo[j] + 1e-6 else "upper" if best.x[j] >= hi[j] - 1e-6 else None
        if side is not None:
            flags.append(bound_flag(nm, side, values[nm], units[nm]))
            stderr[nm] = None
    if current_limit:
        # the limit's profile (the gains re-fitted at each point), robust to runs that
        # disagree by more than the noise
        clusters = row_blocks([run.t_s.size for run in runs])
        try:
            (prof,) = profile_intervals(lambda us: [residual(u) for u in us], best.x, lo, hi, [2],
                                        sigma2 * tau, fd_step=1e-4, max_nfev=8, max_points=10,
                                        max_refine=3, tol_dev=0.02, clusters=clusters)
        except (DriveIdentificationError, IdentificationError) as err:
            # the fit stands; only its interval is not estimated (never a made-up one)
            intervals["current_limit_A"] = None
            iv_notes["current_limit_A"] = [f"no profile interval: {err}"]
        else:
            intervals["current_limit_A"] = None if prof.rough else [
                None if x is None else float(math.exp(x)) for x in (prof.low_u, prof.high_u)]
            iv_notes["current_limit_A"] = list(prof.notes)
    rms = float(np.sqrt(np.mean((r * np.concatenate([np.full(run.t_s.size, run.noise_rad_s) for run in runs]))**2)))
    peak = float(max(np.max(y[:, 0]) for y in states(best.x)))
    return DriveFit(values, stderr, units, chisqr, n, tau, bic, int(best.nfev), bool(best.success),
                    current_limit, flags, rms, peak, intervals, iv_notes, architecture)


def _nested_pair(params, runs: list[DriveRun], architecture: str) -> tuple[DriveFit, DriveFit]:
    """The drive of one architecture fitted without and with the current limit, each
    also started from the other's gains (nested models: a limit above every current
    drawn is the model without it, so a better basin of the gains that the limited
    fit finds is searched without the limit too)."""
    own = _gains(params, architecture)
    without = fit_drive(params, runs, current_limit=False, architecture=architecture)
    with_limit = fit_drive(params, runs, current_limit=True, architecture=architecture,
                           gain_starts=[own, _gains(without.values, architecture)])
    if with_limit.chisqr < without.chisqr:
        again = fit_drive(params, runs, current_limit=False, architecture=architecture,
                          gain_starts=[_gains(with_limit.values, architecture)])
        if again.chisqr < without.chisqr:
            without = again
    return without, with_limit


def _fit_doc(f: DriveFit) -> dict:
    return {"values": f.values, "stderr": f.stderr, "units": f.units, "rms_rad_s": f.rms_rad_s,
            "nfev": f.nfev, "success": f.success, "flags": f.flags, "tau": f.tau,
            "peak_current_A": f.peak_current_A, "interval95": f.interval95,
            "interval_notes": f.interval_notes, "architecture": f.architecture}


def identify_drive(params, runs: list[DriveRun], min_delta_bic: float = MIN_DELTA_BIC,
                   architectures: tuple[str, ...] = ARCHITECTURES) -> dict:
    """Fit the drive without and with the current limit, for each architecture, and
    keep the limit only when it lowers the BIC by at least ``min_delta_bic``
    (effective samples) and the fitted drive reaches it.

    Architectures (:data:`ARCHITECTURES`).  The thesis's drive is a PI commanding the
    motor voltage (eqs 2.11-2.12), its limit a proportional cut-back of the voltage.
    The servo amplifiers such motors are sold with (a speed loop cascaded on a current
    loop, with the current limit a clamp on the current command) are the other
    reading of the same "P 0.09, I 0.75", and their limit saturates differently: the
    voltage-mode limiter lets the current overshoot the limit by what the supply's
    headroom and the limiter's gain allow, the clamp does not.  A limit fitted in the
    wrong architecture is biased (the quick benchmark's voltage-mode limits were
    0.51-0.87 of the plant's).  Both have the same number of parameters, so the
    architecture is the one of the lower BIC, and the limit is then judged within it.

    Each architecture's pair is fitted by :func:`_nested_pair` (nested starts).  When
    another architecture's best BIC is within ``min_delta_bic`` of the chosen one's,
    the speed record does not tell them apart: it is returned as ``rival``, with its
    fits, and the caller says so (a limit read in either is the honest range).

    Returns
    -------
    dict
        ``{"selected": ["motor_torque_limit"] or [], "architecture": str,
        "fits": {"without": ..., "with": ...}, "delta_bic": float,
        "limit_reached": bool, "architectures": {name: {"bic_without": ..., ...}},
        "architecture_delta_bic": float, "rival": None or {...}}``
        with the chosen architecture's fits (values, stderr, units, rms, flags and
        peak current).
    """
    pairs = {a: _nested_pair(params, runs, a) for a in architectures}
    # compare on one residual scale: every BIC uses the same n and tau (those of the
    # first architecture's simpler model)
    ref = pairs[architectures[0]][0]
    n_eff = ref.n_data / ref.tau

    def bic(f: DriveFit) -> float:
        return n_eff * math.log(f.chisqr / f.n_data) + len(f.values) * math.log(n_eff)

    summary = {}
    for a, (without, with_limit) in pairs.items():
        b0, b1 = bic(without), bic(with_limit)
        keep = (b0 - b1) >= min_delta_bic and with_limit.limit_reached
        summary[a] = {"bic_without": float(b0), "bic_with": float(b1), "delta_bic": float(b0 - b1),
                      "limit_reached": with_limit.limit_reached, "best_bic": float(b1 if keep else b0),
                      "rms_rad_s": float((with_limit if keep else without).rms_rad_s)}
    chosen = min(architectures, key=lambda a: summary[a]["best_bic"])
    without, with_limit = pairs[chosen]
    delta = summary[chosen]["delta_bic"]
    reached = with_limit.limit_reached
    out = {"selected": ["motor_torque_limit"] if delta >= min_delta_bic and reached else [],
           "architecture": chosen, "delta_bic": float(delta), "limit_reached": reached,
           "fits": {"without": _fit_doc(without), "with": _fit_doc(with_limit)},
           "architectures": summary, "rival": None}
    others = [a for a in architectures if a != chosen]
    if others:
        other = min(others, key=lambda a: summary[a]["best_bic"])
        gap = summary[other]["best_bic"] - summary[chosen]["best_bic"]
        out["architecture_delta_bic"] = float(gap)
        if gap < min_delta_bic:
            # the speed record does not tell the architectures apart: the other one is a
            # rival, with its own fits (and its own reading of the limit)
            o_without, o_with = pairs[other]
            o_keep = summary[other]["delta_bic"] >= min_delta_bic and o_with.limit_reached
            out["rival"] = {"architecture": other, "delta_bic_to_chosen": float(gap),
                            "selected": ["motor_torque_limit"] if o_keep else [],
                            "fits": {"without": _fit_doc(o_without), "with": _fit_doc(o_with)}}
    return out


def reported_limit(found: dict) -> dict:
    """The current limit as the diagnosis reports it, from :func:`identify_drive`'s
    document: ``{"value", "stderr", "interval95", "interval_notes"}`` of the chosen
    architecture's fit.  When a rival architecture (one the speed record does not tell
    apart) also names a limit, the interval spans both readings' intervals (``None``
    when either has none), and a note says so."""
    fit_with = found["fits"]["with"]
    entry = {"value": fit_with["values"]["current_limit_A"], "stderr": fit_with["stderr"]["current_limit_A"],
             "interval95": fit_with["interval95"].get("current_limit_A"),
             "interval_notes": list(fit_with["interval_notes"].get("current_limit_A") or [])}
    rival = found.get("rival")
    if rival and rival["selected"]:
        r_with = rival["fits"]["with"]
        ivs = [entry["interval95"], r_with["interval95"].get("current_limit_A")]
        entry["interval95"] = None if any(iv is None for iv in ivs) else [
            None if any(iv[0] is None for iv in ivs) else min(iv[0] for iv in ivs),
            None if any(iv[1] is None for iv in ivs) else max(iv[1] for iv in ivs)]
        entry["interval_notes"].insert(0, (
            f"the {rival['architecture']}-mode drive fits the speed record nearly as well (ΔBIC "
            f"{rival['delta_bic_to_chosen']:.1f}) with a limit of {r_with['values']['current_limit_A']:.2f} A: "
            "the record does not tell the drive's architecture apart, and the interval spans both readings"
            + ("" if entry["interval95"] else " (one of them has none, so none is given)")))
    if not entry["interval_notes"]:
        del entry["interval_notes"]
    return entry


def drive_runs_from_fit(spec, u: np.ndarray, runs, load_law: bool = True) -> list[DriveRun]:
    """The drive problem's runs from a hydraulic fit driven by the recorded speed: each
    run's speed record, and as the load the pump's pressure difference (pipe drop
    included) that the fitted hydraulic model gives at the record's instants.

    Parameters
    ----------
    spec : hafo_id.identify.transient.ModelSpec
        The fitted model.
    u : ndarray
        Its fitted point (``FitResult.u``).
    runs : list of RunData
        Runs with a speed input (``prepare_runs(..., speed_input=True)``) and their
        ``measured["motor_speed_rad_s"]``.
    load_law : bool
        Load the drive by the parameter set's torque law (:func:`load_torque_terms`:
        the characterised pump's and motor's drag where the stages gave them); False:
        eq. (2.16) with the nominal ``eta_mech`` whatever the set holds (the
        benchmark's comparison).
    """
    params, effects = spec.realise(u)
    return drive_runs_for(params, effects, 1.0 + spec.sensor(u).get("speed_gain_error", 0.0), runs, load_law)


def load_torque_terms(params, viscosity_m2_s: float | None):
    """The drive's load law for one run, the lift model's shaft load (``circuit/rhs.py``):
    the pump's Coulomb drag, its viscous drag at the run's oil (``b nu / nu_nom``) plus
    the motor's viscous drag, ``f_inf = 1/eta_mech - 1`` and the low-speed pressure
    friction ``f_s``, ``w_s`` of the parameter set (the pump and motor stages' where
    they characterised them, ``diagnose.jobs.characterised_parts``); ``None`` when the
    set has no drag law (then eq. 2.16 with its ``eta_mech``, which the same law with
    zero drag equals).

    At the start of a lift the pump turns slowly under a rising pressure, where its
    pressure-proportional friction is far above the nominal point's (the stand's
    ``f_s exp(-w/w_s)``): a drive loaded by the nominal ``eta_mech`` accelerates too fast
    there, and a current limit fitted to it is biased low."""
    drag = (params.pump_torque_coulomb_Nm, params.pump_torque_viscous_Nm_s_rad,
            params.pump_pressure_friction_stribeck, params.motor_friction_viscous_Nm_s_rad)
    if not any(drag):
        return None
    nu = viscosity_m2_s or params.fluid_viscosity_m2_s
    eta_mech = params.pump_total_efficiency / params.pump_volumetric_efficiency
    return (params.pump_torque_coulomb_Nm,
            params.pump_torque_viscous_Nm_s_rad * nu / params.pump_nominal_viscosity_m2_s
            + params.motor_friction_viscous_Nm_s_rad,
            1.0 / eta_mech - 1.0, params.pump_pressure_friction_stribeck, params.pump_friction_stribeck_speed_rad_s)


def drive_runs_for(params, effects, speed_gain: float, runs, load_law: bool = True) -> list[DriveRun]:
    """:func:`drive_runs_from_fit` for a hydraulic model given as its parameters,
    effects and the speed monitor's gain (e.g. read back from a ``transient.json`` by
    :func:`hafo_id.circuit.model_file.read_model`)."""
    from hafo_id.circuit.simulation import simulate_batch
    from hafo_id.identify.speed_input import smoothed_speed_input

    gain = float(speed_gain)
    sims = simulate_batch([params] * len(runs), [r.experiment for r in runs], [effects or None] * len(runs))
    out = []
    for r, res in zip(runs, sims, strict=True):
        t = r.t_full_s if r.t_full_s is not None else r.t_s
        w = np.asarray(r.measured["motor_speed_rad_s"], dtype=float) / gain
        dp = np.interp(t, res.time_s, res["pump_pressure_difference_Pa"])
        noise = smoothed_speed_input(t, w, r.experiment.command_start_s,
                                     where=f"{r.dataset}/{r.name}").residual_rms_rad_s
        terms = load_torque_terms(params, r.experiment.fluid_viscosity_m2_s) if load_law else None
        out.append(DriveRun.from_series(f"{r.dataset}/{r.name}", t, w, r.experiment.speed_command_rad_s,
                                        r.experiment.command_start_s, dp, max(noise, 1e-3), terms))
    return out


__all__ = ["ARCHITECTURES", "MIN_DELTA_BIC", "DriveFit", "DriveIdentificationError", "DriveRun", "drive_integrator",
           "drive_runs_for", "drive_runs_from_fit", "drive_vector", "fit_drive", "identify_drive", "load_torque_terms",
           "reported_limit", "simulate_drive"]
