"""Motor and speed-controller identification from dynamometer records (thesis 2.4.1, 3.3.2).

Per torque plateau: speed, torque, supply voltage and current, efficiency
``eta = w T / (V i)`` (eq 2.23).  Per direction: the torque-speed operating
envelope (maximum speed, which plateaus the controller holds at the commanded
speed and which not).  A weighted least-squares fit (lmfit) of a steady-state
motor-and-controller model to all plateaus:

- supply current ``I_s = I_q + u i / V``, ``u = k w + R i``, ``i = (T + T_c + b w) / k``;
- speed ``w = min(w_cmd, w_I, w_U)`` with the current-limited speed
  ``w_I = (k (I_lim + g w_cmd) - T - T_c) / (k g + b)`` (proportional current-limit
  clamp ``i <= I_lim + g (w_cmd - w)``) and the voltage-limited speed
  ``w_U = (m_dir V - R (T + T_c) / k) / (k + R b / k)``, ``m_dir`` the effective
  maximum modulation per direction.

``k`` (torque constant = back-EMF constant in SI) is fixed to the datasheet value:
from supply-side measurements (w, T, V, I_s) the set (k, R, m, I_lim, g) is only
identifiable up to the scaling (a k, a^2 R, a m, I_lim / a, g / a).

Weights: plateau means' standard errors corrected for autocorrelation, propagated
through the model to an effective variance (errors in w, T and V as well as in the
response); two passes so the propagation uses the fitted slopes.  The maximum
continuous torque is the model's knee ``k I_lim - T_c - b w`` (reported at each
commanded speed and at 3000 rpm) and is bracketed by the data (highest plateau
held at speed, lowest plateau not held).
"""

from __future__ import annotations

import math
from typing import Any

import lmfit
import numpy as np
import pandas as pd

from hafo_id.identify import (
    IdentificationError,
    calibration_sources,
    delta_method_entry,
    fit_entry,
    fit_flags,
    fit_systematic_covariance,
    param_entry,
    physical_entry,
    reweighted_fit,
)
from hafo_id.identify.plateaus import find_plateaus
from hafo_id.io.dataset import Dataset
from hafo_id.io.units import OZIN_NM, RPM_RAD_S
from hafo_id.parameters.spec import spec_like

#: maxon EC 45 flat 50 W 370426 datasheet torque constant, N m/A.
DATASHEET_TORQUE_CONSTANT = 0.0357
#: a plateau whose speed is within this fraction of the command is "held".
HOLD_TOL = 0.015

#: the physical range of the stage's estimates: the lift model's Parameter each is
#: (or, for the efficiency, is bounded like)
PHYSICAL_RANGE = {
    "torque_constant": "motor_torque_constant_Nm_A",
    "resistance": "motor_resistance_ohm",
    "friction_coulomb": "motor_friction_torque_Nm",
    "efficiency_max": "pump_total_efficiency",
}

POINT_COLUMNS = ["dataset", "run", "direction", "speed_command_rpm", "speed_rpm", "torque_Nm", "voltage_V", "current_A",
                 "power_out_W", "efficiency"]


