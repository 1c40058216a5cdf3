"""The lift test (thesis §2.5, Fig. 2.8) as an experiment description.

The cylinder hangs vertically with a weight ``load_N`` on the rod, resting on the
extended end stop at zero pressure; the motor is commanded from rest to
``speed_command_rad_s`` at ``command_start_s`` (a step, or a ramp at
``command_ramp_rate_rad_s2``); flow goes to the rod side, the piston retracts and
lifts the weight.  The bench recorded rod pressure and position at 100 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from hafo_id.io.units import LBF_N, RPM_RAD_S

CAP_RELIEFS = ("check_valve", "tank", "blocked")


@dataclass(frozen=True)
class LiftExperiment:
    """One lift test; all fields SI.

    ``cap_relief`` selects the cap-side circuit: ``"check_valve"`` (the prototype,
    Fig 3.8), ``"tank"`` (cap side open to the tank, Fig 3.9) or ``"blocked"``
    (no relief, Fig 3.10).  ``command_ramp_rate_rad_s2 = None`` is a step.
    ``fluid_viscosity_m2_s``: the oil's kinematic viscosity during this run (from its
    recorded temperature, ``components.fluid.viscosity_at_temperature_m2_s``); ``None``
    keeps the parameter set's ``fluid_viscosity_m2_s``.
    ``speed_input``: the recorded pump speed as the model's input, a table of
    :mod:`hafo_id.circuit.recorded_input` (:meth:`hafo_id.identify.speed_input.SpeedInput.table`);
    the drive's model (PI loop, current limit, eqs 2.11-2.12) is then not integrated and
    the pump turns at the recorded speed.  ``None``: the drive follows the command.
    ``output_times_s``: the instants the simulation reports (the integrator's dense
    output there, from the first of them); ``None``: a uniform grid from 0 at
    ``sample_rate_Hz``.  A run fitted to a record reports at the record's own
    (jittered) instants, so its model is never interpolated.
    """

    speed_command_rad_s: float
    load_N: float
    command_start_s: float = 0.5
    duration_s: float = 5.0
    sample_rate_Hz: float = 100.0
    command_ramp_rate_rad_s2: float | None = None
    cap_relief: str = "check_valve"
    fluid_viscosity_m2_s: float | None = None
    speed_input: np.ndarray | None = field(default=None, compare=False, repr=False)
    output_times_s: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("speed_command_rad_s", "load_N", "command_start_s", "duration_s", "sample_rate_Hz"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"LiftExperiment.{name} must be finite, got {v!r}")
        if self.load_N < 0:
            raise ValueError(f"LiftExperiment.load_N must be >= 0 (a weight), got {self.load_N}")
        if self.duration_s <= 0 or self.sample_rate_Hz <= 0:
            raise ValueError("LiftExperiment: duration_s and sample_rate_Hz must be > 0")
        if not 0 <= self.command_start_s < self.duration_s:
            raise ValueError("LiftExperiment: command_start_s must lie in [0, duration_s)")
        if self.command_ramp_rate_rad_s2 is not None and not self.command_ramp_rate_rad_s2 > 0:
            raise ValueError("LiftExperiment: command_ramp_rate_rad_s2 must be > 0 or None")
        if self.fluid_viscosity_m2_s is not None and not (
                math.isfinite(self.fluid_viscosity_m2_s) and self.fluid_viscosity_m2_s > 0):
            raise ValueError("LiftExperiment.fluid_viscosity_m2_s must be finite and > 0 or None, "
                             f"got {self.fluid_viscosity_m2_s!r}")
        if self.cap_relief not in CAP_RELIEFS:
            raise ValueError(f"LiftExperiment.cap_relief must be one of {CAP_RELIEFS}")
        if self.speed_input is not None:
            tab = np.asarray(self.speed_input, dtype=float)
            from hafo_id.circuit.recorded_input import TABLE_HEADER

            if tab.ndim != 1 or tab.size < TABLE_HEADER or tab.size != TABLE_HEADER + 2 * int(tab[2]):
                raise ValueError("LiftExperiment.speed_input must be a recorded-input table "
                                 "[t_first, dt, n, values..., slopes...]")
            if not np.all(np.isfinite(tab)):
                raise ValueError("LiftExperiment.speed_input holds non-finite values")
            object.__setattr__(self, "speed_input", tab)
        if self.output_times_s is not None:
            ts = np.asarray(self.output_times_s, dtype=float)
            if ts.ndim != 1 or ts.size < 2 or not np.all(np.isfinite(ts)):
                raise ValueError("LiftExperiment.output_times_s must be a 1-D array of at least two finite times")
            if ts[0] < 0 or ts[-1] > self.duration_s or np.any(np.diff(ts) <= 0):
                raise ValueError("LiftExperiment.output_times_s must increase strictly within [0, duration_s]")
            object.__setattr__(self, "output_times_s", ts)

    @classmethod
    def from_rpm(cls, speed_command_rpm: float, load_N: float, **kw) -> LiftExperiment:
        return cls(speed_command_rad_s=speed_command_rpm * RPM_RAD_S, load_N=load_N, **kw)

    @classmethod
    def from_test_point(cls, speed_rpm: float, load_lbf: float, **kw) -> LiftExperiment:
        """The thesis's test matrix is in rpm and lbf (800/1400/2000 rpm, 55/80/105 lbf)."""
        return cls(speed_command_rad_s=speed_rpm * RPM_RAD_S, load_N=load_lbf * LBF_N, **kw)

    def replace(self, **kw) -> LiftExperiment:
        return replace(self, **kw)

    @property
    def speed_command_rpm(self) -> float:
        return self.speed_command_rad_s / RPM_RAD_S

    def sample_times_s(self) -> np.ndarray:
        if self.output_times_s is not None:
            return self.output_times_s
        n = int(math.floor(self.duration_s * self.sample_rate_Hz + 1e-9)) + 1
        return np.arange(n) / self.sample_rate_Hz

    def breakpoints_s(self) -> list[float]:
        """Times where the command has a corner (the integrator restarts there)."""
        pts = [self.command_start_s]
        if self.command_ramp_rate_rad_s2 is not None:
            pts.append(self.command_start_s + abs(self.speed_command_rad_s) / self.command_ramp_rate_rad_s2)
        return [t for t in pts if 0.0 < t < self.duration_s]

    def speed_command_at(self, t_s):
        """Commanded speed [rad/s] at times ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        after = t >= self.command_start_s
        if self.command_ramp_rate_rad_s2 is None:
            return np.where(after, self.speed_command_rad_s, 0.0)
        ramp = np.minimum(self.command_ramp_rate_rad_s2 * (t - self.command_start_s), abs(self.speed_command_rad_s))
        return np.where(after, math.copysign(1.0, self.speed_command_rad_s) * ramp, 0.0)
