"""Pump identification from pump-stand records (thesis 2.4.2, 3.3.1, eqs 2.13-2.16).

The thesis's own analyses, applied to the steady pressure plateaus:

- torque versus pressure at each speed: ``T = a + s p``; mechanical efficiency
  ``eta_mech = D / s`` (eq 2.16 with D the displacement per radian);
- flow versus speed at each pressure: ``Q = c + q w``; volumetric efficiency
  ``eta_vol = q / D`` (simplified eq 2.13);
- total efficiency ``p Q / (T w)`` at every plateau and versus output power
  (mean above 75 W; mean of the plateaus between 30 and 70 W for "at 50 W");
- the Hagen-Poiseuille coefficient (eq 2.15) at nominal 2000 rpm and 2000 psi.

A joint weighted least-squares fit (lmfit) of a pump model to all plateaus:

    Q = D w (1 - s0 - c p) - k_leak p
    T = T_c + b w + D p (1 + f_inf + f_s exp(-w / w_s))

with autocorrelation-corrected plateau standard errors propagated to effective
variances, covariance scaled by the reduced chi-square, plus the calibration
systematics (gains per dataset, zero offsets per run) propagated linearly.
The displacement comes from the metadata (``pump.displacement_cc_rev``).
"""

from __future__ import annotations

import math
from typing import Any

import lmfit
import numpy as np
import pandas as pd