def motor_points(datasets: list[Dataset], min_plateaus: int = 3, **plateau_kw: Any) -> pd.DataFrame:
    """Steady torque plateaus of every run as a table (contract columns first, then
    SI means and standard errors ``*_sem`` used by the fit)."""
    rows = []
    for ds in datasets:
        if ds.kind != "dynamometer":
            raise IdentificationError(f"dataset {ds.id} is of kind {ds.kind!r}; the motor stage needs 'dynamometer' "
                                      "records")
        hint = ds.metadata_si.get("torque_program_Nm")
        for run in ds.runs:
            f = run.frame
            missing = [c for c in ("time_s", "speed_rad_s", "torque_Nm", "voltage_V", "current_A")
                       if c not in f.columns]
            if missing:
                raise IdentificationError(f"dataset {ds.id} run {run.name}: missing columns {missing}")
            direction = str(run.meta.get("direction", "")).lower()
            if direction not in ("cw", "ccw"):
                raise IdentificationError(f"dataset {ds.id} run {run.name}: direction must be cw or ccw, got "
                                          f"{direction!r}")
            cmd = run.meta_si.get("speed_command_rad_s")
            if cmd is None:
                raise IdentificationError(f"dataset {ds.id} run {run.name}: no speed_command_rpm in the metadata")
            kw = {"min_dwell_s": 0.8} | plateau_kw
            for p in find_plateaus(f, "torque_Nm", check=("speed_rad_s",), hint=hint, **kw):
                w, T, V, cur = (p.mean[c] for c in ("speed_rad_s", "torque_Nm", "voltage_V", "current_A"))
                rows.append(
                    {
                        "dataset": ds.id,
                        "run": run.name,
                        "direction": direction,
                        "speed_command_rpm": float(cmd) / RPM_RAD_S,
                        "speed_rpm": w / RPM_RAD_S,
                        "torque_Nm": T,
                        "voltage_V": V,
                        "current_A": cur,
                        "power_out_W": w * T,
                        "efficiency": w * T / (V * cur) if V * cur > 0 else float("nan"),
                        "speed_rad_s": w,
                        "speed_command_rad_s": float(cmd),
                        "speed_sem_rad_s": p.sem["speed_rad_s"],
                        "torque_sem_Nm": p.sem["torque_Nm"],
                        "voltage_sem_V": p.sem["voltage_V"],
                        "current_sem_A": p.sem["current_A"],
                        "start_s": p.start_s,
                        "end_s": p.end_s,
                        "duration_s": p.duration_s,
                        "held": abs(w - float(cmd)) <= HOLD_TOL * float(cmd),
                    }
                )
    pts = pd.DataFrame(rows)
    if len(pts) < min_plateaus:
        raise IdentificationError(f"motor stage: found {len(pts)} steady torque plateaus in "
                                  f"{[d.id for d in datasets]}, need at least {min_plateaus}")
    return pts


# ------------------------------------------------------------------ model
def model_current(pv: dict[str, float], w, T, V):
    """Supply current of the motor + drive at steady state, A."""
    k, R = pv["torque_constant"], pv["resistance"]
    i = (T + pv["friction_coulomb"] + pv["friction_viscous"] * w) / k
    u = k * w + R * i
    return pv["quiescent_current"] + u * i / V


def model_speed(pv: dict[str, float], w_cmd, T, V, direction):
    """Steady speed reached under brake torque T, rad/s (``direction`` "cw"/"ccw")."""
    return _model_speed(pv, w_cmd, T, V, np.asarray(direction) == "cw")


def _limit_speeds(pv: dict[str, float], w_cmd, T, V, is_cw):
    """``(w_I, w_U)``: the current-limited and the voltage-limited steady speeds
    (module docstring)."""
    k, R, b, Tc = pv["torque_constant"], pv["resistance"], pv["friction_viscous"], pv["friction_coulomb"]
    g, Il = pv["current_limit_droop"], pv["current_limit"]
    m = np.where(is_cw, pv["modulation_max_cw"], pv["modulation_max_ccw"])
    w_i = (k * (Il + g * w_cmd) - T - Tc) / (k * g + b)
    w_u = (m * V - R * (T + Tc) / k) / (k + R * b / k)
    return w_i, w_u


def _model_speed(pv: dict[str, float], w_cmd, T, V, is_cw):
    w_i, w_u = _limit_speeds(pv, w_cmd, T, V, is_cw)
    return np.maximum(np.minimum(np.minimum(w_cmd, w_i), w_u), 0.0)


def max_continuous_torque(pv: dict[str, float], w):
    """Torque the drive delivers at the current limit without losing speed, N m."""
    return pv["torque_constant"] * pv["current_limit"] - pv["friction_coulomb"] - pv["friction_viscous"] * np.asarray(w)


