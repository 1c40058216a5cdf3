"""Transient identification: fit the lift-test model to measured transients.

The model is the component model of ``hafo_id.circuit`` (eqs 2.9-2.22) simulated by
``hafo_id.circuit.simulation``; some of its parameters cannot be seen by the component stages
(the effective bulk modulus of the oil in the assembled circuit, the controller
gains, the cross-piston leakage as a single orifice) and are estimated here from
the transients of the lift runs themselves, with the effects the diagnosis switches
on adding their own parameters.

Residuals compare, per run, the measured piston velocity (the Savitzky-Golay
derivative of the calibrated potentiometer, as ingested) with the *same*
differentiator applied to the simulated position at the measured instants, and the
measured rod pressure with the simulated one; each signal is scaled by its own
spread ``||y - mean(y)||`` so that the objective is a sum of squared NRMSEs
(velocity and pressure weigh alike, runs alike).

Uncertainties: the Gauss-Newton covariance ``s^2 (J^T J)^-1`` scaled by the
integrated autocorrelation time of the residuals (100 Hz residuals of a
mis-specified or filtered model are strongly correlated; treating them as
independent would understate every standard error by ``sqrt(tau)``).  Parameters
whose correlation exceeds 0.95, or whose profile is flat (zero Jacobian column),
are flagged as not identifiable from these data.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import lmfit
import numpy as np

from hafo_id.identify import (
    IdentificationError,
    bound_flag,
    correlation_key,
    fit_block,
    lmfit_name,
    param_entry,
)
from hafo_id.identify.plateaus import integrated_autocorr_time
from hafo_id.io.dataset import Dataset
from hafo_id.io.ingest import differentiate
from hafo_id.parameters.spec import SPEC_BY_NAME
from hafo_id.parameters.vocabulary import INF, Hint, LabPrior, Parameter

log = logging.getLogger(__name__)

#: start of the fitted window relative to the command (s); the rig is at rest before.
PRE_COMMAND_S = 0.1
#: pseudo-effect name of the transducers' calibration parameters (not simulated)
SENSOR = "sensor"


@dataclass
class SimulationCounter:
    """Counts lift-test simulations; pass one to :func:`simulate_runs` / :func:`fit`
    (``n`` grows by one per simulated run)."""

    n: int = 0

    def add(self, k: int) -> None:
        """Count ``k`` more simulations."""
        self.n += int(k)


def _gain_error(name: str, what: str, accuracy_option: str) -> Parameter:
    return Parameter(name, "1", f"calibration gain error of {what}", value=0.0, lower=-1.0, upper=INF,
                     lower_inclusive=False, effect=SENSOR,
                     hint=Hint(0.0, -0.03, 0.03, log=False, prior=LabPrior(accuracy_option)))


#: the transducers' calibration gain errors (nuisance parameters of the fit; a
#: calibrated transducer is good to a fraction of a per cent; left out, a gain error
#: is "explained" by whichever effect shifts the steady pressure).  Their prior is the
#: dataset's stated accuracy (``calibration.<channel>.accuracy_rel``, one standard
#: deviation; ``hafo_id.diagnose.candidates.nuisance_priors``)
SENSOR_PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    _gain_error("pressure_gain_error", "the pressure transducers", "calibration.pressure.accuracy_rel"),
    _gain_error("position_gain_error", "the position transducer", "calibration.position.accuracy_rel"),
    # the speed monitor's gain, when the recorded speed drives the model
    _gain_error("speed_gain_error", "the speed monitor", "calibration.motor_speed.accuracy_rel"),
)}

#: the transient parameters of the baseline (the thesis's model): what the component
#: stages cannot see, from their fit hints in the prototype set (starting points and
#: fit bounds), and the two transducers' gain errors
BASELINE_FREE: tuple[Parameter, ...] = (
    *(SPEC_BY_NAME[name].varied() for name in ("cylinder_leak_area_m2", "fluid_bulk_modulus_Pa",
                                                "controller_kp_V_s_rad", "controller_ki_V_rad")),
    SENSOR_PARAMETERS["pressure_gain_error"].varied(),
    SENSOR_PARAMETERS["position_gain_error"].varied(),
)


#: the directly measured lift-test channels ``RunData.measured`` keeps (SI columns, and
#: the transducers' voltages: a reading on the DAQ's rail is censored)
MEASURED_CHANNELS = ("position_m", "pressure_rod_Pa", "pressure_cap_Pa", "current_A",
                     "motor_speed_rad_s", "position_V", "pressure_V", "pressure_cap_V")


@dataclass
class RunData:
    """One lift run prepared for fitting: experiment, measured instants and signals."""

    dataset: str
    name: str
    experiment: object
    t_s: np.ndarray
    velocity_m_s: np.ndarray
    pressure_Pa: np.ndarray
    speed_command_rpm: float
    load_N: float
    velocity_window_s: float
    #: white-noise level of the calibrated position, from its second differences
    position_noise_m: float = 0.0
    #: every measured instant of the run (the differentiator sees the whole record,
    #: as at ingestion, so that the window's edge is treated alike in both)
    t_full_s: np.ndarray | None = None
    #: the directly measured channels at every instant of ``t_full_s`` (SI columns of
    #: ``MEASURED_CHANNELS`` the record has), for the residual tests of
    #: ``hafo_id.diagnose.residual_tests``
    measured: dict[str, np.ndarray] = field(default_factory=dict)
    # ---- the optional outputs (issue #14 item 1; ``prepare_runs``): absent -> as before
    #: measured drive supply current at ``t_s`` [A] and its uncertainty per sample
    #: (noise, calibration accuracy, the current output's model error; ``current_sigma``)
    current_A: np.ndarray | None = None
    current_sigma_A: np.ndarray | None = None
    #: the output equation of the supply current (the characterised parts)
    current_output: CurrentOutput | None = None
    #: measured cap-side pressure at ``t_s`` [Pa] and its uncertainty per sample
    pressure_cap_Pa: np.ndarray | None = None
    pressure_cap_sigma_Pa: np.ndarray | None = None
    #: the run's mean recorded oil temperature [degC] (its viscosity is in ``experiment``)
    temperature_degC: float | None = None
    #: white-noise level of the rod pressure [Pa]: the yardstick of the extra outputs' weights
    pressure_noise_Pa: float = 0.0
    #: per output (``velocity``, ``pressure_rod``, ``pressure_cap``, ``current``): ``True``
    #: at the instants of ``t_s`` whose reading is not censored by a DAQ rail or the
    #: piston's end stop (:mod:`hafo_id.io.censoring`); an output without an entry is
    #: valid throughout
    valid: dict[str, np.ndarray] = field(default_factory=dict)
    #: when the piston reached its end stop, or the earliest a model may put it there [s]
    #: (``censoring.end_stop_onset_s``, ``censoring.stroke_end_s``), or None
    end_stop_s: float | None = None
    #: per output, a weight per sample of ``t_s`` that multiplies its residual: the
    #: diagnosis's error model (:mod:`hafo_id.diagnose.error_model`); none -> 1
    error_weight: dict[str, np.ndarray] = field(default_factory=dict)

    def uncensored(self, output: str) -> np.ndarray | float:
        """1 where the output's sample counts, 0 where it is censored (``valid``)."""
        m = self.valid.get(output)
        return 1.0 if m is None else m.astype(float)

    def weight(self, output: str) -> np.ndarray | float:
        """The weight of the output's residual per sample in the fit: 0 where the sample
        is censored (``valid``), else the error model's weight (1 without one)."""
        w = self.error_weight.get(output)
        return self.uncensored(output) if w is None else w * self.uncensored(output)

    def n_valid(self, output: str) -> int:
        m = self.valid.get(output)
        return int(self.t_s.size if m is None else np.count_nonzero(m))

    @property
    def outputs(self) -> tuple[str, ...]:
        """The residual blocks of the run, in order: velocity, rod pressure, then the
        optional outputs it has (``current``, ``pressure_cap``)."""
        extra = (("current",) if self.current_A is not None else ()) + (
            ("pressure_cap",) if self.pressure_cap_Pa is not None else ())
        return ("velocity", "pressure_rod", *extra)

    @property
    def n_residuals(self) -> int:
        """Rows of the run's data residuals (``residual_vector``): one per sample and output."""
        return len(self.outputs) * self.t_s.size

    @property
    def n_informative(self) -> int:
        """Data residuals that carry information: the uncensored samples of every output
        (``n_residuals`` when no reading is on a rail)."""
        return sum(self.n_valid(o) for o in self.outputs)

    @property
    def extra_weight(self) -> float:
        """Weight of an extra output's residual in units of its own uncertainty: the rod
        pressure's white noise over its scale, so that a residual at its uncertainty
        weighs as much as a rod-pressure residual at the pressure's noise."""
        return max(self.pressure_noise_Pa, PRESSURE_NOISE_FLOOR_PA) / self.p_scale

    @property
    def v_scale(self) -> float:
        """Spread of the uncensored velocity (its norm about its mean)."""
        return _spread(self.velocity_m_s, self.valid.get("velocity"))

    @property
    def p_scale(self) -> float:
        """Spread of the uncensored rod pressure (its norm about its mean)."""
        return _spread(self.pressure_Pa, self.valid.get("pressure_rod"))