from hafo_id.identify import (
    DEFAULT_GAIN_ACCURACY,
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
from hafo_id.io.units import INCH_M, LBF_N, PSI_PA, RPM_RAD_S
from hafo_id.parameters.spec import spec_like

POINT_COLUMNS = ["dataset", "run", "speed_rpm", "pressure_Pa", "flow_m3_s", "torque_Nm", "power_out_W", "eta_vol",
                 "eta_mech", "eta_total"]

NOMINAL_SPEED_RPM = 2000.0
NOMINAL_PRESSURE_PSI = 2000.0

#: default 1-sigma calibration uncertainties of the pump stand's channels (SI):
#: relative gains shared by the dataset, zero offsets independent per run (tared
#: before each run; including the drift over a run).
DEFAULT_CALIBRATION = {
    "speed_gain": 2e-4,
    "torque_gain": 1e-3,
    "torque_offset_Nm": 0.012 * LBF_N * INCH_M,
    "flow_gain": 1e-3,
    "flow_offset_m3_s": 0.15e-6 / 60.0,
    "pressure_gain": 1e-3,
    "pressure_offset_Pa": 0.5 * PSI_PA,
    "torque_drift_Nm_sqrt_s": 0.002 * LBF_N * INCH_M,
    "flow_drift_m3_s_sqrt_s": 0.02e-6 / 60.0,
}

#: the physical range of each efficiency and leakage the stage reports: the lift
#: model's Parameter it is (eta_vol) or is bounded like (the others)
PHYSICAL_RANGE = {
    "eta_vol": "pump_volumetric_efficiency",
    "eta_vol_nominal": "pump_volumetric_efficiency",
    "eta_mech": "pump_total_efficiency",
    "eta_mech_min": "pump_total_efficiency",
    "eta_mech_max": "pump_total_efficiency",
    "eta_mech_nominal": "pump_total_efficiency",
    "eta_total_above_75W": "pump_total_efficiency",
    "eta_total_at_50W": "pump_total_efficiency",
    "eta_total_nominal": "pump_total_efficiency",
    "k_HP": "cylinder_leak_area_m2",
    "k_HP_laminar": "cylinder_leak_area_m2",
}

#: which channels' gains each quantity scales with, and what to check when it is out
#: of range by more than noise explains
_QUANTITY_CHANNELS = {
    "eta_vol": (("flow", "speed"), "the flow meter's calibration and that the displacement in dataset.yaml "
                "(pump.displacement_cc_rev) is the pump's"),
    "eta_mech": (("torque", "pressure"), "the torque sensor's and the pressure transducer's calibration and "
                 "that the displacement in dataset.yaml (pump.displacement_cc_rev) is the pump's"),
    "eta_total": (("flow", "speed", "torque", "pressure"), "the calibration of the flow meter, torque sensor, "
                  "pressure transducer and speed channel"),
}


def gain_accuracy(cal: dict[str, float], channel: str) -> float:
    """Accuracy (bound of the gain error, fraction of reading) of a stand channel:
    three times its 1-sigma calibration uncertainty, and for the flow meter at least
    the documented default ``DEFAULT_GAIN_ACCURACY`` (+-0.5 %)."""
    acc = 3.0 * float(cal.get(f"{channel}_gain", 0.0))
    return max(acc, DEFAULT_GAIN_ACCURACY) if channel == "flow" else acc


def accuracy_rel(cal: dict[str, float], kind: str) -> float:
    """Relative calibration accuracy of an efficiency of ``kind`` ('eta_vol',
    'eta_mech', 'eta_total'): root sum square over the channels it is a ratio of."""
    return math.sqrt(sum(gain_accuracy(cal, ch) ** 2 for ch in _QUANTITY_CHANNELS[kind][0]))


#: the entries of the pump stage's torque law (``torque``: ``T_c + b w + D p (1 + f_inf
#: + f_s exp(-w/w_s))``), in that order; the lift model takes them whole
#: (``diagnose.jobs.characterised_parts``, ``identify.transient.CurrentOutput``)
TORQUE_LAW_ENTRIES = ("torque_coulomb", "torque_viscous", "friction_pressure_inf", "friction_pressure_stribeck",
                      "friction_stribeck_speed")

PARAM_UNITS = {
    "torque_coulomb": "N m",
    "torque_viscous": "N m s/rad",
    "friction_pressure_inf": "1",
    "friction_pressure_stribeck": "1",
    "friction_stribeck_speed": "rad/s",
    "speed_loss": "1",
    "compression_loss": "1/Pa",
    "leak_coefficient": "m3/(s Pa)",
}


def _displacement(ds: Dataset) -> float:
    pump = ds.metadata_si.get("pump") or {}
    d = pump.get("displacement_m3_rev")
    if d is None:
        raise IdentificationError(f"dataset {ds.id}: pump.displacement_cc_rev missing from dataset.yaml; the pump "
                                  "stage needs the displacement")
    return float(d)


def pump_points(datasets: list[Dataset], **plateau_kw: Any) -> pd.DataFrame:
    """Steady pressure plateaus of every run (contract columns, then SI standard
    errors and bookkeeping)."""
    rows = []
    for ds in datasets:
        if ds.kind != "pump_stand":
            raise IdentificationError(f"dataset {ds.id} is of kind {ds.kind!r}; the pump stage needs 'pump_stand' "
                                      "records")
        D = _displacement(ds) / (2.0 * math.pi)
        hint = ds.metadata_si.get("pressure_program_Pa")
        for run in ds.runs:
            f = run.frame
            need = ("time_s", "speed_rad_s", "torque_Nm", "flow_m3_s", "pressure_Pa")
            missing = [c for c in need if c not in f.columns]
            if missing:
                raise IdentificationError(f"dataset {ds.id} run {run.name}: missing columns {missing}")
            kw = {"min_dwell_s": 1.0} | plateau_kw
            for p in find_plateaus(f, "pressure_Pa", check=("flow_m3_s", "torque_Nm", "speed_rad_s"), hint=hint, **kw):
                w, T, Q, P = (p.mean[c] for c in ("speed_rad_s", "torque_Nm", "flow_m3_s", "pressure_Pa"))
                eta_vol = Q / (D * w)
                eta_total = P * Q / (T * w) if T * w > 0 else float("nan")
                rows.append(
                    {
                        "dataset": ds.id,
                        "run": run.name,
                        "speed_rpm": w / RPM_RAD_S,
                        "pressure_Pa": P,
                        "flow_m3_s": Q,
                        "torque_Nm": T,
                        "power_out_W": P * Q,
                        "eta_vol": eta_vol,
                        "eta_mech": eta_total / eta_vol if eta_vol > 0 else float("nan"),
                        "eta_total": eta_total,
                        "speed_rad_s": w,
                        "speed_command_rpm": float(run.meta_si.get("speed_command_rad_s", w)) / RPM_RAD_S,
                        "displacement_m3_rad": D,
                        "speed_sem_rad_s": p.sem["speed_rad_s"],
                        "torque_sem_Nm": p.sem["torque_Nm"],
                        "flow_sem_m3_s": p.sem["flow_m3_s"],
                        "pressure_sem_Pa": p.sem["pressure_Pa"],
                        "temperature_degC": p.mean.get("temperature_degC", float("nan")),
                        "start_s": p.start_s,
                        "end_s": p.end_s,
                        "duration_s": p.duration_s,
                        "nominal_pressure_Pa": p.nominal,
                    }
                )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ models
def model_flow(pv: dict[str, float], w, p, D: float):
    """Pump outlet flow, m3/s (D displacement per radian)."""
    return D * w * (1.0 - pv["speed_loss"] - pv["compression_loss"] * p) - pv["leak_coefficient"] * p


def pressure_friction(pv: dict[str, float], w):
    return pv["friction_pressure_inf"] + pv["friction_pressure_stribeck"] * np.exp(
        -np.asarray(w) / pv["friction_stribeck_speed"])


def model_torque(pv: dict[str, float], w, p, D: float):
    """Pump shaft torque, N m."""
    return pv["torque_coulomb"] + pv["torque_viscous"] * w + D * p * (1.0 + pressure_friction(pv, w))


def model_eta_mech(pv: dict[str, float], w):
    """Mechanical efficiency the torque-pressure slope shows at speed w."""
    return 1.0 / (1.0 + pressure_friction(pv, w))


# ------------------------------------------------------------------ thesis analyses
def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float | None, float | None]:
    """Ordinary least-squares line y = a + s x: (a, s, se_a, se_s); se None if n <= 2."""
    n = len(x)
    A = np.c_[np.ones(n), x]
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    if n <= 2:
        return float(coef[0]), float(coef[1]), None, None
    resid = y - A @ coef
    s2 = float(resid @ resid) / (n - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), float(coef[1]), math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])


