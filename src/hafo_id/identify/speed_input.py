"""The recorded pump speed as a smoothed input of the hydraulic model (issue #14).

When a lift record carries the drive's speed monitor (``motor_speed_rpm``), the
hydraulic model can be driven by the speed the pump actually turned at instead of
by the model of the drive (PI speed loop, current limit, supply, eqs 2.11–2.12).
That takes the speed controller, whose real structure a lab rarely knows
(anti-windup, voltage headroom, battery current limit), out of the hydraulic fit:
a flow loss can no longer hide in the controller gains.

The monitor's samples are quantised (e.g. 5 rpm steps) and noisy, and the drive
spins up within tens of milliseconds of the command, so the record is smoothed by
a cubic smoothing spline (scipy's :func:`~scipy.interpolate.make_smoothing_spline`,
penalised second derivative, smoothing chosen by generalised cross-validation):

* before the command the motor is at rest; the input is exactly 0 there;
* from the command on, the spline is fitted to the samples with the point
  ``(t_command, 0)`` pinned by a large weight, so the input starts from rest with
  a corner only at the command instant (a breakpoint of the integrator anyway);
* the spin-up gets its own time scale.  One smoothing parameter for the whole run
  is chosen by GCV mostly from the plateau, and the spin-up (a few samples) then
  counts as noise: on the bundled records the plain spline missed the monitor by
  5.5-8.2 rad/s RMS in the first 150 ms.  So the spline is fitted in a stretched
  time ``φ(t) = (t − t₀) + (k − 1) T (1 − e^{−(t − t₀)/T})``, ``φ' = 1 + (k − 1)
  e^{−(t − t₀)/T}``, with ``T`` the record's own spin-up time (to 63 % of its
  plateau, at least one sample step) and ``k = SPIN_UP_STRETCH``.  A smoothing
  spline is locally a kernel smoother of bandwidth ``(λ / (w ρ))^{1/4}`` (Silverman
  1984, *Ann. Statist.* 12:898; ρ the sample density), which in real time is
  ``φ'^{−3/4}`` of the unstretched one: short at the command, the same on the plateau.

The spline's values and slopes on a uniform grid from the command on, with the
record's median sample step, make the table of :mod:`hafo_id.circuit.recorded_input`;
its cubic Hermite pieces reproduce the spline exactly where the grid holds the
spline's knots (a steadily sampled record whose command falls on a sample) and to
within the spline's fourth-order interpolation error otherwise (clock jitter).

The monitor's gain is uncertain (``calibration.motor_speed.accuracy_rel``, one
standard deviation): the fit carries it as a nuisance with that prior, since a
gain error is otherwise indistinguishable from a flow loss (both scale the
delivered flow ``D_p w``, eq. 2.13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hafo_id.circuit.recorded_input import make_table

#: weight of the pinned rest point relative to one sample
_PIN_WEIGHT = 1e4
#: stretch of the smoothing's time axis at the command, relaxing over the spin-up's
#: time constant (see ``spin_up_warp``): the spline's local bandwidth there is
#: ``100^(-3/4)``, about 1/30, of the plateau's.  On synthetic records with a known
#: speed (the drive model's, a 2 rpm AR monitor noise, 5 rpm steps; five bundled
#: runs, 2026-12-24) the error in the first 150 ms fell from 9.7-24 to 0.85-3.1 rad/s
#: RMS, the plateau's from 0.11-0.80 to 0.10-0.80, and the integrator took 1-22 %
#: fewer steps; 30 did about as well, 300 worse at the fastest spin-ups (its value
#: is not fitted to any benchmark)
SPIN_UP_STRETCH = 100.0


@dataclass(frozen=True)
class SpeedInput:
    """A smoothed speed record on a uniform grid starting at the command.

    Attributes
    ----------
    t_first_s, dt_s : float
        First grid instant (the command) and grid step [s].
    speed_rad_s, slope_rad_s2 : ndarray
        The smoothing spline's value and time derivative at the grid instants.
    residual_rms_rad_s : float
        RMS of record minus spline over the samples after the command (the
        monitor's noise and quantisation as the smoothing saw them).
    """

    t_first_s: float
    dt_s: float
    speed_rad_s: np.ndarray
    slope_rad_s2: np.ndarray
    residual_rms_rad_s: float

    def table(self) -> np.ndarray:
        """The table of :mod:`hafo_id.circuit.recorded_input`."""
        return make_table(self.t_first_s, self.dt_s, self.speed_rad_s, self.slope_rad_s2)

    def at(self, t_s) -> np.ndarray:
        """The input at times ``t_s`` (numpy evaluation of the same Hermite pieces)."""
        from hafo_id.circuit.recorded_input import table_input

        tab = self.table()
        return np.array([table_input(float(t), tab, 0)[0] for t in np.atleast_1d(t_s)])


def smoothed_speed_input(t_s: np.ndarray, speed_rad_s: np.ndarray, command_start_s: float,
                         where: str = "speed record") -> SpeedInput:
    """Smooth a speed-monitor record into a model input (see the module docstring).

    The same smoothing serves any recorded signal that is at rest (0) before the
    command, e.g. a pressure difference that loads the drive (:mod:`hafo_id.identify.drive`).

    Parameters
    ----------
    t_s : ndarray
        Sample instants of the record [s], steadily sampled (clock jitter is fine).
    speed_rad_s : ndarray
        The monitor's reading [rad/s] at those instants.
    command_start_s : float
        Instant of the speed command [s]; the motor is at rest before it.
    where : str
        What the record is (``dataset/run``), for error messages.

    Returns
    -------
    SpeedInput

    Raises
    ------
    ValueError
        Gaps or non-increasing time, non-finite readings, or too few samples after the
        command to smooth.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 2.0, 0.01)
    >>> w = np.where(t >= 0.5, 100.0 * (1 - np.exp(-(t - 0.5) / 0.05)), 0.0)
    >>> si = smoothed_speed_input(t, w, 0.5)
    >>> bool(abs(si.at(1.5)[0] - 100.0) < 0.5)
    True
    """
    from scipy.interpolate import make_smoothing_spline

    t = np.asarray(t_s, dtype=float)
    w = np.asarray(speed_rad_s, dtype=float)
    if t.shape != w.shape or t.ndim != 1:
        raise ValueError(f"{where}: time and speed columns differ in length")
    if not np.all(np.isfinite(w)):
        bad = int(np.argmax(~np.isfinite(w)))
        raise ValueError(f"{where}: speed reading at t = {t[bad]:.3f} s is not a number")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not (dt > 0 and np.all(steps > 0)):
        bad = int(np.argmax(~(steps > 0)))
        raise ValueError(f"{where}: time does not increase at t = {t[bad + 1]:.5f} s (speed record)")
    if np.max(np.abs(steps - dt)) > 0.5 * dt:
        bad = int(np.argmax(np.abs(steps - dt)))
        raise ValueError(f"{where}: the sampling has a gap or burst at t = {t[bad]:.5f} s "
                         f"(step {steps[bad]:.5f} s against the usual {dt:.5f} s); the smoothed speed "
                         "input needs a steadily sampled record")
    # the grid starts at the command; the command need not fall on a sample
    after = t > command_start_s + 1e-12
    if after.sum() < 10:
        raise ValueError(f"{where}: fewer than 10 speed samples after the command at {command_start_s:g} s")
    ts = np.concatenate([[command_start_s], t[after]])
    ws = np.concatenate([[0.0], w[after]])
    weights = np.ones_like(ts)
    weights[0] = _PIN_WEIGHT
    phi, dphi = spin_up_warp(ts, ws, dt)
    spline = make_smoothing_spline(phi(ts), ws, w=weights)
    n = int(math.floor((t[-1] - command_start_s) / dt + 1e-9)) + 1
    grid = command_start_s + dt * np.arange(n)
    values = spline(phi(grid))
    slopes = spline.derivative()(phi(grid)) * dphi(grid)
    resid = w[after] - spline(phi(t[after]))
    return SpeedInput(float(command_start_s), dt, values, slopes, float(np.sqrt(np.mean(resid**2))))


def spin_up_warp(ts: np.ndarray, ws: np.ndarray, dt_s: float, stretch: float | None = None):
    """The stretched time of the smoothing (module docstring): ``(φ, φ')`` as functions
    of real time, from the samples ``ts, ws`` that start with the pinned rest point
    at the command ``ts[0]``.  ``T`` is the time the record takes to 63 % of its
    plateau (the median of its second half), at least ``dt_s``; a record without a
    plateau (it stays at 0) is not stretched.  ``stretch``: ``SPIN_UP_STRETCH`` by
    default."""
    stretch = SPIN_UP_STRETCH if stretch is None else stretch
    t0 = float(ts[0])
    tail = ws[ts >= t0 + 0.5 * (ts[-1] - t0)]
    plateau = float(np.median(tail)) if tail.size else 0.0
    reached = np.abs(ws[1:]) >= 0.632 * abs(plateau)
    if plateau == 0.0 or not np.any(reached) or stretch <= 1.0:
        return (lambda t: np.asarray(t, dtype=float) - t0), (lambda t: np.ones_like(np.asarray(t, dtype=float)))
    T = max(float(ts[1:][np.argmax(reached)] - t0), float(dt_s))
    k1 = float(stretch) - 1.0

    def phi(t):
        x = np.asarray(t, dtype=float) - t0
        return x + k1 * T * -np.expm1(-x / T)

    def dphi(t):
        x = np.asarray(t, dtype=float) - t0
        return 1.0 + k1 * np.exp(-x / T)

    return phi, dphi


__all__ = ["SpeedInput", "smoothed_speed_input", "spin_up_warp"]
