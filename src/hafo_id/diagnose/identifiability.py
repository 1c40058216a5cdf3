"""Identifiability of a fitted lift-test model, and computed advice on what to record next.

The transient fit (``hafo_id.identify.transient.fit``) minimises the penalised, scaled
residual vector ``r(u)`` (velocity and rod pressure of every run over their spreads,
then the priors' penalty rows) in its fitted coordinates ``u`` (the log of a
log-scaled parameter, the value of a linear one: relative units).  Its covariance is
``s^2 tau (J^T J)^-1``, so the penalised Fisher information it stands for is

    F = J^T J / (s^2 tau)                                                      (1)

with ``J = dr/du`` at the optimum, ``s^2`` the data residuals' variance per row and
``tau`` their integrated autocorrelation time (``N / tau`` independent rows).

Loose combinations.  The eigenvectors ``v_k`` of ``F`` (eq. 1) with eigenvalue
``lambda_k`` are the combinations ``v_k . u`` of relative parameter changes whose
posterior standard deviation is ``1 / sqrt(lambda_k)`` (``relative_sd``).  Those above
``LOOSE_RELATIVE_SD`` are the combinations the data leave loose.  A combination is
named by the parameters whose posterior variance it carries (at least half of
``Sigma_jj``, ``Sigma = F^-1``; at most three, scale-free) and written as the sum the
data *do* fix along it: for a loose direction ``dx`` with two parts, the data see
``x_1 + a x_2`` with ``a = -dx_1 / dx_2`` (seal preload and cracking pressure trade
as ``F_coulomb_N + A_C * cracking_pressure_Pa``, ``a`` the cap area).

Advice.  An extra channel ``c`` (cap-side pressure, supply current, motor speed)
adds, per run, rows ``y_c(u) / sigma_c`` with its own calibration-gain nuisance
``g_c`` (prior ``N(0, accuracy_rel^2)``, the dataset's stated accuracy):

    F' = [[F, 0], [0, 1 / accuracy_rel^2]] + J_c^T J_c / tau,
    J_c = [dy_c/du, y_c] / sigma_c                                             (2)

and shrinks the loose combination's standard deviation by
``sqrt(v^T F^-1 v) / sqrt(v^T [F'^-1]_uu v)``.  One more run (another load or speed)
adds its velocity and rod-pressure rows, scaled like the fit's, ``J_r^T J_r / (s^2
tau)``.  Sensitivities are forward differences of the simulation (step ``STEP_U``
in ``u``, as the fit's Jacobian).  ``sigma_c``: the channel's white-noise level
(``CHANNEL_NOISE``, instrument-class defaults; the cap-side transducer is taken as
noisy as the rod-side one is measured to be), times the factor by which the fit's
rod-pressure error level ``s sqrt(...)`` exceeds the rod-pressure noise: the channel
is assumed to be explained by the model as well, relative to its noise, as the rod
pressure is.

``refit_with_channels`` is the fit the advice predicts (the recorded channel added to
the residuals, its gain fitted with its prior), with the covariance from each
block's own residual level, so that a prediction can be checked on a new record.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from hafo_id.identify import IdentificationError
from hafo_id.identify.plateaus import integrated_autocorr_time
from hafo_id.identify.transient import (
    PRE_COMMAND_S,
    FitResult,
    ModelSpec,
    RunData,
    SimulationCounter,
    penalised_residuals,
    pooled_tau,
    residual_vector,
)
from hafo_id.io.units import LBF_N

log = logging.getLogger(__name__)

#: a combination is loose when its posterior sd (relative units) exceeds this
LOOSE_RELATIVE_SD = 0.3
#: at most this many parameters name one combination
MAX_TERMS = 3
#: a parameter belongs to a combination when the combination carries this share
#: of its posterior variance
SHARE_MIN = 0.3
#: forward-difference step in the fitted coordinates (as the fit's Jacobian)
STEP_U = 1e-3
#: an advice entry is kept when it shrinks the combination's sd by at least this factor
MIN_FACTOR = 1.2


@dataclass(frozen=True)
class Channel:
    """A channel the lift test may add to position and rod pressure."""

    key: str  #: the raw-data contract's channel name
    label: str  #: in a lab's words
    signal: str  #: the simulation's column (``hafo_id.circuit.result``)
    column: str  #: the processed run's column
    unit: str
    noise: float | None  #: white-noise sd per sample (SI); None: the rod transducer's, measured
    accuracy_key: str  #: ``lift_option`` key of its calibration accuracy


#: candidate extra channels.  Noise levels are instrument-class defaults: a supply
#: current sensor good to 10 mA per sample; the drive's speed monitor with 2 rpm noise
#: and 5 rpm steps (sqrt(2^2 + 5^2 / 12) = 2.5 rpm = 0.26 rad/s); the cap-side
#: transducer is of the rod-side class and taken as noisy as that one measures.
CHANNELS = (
    Channel("pressure_cap", "cap-side pressure", "pressure_cap_Pa", "pressure_cap_Pa", "Pa", None,
            "calibration.pressure_cap.accuracy_rel"),
    Channel("current", "supply current", "supply_current_A", "current_A", "A", 0.010,
            "calibration.current.accuracy_rel"),
    Channel("motor_speed", "motor speed", "motor_speed_rad_s", "motor_speed_rad_s", "rad/s", 0.26,
            "calibration.motor_speed.accuracy_rel"),
)
CHANNEL_BY_KEY = {c.key: c for c in CHANNELS}
#: the ``RunData`` fields (value, sd per sample) that hold a channel the fit already
#: compares the model with (absent fields: the fit uses velocity and rod pressure only)
FIT_OUTPUT_FIELDS = {"pressure_cap": ("pressure_cap_Pa", "pressure_cap_sigma_Pa"),
                     "current": ("current_A", "current_sigma_A")}


def in_fit(channel: str, runs: list[RunData]) -> bool:
    """Whether the fit already compares the model with ``channel`` on these runs."""
    fields = FIT_OUTPUT_FIELDS.get(channel)
    return bool(fields) and any(getattr(r, fields[0], None) is not None for r in runs)


def _without_output(runs: list[RunData], channel: str) -> list[RunData]:
    """The runs with ``channel`` taken out of the fit's outputs (it is then a block of
    its own in ``refit_with_channels``)."""
    import dataclasses

    fields = FIT_OUTPUT_FIELDS.get(channel)
    if not fields or not in_fit(channel, runs):
        return runs
    return [dataclasses.replace(r, **dict.fromkeys(fields)) for r in runs]


#: parameters in a lab's words (the report's "what to record next")
LAB_WORDS = {
    "seal_friction.F_coulomb_N": "the seal preload friction",
    "seal_friction.pressure_coefficient_m2": "the pressure-proportional seal friction",
    "seal_friction.viscous_N_s_m": "the viscous seal friction",
    "check_valve_cracking.cracking_pressure_Pa": "the cap-side check valve's cracking pressure",
    "sensor.pressure_gain_error": "the rod pressure transducer's gain",
    "sensor.position_gain_error": "the position transducer's gain",
    "cylinder_leak_area_m2": "the cross-piston leak",
    "fluid_bulk_modulus_Pa": "the oil's effective stiffness (bulk modulus)",
    "controller_kp_V_s_rad": "the speed controller's proportional gain",
    "controller_ki_V_rad": "the speed controller's integral gain",
    "controller_kp_A_s_rad": "the cascaded speed controller's proportional gain",
    "controller_ki_A_rad": "the cascaded speed controller's integral gain",
    "entrained_air.alpha": "the free-gas content of the oil",
    "entrained_air_by_load.alpha_ref": "the free-gas content of the oil",
    "entrained_air_by_load.load_slope": "how the gas content changes with the load",
    "laminar_leakage.coefficient_m3_s_Pa": "the laminar cross-piston leak",
    "speed_proportional_flow_loss.loss_fraction": "the speed-proportional flow loss",
    "speed_dependent_seal_leakage.coefficient_m3_s_Pa_per_m_s": "the speed-dependent seal leak",
    "motor_torque_limit.current_limit_A": "the drive's current limit",
    "pressure_dependent_leakage.reference_pressure_Pa": "the pressure dependence of the leak",
}


def lab_words(key: str) -> str:
    """A parameter key in a lab's words (the key itself, humanised, when not listed)."""
    return LAB_WORDS.get(key) or "the " + key.replace(".", " ").replace("_", " ")