def _spread(y: np.ndarray, valid: np.ndarray | None) -> float:
    y = y if valid is None or not valid.any() else y[valid]
    return max(float(np.linalg.norm(y - y.mean())), 1e-12)


def prepare_runs(datasets: list[Dataset], velocity_window_s: float = 0.25,
                 current_output: CurrentOutput | None = None, speed_input: bool = False) -> list[RunData]:
    """Lift runs of the datasets as ``RunData`` (the fitted window starts just before
    the command).

    The optional channels a run has (issue #14 item 1; ``_optional_channels``): its
    mean ``temperature_degC`` sets its oil's viscosity (``components.fluid``); a
    ``pressure_cap_Pa`` is an output; a ``current_A`` is an output when
    ``current_output`` (the characterised parts' :class:`CurrentOutput`) is given.
    A run without them is prepared as before.  With ``speed_input``, a run's recorded
    ``motor_speed_rad_s`` (the drive's speed monitor) is smoothed into the model's
    input (:mod:`hafo_id.identify.speed_input`): the pump turns at the recorded speed
    and the drive's model leaves the hydraulic fit.
    """
    from hafo_id.circuit import LiftExperiment

    out = []
    for ds in datasets:
        if ds.kind != "lift_test":
            raise IdentificationError(f"dataset {ds.id} is a {ds.kind} dataset, not a lift test")
        for run in ds.runs:
            f = run.frame
            m = run.meta_si
            t = f["time_s"].to_numpy(float)
            start = float(m["command_start_s"])
            keep = t >= start - PRE_COMMAND_S
            if keep.sum() < 50:
                raise IdentificationError(f"{ds.id}/{run.name}: fewer than 50 samples after the command")
            dt = float(np.median(np.diff(t)))
            exp = LiftExperiment(speed_command_rad_s=float(m["speed_command_rad_s"]),
                                 load_N=float(m["load_N"]), command_start_s=start,
                                 duration_s=float(t[-1]) + dt, sample_rate_Hz=1.0 / dt,
                                 # the model reports at the record's own, jittered instants
                                 # (the integrator's dense output): interpolated from a grid
                                 # of the record's 100 Hz, a 2000 rpm pressure rise would be
                                 # wrong by up to ~90 kPa for a 3 ms offset
                                 output_times_s=t,
                                 fluid_viscosity_m2_s=run_viscosity_m2_s(ds, run))
            if speed_input and "motor_speed_rad_s" in f:
                from hafo_id.identify.speed_input import smoothed_speed_input

                try:
                    si = smoothed_speed_input(t, f["motor_speed_rad_s"].to_numpy(float), start,
                                              where=f"{ds.id}/{run.name}")
                except ValueError as err:
                    raise IdentificationError(str(err)) from None
                exp = exp.replace(speed_input=si.table())
            x = f["position_m"].to_numpy(float)[keep]
            sigma_x = _robust_sigma(np.diff(x, 2)) / math.sqrt(6.0) if x.size > 3 else 0.0
            out.append(RunData(ds.id, run.name, exp, t[keep], f["velocity_m_s"].to_numpy(float)[keep],
                               f["pressure_rod_Pa"].to_numpy(float)[keep],
                               float(m["speed_command_rad_s"]) * 30 / math.pi, float(m["load_N"]),
                               velocity_window_s, sigma_x, t,
                               {c: f[c].to_numpy(float) for c in MEASURED_CHANNELS if c in f}))
            _optional_channels(out[-1], ds, f, keep, current_output)
            out[-1].valid, out[-1].end_stop_s = censored_outputs(
                f, keep, velocity_window_s, out[-1].outputs, start,
                (ds.metadata_si.get("cylinder") or {}).get("stroke_m"))
    if not out:
        raise IdentificationError("no lift runs to fit")
    return out


@dataclass
class ModelSpec:
    """Base parameters, fixed effects, and the parameters the fit varies."""

    base: object  # hafo_id.parameters.Parameters
    effects: dict[str, dict[str, float]] = field(default_factory=dict)
    free: tuple[Parameter, ...] = BASELINE_FREE
    #: the integrator's relative tolerance in the fit's simulations
    #: (:func:`solver_tolerance` chooses it from the data's noise)
    rtol: float = 1e-6

    def values(self, u: np.ndarray) -> dict[str, float]:
        return {fp.key: fp.from_u(float(x)) for fp, x in zip(self.free, u, strict=True)}

    def u0(self) -> np.ndarray:
        return np.array([fp.to_u(fp.value) for fp in self.free])

    def realise(self, u: np.ndarray):
        """(Parameters, effects spec) for a point of the fit."""
        model_changes, effects = {}, {k: dict(v) for k, v in self.effects.items()}
        for fp, x in zip(self.free, u, strict=True):
            v = fp.from_u(float(x))
            if fp.effect is None:
                model_changes[fp.name] = v
            elif fp.effect != SENSOR:
                effects.setdefault(fp.effect, {})[fp.name] = v
        return self.base.replace(**model_changes), effects

    def sensor(self, u: np.ndarray) -> dict[str, float]:
        """Calibration gain errors at a point of the fit (0 when not fitted)."""
        out = {"pressure_gain_error": 0.0, "position_gain_error": 0.0, "speed_gain_error": 0.0}
        for fp, x in zip(self.free, u, strict=True):
            if fp.effect == SENSOR:
                out[fp.name] = fp.from_u(float(x))
        return out

    def with_values(self, values: dict[str, float]) -> ModelSpec:
        free = tuple(
            dataclasses.replace(fp, value=float(np.clip(values.get(fp.key, fp.value), fp.lower, fp.upper)))
            for fp in self.free
        )
        return ModelSpec(self.base, self.effects, free, self.rtol)

    def with_priors(self, priors: dict[str, tuple[float, float]]) -> ModelSpec:
        """The same spec with ``priors`` (key -> (mean, sd)) on the named free parameters."""
        free = tuple(fp.with_prior(priors.get(fp.key, fp.hint.prior)) for fp in self.free)
        return ModelSpec(self.base, self.effects, free, self.rtol)


#: the PI gains of each drive architecture (``drive_current_mode`` 0 / 1; components/motor.py)
DRIVE_GAINS = {"voltage": ("controller_kp_V_s_rad", "controller_ki_V_rad"),
               "current": ("controller_kp_A_s_rad", "controller_ki_A_rad")}


def drive_architecture(spec: ModelSpec) -> str:
    """``"current"`` when the spec's drive is the cascade (``drive_current_mode`` 1),
    else ``"voltage"`` (the thesis's PI commanding the voltage)."""
    return "current" if float(getattr(spec.base, "drive_current_mode", 0.0)) > 0.5 else "voltage"