def _initial(pts: pd.DataFrame, k: float) -> lmfit.Parameters:
    held = pts[pts.held]
    p = lmfit.Parameters()
    # linear power-balance fit on held plateaus for R, T_c, I_q (b from a guess)
    R0, Tc0, Iq0 = 0.7, 0.004, 0.05
    if len(held) >= 4:
        w, T, V, cur = (held[c].to_numpy() for c in ("speed_rad_s", "torque_Nm", "voltage_V", "current_A"))
        # V I = V Iq + w (T + Tc) + R ((T + Tc)/k)^2, approximately linear in (Iq, Tc, R) for small Tc
        A = np.c_[V, w, (T / k) ** 2]
        y = V * cur - w * T
        try:
            c = np.linalg.lstsq(A, y, rcond=None)[0]
            Iq0, Tc0, R0 = (float(np.clip(c[0], 0.0, 0.5)), float(np.clip(c[1], 1e-4, 0.03)),
                            float(np.clip(c[2], 0.1, 3.0)))
        except np.linalg.LinAlgError:
            pass
    p.add("torque_constant", value=k, vary=False)
    p.add("resistance", value=R0, min=0.01, max=10.0)
    p.add("friction_coulomb", value=Tc0, min=0.0, max=0.1)
    p.add("friction_viscous", value=3e-6, min=0.0, max=1e-3)
    p.add("quiescent_current", value=Iq0, min=0.0, max=2.0)
    lim = pts[~pts.held]
    for d in ("cw", "ccw"):
        sub = lim[lim.direction == d]
        m0 = 0.85
        if len(sub):
            i = (sub.torque_Nm + Tc0) / k
            m0 = float(np.clip(np.max((k * sub.speed_rad_s + R0 * i) / sub.voltage_V), 0.2, 0.99))
        p.add(f"modulation_max_{d}", value=m0, min=0.05, max=1.0)
    il0 = float(np.clip(((lim.torque_Nm.min() if len(lim) else 0.12) + Tc0) / k * 0.95, 0.2, 20.0))
    p.add("current_limit", value=il0, min=0.05, max=50.0)
    p.add("current_limit_droop", value=0.01, min=1e-5, max=10.0)
    return p


def _arrays(pts: pd.DataFrame) -> dict[str, np.ndarray]:
    """The plateau table as plain arrays (the fit's residual is evaluated often)."""
    lim = ~pts.held.to_numpy()
    a = {
        "w": pts.speed_rad_s.to_numpy(dtype=float),
        "T": pts.torque_Nm.to_numpy(dtype=float),
        "V": pts.voltage_V.to_numpy(dtype=float),
        "I": pts.current_A.to_numpy(dtype=float),
        "wc": pts.speed_command_rad_s.to_numpy(dtype=float),
        "cw": pts.direction.to_numpy() == "cw",
        "sw": np.nan_to_num(pts.speed_sem_rad_s.to_numpy(dtype=float), nan=0.0),
        "sT": np.nan_to_num(pts.torque_sem_Nm.to_numpy(dtype=float), nan=0.0),
        "sV": np.nan_to_num(pts.voltage_sem_V.to_numpy(dtype=float), nan=0.0),
        "sI": np.nan_to_num(pts.current_sem_A.to_numpy(dtype=float), nan=0.0),
        "run": (pts["dataset"] + "/" + pts["run"]).to_numpy(),
        "lim": lim,
    }
    return a


def _limited_torque(pv: dict[str, float], a: dict[str, np.ndarray]) -> np.ndarray:
    """True torques of the speed-limited plateaus: nuisance parameters ``tau_j``
    (errors in variables) when present, else the measured means."""
    T = a["T"][a["lim"]]
    if "tau_0" in pv:
        T = np.array([pv[f"tau_{j}"] for j in range(len(T))])
    return T


def _residual_parts(pv: dict[str, float], a: dict[str, np.ndarray]):
    lim = a["lim"]
    i_model = model_current(pv, a["w"], a["T"], a["V"])
    w_model = _model_speed(pv, a["wc"][lim], _limited_torque(pv, a), a["V"][lim], a["cw"][lim])
    return i_model, w_model