def _joined(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _combination_words(members: list[str], sd: float | None) -> str:
    names = [lab_words(m) for m in members]
    size = f"{100 * sd:.0f} % (one standard deviation)" if sd is not None else "without bound"
    if len(names) == 1:
        return f"the records leave {names[0]} loose: uncertain by {size}"
    joined = _joined(names)
    return (f"the records do not tell {joined} apart: they fix one sum of them, and along the "
            f"trade-off the parameters are uncertain by {size}")


def _robust_sigma(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(1.4826 * np.median(np.abs(x - np.median(x)))) if x.size else 0.0


def fisher_information(jac: np.ndarray, s2: float, tau: float) -> np.ndarray:
    """Penalised Fisher information ``J^T J / (s^2 tau)`` (eq. 1 of the module).

    Parameters
    ----------
    jac : (n, k) array
        Jacobian of the penalised, scaled residual vector w.r.t. the fitted coordinates.
    s2 : float
        Variance per row of the data residuals (as the fit scales its covariance).
    tau : float
        Integrated autocorrelation time of the data residuals (samples).

    Returns
    -------
    (k, k) array
    """
    jac = np.asarray(jac, float)
    if not (s2 > 0 and tau > 0) or not np.all(np.isfinite(jac)):
        raise IdentificationError(f"Fisher information: need finite J, s2 > 0, tau > 0 (s2={s2}, tau={tau})")
    return jac.T @ jac / (s2 * tau)


def _scale(value: float, log: bool) -> float:
    """d x / d u: the value for a log-scaled parameter, 1 for a linear one."""
    return float(value) if log else 1.0


def _fmt(x: float) -> str:
    return f"{x:.2g}" if abs(x) >= 0.01 and abs(x) < 1000 else f"{x:.2e}"


def name_combination(v: np.ndarray, cov: np.ndarray, keys: list[str], values: list[float],
                     logs: list[bool], units: list[str], members: list[int]) -> str:
    """Readable combination for the loose direction ``v`` (relative units) over ``members``.

    The lead is the member with the largest ``|v_j|``; the others enter with the
    coefficients of the sum of the members that the data fix best, ``x_1 + sum a_j x_j``
    with ``a = -Sigma_rr^-1 Sigma_r1`` (the regression of the lead on the others under
    the posterior covariance ``cov``), in physical units.  For a pure trade-off of two
    parameters (correlation -1) this is the sum along which they trade, ``a = -dx_1 /
    dx_2`` (seal preload and cracking pressure: ``a`` the cap area)."""
    lead = max(members, key=lambda j: abs(v[j]))
    rest = [j for j in members if j != lead]
    if not rest:
        return keys[lead]
    c_u = -np.linalg.solve(cov[np.ix_(rest, rest)], cov[rest, lead])  # relative units
    s1 = _scale(values[lead], logs[lead])
    out = keys[lead]
    for j, cj in zip(rest, c_u, strict=True):
        a = float(cj) * s1 / _scale(values[j], logs[j])
        unit = _ratio_unit(units[lead], units[j])
        sign = "-" if a < 0 else "+"
        out += f" {sign} {_fmt(abs(a))}{(' ' + unit) if unit else ''} * {keys[j]}"
    return out


def _ratio_unit(num: str, den: str) -> str:
    """Unit of ``num / den`` (the coefficient of a combination)."""
    if num == den:
        return ""
    if (num, den) == ("N", "Pa"):
        return "m2"
    if den in ("1", ""):
        return num
    if num in ("1", ""):
        num = "1"

    def wrap(u):
        return f"({u})" if any(c in u for c in " /") else u

    return f"{wrap(num)}/{wrap(den)}"


def loose_combinations(info: np.ndarray, keys: list[str], values: list[float], logs: list[bool],
                       units: list[str], threshold: float = LOOSE_RELATIVE_SD,
                       flat: list[str] | None = None) -> list[dict]:
    """The combinations the data leave loose: eigen-analysis of the information ``info``.

    Parameters
    ----------
    info : (k, k) array
        Penalised Fisher information in the fitted (relative) coordinates.
    keys, values, logs, units
        Per parameter: key, fitted value, log-scaled or not, unit.
    threshold : float
        ``relative_sd`` above which a combination counts as loose.
    flat : list of str
        Parameters left out of ``info`` because the data do not depend on them; each is
        reported as loose on its own, with ``relative_sd`` None.

    Returns
    -------
    list of dict
        ``{"combination", "relative_sd", "members", "direction", "eigenvalue"}``, loosest
        first; ``direction`` gives, per member, the relative change along one sd.
    """
    info = 0.5 * (info + info.T)
    lam, vec = np.linalg.eigh(info)
    if not np.all(np.isfinite(lam)):
        raise IdentificationError("identifiability: the information matrix has non-finite eigenvalues")
    lam_max = float(max(lam.max(), 1e-300))
    # posterior covariance; directions without information are kept apart (below)
    good = lam > 1e-12 * lam_max
    cov = (vec[:, good] / lam[good]) @ vec[:, good].T
    out = []
    for k in np.argsort(lam):
        v = vec[:, k]
        determined = bool(good[k])
        sd = 1.0 / math.sqrt(lam[k]) if determined else math.inf
        if sd <= threshold:
            continue
        if determined:
            share = (v ** 2 / lam[k]) / np.maximum(np.diag(cov), 1e-300)
        else:
            share = v ** 2
        order = [int(j) for j in np.argsort(-share) if share[j] >= SHARE_MIN or not determined]
        members = order[:MAX_TERMS] or [int(np.argmax(np.abs(v)))]
        if not determined:
            members = [int(j) for j in np.argsort(-np.abs(v))[:MAX_TERMS] if abs(v[j]) >= 0.2]
        out.append({
            "words": _combination_words([keys[j] for j in members], sd if determined else None),
            "combination": name_combination(v, cov if determined else np.eye(v.size), keys, values,
                                            logs, units, members),
            "relative_sd": sd if determined else None,
            "members": [keys[j] for j in members],
            "direction": {keys[j]: float(v[j] * min(sd, 1e6)) for j in members},
            "eigenvalue": float(lam[k]),
            "_v": v,
            "_keys": list(keys),
        })
    for key in flat or []:
        out.append({"combination": key, "relative_sd": None, "members": [key], "direction": {},
                    "words": f"the records do not depend on {lab_words(key)} at all",
                    "eigenvalue": 0.0, "note": "the data do not depend on it (flat profile)"})
    return out


def shrink_factor(info: np.ndarray, v: np.ndarray, added: np.ndarray, n_extra: int = 0,
                  extra_prior: np.ndarray | None = None) -> float:
    """Factor by which the sd of ``v . u`` shrinks when ``added`` information is added.

    ``added`` is ``(k + m, k + m)``: information on the ``k`` parameters and ``m =
    n_extra`` new nuisances (a new channel's gain), whose prior information is the
    diagonal ``extra_prior``; the new nuisances are marginalised (eq. 2)."""
    k = info.shape[0]
    before = float(v @ np.linalg.solve(info, v))
    big = np.zeros((k + n_extra, k + n_extra))
    big[:k, :k] = info
    if n_extra:
        big[k:, k:] = np.diag(np.asarray(extra_prior, float))
    big += added
    cov = np.linalg.inv(big)[:k, :k]
    after = float(v @ cov @ v)
    if not (before > 0 and after > 0):
        raise IdentificationError(f"shrink factor: non-positive variance (before {before}, after {after})")
    return math.sqrt(before / after)


# ----------------------------------------------------------------------------- simulation


def simulate_signals(spec: ModelSpec, u_list: list[np.ndarray], runs: list[RunData], signals: tuple[str, ...],
                     n_jobs: int = 2, counter: SimulationCounter | None = None) -> list[list[dict | None]]:
    """Simulated velocity and rod pressure (``transient.simulated_grid``: the fit's
    differentiator and sensor gains) and the named extra ``signals`` (no gain), at
    the measured instants, per point of ``u_list`` and run; None where the solver failed."""
    from hafo_id.identify.transient import simulated_grid

    out = []
    for row in simulated_grid(spec, u_list, runs, n_jobs, counter):
        out_row = []
        for cell, r in zip(row, runs, strict=True):
            if cell is None:
                out_row.append(None)
                continue
            res, v, p = cell
            d = {"velocity": v, "pressure": p}
            for name in signals:
                d[name] = np.interp(r.t_s, res.time_s, res[name])
            out_row.append(d)
        out.append(out_row)
    return out


def _steps(spec: ModelSpec, u: np.ndarray) -> list[tuple[np.ndarray, float]]:
    lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
    pts = []
    for j in range(u.size):
        uj = u.copy()
        step = STEP_U if u[j] + STEP_U <= hi[j] else -STEP_U
        uj[j] += step
        pts.append((uj, step))
    return pts


def _failed(where: str, spec: ModelSpec, u: np.ndarray):
    vals = ", ".join(f"{k}={v:.4g}" for k, v in spec.values(u).items())
    return IdentificationError(f"identifiability: the lift-test simulation failed {where} ({vals})")


@dataclass
class Sensitivities:
    """Everything the analysis needs at the fitted point: the fit's penalised Jacobian
    and its scaling, and the extra channels' signals and sensitivities per run."""

    u: np.ndarray
    jac: np.ndarray
    r: np.ndarray
    n_data: int
    s2: float
    tau: float
    base: list[dict]
    d_signals: list[dict[str, np.ndarray]]  # per run: signal -> (n_t, k) d y / d u
    n_simulations: int
    elapsed_s: float


def sensitivities(result: FitResult, runs: list[RunData], signals: tuple[str, ...] = (),
                  n_jobs: int = 2) -> Sensitivities:
    """Forward-difference sensitivities at the fit's optimum: the Jacobian of the fit's
    penalised objective (data rows, then prior rows weighed by ``result.prior_weight``)
    and of the extra ``signals``; ``(k + 1) * len(runs)`` simulations."""
    t0 = time.perf_counter()
    spec, u = result.spec, np.asarray(result.u, float)
    counter = SimulationCounter()
    pts = _steps(spec, u)
    points = [u] + [p for p, _ in pts]
    # the fit's own objective, by the fit's own functions (whatever outputs the runs have)
    obj = penalised_residuals(spec, runs, points, result.prior_weight, n_jobs, counter)
    sims = simulate_signals(spec, points, runs, signals, n_jobs, counter)
    if any(s is None for s in sims[0]):
        raise _failed("at the fitted point", spec, u)
    n_prior = sum(1 for fp in spec.free if fp.hint.prior is not None)
    r0 = obj[0]
    jac = np.empty((r0.size, u.size))
    d_sig = [{name: np.empty((r.t_s.size, u.size)) for name in signals} for r in runs]
    for j, ((uj, step), row) in enumerate(zip(pts, sims[1:], strict=True)):
        if any(s is None for s in row):
            raise _failed(f"with {spec.free[j].key} stepped", spec, uj)
        jac[:, j] = (obj[1 + j] - r0) / step
        for i, s in enumerate(row):
            for name in signals:
                d_sig[i][name][:, j] = (s[name] - sims[0][i][name]) / step
    n = r0.size - n_prior
    r_data = r0[:n]
    s2 = float(r_data @ r_data) / max(n - u.size, 1)
    tau = pooled_tau(r_data, runs)
    return Sensitivities(u, jac, r0, n, s2, tau, sims[0], d_sig, counter.n, time.perf_counter() - t0)


def _live(result: FitResult, jac: np.ndarray) -> tuple[list[int], list[str]]:
    """Columns the data depend on, and the keys of the flat ones."""
    live, flat = [], []
    for j in range(len(result.spec.free)):
        (live if np.any(np.abs(jac[:, j]) > 1e-12) else flat).append(j)
    return live, [result.spec.free[j].key for j in flat]


def channel_sigma(ch: Channel, runs: list[RunData], base: list[dict]) -> list[float]:
    """Per run: the error level per sample assumed for channel ``ch`` (its unit).

    The channel's white-noise level (``Channel.noise``; for the cap-side transducer the
    rod-side one's, measured from first differences) times ``max(1, e_rod / n_rod)``: the
    rod pressure's rms misfit at the fitted point ``e_rod`` (``base``: the simulated
    signals) over its noise ``n_rod``.  The model is taken to explain the new channel as
    well, relative to its noise, as it explains the rod pressure."""
    out = []
    for r, sim in zip(runs, base, strict=True):
        rod_noise = max(_robust_sigma(np.diff(r.pressure_Pa)) / math.sqrt(2.0), 1e-6)
        rod_misfit = float(np.sqrt(np.mean((sim["pressure"] - r.pressure_Pa) ** 2)))
        ratio = max(1.0, rod_misfit / rod_noise)
        out.append(ratio * (rod_noise if ch.noise is None else ch.noise))
    return out


def channel_information(sens: Sensitivities, runs: list[RunData], ch: Channel, live: list[int]) -> np.ndarray:
    """Information (eq. 2) of channel ``ch`` on the ``live`` parameters and its gain
    (last row/column)."""
    k = len(live)
    sig = channel_sigma(ch, runs, sens.base)
    add = np.zeros((k + 1, k + 1))
    for i in range(len(runs)):
        y = sens.base[i][ch.signal]
        J = np.column_stack([sens.d_signals[i][ch.signal][:, live], y]) / sig[i]
        add += J.T @ J / sens.tau
    return add


def _new_run(template: RunData, speed_rpm: float, load_N: float) -> RunData:
    from hafo_id.io.units import RPM_RAD_S

    exp = template.experiment.replace(speed_command_rad_s=speed_rpm * RPM_RAD_S, load_N=load_N)
    t_full = exp.sample_times_s()
    t = t_full[t_full >= exp.command_start_s - PRE_COMMAND_S]
    zeros = np.zeros_like(t)
    return RunData(template.dataset, f"s{speed_rpm:.0f}_{load_N:.0f}N", exp, t, zeros, zeros, speed_rpm,
                   load_N, template.velocity_window_s, template.position_noise_m, t_full)


def run_candidates(runs: list[RunData]) -> list[tuple[str, float, float]]:
    """Additional runs to consider: a lighter and a heavier weight at the middle speed, a
    slower and a faster command at the middle load (label, speed rpm, load N)."""
    speeds = sorted({round(r.speed_command_rpm, 6) for r in runs})
    loads = sorted({round(r.load_N, 6) for r in runs})
    s_mid, l_mid = speeds[len(speeds) // 2], loads[len(loads) // 2]
    out = [("lighter", s_mid, 0.5 * loads[0]), ("heavier", s_mid, 1.5 * loads[-1]),
           ("slower", 0.5 * speeds[0], l_mid), ("faster", 1.5 * speeds[-1], l_mid)]
    return out


def run_information(result: FitResult, sens: Sensitivities, run: RunData, live: list[int],
                    n_jobs: int = 2, counter: SimulationCounter | None = None) -> np.ndarray:
    """Information of one more run (velocity and rod pressure rows scaled like the fit's,
    with its ``s^2`` and ``tau``), by forward differences: ``k + 1`` simulations."""
    spec, u = result.spec, sens.u
    pts = _steps(spec, u)
    sims = simulate_signals(spec, [u] + [p for p, _ in pts], [run], (), n_jobs, counter)
    if sims[0][0] is None:
        raise _failed(f"for the candidate run {run.name}", spec, u)
    base = sims[0][0]
    meas = RunData(run.dataset, run.name, run.experiment, run.t_s, base["velocity"], base["pressure"],
                   run.speed_command_rpm, run.load_N, run.velocity_window_s, run.position_noise_m, run.t_full_s)
    r0 = residual_vector([(base["velocity"], base["pressure"])], [meas])
    J = np.empty((r0.size, len(live)))
    for c, j in enumerate(live):
        (uj, step), row = pts[j], sims[1 + j]
        if row[0] is None:
            raise _failed(f"for the candidate run {run.name} with {spec.free[j].key} stepped", spec, uj)
        J[:, c] = (residual_vector([(row[0]["velocity"], row[0]["pressure"])], [meas]) - r0) / step
    return J.T @ J / (sens.s2 * sens.tau)


def _involves(members: list[str], prefix: str) -> bool:
    return any(m.startswith(prefix) for m in members)


LOWERING_NOTE = ("lower the weight under control as well as lifting it: seal friction then reverses "
                 "with the direction of motion while the cap-side check valve's cracking pressure "
                 "does not, so the steady rod pressures of lifting and lowering at one weight differ "
                 "by twice the friction over the rod area. The lift circuit is not modelled for "
                 "lowering, so the factor is not computed")


def mark_bound_members(loose: list[dict], advice: list[dict], bounds: dict[str, str]) -> None:
    """Say where a loose combination has a member on its fit bound (``bounds``: key ->
    ``"lower"``/``"upper"``), in the combination and in every computed advice on it
    (in place).  The posterior there is cut off on one side, and the local (Gaussian)
    analysis overstates how loose the combination is on that side.  Its factors are
    local too: a new record moves such a fit off its bound, and the benchmark's advice
    check measured them off by up to 30-fold either way there
    (docs/benchmark-diagnosis.md, "The advice check")."""
    for c in loose:
        hit = [m for m in c["members"] if m in bounds]
        if not hit:
            continue
        c["on_bound"] = {m: bounds[m] for m in hit}
        c["words"] += ("; " + _joined([f"{lab_words(m)} is on its {bounds[m]} bound" for m in hit])
                       + ", where this local analysis overstates the spread on that side")
        for a in advice:
            if a.get("shrinks") == c["combination"] and a.get("factor") is not None:
                a["on_bound"] = dict(c["on_bound"])
                a["words"] += (f" (a local estimate: {_joined([lab_words(m) for m in hit])} "
                               f"{'is' if len(hit) == 1 else 'are'} on a bound, and the refit with the "
                               "new record may move far from it; the factor may be far off either way)")


def analyse(result: FitResult, runs: list[RunData], metadata: dict | None = None,
            recorded: list[str] | tuple[str, ...] = (), n_jobs: int = 2,
            threshold: float = LOOSE_RELATIVE_SD) -> dict:
    """Identifiability of a fit and computed advice (``diagnosis.json`` ``identifiability``
    and ``advice``).

    Parameters
    ----------
    result : FitResult
        The fit (its spec, optimum ``u`` and ``prior_weight``).
    runs : list of RunData
        The runs it was fitted on.
    metadata : dict
        The dataset's SI metadata (calibration accuracies; documented defaults otherwise).
    recorded : sequence of str
        Channels the dataset already has (advice then says "use", not "record").
    n_jobs : int
        Simulation threads.

    Returns
    -------
    dict
        ``identifiability`` (list), ``advice`` (list), ``cost`` (simulations, seconds) and
        ``basis`` (the scaling used).
    """
    from hafo_id.io.contract import lift_option

    t0 = time.perf_counter()
    counter = SimulationCounter()
    signals = tuple(c.signal for c in CHANNELS)
    sens = sensitivities(result, runs, signals, n_jobs)
    counter.add(sens.n_simulations)
    live, flat = _live(result, sens.jac)
    if not live:
        raise IdentificationError("identifiability: no fitted parameter moves the simulated signals")
    fps = [result.spec.free[j] for j in live]
    keys = [fp.key for fp in fps]
    values = [result.spec.free[j].from_u(float(sens.u[j])) for j in live]
    info = fisher_information(sens.jac[:, live], sens.s2, sens.tau)
    loose = loose_combinations(info, keys, values, [fp.hint.log for fp in fps], [fp.unit for fp in fps],
                               threshold, flat)
    advice = []
    extra = {}
    meta = metadata or {}
    # a new gain's prior weighs as the fit's priors do: rows w g / acc, information
    # w^2 / (s^2 tau) / acc^2 (1 / acc^2 when the fit has no prior and hence no w)
    w = result.prior_weight
    prior_scale = w * w / (sens.s2 * sens.tau) if w > 0 else 1.0
    # a channel the fit already compares the model with adds nothing new
    candidates = [ch for ch in CHANNELS if not in_fit(ch.key, runs)]
    for ch in candidates:
        acc = lift_option(meta, ch.accuracy_key)
        extra[ch.key] = (channel_information(sens, runs, ch, live), acc)
    runs_info = {}
    for label, speed, load in run_candidates(runs):
        run = _new_run(runs[0], speed, load)
        runs_info[(label, speed, load)] = run_information(result, sens, run, live, n_jobs, counter)
    for comb in loose:
        if comb.get("relative_sd") is None:
            continue
        v = comb["_v"]
        about = _joined([lab_words(m) for m in comb["members"]])
        rows = []
        for ch in candidates:
            add, acc = extra[ch.key]
            f = shrink_factor(info, v, add, 1, [prior_scale / max(acc, 1e-9) ** 2])
            what = (f"compare the model with the {ch.label} already recorded" if ch.key in recorded
                    else f"record the {ch.label}")
            rows.append({"record": ch.label, "kind": "channel", "channel": ch.key, "factor": f,
                         "already_recorded": ch.key in recorded,
                         "words": f"{what}: the uncertainty of {about} would shrink {f:.1f}-fold"})
        for (label, speed, load), add in runs_info.items():
            f = shrink_factor(info, v, add)
            rows.append({"record": f"one more run, {label}: {speed:.0f} rpm, {load / LBF_N:.0f} lbf",
                         "kind": "run", "speed_command_rpm": speed, "load_N": load, "factor": f,
                         "words": f"add one lift with {load / LBF_N:.0f} lbf at {speed:.0f} rpm: the "
                                  f"uncertainty of {about} would shrink {f:.1f}-fold"})
        rows.sort(key=lambda r: -r["factor"])
        kept = [r for r in rows if r["factor"] >= MIN_FACTOR]
        for r in kept:
            advice.append({"shrinks": comb["combination"], **r})
        if not kept and rows:
            best = rows[0]
            advice.append({"shrinks": comb["combination"], "record": "nothing among the candidates",
                           "kind": "none", "factor": best["factor"], "best_candidate": best["record"],
                           "words": f"none of the candidate channels or runs would shrink the uncertainty "
                                    f"of {about} {MIN_FACTOR:.1f}-fold or more (the best, "
                                    f"{best['record']}, {best['factor']:.2f}-fold): another kind of test "
                                    "is needed"})
        if _involves(comb["members"], "seal_friction.") and _involves(comb["members"], "check_valve_cracking."):
            advice.append({"record": "lowering the weight", "kind": "protocol", "shrinks": comb["combination"],
                           "factor": None, "computed": False, "words": LOWERING_NOTE})
    mark_bound_members(loose, advice, dict(getattr(result, "on_bound", None) or {}))
    ident = [{k: v for k, v in c.items() if not k.startswith("_")} for c in loose]
    return {"identifiability": ident, "advice": advice, "_loose": loose,
            "cost": {"simulations": counter.n, "elapsed_s": time.perf_counter() - t0},
            "basis": {"s2": sens.s2, "tau": sens.tau, "threshold_relative_sd": threshold,
                      "parameters": keys, "channels_in_fit": [c.key for c in CHANNELS if c not in candidates],
                      "channel_noise": {c.key: (c.noise if c.noise is not None else "rod transducer, measured")
                                        for c in CHANNELS}}}


# ----------------------------------------------------------------------------- verification


def channel_measurements(datasets, runs: list[RunData], channel: str) -> list[np.ndarray]:
    """The recorded ``channel`` of each run at the fitted instants (as ``prepare_runs``
    keeps them)."""
    ch = CHANNEL_BY_KEY[channel]
    by = {(ds.id, run.name): run for ds in datasets for run in ds.runs}
    out = []
    for r in runs:
        run = by.get((r.dataset, r.name))
        if run is None or ch.column not in run.frame.columns:
            raise IdentificationError(f"dataset {r.dataset}, run {r.name}: no {ch.column} column "
                                      f"(the {ch.label} channel is not recorded)")
        t = run.frame["time_s"].to_numpy(float)
        keep = t >= float(run.meta_si["command_start_s"]) - PRE_COMMAND_S
        y = run.frame[ch.column].to_numpy(float)[keep]
        if y.size != r.t_s.size:
            raise IdentificationError(f"dataset {r.dataset}, run {r.name}: {ch.column} has {y.size} "
                                      f"samples in the fitted window, the run {r.t_s.size}")
        out.append(y)
    return out


@dataclass
class Refit:
    """A fit with extra channels and the covariance from each block's residual level."""

    spec: ModelSpec
    u: np.ndarray
    gains: dict[str, float]
    cov_u: np.ndarray  # over the spec's free parameters (fitted coordinates)
    s2: dict[str, float]
    tau: dict[str, float]
    nfev: int
    n_simulations: int

    def sd_of(self, combination: dict, before: FitResult, carry: str = "physical") -> float:
        """Posterior sd of a loose combination of ``before`` (its relative units), at this
        fit.

        ``carry="physical"`` (the default): the same physical functional, carried
        through the change of scale (``v_j x_new / x_old`` for a log-scaled parameter).
        The degeneracies the rod pressure leaves are sums of physical quantities (a seal
        preload and the cap area times a cracking pressure add as forces), so the loose
        direction stays the same functional of the values when they move.
        ``carry="fitted"``: the same combination ``v . u`` of the fitted coordinates,
        ``sqrt(v^T Sigma_u v)``, relative units at whatever value the refit ends.  The
        two agree when the refit stays near ``before``; where it moves a log-scaled
        parameter by decades they differ by that move, and neither measures only the
        information the new channel brings (the benchmark's advice check records both)."""
        keys = [fp.key for fp in self.spec.free]
        d_old = {fp.key: _scale(before.values[fp.key], fp.hint.log) for fp in before.spec.free}
        c = np.zeros(len(keys))
        v = combination["_v"]
        live_keys = combination["_keys"]
        for key, vj in zip(live_keys, v, strict=True):
            j = keys.index(key)
            fp = self.spec.free[j]
            if carry == "fitted":
                c[j] = vj
            elif carry == "physical":
                # functional on physical x (v_j / s_old), then on this fit's u (times s_new)
                c[j] = vj / d_old[key] * _scale(fp.from_u(float(self.u[j])), fp.hint.log)
            else:
                raise ValueError(f"carry must be 'fitted' or 'physical', not {carry!r}")
        return math.sqrt(float(c @ self.cov_u @ c))


def refit_with_channels(result: FitResult, runs: list[RunData], measured: dict[str, list[np.ndarray]],
                        metadata: dict | None = None, max_nfev: int = 30, n_jobs: int = 2) -> Refit:
    """Refit ``result``'s model with the recorded extra channels in the residuals.

    ``measured``: channel key -> per run, its record at the fitted instants
    (``channel_measurements``).  Each channel gets a gain nuisance with the prior of its
    stated accuracy; its rows are weighed by the level the advice assumed
    (``channel_sigma``).  The covariance is built per block with the block's own
    residual variance and autocorrelation time at the optimum (not the assumed ones):
    what the new record actually gives."""
    from scipy.optimize import least_squares

    from hafo_id.io.contract import lift_option

    spec = result.spec
    k = len(spec.free)
    chans = [CHANNEL_BY_KEY[c] for c in measured]
    for ch in chans:
        runs = _without_output(runs, ch.key)
    acc = [lift_option(metadata or {}, ch.accuracy_key) for ch in chans]
    s2_0 = result.chisqr / max(result.n_data, 1)  # the fit's row level: weights the new rows alike
    w = result.prior_weight if result.prior_weight > 0 else math.sqrt(s2_0 * max(result.tau_int, 1.0))
    counter = SimulationCounter()
    signals = tuple(ch.signal for ch in chans)
    base = simulate_signals(spec, [np.asarray(result.u, float)], runs, signals, n_jobs, counter)[0]
    if any(b is None for b in base):
        raise _failed("at the fit's optimum", spec, np.asarray(result.u, float))
    sig = {ch.key: channel_sigma(ch, runs, base) for ch in chans}
    lo, hi = np.array([fp.bounds_u() for fp in spec.free]).T
    lo = np.concatenate([lo, [-5 * a for a in acc]])
    hi = np.concatenate([hi, [5 * a for a in acc]])
    n_prior = sum(1 for fp in spec.free if fp.hint.prior is not None)

    def channel_rows(z, row):
        rc = []
        for ch, gc, a in zip(chans, z[k:], acc, strict=True):
            for i, (s, r) in enumerate(zip(row, runs, strict=True)):
                y = measured[ch.key][i]
                if s is None:
                    rc.append(np.full(r.t_s.size, 10.0 / math.sqrt(r.t_s.size)))
                else:
                    rc.append(((1.0 + gc) * s[ch.signal] - y) / sig[ch.key][i] * math.sqrt(s2_0))
            rc.append(np.array([w * gc / a]))
        return np.concatenate(rc) if rc else np.zeros(0)

    cache: dict[bytes, np.ndarray] = {}

    def evaluate(points):
        todo = [p for p in points if p.tobytes() not in cache]
        if todo:
            us = [p[:k] for p in todo]
            # the fit's objective by the fit's functions (data rows, then the priors' rows)
            objs = penalised_residuals(spec, runs, us, result.prior_weight, n_jobs, counter)
            rows = simulate_signals(spec, us, runs, signals, n_jobs, counter)
            for p, obj, row in zip(todo, objs, rows, strict=True):
                cache[p.tobytes()] = np.concatenate([obj, channel_rows(p, row)])
        return [cache[p.tobytes()] for p in points]

    def fun(z):
        return evaluate([np.asarray(z, float)])[0]

    def jac(z):
        z = np.asarray(z, float)
        pts = []
        for j in range(z.size):
            zj = z.copy()
            step = STEP_U if z[j] + STEP_U <= hi[j] else -STEP_U
            zj[j] += step
            pts.append((zj, step))
        f0 = fun(z)
        fs = evaluate([p for p, _ in pts])
        return np.column_stack([(f - f0) / s for f, (_, s) in zip(fs, pts, strict=True)])

    z0 = np.clip(np.concatenate([result.u, np.zeros(len(chans))]), lo + 1e-9, hi - 1e-9)
    out = least_squares(fun, z0, jac=jac, bounds=(lo, hi), x_scale="jac", max_nfev=max_nfev,
                        xtol=1e-6, ftol=1e-8, gtol=1e-8)
    z = out.x
    J = jac(z)
    r = fun(z)
    n_data = evaluate([z0])[0].size - n_prior - sum(sum(rr.t_s.size for rr in runs) + 1 for _ in chans)
    rd = r[:n_data]
    J_d = J[:n_data + n_prior]  # data rows and the priors' rows: scaled like the fit
    s2_d = float(rd @ rd) / max(n_data - k, 1)
    tau_d = pooled_tau(rd, runs)
    info = J_d.T @ J_d / (s2_d * tau_d)
    s2, taus = {"rod": s2_d}, {"rod": tau_d}
    off = n_data + n_prior
    for ch in chans:
        n_c = sum(rr.t_s.size for rr in runs)
        rc, Jc = r[off:off + n_c], J[off:off + n_c]
        s2_c = float(rc @ rc) / max(n_c, 1)
        tau_c, o = [], 0
        for rr in runs:
            tau_c.append(integrated_autocorr_time(rc[o:o + rr.t_s.size]))
            o += rr.t_s.size
        tau_c = float(max(1.0, np.median(tau_c)))
        info += Jc.T @ Jc / (s2_c * tau_c)
        Jg = J[off + n_c:off + n_c + 1]  # the gain's prior row, weighed like the fit's priors
        info += Jg.T @ Jg / (s2_d * tau_d)
        s2[ch.key], taus[ch.key] = s2_c, tau_c
        off += n_c + 1
    cov = np.linalg.pinv(info)[:k, :k]
    new_spec = spec.with_values(spec.values(z[:k]))
    return Refit(new_spec, z[:k], {ch.key: float(g) for ch, g in zip(chans, z[k:], strict=True)},
                 cov, s2, taus, int(out.nfev), counter.n)


# ----------------------------------------------------------------------------- the diagnosis's block


def analysis_block(final, dataset, n_jobs: int = 2) -> dict:
    """``diagnosis.json``'s ``identifiability`` and ``advice`` for the diagnosis's final fit.

    Parameters
    ----------
    final : (FitResult, list of RunData) or None
        The final model's fit and the runs it was fitted on (None: nothing to add).
    dataset : Dataset
        The lift dataset (its metadata's calibration accuracies, its recorded channels).
    n_jobs : int
        Simulation threads.

    Returns
    -------
    dict
        ``identifiability``, ``advice``, ``identifiability_cost`` (simulations, seconds)
        and ``identifiability_basis``; when the analysis fails, ``identifiability`` and
        ``advice`` are None and ``identifiability_error`` says why (the diagnosis stands).
    """
    if final is None:
        return {}
    result, runs = final
    recorded = sorted({c for r in dataset.runs for c in (getattr(r, "channels", None) or [])})
    try:
        out = analyse(result, runs, dataset.metadata_si, recorded, n_jobs)
    except (IdentificationError, np.linalg.LinAlgError, ValueError) as exc:
        msg = f"dataset {dataset.id}: identifiability analysis of the final model failed: {exc}"
        log.warning(msg)
        return {"identifiability": None, "advice": None, "identifiability_error": msg}
    return {"identifiability": out["identifiability"], "advice": out["advice"],
            "identifiability_cost": out["cost"], "identifiability_basis": out["basis"]}