def with_drive_architecture(spec: ModelSpec, architecture: str) -> ModelSpec | None:
    """The same model with the other drive architecture: ``drive_current_mode`` set and
    the free PI gains swapped for that architecture's (from their fit hints; the two
    sets' units differ, V s/rad and V/rad against A s/rad and A/rad).  ``None`` when the
    spec fits no PI gain (the recorded speed drives the pump: the drive is not in the
    hydraulic fit)."""
    if architecture not in DRIVE_GAINS:
        raise ValueError(f"unknown drive architecture {architecture!r} (one of {sorted(DRIVE_GAINS)})")
    other = DRIVE_GAINS["current" if architecture == "voltage" else "voltage"]
    if not any(fp.name in other + DRIVE_GAINS[architecture] for fp in spec.free):
        return None
    swap = dict(zip(other, DRIVE_GAINS[architecture], strict=True))
    free = tuple(SPEC_BY_NAME[swap[fp.name]].varied() if fp.name in swap else fp for fp in spec.free)
    base = spec.base.replace(drive_current_mode=1.0 if architecture == "current" else 0.0)
    return ModelSpec(base, spec.effects, free, spec.rtol)


def simulated_grid(spec: ModelSpec, u_list: list[np.ndarray], runs: list[RunData], n_jobs: int = 2,
                   counter: SimulationCounter | None = None):
    """The runs simulated at each point of ``u_list``, as the fit compares them: per
    point a row, per run ``(result, velocity, pressure)`` -- the simulation result, its
    velocity through the fit's differentiator and its rod pressure at the measured
    instants, with the point's sensor gains (the speed monitor's acting on the
    recorded-speed input) -- or ``None`` where the solver failed.  ``counter`` (if
    given) counts the simulations."""
    from hafo_id.circuit.simulation import simulate_batch

    plist, elist, xlist = [], [], []
    for u in u_list:
        params, effects = spec.realise(u)
        speed_gain = 1.0 + spec.sensor(u)["speed_gain_error"]
        for r in runs:
            plist.append(params)
            elist.append(effects or None)
            xlist.append(_speed_read_with_gain(r.experiment, speed_gain))
    # the supply current is a derived signal: computed in the batch's threads
    signals = any(r.current_A is not None for r in runs)
    results = simulate_batch(plist, xlist, elist, rtol=spec.rtol, n_jobs=n_jobs, raise_on_error=False,
                             signals=signals)
    if counter is not None:
        counter.add(len(results))
    out = []
    k = 0
    for u in u_list:
        gains = spec.sensor(u)
        gp, gx = 1.0 + gains["pressure_gain_error"], 1.0 + gains["position_gain_error"]
        row = []
        for r in runs:
            res = results[k]
            k += 1
            if isinstance(res, Exception):
                row.append(None)
                continue
            ts = res.time_s
            tf = r.t_full_s if r.t_full_s is not None else r.t_s
            x = np.interp(tf, ts, res.states[:, 5])
            v = gx * differentiate(tf, x, r.velocity_window_s)[tf.size - r.t_s.size:]
            p = gp * np.interp(r.t_s, ts, res.states[:, 3])
            row.append((res, v, p))
        out.append(row)
    return out


def simulate_runs(spec: ModelSpec, u_list: list[np.ndarray], runs: list[RunData], n_jobs: int = 2,
                  counter: SimulationCounter | None = None):
    """Simulated (velocity, pressure) at the measured instants, for each point in
    ``u_list`` and each run; ``None`` where the solver failed.  ``counter`` (if
    given) counts the simulations.  Each pair is a :class:`SimulatedRun`, whose
    ``extra`` holds the run's optional outputs (``current_A``, ``pressure_cap_Pa``)."""
    grid = simulated_grid(spec, u_list, runs, n_jobs, counter)
    return [[None if c is None else SimulatedRun(c[1], c[2], _extra_outputs(c[0], r))
             for c, r in zip(row, runs, strict=True)] for row in grid]


def _speed_read_with_gain(experiment, gain: float):
    """The experiment with its recorded speed input corrected for the monitor's gain
    (reading = gain x true speed); unchanged without an input or at gain 1."""
    tab = experiment.speed_input
    if tab is None or gain == 1.0:
        return experiment
    if not (math.isfinite(gain) and gain > 0):
        raise ValueError(f"speed monitor gain {gain!r} is not a positive number")
    tab = tab.copy()
    tab[3:] /= gain  # values and slopes (after the 3-entry header)
    # a copy of the validated experiment with the rescaled table (same shape, finite): one
    # per run and simulation, so the dataclass's validation is not repeated
    out = copy.copy(experiment)
    object.__setattr__(out, "speed_input", tab)
    return out


def residual_vector(sim_row, runs: list[RunData]) -> np.ndarray:
    """The scaled residuals of the runs, one block per output (``RunData.outputs``):
    velocity and rod pressure over their spread (``v_scale``, ``p_scale``); an extra
    output over its uncertainty per sample times ``RunData.extra_weight``.  A sample
    censored by a DAQ rail (``RunData.valid``) is 0.  A failed simulation's blocks are
    a large constant."""
    parts = []
    for sim, r in zip(sim_row, runs, strict=True):
        if sim is None:
            n = r.t_s.size
            parts += [np.full(n, 1.0 / math.sqrt(n) * 10) for _ in r.outputs]
            continue
        v, p = sim
        parts.append((v - r.velocity_m_s) / r.v_scale * r.weight("velocity"))
        parts.append((p - r.pressure_Pa) / r.p_scale * r.weight("pressure_rod"))
        extra = getattr(sim, "extra", {})
        if r.current_A is not None:
            parts.append((extra["current_A"] - r.current_A) / r.current_sigma_A * r.extra_weight
                         * r.weight("current"))
        if r.pressure_cap_Pa is not None:
            parts.append((extra["pressure_cap_Pa"] - r.pressure_cap_Pa) / r.pressure_cap_sigma_Pa
                         * r.extra_weight * r.weight("pressure_cap"))
    return np.concatenate(parts)


@dataclass
class FitResult:
    spec: ModelSpec
    u: np.ndarray
    values: dict[str, float]
    stderr: dict[str, float | None]
    correlations: dict[str, float]
    flags: list[str]
    success: bool
    nfev: int
    chisqr: float
    n_data: int
    n_eff: float
    tau_int: float
    aic: float
    bic: float
    elapsed_s: float
    message: str
    #: lift-test simulations the fit ran
    n_simulations: int = 0
    #: scale ``w`` of the priors' penalty residuals in the fit's objective (0: no prior);
    #: ``penalised_residuals`` with it reproduces the objective (``identify.profile``)
    prior_weight: float = 0.0

    #: ``{key: "lower" | "upper"}``: the free parameters that ended on a bound
    on_bound: dict[str, str] = field(default_factory=dict)
    #: the MAP objective's residuals (data rows, then the priors' rows) and their
    #: Jacobian in the fitted coordinates at ``u`` (the diagnosis's fold refits start there)
    residuals: np.ndarray | None = field(default=None, repr=False)
    jacobian: np.ndarray | None = field(default=None, repr=False)

    @property
    def bound_flags(self) -> dict[str, str]:
        """``{key: flag}`` of the parameters on a bound, in the one wording
        (:func:`hafo_id.identify.bound_flag`; the same text is in ``flags``)."""
        fps = {fp.key: fp for fp in self.spec.free}
        out = {}
        for k, side in self.on_bound.items():
            fp = fps[k]
            out[k] = bound_flag(k, side, fp.lower if side == "lower" else fp.upper, fp.unit)
        return out

    def parameters_doc(self) -> dict:
        """The parameter entries (:func:`hafo_id.identify.param_entry`) of the free
        parameters, keyed as in the model (``<effect>.<parameter>`` for an effect's);
        one on a bound carries ``on_bound``."""
        units = {fp.key: fp.unit for fp in self.spec.free}
        return {k: param_entry(v, self.stderr.get(k), units[k],
                               **({"on_bound": self.on_bound[k]} if k in self.on_bound else {}))
                for k, v in self.values.items()}

    def fit_doc(self) -> dict:
        """The ``fit`` block (:func:`hafo_id.identify.fit_block`), with the effective
        number of data ``n_eff``, the residuals' ``tau_int`` and ``elapsed_s``."""
        k = len(self.values)
        return fit_block(
            "lmfit least_squares (trust region reflective) on scaled velocity and pressure "
            "residuals; covariance scaled by the residuals' integrated autocorrelation time",
            success=self.success, nfev=self.nfev, chisqr=self.chisqr,
            redchi=self.chisqr / max(self.n_data - k, 1), aic=self.aic, bic=self.bic,
            n_data=self.n_data, n_varys=k, message=self.message, correlations=self.correlations,
            on_bound=self.on_bound, n_eff=self.n_eff, tau_int=self.tau_int,
            elapsed_s=self.elapsed_s)