def _effective_sigmas(pv: dict[str, float], a: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    w, T, V, lim = a["w"], a["T"], a["V"], a["lim"]
    base_i = model_current(pv, w, T, V)
    var_i = a["sI"] ** 2
    var_i = var_i + ((model_current(pv, w + 1e-3, T, V) - base_i) / 1e-3 * a["sw"]) ** 2
    var_i = var_i + ((model_current(pv, w, T + 1e-6, V) - base_i) / 1e-6 * a["sT"]) ** 2
    var_i = var_i + ((model_current(pv, w, T, V + 1e-4) - base_i) / 1e-4 * a["sV"]) ** 2
    wc, cw, Tl, Vl = a["wc"][lim], a["cw"][lim], T[lim], V[lim]
    base = _model_speed(pv, wc, Tl, Vl, cw)
    dT = (_model_speed(pv, wc, Tl + 1e-6, Vl, cw) - base) / 1e-6
    dV = (_model_speed(pv, wc, Tl, Vl + 1e-4, cw) - base) / 1e-4
    var_w = a["sw"][lim] ** 2 + (dV * a["sV"][lim]) ** 2
    if "tau_0" not in pv:
        var_w = var_w + (dT * a["sT"][lim]) ** 2
    return np.sqrt(var_i + 1e-6**2), np.sqrt(var_w + 1e-4**2)


#: default 1-sigma calibration uncertainties of the dynamometer's channels: relative
#: gains (shared by the whole dataset) and zero offsets in SI (the instruments are
#: tared before every run, so offsets are independent between runs; the torque
#: offset includes the drift over a run).
DEFAULT_CALIBRATION = {
    "speed_gain": 2e-4,
    "torque_gain": 1e-3,
    "torque_offset_Nm": 0.012 * OZIN_NM,
    "voltage_gain": 5e-4,
    "voltage_offset_V": 0.005,
    "current_gain": 1e-3,
    "current_offset_A": 0.002,
}


def _calibration_sources(a: dict[str, np.ndarray], cal: dict[str, float]) -> dict:
    return calibration_sources(
        a, cal, {"speed_gain": "w", "torque_gain": "T", "voltage_gain": "V", "current_gain": "I"},
        {"torque_offset": ("T", "torque_offset_Nm"), "voltage_offset": ("V", "voltage_offset_V"),
         "current_offset": ("I", "current_offset_A")})


def _weighted_residual(pv: dict[str, float], a: dict[str, np.ndarray],
                       sig: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    i_model, w_model = _residual_parts(pv, a)
    lim = a["lim"]
    parts = [(a["I"] - i_model) / sig[0], (a["w"][lim] - w_model) / sig[1]]
    if "tau_0" in pv:
        sT = np.maximum(a["sT"][lim], 1e-7)
        parts.append((a["T"][lim] - _limited_torque(pv, a)) / sT)
    return np.concatenate(parts)


def _minimize(a: dict[str, np.ndarray], start: lmfit.Parameters, sig: tuple[np.ndarray, np.ndarray]):
    return lmfit.minimize(
        lambda p: _weighted_residual(p.valuesdict(), a, sig), start, method="least_squares", scale_covar=True,
        x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12
    )


#: the drive's limits and the parameters each one alone sets: a limit that no
#: speed-limited plateau reaches leaves its parameters without information
LIMITS = {
    "modulation_max_cw": ("modulation_max_cw",),
    "modulation_max_ccw": ("modulation_max_ccw",),
    "current_limit": ("current_limit", "current_limit_droop"),
}


def binding_limits(pv: dict[str, float], a: dict[str, np.ndarray]) -> dict[str, int]:
    """How many speed-limited plateaus each of the drive's limits (``LIMITS``) sets
    at the values ``pv``: the current limit where ``w_I`` is the smallest of the
    model's three speeds (eq. in the module docstring), a direction's modulation
    where ``w_U`` is."""
    lim = a["lim"]
    wc, cw = a["wc"][lim], a["cw"][lim]
    w_i, w_u = _limit_speeds(pv, wc, _limited_torque(pv, a), a["V"][lim], cw)
    by_u = (w_u < w_i) & (w_u < wc)
    by_i = ~by_u & (w_i < wc)
    return {"modulation_max_cw": int(np.sum(by_u & cw)), "modulation_max_ccw": int(np.sum(by_u & ~cw)),
            "current_limit": int(np.sum(by_i))}


def required_limits(pv: dict[str, float], pts: pd.DataFrame) -> dict[str, float | None]:
    """The least value of each limit (``LIMITS``) that lets the drive run every plateau
    as it was measured: the modulation ``(k w + R i) / V`` of each direction's
    plateaus, ``i = (T + T_c + b w) / k``, and the motor current ``i`` of every
    plateau for the current limit (without its droop).  ``None`` where a direction
    has no plateau.  A limit no plateau reached is known to lie above this."""
    k, R, b, Tc = pv["torque_constant"], pv["resistance"], pv["friction_viscous"], pv["friction_coulomb"]
    w, T, V = (pts[c].to_numpy(dtype=float) for c in ("speed_rad_s", "torque_Nm", "voltage_V"))
    i = (T + Tc + b * w) / k
    m = (k * w + R * i) / V
    out: dict[str, float | None] = {}
    for d in ("cw", "ccw"):
        sel = pts.direction.to_numpy() == d
        out[f"modulation_max_{d}"] = float(np.max(m[sel])) if sel.any() else None
    out["current_limit"] = float(np.max(i)) if i.size else None
    return out


#: level of the likelihood-ratio test that a limit stops some plateau (``fit_motor``)
LIMIT_TEST_LEVEL = 0.05


def _hold(params: lmfit.Parameters, limit: str) -> None:
    """Hold a limit's parameters (``LIMITS``) at their upper bounds, where it stops nothing."""
    for q in LIMITS[limit]:
        params[q].set(value=params[q].max, vary=False)


def _drop_unneeded_limits(a: dict[str, np.ndarray], result, sig, held: dict[str, str]):
    """Hold each drive limit that the plateaus do not need, one at a time.

    A limit that stops a plateau at the fit may still not be needed: a plateau a
    little below its command can be stopped by the current limit or by the output
    voltage, and with one such plateau either fits it (the bundled record cut to 900
    and 1400 rpm fitted the clockwise modulation as 0.293 +- 0.001 against 0.736).
    The likelihood-ratio test: refit with the limit held where it stops nothing, at
    the same weights; it is needed when the chi-square rises by more than the
    ``1 - LIMIT_TEST_LEVEL`` quantile of chi^2 with as many degrees of freedom as it
    has parameters, scaled by the reduced chi-square when that exceeds 1 (Wilks;
    the scaling as lmfit's ``scale_covar``).  The least needed is held first, and
    the others tested again on the smaller model."""
    from scipy.stats import chi2

    while True:
        trials = []
        for name, pars in LIMITS.items():
            if name in held or not any(result.params[q].vary for q in pars):
                continue
            start = result.params.copy()
            _hold(start, name)
            trial = _minimize(a, start, sig)
            rise = float(trial.chisqr - result.chisqr)
            bar = float(chi2.ppf(1.0 - LIMIT_TEST_LEVEL, len(pars))) * max(float(result.redchi), 1.0)
            if rise < bar:
                trials.append((rise / bar, name, trial, rise, bar))
        if not trials:
            return result, held
        _, name, trial, rise, bar = min(trials, key=lambda t: t[0])
        held = {**held, name: (f"the measured plateaus do not need it (held where it stops nothing, the fit's "
                               f"chi-square rises by {rise:.3g}, less than {bar:.3g})")}
        result = trial


def fit_motor(
    pts: pd.DataFrame, torque_constant: float = DATASHEET_TORQUE_CONSTANT, calibration: dict[str, float] | None = None
) -> tuple[lmfit.minimizer.MinimizerResult, np.ndarray, np.ndarray | None, np.ndarray | None, dict[str, str]]:
    """Weighted least-squares fit of the motor-and-controller model to the plateaus.

    Errors in variables: the torques of the speed-limited plateaus are nuisance
    parameters ``tau_j`` tied to their measured means (the speed there is very
    sensitive to torque; treating the noisy torque as exact biases the droop).

    A limit of the drive that no speed-limited plateau reaches (``binding_limits``:
    a direction without runs, or whose plateaus all reach the command or stop at the
    current limit; a record whose limited plateaus are all voltage-bound) carries no
    information: left free, its parameter drifts along a flat direction, the
    trust-region fit runs to its evaluation budget and the covariance of every
    parameter is singular (a dynamometer record of one direction: 36 000 evaluations,
    no standard errors).  Such a limit is held where it binds nothing (its upper
    bound) and the fit repeated; the stage reports it as not identified.

    Returns (lmfit result, mask of speed-limited plateaus, statistical covariance,
    total covariance = statistical + calibration-systematic) over the varied
    parameters in ``result.var_names``, and ``{limit: why it was held}``.
    """
    cal = DEFAULT_CALIBRATION if calibration is None else calibration
    a = _arrays(pts)
    limited = a["lim"]
    params = _initial(pts, torque_constant)
    for j, T in enumerate(a["T"][limited]):
        params.add(f"tau_{j}", value=float(T))
    held: dict[str, str] = {}
    n_dir = {d: int((pts.direction == d).sum()) for d in ("cw", "ccw")}
    for d in ("cw", "ccw"):
        if n_dir[d] == 0:
            held[f"modulation_max_{d}"] = f"no {d} runs"
    for _ in range(len(LIMITS)):
        for name in held:
            _hold(params, name)
        result, sig = reweighted_fit(params, lambda pv: _effective_sigmas(pv, a),
                                     lambda start, sig: _minimize(a, start, sig))
        reached = binding_limits(result.params.valuesdict(), a)
        new = {name: "no speed-limited plateau reaches it" for name, n in reached.items()
               if n == 0 and name not in held}
        if not new:
            break
        held.update(new)
        params = result.params.copy()
    result, held = _drop_unneeded_limits(a, result, sig, held)
    cov_stat = result.covar
    if cov_stat is None:
        return result, limited, None, None, held
    cov_sys = fit_systematic_covariance(result, lambda pv, d: _weighted_residual(pv, d, sig), a,
                                        _calibration_sources(a, cal))
    return result, limited, cov_stat, cov_stat + cov_sys, held


# ------------------------------------------------------------------ envelope
def motor_envelope(pts: pd.DataFrame, loaded_fraction: float = 0.5) -> dict[str, Any]:
    """Operating envelope per direction from the plateaus alone.

    Loaded plateaus are those with torque above ``loaded_fraction`` of the smallest
    clearly loaded plateau (the brake's residual drag at zero excitation is not a
    programmed step).  ``max_speed_rpm`` is over loaded plateaus (the thesis's
    torque-speed curves start at the first torque step)."""
    out: dict[str, Any] = {}
    tmax = pts.torque_Nm.max()
    loaded = pts.torque_Nm >= loaded_fraction * max(pts.torque_Nm[pts.torque_Nm > 0.1 * tmax].min(), 0.0)
    for d in sorted(pts.direction.unique()):
        sub = pts[(pts.direction == d) & loaded]
        allsub = pts[pts.direction == d]
        if sub.empty:
            continue
        j = sub.speed_rpm.idxmax()
        runs = {}
        for run, g in allsub.groupby("run", sort=True):
            g = g.sort_values("start_s")
            gl = g[g.index.isin(sub.index)]
            held = gl[gl.held]
            notheld = gl[~gl.held]
            runs[run] = {
                "speed_command_rpm": float(g.speed_command_rpm.iloc[0]),
                "max_held_torque_Nm": float(held.torque_Nm.max()) if len(held) else None,
                "min_not_held_torque_Nm": float(notheld.torque_Nm.min()) if len(notheld) else None,
                "max_speed_rpm": float(gl.speed_rpm.max()) if len(gl) else None,
                "voltage_limited": bool(len(gl) and not gl.held.iloc[0]),
            }
        held_all = sub[sub.held]
        bracket_lo = [r["max_held_torque_Nm"] for r in runs.values() if r["max_held_torque_Nm"] is not None
                      and r["min_not_held_torque_Nm"] is not None]
        bracket_hi = [r["min_not_held_torque_Nm"] for r in runs.values() if r["max_held_torque_Nm"] is not None
                      and r["min_not_held_torque_Nm"] is not None]
        out[d] = {
            "max_speed_rpm": float(sub.speed_rpm.loc[j]),
            "max_speed_sem_rpm": float(sub.speed_sem_rad_s.loc[j] / RPM_RAD_S),
            "max_speed_all_plateaus_rpm": float(allsub.speed_rpm.max()),
            "max_torque_Nm": float(sub.torque_Nm.max()),
            "max_held_torque_Nm": float(held_all.torque_Nm.max()) if len(held_all) else None,
            "continuous_torque_bracket_Nm": ([float(np.median(bracket_lo)), float(np.median(bracket_hi))]
                                             if bracket_lo else None),
            "runs": runs,
        }
    return out


# ------------------------------------------------------------------ stage
def stated_torque_constant(datasets: list[Dataset]) -> tuple[float, str]:
    """The torque constant the fit holds fixed [N m/A] and where it comes from.

    Supply-side records (w, T, V, I_s) fix the torque constant only together with
    the resistance, the modulation and the current limit (see the module's
    docstring), so it is taken from the motor's datasheet: ``motor.torque_constant_Nm_A``
    (or ``_mNm_A``) of ``dataset.yaml`` where the lab states it, else the thesis's
    motor (maxon EC 45 flat 50 W, 370426: 35.7 mN m/A, Table 2.3).  Datasets that
    state different values are an error."""
    stated = {ds.id: (ds.metadata_si.get("motor") or {}).get("torque_constant_Nm_A") for ds in datasets}
    values = {k: float(v) for k, v in stated.items() if v is not None}
    if len(set(values.values())) > 1:
        raise IdentificationError(
            "motor stage: the dynamometer datasets state different torque constants ("
            + ", ".join(f"{k}: {1e3 * v:g} mN m/A" for k, v in values.items())
            + "); fit one motor at a time")
    if values:
        k = next(iter(values.values()))
        if not 1e-4 < k < 10.0:
            raise IdentificationError(
                f"motor stage: dataset {next(iter(values))} states a torque constant of {k:g} N m/A "
                "(dataset.yaml motor.torque_constant_*); a small motor's is 1e-4 to 10 N m/A")
        return k, "dataset.yaml motor.torque_constant"
    return DATASHEET_TORQUE_CONSTANT, "datasheet of the thesis's motor (maxon EC 45 flat 50 W, 370426)"


def identify_motor(
    datasets: list[Dataset],
    torque_constant: float | None = None,
    calibration: dict[str, float] | None = None,
    **plateau_kw: Any,
) -> tuple[dict, pd.DataFrame]:
    """Identify the motor and speed controller from dynamometer datasets.

    ``torque_constant`` [N m/A]: held fixed in the fit; ``None`` takes it from the
    datasets (:func:`stated_torque_constant`).

    Returns ``(document, motor_points)``: the ``identified/motor.json`` document
    (results contract; the lead adds ``provenance``) and the per-plateau table
    (contract columns, then extra columns with standard errors)."""
    if not datasets:
        raise IdentificationError("motor stage: no dynamometer dataset given")
    k_source = "given by the caller"
    if torque_constant is None:
        torque_constant, k_source = stated_torque_constant(datasets)
    pts = motor_points(datasets, **plateau_kw)
    if int(pts.held.sum()) < 4:
        raise IdentificationError(f"motor stage: only {int(pts.held.sum())} plateaus at the commanded speed; need at "
                                  "least 4 to fit resistance, friction and quiescent current")
    lim = pts[~pts.held]
    if lim.empty:
        raise IdentificationError("motor stage: no plateau where the controller loses speed; the current and voltage "
                                  "limits cannot be identified")
    result, limited, cov_stat, cov, held = fit_motor(pts, torque_constant, calibration)
    pv = result.params.valuesdict()
    need = required_limits(pv, pts)
    names = list(result.var_names)
    env = motor_envelope(pts)
    flags = fit_flags(result)
    if k_source.startswith("datasheet"):
        models = {str((ds.metadata.get("motor") or {}).get("model", "")) for ds in datasets}
        other = sorted(m for m in models if "370426" not in m)
        if other:
            tested = ("a motor whose model dataset.yaml does not name" if other == [""]
                      else ", ".join(repr(m) for m in other if m))
            flags.append(
                f"the torque constant is the thesis motor's datasheet value ({1e3 * torque_constant:g} mN m/A), "
                f"but the dynamometer tested {tested}: state its datasheet value as "
                "motor.torque_constant_mNm_A in dataset.yaml, or the resistance, limits and modulation are scaled "
                "by the ratio of the two")
    for name, why in held.items():
        bound = need.get(name)
        unit = " A" if name == "current_limit" else ""
        flags.append(f"{why}: {', '.join(LIMITS[name])} not identified"
                     + (f" (the measured plateaus need at least {bound:.3g}{unit})" if bound is not None else ""))
    units = {
        "torque_constant": "N m/A",
        "resistance": "ohm",
        "friction_coulomb": "N m",
        "friction_viscous": "N m s/rad",
        "quiescent_current": "A",
        "modulation_max_cw": "1",
        "modulation_max_ccw": "1",
        "current_limit": "A",
        "current_limit_droop": "A s/rad",
    }
    params: dict[str, Any] = {}
    for name, unit in units.items():
        p = result.params[name]
        limit = next((lim for lim, pars in LIMITS.items() if name in pars and lim in held), None)
        if limit is not None:
            # not identified: no value (never the bound it was held at); the least value
            # the measured plateaus need, where there is one
            bound = need.get(limit) if name == limit else None
            params[name] = param_entry(None, None, unit, interval95=(bound, None) if bound is not None else None,
                                       not_identified=held[limit])
        elif not p.vary:
            params[name] = param_entry(p.value, None, unit, fixed="datasheet",
                                       **({"source": k_source} if name == "torque_constant" else {}))
        elif cov is None:
            params[name] = param_entry(p.value, None, unit)
        else:
            j = names.index(name)
            params[name] = param_entry(p.value, math.sqrt(cov[j, j]), unit,
                                       stderr_statistical=math.sqrt(cov_stat[j, j]))

    def derived(fun, unit: str, limit: str) -> dict:
        if limit in held:
            bound = need.get(limit)
            return param_entry(None, None, unit, interval95=(fun(pv | {limit: bound}), None)
                               if bound is not None else None, not_identified=held[limit])
        return delta_method_entry(fun, pv, names, cov, unit, min_step=1e-12)

    params["u_max_cw_24V"] = derived(lambda q: q["modulation_max_cw"] * 24.0, "V", "modulation_max_cw")
    params["u_max_ccw_24V"] = derived(lambda q: q["modulation_max_ccw"] * 24.0, "V", "modulation_max_ccw")
    params["max_continuous_torque"] = derived(lambda q: float(max_continuous_torque(q, 3000 * RPM_RAD_S)), "N m",
                                              "current_limit")
    params["max_continuous_torque"]["description"] = (
        "k I_lim - T_c - b w at 3000 rpm (model knee: beyond it the drive loses speed)")
    for d in ("cw", "ccw"):
        if d in env:
            e = env[d]
            params[f"max_speed_{d}"] = param_entry(e["max_speed_rpm"] * RPM_RAD_S, e["max_speed_sem_rpm"] * RPM_RAD_S,
                                                   "rad/s")
            params[f"max_speed_{d}_rpm"] = param_entry(e["max_speed_rpm"], e["max_speed_sem_rpm"], "rpm")
    params["efficiency_max"] = param_entry(float(pts.efficiency.max()), None, "1")
    # estimates outside their physical range: clipped and flagged when noise explains it
    # (a fitted friction of 0 is on its bound, not outside: friction >= 0)
    cal = DEFAULT_CALIBRATION if calibration is None else calibration
    eff_acc = 3.0 * math.sqrt(sum(cal.get(f"{c}_gain", 0.0) ** 2 for c in ("speed", "torque", "voltage", "current")))
    checks = {"efficiency_max": "the calibration of the torque, speed, voltage and current channels",
              "resistance": "the current and voltage channels and the torque constant",
              "friction_coulomb": "the torque sensor's zero offset", "torque_constant": "the datasheet value"}
    for name, like in PHYSICAL_RANGE.items():
        allowance = eff_acc * abs(params[name]["value"] or 0.0) if name == "efficiency_max" else 0.0
        physical_entry(params[name], spec_like(name, like, params[name]["unit"]), name=name, stage="motor",
                       dataset=", ".join(d.id for d in datasets), flags=flags, allowance=allowance,
                       allowance_note=f"speed, torque, voltage and current gain accuracy ±{100 * eff_acc:.2g} %"
                       if allowance else "", check=checks[name])
    knees = {f"{int(round(c))}rpm": float(max_continuous_torque(pv, c * RPM_RAD_S)) if "current_limit" not in held
             else None
             for c in sorted(pts.speed_command_rpm.unique())}
    doc = {
        "stage": "motor",
        "datasets": [d.id for d in datasets],
        "parameters": params,
        "fit": fit_entry(result, "lmfit least_squares (trust region), weighted by autocorrelation-corrected plateau "
                                 "standard errors propagated to effective variances; covariance scaled by reduced "
                                 "chi-square plus calibration systematics (one-at-a-time refits)"),
        "calibration_uncertainty": dict(DEFAULT_CALIBRATION if calibration is None else calibration),
        "envelope": env,
        "max_continuous_torque_by_speed_Nm": knees,
        "model": {
            "current": "I_s = I_q + u i / V; u = k w + R i; i = (T + T_c + b w) / k",
            "speed": "w = min(w_cmd, (k (I_lim + g w_cmd) - T - T_c) / (k g + b), "
                     "(m_dir V - R (T + T_c) / k) / (k + R b / k))",
            "note": "k fixed to the datasheet: (k, R, m, I_lim, g) are identifiable only up to a common scaling from "
                    "supply-side data",
        },
        "n_plateaus": int(len(pts)),
        "n_speed_limited": int(limited.sum()),
        "flags": flags,
    }
    return doc, pts.reset_index(drop=True)


def torque_program_ozin_to_Nm(values: list[float]) -> list[float]:
    return [v * OZIN_NM for v in values]