def cluster_pressures(p: np.ndarray, rel_gap: float = 0.12, abs_gap: float = 20 * PSI_PA) -> np.ndarray:
    """Group plateau pressures into levels from the data (a new level where the
    sorted pressures jump by more than ``rel_gap`` of the level plus ``abs_gap``)."""
    order = np.argsort(p)
    labels = np.empty(len(p), dtype=int)
    lab = 0
    prev = None
    for i in order:
        if prev is not None and p[i] - prev > rel_gap * prev + abs_gap:
            lab += 1
        labels[i] = lab
        prev = p[i]
    return labels


def thesis_analysis(pts: pd.DataFrame) -> dict[str, Any]:
    """Per-speed torque-pressure lines, per-pressure flow-speed lines, total
    efficiency summaries (the reference thesis's method)."""
    D = float(pts.displacement_m3_rad.iloc[0])
    per_speed = []
    for (ds, run), g in pts.groupby(["dataset", "run"], sort=True):
        if len(g) < 3:
            continue
        a, s, se_a, se_s = _line(g.pressure_Pa.to_numpy(), g.torque_Nm.to_numpy())
        per_speed.append(
            {
                "dataset": ds,
                "run": run,
                "speed_rpm": float(g.speed_rpm.mean()),
                "slope_Nm_Pa": s,
                "intercept_Nm": a,
                "eta_mech": D / s,
                "eta_mech_stderr": (D / s) * se_s / abs(s) if se_s is not None else None,
                "n": int(len(g)),
            }
        )
    labels = cluster_pressures(pts.pressure_Pa.to_numpy())
    per_pressure = []
    for lab in np.unique(labels):
        g = pts[labels == lab]
        if g.run.nunique() < 3:
            continue
        a, q, se_a, se_q = _line(g.speed_rad_s.to_numpy(), g.flow_m3_s.to_numpy())
        per_pressure.append(
            {
                "pressure_Pa": float(g.pressure_Pa.mean()),
                "pressure_psi": float(g.pressure_Pa.mean() / PSI_PA),
                "slope_m3_rad": q,
                "intercept_m3_s": a,
                "eta_vol": q / D,
                "eta_vol_stderr": se_q / D if se_q is not None else None,
                "n": int(len(g)),
            }
        )
    hi = pts[pts.power_out_W > 75.0]
    mid = pts[(pts.power_out_W >= 30.0) & (pts.power_out_W <= 70.0)]

    def mean_se(x: pd.Series) -> tuple[float | None, float | None]:
        if len(x) == 0:
            return None, None
        return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else None

    ev = [r["eta_vol"] for r in per_pressure]
    ev_se = [r["eta_vol_stderr"] for r in per_pressure]
    em = [r["eta_mech"] for r in per_speed]
    out = {
        "per_speed": per_speed,
        "per_pressure": per_pressure,
        "eta_vol": float(np.mean(ev)) if ev else None,
        "eta_vol_stderr": (float(math.sqrt(sum(e**2 for e in ev_se if e is not None)) / len(ev))
                           if ev and all(e is not None for e in ev_se) else None),
        "eta_mech_min": float(min(em)) if em else None,
        "eta_mech_max": float(max(em)) if em else None,
        "eta_total_above_75W": mean_se(hi.eta_total),
        "eta_total_30_70W": mean_se(mid.eta_total),
        "n_above_75W": int(len(hi)),
        "n_30_70W": int(len(mid)),
    }
    return out