@dataclass
class _FitOutcome:
    """Best point of the least-squares run: coordinates, residuals, Jacobian, status."""

    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    success: bool
    message: str


def pooled_tau(r: np.ndarray, runs: list[RunData]) -> float:
    """Integrated autocorrelation time of the data residuals ``r`` (the blocks of
    each run's ``outputs``, in order; rows after them are ignored): the median over
    the blocks, at least 1."""
    taus, off = [], 0
    for run in runs:
        m = run.t_s.size
        for o in run.outputs:
            block = r[off:off + m]
            valid = run.valid.get(o)
            taus.append(integrated_autocorr_time(block if valid is None else block[valid]))
            off += m
    return float(max(1.0, np.median(taus)))


def _prior_weight(r0: np.ndarray, runs: list[RunData]) -> float:
    """Scale of a prior's penalty residual against the data residuals:
    ``sqrt(s^2 tau)``, the data residuals' variance per sample times their integrated
    autocorrelation time (``N / tau`` of them are independent), at the fit's start.
    A penalty ``w (x - mu) / sd`` then weighs the prior as one Gaussian observation
    against the data's Gaussian likelihood (MAP).  The variance is over the
    informative rows: a sample censored by a DAQ rail is a 0 row and carries nothing."""
    n = max(sum(r.n_informative for r in runs), 1)
    return math.sqrt(max(float(r0 @ r0) / n, 1e-30) * pooled_tau(r0, runs))


def prior_weight_at(result: FitResult, runs: list[RunData]) -> float:
    """``_prior_weight`` at a fit's optimum: ``sqrt(s^2 tau)`` of its data residuals,
    ``s^2`` over the informative rows (a censored row is 0 and carries nothing)."""
    n_rows = sum(r.n_residuals for r in runs)
    return _prior_weight(np.asarray(result.residuals[:n_rows], dtype=float), runs)


def prior_residuals(spec: ModelSpec, u: np.ndarray, weight: float) -> np.ndarray:
    """Penalty residuals ``w (x - mu) / sd`` of the free parameters that carry a prior."""
    out = [weight * (fp.from_u(float(x)) - fp.hint.prior[0]) / fp.hint.prior[1]
           for fp, x in zip(spec.free, u, strict=True) if fp.hint.prior is not None]
    return np.asarray(out, dtype=float)


def penalised_residuals(spec: ModelSpec, runs: list[RunData], u_list: list[np.ndarray], weight: float,
                        n_jobs: int = 2, counter: SimulationCounter | None = None) -> list[np.ndarray]:
    """Residual vectors of the fit's (MAP) objective at each point of ``u_list``: the
    scaled data residuals (``residual_vector``), then the priors' penalty rows
    (``prior_residuals`` with ``weight``, a ``FitResult.prior_weight``)."""
    sims = simulate_runs(spec, list(u_list), runs, n_jobs, counter)
    return [_with_priors(spec, u, residual_vector(row, runs), weight)
            for u, row in zip(u_list, sims, strict=True)]


def _with_priors(spec: ModelSpec, u: np.ndarray, r_data: np.ndarray, weight: float) -> np.ndarray:
    if not any(fp.hint.prior is not None for fp in spec.free):
        return r_data
    return np.concatenate([r_data, prior_residuals(spec, u, weight)])


#: the integrator tolerances :func:`solver_tolerance` chooses from, loosest first
FIT_RTOLS = (1e-6, 1e-7, 1e-8)
#: the most the integrator's error may move the objective, in units of the residual
#: variance times its autocorrelation time (the profiles' unit: an interval's
#: threshold is 3.84 of them)
MAX_SOLVER_ERROR_S2TAU = 0.1


def solver_tolerance(result, runs: list[RunData], n_jobs: int = 2, counter: SimulationCounter | None = None,
                     tolerances: tuple[float, ...] = FIT_RTOLS,
                     max_error_s2tau: float = MAX_SOLVER_ERROR_S2TAU, step_sd: float = 0.5) -> tuple[float, dict]:
    """The loosest integrator tolerance at which the objective near ``result`` is the
    data's, not the integrator's: ``(rtol, doc)``.

    An adaptive integrator's error changes with its step sequence, and the step
    sequence changes in jumps as the parameters move, so the objective carries a rough
    "noise" of the size of the integrator's error.  Where the records are precise (a
    residual variance ``s^2`` of 3e-5 on a plant scenario against 1.4e-3 on the bundled
    lift test) and a switching effect is in the model (a check valve that regulates),
    that noise at ``rtol = 1e-6`` is 0.6-0.7 ``s^2 tau`` RMS along a parameter: the fit
    stops in a dip of it (its own restart does not move it), and a profile's many
    evaluations find points lower by more than an interval's threshold.

    So the objective is evaluated at ``result.u`` and at ``±step_sd`` standard errors
    along each fitted coordinate, at each tolerance; the integrator's part of it at a
    tolerance is its difference from the tightest's.  Its spread over the points (its
    mean, a bias common to all, moves no optimum) is the noise; the loosest tolerance
    whose noise is within ``max_error_s2tau`` is taken (the tightest when none is).

    Returns
    -------
    rtol : float
    doc : dict
        ``{"rtol", "noise_s2tau": {rtol: spread / s^2 tau}, "bias_s2tau": {rtol: mean /
        s^2 tau}, "max_error_s2tau", "s2tau", "n_points"}``.
    """
    import dataclasses as _dc

    u0 = np.asarray(result.u, dtype=float)
    dof = max(result.n_data - len(result.values), 1)
    s2tau = float(result.chisqr) / dof * max(float(result.tau_int), 1.0)
    pts = [u0]
    J = None if result.jacobian is None else np.asarray(result.jacobian, dtype=float)
    if J is not None and J.shape[1] == u0.size:
        try:
            sd = np.sqrt(np.clip(np.diag(np.linalg.pinv(J.T @ J)) * s2tau, 0.0, None))
        except np.linalg.LinAlgError:
            sd = np.zeros(u0.size)
        lo, hi = np.array([fp.bounds_u() for fp in result.spec.free]).T
        for k in range(u0.size):
            for sign in (-1.0, 1.0):
                if sd[k] > 0:
                    u = u0.copy()
                    u[k] = float(np.clip(u[k] + sign * step_sd * sd[k], lo[k], hi[k]))
                    pts.append(u)
    S = {}
    for rtol in tolerances:
        spec = _dc.replace(result.spec, rtol=float(rtol))
        rows = simulate_runs(spec, pts, runs, n_jobs, counter)
        S[rtol] = np.array([float(np.sum(residual_vector(row, runs) ** 2)) for row in rows])
    ref = S[tolerances[-1]]
    noise = {rtol: float(np.std(S[rtol] - ref)) / s2tau for rtol in tolerances}
    bias = {rtol: float(np.mean(S[rtol] - ref)) / s2tau for rtol in tolerances}
    chosen = next((t for t in tolerances[:-1] if noise[t] <= max_error_s2tau), tolerances[-1])
    return float(chosen), {
        "rtol": float(chosen), "max_error_s2tau": max_error_s2tau, "s2tau": s2tau, "n_points": len(pts),
        "noise_s2tau": {f"{k:g}": v for k, v in noise.items()},
        "bias_s2tau": {f"{k:g}": v for k, v in bias.items()}}


#: forward-difference step of the fit's Jacobian, in the fitted coordinates (log of
#: positive quantities: a relative step); read at each call
FD_STEP_U = 1e-3


def fit(spec: ModelSpec, runs: list[RunData], max_nfev: int = 40, n_jobs: int = 2,
        progress=None, simulations: SimulationCounter | None = None,
        prior_weight: float | None = None) -> FitResult:
    """Least-squares fit of ``spec.free`` to ``runs`` (see module docstring).

    The lift model (eqs 2.9-2.22 of the reference thesis) is simulated for every run
    and compared on the piston velocity and the rod pressure, each scaled by its
    spread; lmfit's trust-region reflective least squares varies the fitted
    coordinates (log of positive quantities), its parameters named after the model's
    keys (:func:`hafo_id.identify.lmfit_name`).  Free parameters with a ``prior`` are
    fitted MAP: the priors' penalty residuals (``prior_residuals``, weighed by
    ``_prior_weight``) are appended to the data residuals, and ``chisqr``, the
    information criteria and the covariance are those of the penalised objective (the
    covariance is then the Laplace posterior's).

    Parameters
    ----------
    spec : ModelSpec
        Base parameters, fixed effects and the free parameters with their starting
        values, bounds and priors.
    runs : list of RunData
        The lift runs to fit (:func:`prepare_runs`).
    max_nfev : int
        Budget of residual evaluations; a fit that uses it up takes the best point
        evaluated and is flagged as not converged.
    n_jobs : int
        Processes for the simulations (1: in this process).
    progress : callable, optional
        Called as ``progress(evaluations, chisqr)`` at every Jacobian.
    simulations : SimulationCounter, optional
        Advanced by the lift-test simulations the fit runs.
    prior_weight : float, optional
        The priors' penalty weight (``FitResult.prior_weight`` of another fit).  Fits
        whose objectives are compared (a model and its candidates, their folds) must
        weigh the priors alike; by default the weight is ``_prior_weight`` at this
        fit's start.

    Returns
    -------
    FitResult
        Values, standard errors (covariance scaled by the residuals' integrated
        autocorrelation time), correlations (keys ``"a~b"``), the parameters on a
        bound (``on_bound``), flags, and the statistics of the ``fit`` block
        (:meth:`FitResult.fit_doc`); ``n_simulations`` counts the simulations.

    Raises
    ------
    ValueError
        A free parameter's key cannot be named in lmfit (it contains ``"__"``).

    Examples
    --------
    Recover the oil's effective bulk modulus from a noise-free simulated lift run:

    >>> from hafo_id.circuit import LiftExperiment, simulate
    >>> from hafo_id.io.ingest import differentiate
    >>> from hafo_id.parameters import load_parameters
    >>> truth = load_parameters("prototype", {"fluid_bulk_modulus_Pa": 1.2e9})
    >>> lift = LiftExperiment.from_test_point(1400, 80, duration_s=1.0, command_start_s=0.1)
    >>> sim = simulate(truth, lift)
    >>> t = sim.time_s
    >>> run = RunData("synthetic", "s1400_l080", lift, t, differentiate(t, sim["position_m"], 0.25),
    ...               sim["pressure_rod_Pa"], 1400.0, lift.load_N, 0.25, 0.0, t)
    >>> from hafo_id.parameters import SPEC_BY_NAME
    >>> start = SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.6e9)
    >>> result = fit(ModelSpec(load_parameters("prototype"), {}, (start,)), [run], n_jobs=1)
    >>> round(result.values["fluid_bulk_modulus_Pa"] / 1e9, 3), result.success, result.on_bound
    (1.2, True, {})
    """
    t0 = time.perf_counter()
    n_sims = SimulationCounter()
    lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
    u0 = np.clip(spec.u0(), lo + 1e-9, hi - 1e-9)
    cache: dict[bytes, np.ndarray] = {}
    counter = {"n": 0}
    has_prior = any(fp.hint.prior is not None for fp in spec.free)
    weight = 0.0

    def full(u, r_data):
        return _with_priors(spec, u, r_data, weight)

    if has_prior:
        r_start = residual_vector(simulate_runs(spec, [u0], runs, n_jobs, n_sims)[0], runs)
        counter["n"] += 1
        weight = float(prior_weight) if prior_weight else _prior_weight(r_start, runs)
        cache[np.asarray(u0).tobytes()] = full(u0, r_start)

    def fun(u):
        key = np.asarray(u).tobytes()
        if key not in cache:
            cache[key] = full(u, residual_vector(simulate_runs(spec, [u], runs, n_jobs, n_sims)[0], runs))
            counter["n"] += 1
        return cache[key]

    def jac(u):
        h = np.full(u.size, FD_STEP_U)  # forward-difference step in the fitted (log/linear) units
        pts = []
        for j in range(u.size):
            uj = u.copy()
            step = h[j] if u[j] + h[j] <= hi[j] else -h[j]
            uj[j] += step
            pts.append((uj, step))
        sims = simulate_runs(spec, [p for p, _ in pts], runs, n_jobs, n_sims)
        f0 = fun(u)
        J = np.empty((f0.size, u.size))
        for j, ((uj, step), row) in enumerate(zip(pts, sims, strict=True)):
            J[:, j] = (full(uj, residual_vector(row, runs)) - f0) / step
        counter["n"] += u.size
        if progress:
            progress(counter["n"], float(f0 @ f0))
        return J

    # lmfit drives scipy's trust-region reflective least squares; the parameters are
    # the fitted coordinates u (log of positive quantities), named after the model's
    # keys (``lmfit_name``: the dots of effect keys become "__").  lmfit's budget counts
    # residual evaluations and ends the fit by aborting: the best point evaluated (for
    # trf, the last accepted iterate) is then taken, with its Jacobian.
    names = [lmfit_name(fp.key) for fp in spec.free]
    params = lmfit.Parameters()
    for name, x0, a, b in zip(names, u0, lo, hi, strict=True):
        params.add(name, value=float(x0), min=float(a), max=float(b))

    def as_u(p) -> np.ndarray:
        return np.array([p[name].value for name in names])

    mini = lmfit.Minimizer(lambda p: fun(as_u(p)), params, max_nfev=max_nfev, calc_covar=False)
    out = mini.minimize(method="least_squares", Dfun=lambda p: jac(as_u(p)), x_scale="jac",
                        xtol=1e-6, ftol=1e-8, gtol=1e-8)
    best_key = min(cache, key=lambda k: float(cache[k] @ cache[k]))
    u_best = np.frombuffer(best_key, dtype=float).copy()
    aborted = bool(getattr(out, "aborted", False))
    J_final = getattr(out, "jac", None)
    x_out = np.atleast_1d(getattr(out, "x", u_best))
    if aborted or J_final is None or not np.array_equal(x_out, u_best):
        J_final = jac(u_best)
    res = _FitOutcome(u_best, cache[best_key], J_final, bool(out.success) and not aborted,
                      f"evaluation budget ({max_nfev}) used up" if aborted else str(out.message))
    r = res.fun
    n_rows = sum(run.n_residuals for run in runs)  # data rows (the priors' penalty rows follow)
    n = sum(run.n_informative for run in runs)  # the rows a censored reading leaves informative
    chisqr = float(r @ r)
    tau = pooled_tau(r, runs)  # autocorrelation of the residuals, per signal block, pooled
    n_eff = n / tau
    k = res.x.size
    values = spec.values(res.x)
    flags: list[str] = []
    stderr: dict[str, float | None] = dict.fromkeys(values)
    corr: dict[str, float] = {}
    J = res.jac
    dof = max(n - k, 1)
    s2 = float(r[:n_rows] @ r[:n_rows]) / dof
    flat = [fp.key for fp, col in zip(spec.free, J.T, strict=True) if not np.any(np.abs(col) > 1e-12)]
    for key in flat:
        flags.append(f"{key}: flat profile (the data do not depend on it); not identifiable")
    # the covariance of the parameters the data do depend on (a flat column would make
    # J^T J singular and take every other standard error with it)
    live = [j for j, fp in enumerate(spec.free) if fp.key not in flat]
    try:
        Jl = J[:, live]
        cov_u = np.linalg.inv(Jl.T @ Jl) * s2 * tau
        if not np.all(np.isfinite(cov_u)) or np.any(np.diag(cov_u) < 0):
            raise np.linalg.LinAlgError("non-finite covariance")
        sd_u = np.sqrt(np.diag(cov_u))
        for j, sdu in zip(live, sd_u, strict=True):
            fp, x = spec.free[j], res.x[j]
            stderr[fp.key] = float(fp.from_u(x) * sdu) if fp.hint.log else float(sdu)
        cn = cov_u / np.outer(sd_u, sd_u)
        keys = [spec.free[j].key for j in live]
        for i in range(len(live)):
            for j in range(i + 1, len(live)):
                c = float(cn[i, j])
                corr[correlation_key(keys[i], keys[j])] = c
                if abs(c) > 0.95:
                    flags.append(f"{keys[i]} and {keys[j]} correlated ({c:+.3f}): not separately identifiable")
    except np.linalg.LinAlgError:
        flags.append("covariance singular: standard errors not estimated")
    on_bound: dict[str, str] = {}
    for fp, x in zip(spec.free, res.x, strict=True):
        a, b = fp.bounds_u()
        if min(x - a, b - x) < 1e-6 * max(1.0, abs(b - a)):
            side = "lower" if x - a <= b - x else "upper"
            on_bound[fp.key] = side
            bound = fp.lower if side == "lower" else fp.upper
            flags.append(bound_flag(fp.key, side, bound, fp.unit))
        if fp.hint.prior is not None:
            mean, sd = fp.hint.prior
            z = (fp.from_u(x) - mean) / sd
            if abs(z) > 3.0:
                flags.append(f"{fp.key} is {z:+.1f} prior standard deviations from what the lab states "
                             f"({mean:.4g} +- {sd:.3g} {fp.unit})")
    if not res.success:
        flags.append(f"fit did not converge: {res.message}")
    loglike_term = n_eff * math.log(max(chisqr / n, 1e-300))
    aic = loglike_term + 2 * k
    bic = loglike_term + k * math.log(n_eff)
    if simulations is not None:
        simulations.add(n_sims.n)
    return FitResult(spec.with_values(values), res.x, values, stderr, corr, flags, bool(res.success),
                     counter["n"], chisqr, n, n_eff, tau, aic, bic, time.perf_counter() - t0,
                     str(res.message), n_sims.n, prior_weight=weight, on_bound=on_bound,
                     residuals=np.asarray(res.fun, dtype=float), jacobian=np.asarray(res.jac, dtype=float))