# ------------------------------------------------------------------ joint fit
def _arrays(pts: pd.DataFrame) -> dict[str, np.ndarray]:
    return {
        "w": pts.speed_rad_s.to_numpy(dtype=float),
        "p": pts.pressure_Pa.to_numpy(dtype=float),
        "T": pts.torque_Nm.to_numpy(dtype=float),
        "Q": pts.flow_m3_s.to_numpy(dtype=float),
        "D": pts.displacement_m3_rad.to_numpy(dtype=float),
        "sw": np.nan_to_num(pts.speed_sem_rad_s.to_numpy(dtype=float), nan=0.0),
        "sp": np.nan_to_num(pts.pressure_sem_Pa.to_numpy(dtype=float), nan=0.0),
        "sT": np.nan_to_num(pts.torque_sem_Nm.to_numpy(dtype=float), nan=0.0),
        "sQ": np.nan_to_num(pts.flow_sem_m3_s.to_numpy(dtype=float), nan=0.0),
        "run": (pts["dataset"] + "/" + pts["run"]).to_numpy(),
        "t": (0.5 * (pts.start_s + pts.end_s)).to_numpy(dtype=float),
    }


def _sigmas(pv: dict[str, float], a: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    w, p, D = a["w"], a["p"], a["D"]
    hw, hp = 1e-3, 1e2
    dT_dw = (model_torque(pv, w + hw, p, D) - model_torque(pv, w, p, D)) / hw
    dT_dp = (model_torque(pv, w, p + hp, D) - model_torque(pv, w, p, D)) / hp
    dQ_dw = (model_flow(pv, w + hw, p, D) - model_flow(pv, w, p, D)) / hw
    dQ_dp = (model_flow(pv, w, p + hp, D) - model_flow(pv, w, p, D)) / hp
    sT = np.sqrt(a["sT"] ** 2 + (dT_dw * a["sw"]) ** 2 + (dT_dp * a["sp"]) ** 2 + 1e-7**2)
    sQ = np.sqrt(a["sQ"] ** 2 + (dQ_dw * a["sw"]) ** 2 + (dQ_dp * a["sp"]) ** 2 + 1e-12**2)
    return sT, sQ


def _resid(pv: dict[str, float], a: dict[str, np.ndarray], sig) -> np.ndarray:
    return np.concatenate([(a["T"] - model_torque(pv, a["w"], a["p"], a["D"])) / sig[0],
                           (a["Q"] - model_flow(pv, a["w"], a["p"], a["D"])) / sig[1]])


def _initial(pts: pd.DataFrame) -> lmfit.Parameters:
    p = lmfit.Parameters()
    p.add("torque_coulomb", value=0.01, min=-0.5, max=2.0)
    p.add("torque_viscous", value=2e-5, min=-1e-3, max=1e-2)
    p.add("friction_pressure_inf", value=0.3, min=-0.5, max=5.0)
    p.add("friction_pressure_stribeck", value=0.5, min=0.0, max=20.0)
    w_min = float(pts.speed_rad_s.min())
    p.add("friction_stribeck_speed", value=max(w_min, 10.0), min=1.0, max=1e4)
    p.add("speed_loss", value=0.005, min=-0.2, max=0.5)
    p.add("compression_loss", value=1e-10, min=-1e-7, max=1e-7)
    p.add("leak_coefficient", value=1e-15, min=-1e-11, max=1e-11)
    return p


def _calibration_sources(a: dict[str, np.ndarray], cal: dict[str, float]) -> dict:
    def drift(col: str, run: str, length: float):
        # a random walk over the run, approximated by a linear trend of the same end-to-end spread
        return lambda d, s: d | {col: d[col] + s * math.sqrt(length) * (d["run"] == run) * (d["t"] / length - 0.5)}

    src = calibration_sources(
        a, cal, {"speed_gain": "w", "torque_gain": "T", "flow_gain": "Q", "pressure_gain": "p"},
        {"torque_offset": ("T", "torque_offset_Nm"), "flow_offset": ("Q", "flow_offset_m3_s"),
         "pressure_offset": ("p", "pressure_offset_Pa")})
    for run in sorted(set(a["run"])):
        length = float(max(a["t"][a["run"] == run].max(), 1.0))
        src[f"torque_drift:{run}"] = (drift("T", run, length), cal.get("torque_drift_Nm_sqrt_s", 0.0))
        src[f"flow_drift:{run}"] = (drift("Q", run, length), cal.get("flow_drift_m3_s_sqrt_s", 0.0))
    return src


def fit_pump(pts: pd.DataFrame, calibration: dict[str, float] | None = None):
    """Joint fit; returns (lmfit result, statistical covariance, total covariance)."""
    cal = DEFAULT_CALIBRATION if calibration is None else calibration
    a = _arrays(pts)
    params = _initial(pts)
    # the pressure-friction law needs at least three speeds; with fewer, fix its speed
    # scale (at the lowest speed) and keep its size: two speeds give two torque-pressure
    # slopes, and f_inf + f_s exp(-w / w_s) with w_s fixed meets both.  Without the
    # Stribeck term one slope is forced on both speeds, the intercepts take up the
    # difference (viscous torque negative) and eta_mech at nominal came out 0.681 +-
    # 0.016 on the bundled record's 459 and 2012 rpm runs against 0.762 from all four.
    if pts.run.nunique() < 3:
        params["friction_stribeck_speed"].set(vary=False)
    def minimize(start, sig):
        return lmfit.minimize(lambda p: _resid(p.valuesdict(), a, sig), start, method="least_squares",
                              scale_covar=True, x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12)

    result, sig = reweighted_fit(params, lambda pv: _sigmas(pv, a), minimize)
    if result.covar is None:
        return result, None, None
    cov_sys = fit_systematic_covariance(result, lambda pv, d: _resid(pv, d, sig), a,
                                        _calibration_sources(a, cal))
    return result, result.covar, result.covar + cov_sys


def _fluid(ds: Dataset) -> tuple[float | None, float | None]:
    fl = ds.metadata_si.get("fluid") or {}
    return fl.get("viscosity_m2_s"), fl.get("density_kg_m3")


def identify_pump(datasets: list[Dataset], calibration: dict[str, float] | None = None,
                  **plateau_kw: Any) -> tuple[dict, pd.DataFrame]:
    """Identify the pump from pump-stand datasets (all of the same pump).

    Returns ``(document, pump_points)``: the ``identified/pump.json`` document in
    the results contract (the lead adds ``provenance``) and the per-plateau table.
    """
    if not datasets:
        raise IdentificationError("pump stage: no pump_stand dataset given")
    for d in datasets:
        if d.kind != "pump_stand":
            raise IdentificationError(f"dataset {d.id} is of kind {d.kind!r}; the pump stage needs 'pump_stand' "
                                      "records")
    disps = {round(_displacement(d), 12) for d in datasets}
    if len(disps) > 1:
        raise IdentificationError(f"pump stage: datasets {[d.id for d in datasets]} have different displacements "
                                  f"{sorted(disps)}; identify one pump at a time")
    pts = pump_points(datasets, **plateau_kw)
    per_run = pts.groupby("run").size() if len(pts) else pd.Series(dtype=int)
    good = per_run[per_run >= 3]
    if len(good) < 2:
        raise IdentificationError(
            "pump stage: need at least two speeds (runs) with at least three steady pressure plateaus each; found "
            f"{dict(per_run)} in {[d.id for d in datasets]}"
        )
    D = float(pts.displacement_m3_rad.iloc[0])
    th = thesis_analysis(pts)
    result, cov_stat, cov = fit_pump(pts, calibration)
    pv = result.params.valuesdict()
    names = list(result.var_names)
    flags = fit_flags(result)

    def entry(name: str) -> dict:
        p = result.params[name]
        if not p.vary:
            return param_entry(p.value, None, PARAM_UNITS[name],
                               fixed="the lowest speed: fewer than three speeds cannot tell the pressure friction's "
                                     "speed scale")
        if cov is None:
            return param_entry(p.value, None, PARAM_UNITS[name])
        j = names.index(name)
        return param_entry(p.value, math.sqrt(cov[j, j]), PARAM_UNITS[name],
                           stderr_statistical=math.sqrt(cov_stat[j, j]))

    def derived(fun, unit: str, **extra) -> dict:
        return delta_method_entry(fun, pv, names, cov, unit, min_step=1e-18, **extra)

    w_nom, p_nom = NOMINAL_SPEED_RPM * RPM_RAD_S, NOMINAL_PRESSURE_PSI * PSI_PA
    nu, rho = _fluid(datasets[0])
    params: dict[str, Any] = {}
    # thesis-method numbers
    params["eta_vol"] = param_entry(th["eta_vol"], th["eta_vol_stderr"], "1",
                                    method="mean over pressures of flow-speed slope / D (eq 2.13 simplified)")
    nominal_run = min(th["per_speed"],
                      key=lambda r: abs(r["speed_rpm"] - NOMINAL_SPEED_RPM)) if th["per_speed"] else None
    params["eta_mech"] = param_entry(
        nominal_run["eta_mech"] if nominal_run else None,
        nominal_run["eta_mech_stderr"] if nominal_run else None,
        "1",
        method=f"D / torque-pressure slope (eq 2.16) at the speed nearest {NOMINAL_SPEED_RPM:.0f} rpm "
               f"({nominal_run['speed_rpm']:.0f} rpm)" if nominal_run else "",
    )
    params["eta_mech_min"] = param_entry(th["eta_mech_min"], None, "1")
    params["eta_mech_max"] = param_entry(th["eta_mech_max"], None, "1")
    m75, s75 = th["eta_total_above_75W"]
    m50, s50 = th["eta_total_30_70W"]
    params["eta_total_above_75W"] = param_entry(m75, s75, "1", n=th["n_above_75W"])
    params["eta_total_at_50W"] = param_entry(m50, s50, "1", method="mean of the plateaus with 30 W <= p Q <= 70 W",
                                             n=th["n_30_70W"])
    # model-based numbers
    params["eta_vol_nominal"] = derived(lambda q: model_flow(q, w_nom, p_nom, D) / (D * w_nom), "1",
                                        description="Q / (D w) at 2000 rpm, 2000 psi (joint model)")
    params["eta_mech_nominal"] = derived(lambda q: model_eta_mech(q, w_nom), "1",
                                         description="1 / (1 + f(w)) at 2000 rpm (joint model)")
    cal = DEFAULT_CALIBRATION if calibration is None else calibration
    where = ", ".join(d.id for d in datasets)

    def judge(name: str, allowance: float | None = None) -> None:
        # k_HP is eta_vol's complement (eq 2.15): the same channels
        kind = next((k for k in _QUANTITY_CHANNELS if name.startswith(k)), "eta_vol")
        chans, check = _QUANTITY_CHANNELS[kind]
        acc = accuracy_rel(cal, kind)
        value = params[name]["value"]
        physical_entry(params[name], spec_like(name, PHYSICAL_RANGE[name], params[name]["unit"]),
                       name=name, stage="pump", dataset=where, flags=flags,
                       allowance=acc * abs(value or 0.0) if allowance is None else allowance,
                       allowance_note=f"{' and '.join(chans)} gain accuracy ±{100 * acc:.2g} %", check=check)

    for name in ("eta_vol", "eta_mech", "eta_mech_min", "eta_mech_max", "eta_total_above_75W",
                 "eta_total_at_50W", "eta_vol_nominal", "eta_mech_nominal"):
        judge(name)
    params["eta_total_nominal"] = param_entry(
        (params["eta_vol_nominal"]["value"] or float("nan")) * (params["eta_mech_nominal"]["value"] or float("nan")),
        None, "1", description="eta_vol_nominal * eta_mech_nominal (thesis: the simulation's nominal total efficiency)"
    )
    if nu is not None and rho is not None:
        params["k_HP"] = derived(
            lambda q: D * w_nom * (1.0 - model_flow(q, w_nom, p_nom, D) / (D * w_nom)) * nu * rho / p_nom,
            "m3",
            description="eq 2.15 with eta_vol at 2000 rpm, 2000 psi and the metadata's nominal viscosity and density",
        )
        params["k_HP_laminar"] = derived(lambda q: q["leak_coefficient"] * nu * rho, "m3",
                                         description="laminar part only: k_leak nu rho")
        # a flow gain error moves eta_vol by its accuracy, k_HP by D w nu rho / p as much
        k_acc = D * w_nom * nu * rho / p_nom * accuracy_rel(cal, "eta_vol")
        judge("k_HP", k_acc)
        judge("k_HP_laminar", k_acc)
    else:
        flags.append("fluid viscosity or density missing from the metadata: k_HP not computed")
    for n in PARAM_UNITS:
        params[n] = entry(n)
    params["displacement"] = param_entry(D * 2 * math.pi, None, "m3/rev", fixed="metadata")
    # model curves for the figures (evaluated, not fitted, there)
    p_grid = np.linspace(0.0, float(pts.pressure_Pa.max()) * 1.05, 60)
    curve_q = model_flow(pv, w_nom, p_grid, D)
    curve_t = model_torque(pv, w_nom, p_grid, D)
    curve = {
        "speed_rpm": NOMINAL_SPEED_RPM,
        "pressure_Pa": p_grid.tolist(),
        "power_out_W": (p_grid * curve_q).tolist(),
        "eta_total": np.where(p_grid > 0, p_grid * curve_q / (curve_t * w_nom), 0.0).tolist(),
    }
    if m50 is None:
        flags.append("no plateau between 30 W and 70 W output: eta_total_at_50W not available")
    if m75 is None:
        flags.append("no plateau above 75 W output: eta_total_above_75W not available")
    doc = {
        "stage": "pump",
        "datasets": [d.id for d in datasets],
        "parameters": params,
        "fit": fit_entry(result, "lmfit least_squares (trust region), weighted by autocorrelation-corrected plateau "
                                 "standard errors propagated to effective variances; covariance scaled by reduced "
                                 "chi-square plus calibration systematics"),
        "calibration_uncertainty": dict(DEFAULT_CALIBRATION if calibration is None else calibration),
        "thesis_method": {k: v for k, v in th.items() if k in ("per_speed", "per_pressure")},
        "model": {
            "flow": "Q = D w (1 - speed_loss - compression_loss p) - leak_coefficient p",
            "torque": "T = torque_coulomb + torque_viscous w + D p (1 + friction_pressure_inf + "
                      "friction_pressure_stribeck exp(-w / friction_stribeck_speed))",
            "displacement_m3_rad": D,
        },
        "efficiency_curve_nominal": curve,
        "n_plateaus": int(len(pts)),
        "instrument_accuracy_rel": {k: accuracy_rel(cal, k) for k in _QUANTITY_CHANNELS},
        "flags": flags,
    }
    return doc, pts.reset_index(drop=True)