# ----------------------------------------------------------------------------- optional outputs

#: floor of the rod pressure's white-noise level in the extra outputs' weight [Pa]
#: (a noise-free synthetic record would otherwise give them no weight at all)
PRESSURE_NOISE_FLOOR_PA = 1.0


class SimulatedRun(tuple):
    """A run's simulated ``(velocity, rod pressure)`` at the measured instants (it
    unpacks as the pair), with ``extra``: the optional outputs the run is compared on
    (``current_A``, ``pressure_cap_Pa``)."""

    extra: dict

    def __new__(cls, velocity, pressure, extra: dict | None = None):
        obj = super().__new__(cls, (velocity, pressure))
        obj.extra = dict(extra or {})
        return obj


@dataclass(frozen=True)
class CurrentOutput:
    """The drive's supply current as an output of the lift model (issue #14 item 1).

    The lift model's shaft carries the motor's drag (eq. 2.12's Coulomb term plus the
    motor stage's viscous drag) and the pump's torque (eq. 2.16, or the pump stage's
    law ``T_p = T_c tanh(w/w_f) + b_p (nu/nu_nom) w + D dp (1/eta_mech + f_s
    exp(-w/w_s))`` where the stage characterised it: ``circuit/rhs.py``); its lossless
    drive draws ``V_m i / V_s`` from the supply (``components.supply``, the circuit's
    ``supply_current_A``).  The output adds the drive's quiescent current ``I_q``
    (motor stage ``quiescent_current``), which has no place in the circuit:
    ``I_s = I_q + V_m i / V_s``.

    The pump's torque is the current's largest term and follows the pump's pressure
    difference ``p_R - p_C + drop``: cylinder friction raises it by ``F_f / A_R``, a
    cracking-pressure shift by ``(1 - A_R/A_C)`` of its rod-pressure shift, so this
    output separates the two where the rod pressure cannot.  ``torque_rel_sd``
    (``sd(eta_mech)/eta_mech`` of the pump stage) is the relative error of that torque,
    hence of the load current, in the output's uncertainty (``current_sigma``).
    """

    quiescent_current_A: float = 0.0
    quiescent_current_sd_A: float = 0.0
    torque_rel_sd: float = 0.0
    #: stderr of the shaft's drag the model takes from the stages: Coulomb terms [N m]
    #: and viscous terms [N m s/rad] of motor and pump, in quadrature
    drag_coulomb_sd_Nm: float = 0.0
    drag_viscous_sd_Nm_s_rad: float = 0.0
    source: str = ""

    @classmethod
    def from_stages(cls, pump_doc: dict | None, motor_doc: dict | None) -> CurrentOutput | None:
        """The output equation from the pump and motor stages' documents.

        Parameters
        ----------
        pump_doc, motor_doc : dict or None
            ``identified/pump/<id>.json`` and ``identified/motor/<id>.json`` of the
            datasets the lift test's ``characterization`` names.

        Returns
        -------
        CurrentOutput or None
            The motor stage's ``quiescent_current``, ``sd(eta_mech)/eta_mech`` of the
            pump stage's ``eta_mech_nominal`` (else ``eta_mech``) and the stderr of the
            drag terms the lift model takes (``diagnose.jobs.characterised_parts``).
            ``None`` when neither document is given: the datasheet model's current
            lacks the real parts' drag and quiescent current, so it is not compared.
        """
        if not pump_doc and not motor_doc:
            return None
        mp = (motor_doc or {}).get("parameters", {})
        pp = (pump_doc or {}).get("parameters", {})

        def val(block, key, field="value"):
            e = block.get(key)
            v = e.get(field) if isinstance(e, dict) else None
            return float(v) if v is not None else None

        from hafo_id.identify.pump import TORQUE_LAW_ENTRIES

        has_law = all(val(pp, k) is not None for k in TORQUE_LAW_ENTRIES)
        mech = next((k for k in ("eta_mech_nominal", "eta_mech") if val(pp, k) is not None), None)
        rel = 0.0
        if mech is not None and val(pp, mech, "stderr") is not None:
            rel = abs(val(pp, mech, "stderr") / val(pp, mech))
        src = []
        if motor_doc:
            src.append(f"motor stage (dataset {', '.join(motor_doc.get('datasets') or [])})")
        if pump_doc:
            src.append(f"pump stage (dataset {', '.join(pump_doc.get('datasets') or [])})")

        def sd(*pairs):
            return math.hypot(*[val(b, k, "stderr") or 0.0 for b, k in pairs]) if pairs else 0.0

        coulomb = [(mp, "friction_coulomb")] + ([(pp, "torque_coulomb")] if has_law else [])
        viscous = [(mp, "friction_viscous")] + ([(pp, "torque_viscous")] if has_law else [])
        return cls(quiescent_current_A=val(mp, "quiescent_current") or 0.0,
                   quiescent_current_sd_A=val(mp, "quiescent_current", "stderr") or 0.0,
                   torque_rel_sd=rel, drag_coulomb_sd_Nm=sd(*coulomb),
                   drag_viscous_sd_Nm_s_rad=sd(*viscous), source="; ".join(src))

    def supply_current_A(self, res) -> np.ndarray:
        """The supply current [A] at the instants of ``res`` (a simulated lift test,
        :class:`hafo_id.circuit.SimulationResult`, whose parameters carry the
        characterised drag): the circuit's lossless drive's (its motor current at the
        drive's voltage, or with the recorded speed as the input the current the
        shaft's torque balance requires) plus ``I_q``."""
        vm, i = np.asarray(res["motor_voltage_V"], float), np.asarray(res["drive_current_A"], float)
        # the lossless drive's power balance V_s i_s = V_m i (components.supply)
        return self.quiescent_current_A + vm * i / res.params.supply_voltage_V

    def sigma_A(self, current_A: np.ndarray, noise_A: float, accuracy_rel: float,
                speed_rad_s: np.ndarray, supply_voltage_V: float) -> np.ndarray:
        """Uncertainty per sample of a measured supply current [A], in quadrature: its
        white noise ``noise_A``, its calibration accuracy (``accuracy_rel`` of it), the
        quiescent current's stderr, the output's model error ``torque_rel_sd`` times
        the load current ``I - I_q``, and the drag's stderr at ``speed_rad_s`` (the
        commanded speed) as a supply current, ``sd(T) w / V_s`` (power balance)."""
        cur = np.asarray(current_A, float)
        w = np.abs(np.asarray(speed_rad_s, float))
        load = np.maximum(cur - self.quiescent_current_A, 0.0)
        drag = np.hypot(self.drag_coulomb_sd_Nm, self.drag_viscous_sd_Nm_s_rad * w) * w / supply_voltage_V
        return np.sqrt(noise_A**2 + (accuracy_rel * cur) ** 2 + self.quiescent_current_sd_A**2
                       + (self.torque_rel_sd * load) ** 2 + drag**2)


def run_viscosity_m2_s(ds: Dataset, run) -> float | None:
    """The oil's kinematic viscosity during a run from its mean recorded temperature.

    Parameters
    ----------
    ds : Dataset
        The lift-test dataset (its ``fluid`` reference viscosity, reference
        temperature and coefficient, else their documented defaults,
        ``io.contract.LIFT_OPTIONAL``).
    run : hafo_id.io.dataset.Run
        One of its runs.

    Returns
    -------
    float or None
        ``nu(T_mean)`` [m2/s] by the raw-data contract's law
        (``components.fluid.viscosity_at_temperature_m2_s``); ``None`` when the run
        has no (finite) ``temperature_degC``.
    """
    from hafo_id.components.fluid import viscosity_at_temperature_m2_s
    from hafo_id.io.contract import lift_option

    f = run.frame
    if "temperature_degC" not in f:
        return None
    temp = f["temperature_degC"].to_numpy(float)
    temp = temp[np.isfinite(temp)]
    if not temp.size:
        return None
    nu_ref = (ds.metadata_si.get("fluid") or {}).get("viscosity_m2_s")
    if nu_ref is None:
        from hafo_id.parameters import load_parameters

        nu_ref = load_parameters("prototype").fluid_viscosity_m2_s
    try:
        return viscosity_at_temperature_m2_s(
            float(np.mean(temp)), float(nu_ref), lift_option(ds.metadata, "fluid.reference_temperature_degC"),
            lift_option(ds.metadata, "fluid.viscosity_temperature_coeff_per_K"))
    except ValueError as err:
        raise IdentificationError(f"{ds.id}/{run.name}: the oil's viscosity from its temperature: {err}") from err


def _optional_channels(rd: RunData, ds: Dataset, f, keep: np.ndarray,
                       current_output: CurrentOutput | None) -> None:
    """Attach a run's optional outputs (and its mean temperature) to ``rd``."""
    from hafo_id.io.contract import lift_option

    rd.pressure_noise_Pa = _white_noise(rd.pressure_Pa)
    if "temperature_degC" in f:
        temp = f["temperature_degC"].to_numpy(float)
        rd.temperature_degC = float(np.mean(temp[np.isfinite(temp)])) if np.isfinite(temp).any() else None
    for col, what in (("pressure_cap_Pa", "cap pressure"), ("current_A", "current")):
        if col in f and not np.all(np.isfinite(f[col].to_numpy(float)[keep])):
            raise IdentificationError(f"{ds.id}/{rd.name}: the {what} channel {col} has non-finite samples")
    if "pressure_cap_Pa" in f:
        pc = f["pressure_cap_Pa"].to_numpy(float)[keep]
        acc = lift_option(ds.metadata, "calibration.pressure_cap.accuracy_rel")
        noise = max(_white_noise(pc), PRESSURE_NOISE_FLOOR_PA)
        rd.pressure_cap_Pa = pc
        rd.pressure_cap_sigma_Pa = np.sqrt(noise**2 + (acc * pc) ** 2)
    if "current_A" in f and current_output is not None:
        cur = f["current_A"].to_numpy(float)[keep]
        acc = lift_option(ds.metadata, "calibration.current.accuracy_rel")
        noise = max(_white_noise(cur), 1e-6)
        v_s = (ds.metadata_si.get("motor") or {}).get("supply_voltage_V")
        if v_s is None:
            from hafo_id.parameters import load_parameters

            v_s = load_parameters("prototype").supply_voltage_V
        rd.current_A = cur
        rd.current_sigma_A = current_output.sigma_A(cur, noise, acc, rd.experiment.speed_command_at(rd.t_s),
                                                    float(v_s))
        rd.current_output = current_output


def censored_outputs(frame, keep: np.ndarray, velocity_window_s: float, outputs: tuple[str, ...],
                     command_start_s: float | None = None,
                     stroke_m: float | None = None) -> tuple[dict[str, np.ndarray], float | None]:
    """``RunData.valid`` and ``RunData.end_stop_s``: per output, the fitted instants
    whose reading is neither on a DAQ rail (:func:`hafo_id.io.censoring.rail_mask` of
    the channel's raw voltage) nor after the piston reached its end stop, every output
    from ``END_STOP_MARGIN_S`` before the earlier of the onset the rod pressure shows
    (:func:`hafo_id.io.censoring.end_stop_onset_s`, given ``command_start_s``) and the
    earliest a model may reach it by the recorded position and the ``stroke_m``
    (:func:`hafo_id.io.censoring.stroke_end_s`).  The velocity is the Savitzky-Golay
    derivative of the whole position record, so a velocity sample whose window holds
    a censored position is censored too.  Only outputs with censored samples get an
    entry."""
    from hafo_id.io.censoring import after_end_stop, depends_on, end_stop_onset_s, rail_mask, stroke_end_s
    from hafo_id.io.ingest import derivative_operator

    out: dict[str, np.ndarray] = {}
    t = frame["time_s"].to_numpy(float)
    railed_x = rail_mask(frame["position_V"].to_numpy(float)) if "position_V" in frame else np.zeros(t.size, bool)
    onsets = []
    if command_start_s is not None and "pressure_rod_Pa" in frame:
        onsets.append(end_stop_onset_s(t, frame["pressure_rod_Pa"].to_numpy(float), command_start_s))
    if command_start_s is not None and stroke_m and "position_m" in frame:
        onsets.append(stroke_end_s(t, frame["position_m"].to_numpy(float), ~railed_x, stroke_m, command_start_s))
    onsets = [o for o in onsets if o is not None]
    onset = min(onsets) if onsets else None
    stop = after_end_stop(t, onset)
    cens = stop | railed_x
    if cens.any():
        bad = depends_on(derivative_operator(t, velocity_window_s), cens)
        out["velocity"] = ~bad[keep]
    for output, column in (("pressure_rod", "pressure_V"), ("pressure_cap", "pressure_cap_V"),
                           ("current", None)):
        if output in outputs:
            cens = stop | (rail_mask(frame[column].to_numpy(float)) if column in frame else False)
            if cens.any():
                out[output] = ~cens[keep]
    return out, onset


def _white_noise(y: np.ndarray) -> float:
    """White-noise level of a sampled signal from its second differences (robust; a
    ramp or a smooth transient does not inflate it)."""
    return _robust_sigma(np.diff(np.asarray(y, float), 2)) / math.sqrt(6.0) if np.size(y) > 3 else 0.0


def _extra_outputs(res, run: RunData) -> dict[str, np.ndarray]:
    """The optional outputs a run is compared on, simulated, at its instants."""
    out = {}
    if run.pressure_cap_Pa is not None:
        out["pressure_cap_Pa"] = np.interp(run.t_s, res.time_s, res["pressure_cap_Pa"])
    if run.current_A is not None:
        cur = run.current_output.supply_current_A(res)
        out["current_A"] = np.interp(run.t_s, res.time_s, cur)
    return out


# ----------------------------------------------------------------------------- metrics


def nrmse(y: np.ndarray, y_hat: np.ndarray) -> float:
    """``||y - y_hat|| / ||y - mean(y)||`` (0 is perfect; fit % = 100 (1 - NRMSE))."""
    den = float(np.linalg.norm(y - np.mean(y)))
    return float(np.linalg.norm(y - y_hat)) / den if den > 0 else float("nan")


def rise_time_s(t: np.ndarray, p: np.ndarray, t0: float, steady: float, frac: float = 0.9) -> float | None:
    """Time from the command until the pressure first reaches ``frac`` of its steady value."""
    idx = np.flatnonzero((t >= t0) & (p >= frac * steady))
    return float(t[idx[0]] - t0) if idx.size else None


def run_metrics(sim, run: RunData, steady_s: float = 0.5) -> dict:
    """Per-run metrics of the results contract (``validation_metrics.csv``)."""
    if sim is None:
        return {"velocity_nrmse": None, "pressure_nrmse": None, "velocity_ss_error_rel": None,
                "pressure_ss_error_rel": None, "pressure_rise_time_error_s": None, "solver_failed": True}
    v, p = sim
    t = run.t_s
    # censored samples (a reading on a DAQ rail, ``RunData.valid``) take no part; the
    # steady window is the last ``steady_s`` of the uncensored record
    mv = run.valid.get("velocity", np.ones(t.size, bool))
    mp = run.valid.get("pressure_rod", np.ones(t.size, bool))
    ss_v = mv & (t >= t[mv][-1] - steady_s) if mv.any() else mv
    ss_p = mp & (t >= t[mp][-1] - steady_s) if mp.any() else mp
    v_ss_m = float(np.mean(run.velocity_m_s[ss_v])) if ss_v.any() else 0.0
    v_ss_s = float(np.mean(v[ss_v])) if ss_v.any() else 0.0
    p_ss_m = float(np.mean(run.pressure_Pa[ss_p])) if ss_p.any() else 0.0
    p_ss_s = float(np.mean(p[ss_p])) if ss_p.any() else 0.0
    t0 = run.experiment.command_start_s
    rt_m = rise_time_s(t[mp], run.pressure_Pa[mp], t0, p_ss_m)
    rt_s = rise_time_s(t[mp], p[mp], t0, p_ss_s)
    return {
        "velocity_nrmse": nrmse(run.velocity_m_s[mv], v[mv]) if mv.any() else None,
        "pressure_nrmse": nrmse(run.pressure_Pa[mp], p[mp]) if mp.any() else None,
        "velocity_ss_error_rel": (v_ss_s - v_ss_m) / v_ss_m if v_ss_m else None,
        "pressure_ss_error_rel": (p_ss_s - p_ss_m) / p_ss_m if p_ss_m else None,
        "pressure_rise_time_error_s": (rt_s - rt_m) if rt_m is not None and rt_s is not None else None,
        "pressure_rise_time_s": rt_m,
        "solver_failed": False,
        **_extra_metrics(sim, run),
    }


def _extra_metrics(sim, run: RunData) -> dict:
    """NRMSE (and, for the current, the RMS error in A) of the optional outputs."""
    extra, out = getattr(sim, "extra", {}), {}
    if run.current_A is not None and "current_A" in extra:
        m = run.valid.get("current", np.ones(run.t_s.size, bool))
        err = extra["current_A"][m] - run.current_A[m]
        out["current_nrmse"] = nrmse(run.current_A[m], extra["current_A"][m]) if m.any() else None
        out["current_rms_error_A"] = float(np.sqrt(np.mean(err**2))) if m.any() else None
    if run.pressure_cap_Pa is not None and "pressure_cap_Pa" in extra:
        m = run.valid.get("pressure_cap", np.ones(run.t_s.size, bool))
        out["pressure_cap_nrmse"] = (nrmse(run.pressure_cap_Pa[m], extra["pressure_cap_Pa"][m])
                                     if m.any() else None)
    return out


def mean_metric(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None and math.isfinite(r[key])]
    return float(np.mean(vals)) if vals else None


def noise_floor(run: RunData, tail_s: float = 0.6) -> dict:
    """The NRMSE a perfect model would leave: the measurement noise of the run.

    Two estimates, the larger kept (each misses something the other sees):

    * where the rig is steady — the last ``tail_s`` seconds — the scatter of each
      signal about a quadratic fitted there: white and coloured noise,
      quantisation and short-term drift, but from few independent samples of the
      smoothed velocity;
    * over the whole run, robust (MAD) white-noise levels: of the pressure from its
      first differences, of the position from its second differences carried
      through the noise gain of the Savitzky-Golay differentiator.

    Slow calibration errors are not noise; the fit's gain parameters take those.
    Samples censored by a DAQ rail (``RunData.valid``) take no part, as in
    :func:`run_metrics`: the steady tail is the uncensored record's last ``tail_s``.
    Besides the NRMSEs, the noise levels themselves: ``pressure_sd_Pa``,
    ``velocity_sd_m_s``.
    """
    from scipy.signal import savgol_coeffs

    t = run.t_s
    dt = float(np.median(np.diff(t)))
    win = max(4, int(round(run.velocity_window_s / dt)))
    win += 1 - win % 2
    gain = float(np.sqrt(np.sum(savgol_coeffs(win, 2, deriv=1, delta=dt) ** 2)))
    white = {"pressure_nrmse": _robust_sigma(np.diff(run.pressure_Pa)) / math.sqrt(2.0),
             "velocity_nrmse": run.position_noise_m * gain}
    out = {}
    for key, sd_key, output, y in (("pressure_nrmse", "pressure_sd_Pa", "pressure_rod", run.pressure_Pa),
                                   ("velocity_nrmse", "velocity_sd_m_s", "velocity", run.velocity_m_s)):
        m = run.valid.get(output, np.ones(t.size, bool))
        if not m.any():  # nothing uncensored: the white-noise level over the whole run
            m = np.ones(t.size, bool)
        tv, yv = t[m], y[m]
        tail = tv >= tv[-1] - tail_s
        tt, yy = tv[tail], yv[tail]
        sigma = white[key]
        if tt.size >= 8:
            coef = np.polyfit(tt - tt.mean(), yy, 2)
            sigma = max(sigma, float(np.std(yy - np.polyval(coef, tt - tt.mean()), ddof=3)))
        scale = max(float(np.linalg.norm(yv - yv.mean())), 1e-12)
        out[key] = sigma * math.sqrt(tv.size) / scale
        out[sd_key] = sigma
    return out


def _robust_sigma(x: np.ndarray) -> float:
    """Standard deviation from the median absolute deviation (transients do not inflate it)."""
    x = np.asarray(x, float)
    return float(1.4826 * np.median(np.abs(x - np.median(x)))) if x.size else 0.0
