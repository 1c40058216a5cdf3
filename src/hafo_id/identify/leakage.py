"""Cylinder leakage orifice areas from lift tests (§2.4.3, eq. 2.24, Table 2.4).

Per lift run:

1. the steady window — the longest stretch, after the command, in which the rod
   pressure and the piston velocity are both steady while the piston moves
   (``plateaus.find_plateaus``; the end stop and the start transient are excluded);
2. the steady piston velocity (Savitzky–Golay derivative of the calibrated
   potentiometer, done at ingestion) and rod pressure, with standard errors
   corrected for the autocorrelation of 100 Hz records;
3. the flow balance of eq. 2.19 at steady state (``Q_comp = 0``):
   ``Q_leak = Q_pump - A_R v``, with the pump flow from the identified pump model
   at the actual motor speed (the run's ``motor_speed_*`` column when recorded,
   otherwise the commanded speed — flagged);
4. the orifice area of eq. 2.24, ``A = Q_leak / (C_d sqrt(2 dp / rho))`` with
   ``C_d = 0.7``.

The pressure difference: the thesis says "the check valve cracking pressure minus
the pressure of the rod-side which was the pressure of the check valve and
pressure to lift the load".  Our reading: the leakage orifice connects the rod
chamber to the cap chamber; at steady state the cap chamber sits at the cap-side
check valve's cracking pressure (it is relieving), so ``dp = P_rod - P_crack`` with
``P_rod`` the measured steady rod pressure (which equals the cracking pressure
times A_C/A_R plus the load over A_R, eq. 2.9, when friction is negligible).  The
magnitude is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hafo_id.identify import (
    DEFAULT_GAIN_ACCURACY,
    IdentificationError,
    NonPhysicalEstimate,
    fit_block,
    param_entry,
    physical_entry,
)
from hafo_id.identify.plateaus import find_plateaus
from hafo_id.io.dataset import Dataset, Run
from hafo_id.io.units import LBF_N, RPM_RAD_S

#: discharge coefficient of eq. 2.24 (the thesis's value).
C_D = 0.7


@dataclass(frozen=True)
class PumpFlowModel:
    """Steady pump delivery ``Q = D_p ω η_vol - k_leak dp`` (eqs 2.13-2.15).

    ``displacement_m3_rad`` is D_p per radian; ``k_leak_m3_s_Pa`` the laminar
    (Hagen–Poiseuille) leakage coefficient; ``eta_vol`` a residual volumetric
    efficiency factor (1 when the leakage is described by ``k_leak``).  The
    standard errors are used to propagate the pump's uncertainty into the areas.
    """

    displacement_m3_rad: float
    eta_vol: float = 1.0
    k_leak_m3_s_Pa: float = 0.0
    eta_vol_stderr: float | None = None
    k_leak_stderr: float | None = None
    #: the pump stage's joint model: Q = D w (1 - speed_loss - compression_loss dp) - k dp
    speed_loss: float = 0.0
    speed_loss_stderr: float | None = None
    compression_loss_1_Pa: float = 0.0
    compression_loss_stderr: float | None = None
    #: the pump stand's calibration accuracy of eta_vol (relative): what a model
    #: efficiency above 1 may exceed it by and still be noise (flow-meter gain error)
    eta_vol_accuracy_rel: float = DEFAULT_GAIN_ACCURACY

    def model_flow_m3_s(self, omega_rad_s: float, dp_Pa: float) -> float:
        """The identified model's delivery (it may exceed D ω where the pump stand's
        flow meter read high)."""
        d_w = self.displacement_m3_rad * omega_rad_s
        return (d_w * (self.eta_vol - self.speed_loss - self.compression_loss_1_Pa * dp_Pa)
                - self.k_leak_m3_s_Pa * dp_Pa)

    def volumetric_efficiency(self, omega_rad_s: float, dp_Pa: float, dataset: str = "") -> dict:
        """The model's volumetric efficiency at an operating point, judged against its
        physical range (0, 1] (``value`` the one to use; ``clipped`` and ``flags`` when
        noise explains an excess, eq. 2.13: a pump delivers at most what it displaces)."""
        d_w = self.displacement_m3_rad * omega_rad_s
        eta = self.model_flow_m3_s(omega_rad_s, dp_Pa) / d_w
        se = math.sqrt(self.flow_variance(omega_rad_s, dp_Pa)) / d_w
        return physical_entry(
            param_entry(eta, se if se > 0 else None, "1"), "pump_volumetric_efficiency",
            name=f"the pump model's volumetric efficiency at {omega_rad_s / RPM_RAD_S:.0f} rpm, {dp_Pa:.4g} Pa",
            stage="leakage", dataset=dataset or "(not named)",
            allowance=self.eta_vol_accuracy_rel * abs(eta),
            allowance_note=f"flow-meter gain accuracy ±{100 * self.eta_vol_accuracy_rel:.2g} %",
            check="the pump identification: the flow meter's calibration and the displacement")

    def flow_m3_s(self, omega_rad_s: float, dp_Pa: float) -> float:
        """Delivered flow, at most D ω (the model's volumetric efficiency clipped to 1)."""
        eta = self.volumetric_efficiency(omega_rad_s, dp_Pa)["value"]
        return self.displacement_m3_rad * omega_rad_s * eta

    def flow_variance(self, omega_rad_s: float, dp_Pa: float) -> float:
        """Variance of the delivered flow from the pump parameters' standard errors
        (correlations neglected)."""
        d_w = self.displacement_m3_rad * omega_rad_s
        var = 0.0
        for se, sens in ((self.eta_vol_stderr, d_w), (self.k_leak_stderr, dp_Pa),
                         (self.speed_loss_stderr, d_w), (self.compression_loss_stderr, d_w * dp_Pa)):
            if se is not None:
                var += (sens * se) ** 2
        return var

    @classmethod
    def from_identified(cls, doc: dict, displacement_m3_rev: float) -> PumpFlowModel:
        """Build from ``identified/pump.json``: uses ``k_leak_m3_s_Pa`` when the
        pump stage identified a leakage coefficient, else its ``eta_vol``."""
        params = doc.get("parameters", {})

        def get(name):
            entry = params.get(name)
            return (entry.get("value"), entry.get("stderr")) if isinstance(entry, dict) else (None, None)

        d = (params.get("displacement_m3_rev", {}).get("value")
             or params.get("displacement", {}).get("value") or displacement_m3_rev)
        acc = (doc.get("instrument_accuracy_rel") or {}).get("eta_vol", DEFAULT_GAIN_ACCURACY)
        k, k_se = get("leak_coefficient")
        if k is not None:  # the pump stage's joint model (identify/pump.py)
            s_, s_se = get("speed_loss")
            c_, c_se = get("compression_loss")
            return cls(d / (2 * math.pi), 1.0, k, None, k_se, s_ or 0.0, s_se, c_ or 0.0, c_se, acc)
        k, k_se = get("k_leak_m3_s_Pa")
        if k is not None:
            return cls(d / (2 * math.pi), 1.0, k, None, k_se, eta_vol_accuracy_rel=acc)
        eta, eta_se = get("eta_vol")
        if eta is None:
            raise IdentificationError(
                "the pump identification gives neither k_leak_m3_s_Pa nor eta_vol; "
                "the leakage stage needs one of them"
            )
        return cls(d / (2 * math.pi), eta, 0.0, eta_se, None, eta_vol_accuracy_rel=acc)


@dataclass
class LeakagePoint:
    run: str
    speed_command_rpm: float
    load_lbf: float
    window_start_s: float
    window_end_s: float
    velocity_m_s: float
    velocity_sem: float
    pressure_rod_Pa: float
    pressure_rod_sem: float
    motor_speed_rad_s: float
    motor_speed_source: str
    delta_p_Pa: float
    q_pump_m3_s: float
    q_leak_m3_s: float
    orifice_area_m2: float
    orifice_area_stderr_m2: float | None
    #: the part of the variance common to every run of the dataset (calibration, pump)
    orifice_area_common_var: float = 0.0
    #: flags of the pump model at this run's operating point (efficiency clipped to 1)
    pump_flags: list[str] = field(default_factory=list)


def steady_window(run: Run, min_dwell_s: float = 0.4):
    """The steady plateau of a lift run while the piston moves (see module doc)."""
    f = run.frame
    start = float(run.meta_si.get("command_start_s", 0.0))
    moving = f[f["time_s"] > start].reset_index(drop=True)
    if len(moving) < 20:
        raise IdentificationError(f"run {run.name}: fewer than 20 samples after the command")
    plateaus = find_plateaus(
        moving, key="pressure_rod_Pa", check=["velocity_m_s"], min_dwell_s=min_dwell_s,
        guard_s=0.1, window_s=0.3,
    )
    vmax = float(np.nanpercentile(moving["velocity_m_s"], 95))
    candidates = [p for p in plateaus if p.mean["velocity_m_s"] > 0.5 * vmax and vmax > 0]
    if not candidates:
        raise IdentificationError(
            f"run {run.name}: no steady window while the piston moves (rod pressure and velocity "
            f"steady for at least {min_dwell_s:g} s); the run may be too short or the piston "
            "may reach its end stop before the pressure settles"
        )
    return max(candidates, key=lambda p: p.duration_s)


def leakage_point(run: Run, meta_si: dict, pump: PumpFlowModel, c_d: float = C_D,
                  calibration_rel: float = 0.005, dataset: str = "") -> LeakagePoint:
    """Orifice area of one lift run (eqs 2.19, 2.24).

    The standard error combines the noise of the steady means (autocorrelation
    corrected), the calibration gain uncertainty of the potentiometer and of the
    pressure transducer (relative, 1 sigma, ``calibration_rel``; common to all runs
    of a dataset) and the identified pump's standard errors (common too).
    """
    p = steady_window(run)
    area_rod = meta_si["cylinder"]["area_rod_m2"]
    crack = meta_si["check_valve"]["cap_cracking_Pa"]
    rho = meta_si["fluid"]["density_kg_m3"]
    v, v_se = p.mean["velocity_m_s"], p.sem["velocity_m_s"]
    pr, pr_se = p.mean["pressure_rod_Pa"], p.sem["pressure_rod_Pa"]
    if "motor_speed_rad_s" in run.frame:
        omega, source = p.mean["motor_speed_rad_s"], "measured"
    else:
        omega, source = float(run.meta_si["speed_command_rad_s"]), "commanded"
    dp = abs(pr - crack)
    if dp <= 0:
        raise IdentificationError(f"run {run.name}: the rod pressure equals the cracking pressure")
    eta = pump.volumetric_efficiency(omega, dp, f"{dataset}/{run.name}" if dataset else run.name)
    q_pump = pump.displacement_m3_rad * omega * eta["value"]
    q_leak = q_pump - area_rod * v
    denom = c_d * math.sqrt(2.0 * dp / rho)
    area = q_leak / denom
    # linear propagation: velocity, pressure (through dp and the orifice law), pump
    dA_dv = -area_rod / denom
    dq_ddp = -pump.k_leak_m3_s_Pa - pump.displacement_m3_rad * omega * pump.compression_loss_1_Pa
    dA_dp = dq_ddp / denom - 0.5 * area / dp
    var_noise = (dA_dv * v_se) ** 2 + (dA_dp * pr_se) ** 2
    common = (dA_dv * v * calibration_rel) ** 2 + (dA_dp * pr * calibration_rel) ** 2
    common += pump.flow_variance(omega, dp) / denom**2
    var = var_noise + common
    stderr = math.sqrt(var) if math.isfinite(var) else None
    return LeakagePoint(
        run=run.name,
        speed_command_rpm=float(run.meta_si["speed_command_rad_s"]) / RPM_RAD_S,
        load_lbf=float(run.meta_si["load_N"]) / LBF_N,
        window_start_s=p.start_s,
        window_end_s=p.end_s,
        velocity_m_s=v,
        velocity_sem=v_se,
        pressure_rod_Pa=pr,
        pressure_rod_sem=pr_se,
        motor_speed_rad_s=omega,
        motor_speed_source=source,
        delta_p_Pa=dp,
        q_pump_m3_s=q_pump,
        q_leak_m3_s=q_leak,
        orifice_area_m2=area,
        orifice_area_stderr_m2=stderr,
        orifice_area_common_var=common,
        pump_flags=list(eta.get("flags", [])),
    )


def identify_leakage(datasets: list[Dataset], pump_docs: dict[str, dict],
                     c_d: float = C_D, calibration_rel: float = 0.005
                     ) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    """Leakage orifice areas of every lift run (Table 2.4).

    ``pump_docs`` maps each lift dataset id to the identified pump document of the
    pump that characterised it.  Returns the ``identified/leakage.json`` document,
    the per-run table and the per-speed table (mean over loads, with the dataset's id:
    the workflow runs one lift-test dataset at a time, because rigs of different
    hardware are never averaged together).
    """
    ids = sorted({ds.id for ds in datasets})
    if len(ids) > 1:
        raise IdentificationError(
            f"the leakage areas are identified one lift-test dataset at a time, got {ids}: "
            "rigs of different hardware are never averaged together")
    rows, flags = [], []
    for ds in datasets:
        if ds.kind != "lift_test":
            raise IdentificationError(f"dataset {ds.id} is a {ds.kind} dataset, not a lift test")
        meta = ds.metadata_si
        disp = meta.get("pump", {}).get("displacement_m3_rev")
        pump = PumpFlowModel.from_identified(pump_docs[ds.id], disp)
        pump_flags: list[str] = []
        for run in ds.runs:
            try:
                pt = leakage_point(run, meta, pump, c_d, calibration_rel, ds.id)
            except NonPhysicalEstimate:
                raise
            except IdentificationError as exc:
                flags.append(f"{ds.id}: {exc}")
                continue
            if pt.motor_speed_source == "commanded":
                flags.append(f"{ds.id}/{run.name}: motor speed not recorded; commanded speed used")
            pump_flags += [f"{run.name}: {f}" for f in pt.pump_flags]
            if pt.q_leak_m3_s <= 0:
                flags.append(f"{ds.id}/{run.name}: the piston moved faster than the pump delivers "
                             "(negative leakage); check the pump identification")
            rows.append({"dataset": ds.id, **{k: v for k, v in pt.__dict__.items() if k != "pump_flags"},
                         "pump_flow_clipped": bool(pt.pump_flags)})
        if pump_flags:  # one flag per dataset: the first run's, and how many runs
            flags.append(f"{ds.id}/{pump_flags[0]} (the delivered flow used is D ω; so at "
                         f"{len(pump_flags)} of {len(ds.runs)} runs, column pump_flow_clipped)")
    if not rows:
        raise IdentificationError(
            "no lift run has a steady window, so no leakage area can be computed:\n  "
            + "\n  ".join(flags)
        )
    table = pd.DataFrame(rows)
    by_speed = (
        table.groupby(["dataset", "speed_command_rpm"])
        .agg(orifice_area_m2=("orifice_area_m2", "mean"), n_runs=("orifice_area_m2", "size"),
             orifice_area_std_m2=("orifice_area_m2", "std"),
             common_var=("orifice_area_common_var", "mean"))
        .reset_index()
    )
    # spread over loads (independent) plus the part common to all runs (calibration, pump)
    by_speed["orifice_area_stderr_m2"] = np.sqrt(
        by_speed["orifice_area_std_m2"].fillna(0.0) ** 2 / by_speed["n_runs"] + by_speed["common_var"])
    params = {}
    where = ", ".join(sorted({ds.id for ds in datasets}))
    for _, r in by_speed.iterrows():
        se = r["orifice_area_stderr_m2"]
        name = f"orifice_area_{int(round(r['speed_command_rpm'])):04d}rpm_m2"
        # the per-run areas' stderr already holds the calibration gains (common part)
        params[name] = physical_entry(
            param_entry(r["orifice_area_m2"], se, "m2", speed_command_rpm=float(r["speed_command_rpm"]),
                        n_runs=int(r["n_runs"])), "cylinder_leak_area_m2", name=name, stage="leakage",
            dataset=where, flags=flags,
            check="the pump identification the leakage stage used (its displacement and volumetric "
                  "efficiency), and the cylinder's rod area and the potentiometer calibration in dataset.yaml")
    slope, intercept, slope_se = _area_speed_trend(by_speed)
    if slope is not None:
        params["orifice_area_slope_m2_per_rpm"] = param_entry(slope, slope_se, "m2/rpm")
        params["orifice_area_intercept_m2"] = param_entry(intercept, None, "m2")
    doc = {
        "stage": "leakage",
        "datasets": sorted({ds.id for ds in datasets}),
        "parameters": params,
        "fit": fit_block("steady-state flow balance (eq 2.19) and orifice law (eq 2.24), "
                         f"C_d = {c_d:g}; per-speed mean over loads",
                         success=True, nfev=None, chisqr=None, redchi=None, aic=None, bic=None,
                         n_data=len(table), n_varys=len(by_speed),
                         message="closed form: one area per run, averaged per speed"),
        "flags": flags,
        "c_d": c_d,
        "calibration_uncertainty_rel": calibration_rel,
        "pressure_difference": "|P_rod,steady - P_crack,cap| (see docs/identification-leakage.md)",
    }
    per_run = table.rename(columns={})[
        ["dataset", "run", "speed_command_rpm", "load_lbf", "orifice_area_m2",
         "orifice_area_stderr_m2", "velocity_m_s", "pressure_rod_Pa", "delta_p_Pa",
         "motor_speed_rad_s", "motor_speed_source", "q_pump_m3_s", "q_leak_m3_s",
         "window_start_s", "window_end_s", "pump_flow_clipped"]
    ]
    return doc, per_run, by_speed[["dataset", "speed_command_rpm", "orifice_area_m2", "n_runs",
                                   "orifice_area_stderr_m2"]]


def _area_speed_trend(by_speed: pd.DataFrame):
    """Least-squares line of the per-speed areas against speed (the thesis's pattern:
    the area grows with speed).  Returns (slope, intercept, slope stderr) or Nones."""
    if len(by_speed) < 2:
        return None, None, None
    x = by_speed["speed_command_rpm"].to_numpy(float)
    y = by_speed["orifice_area_m2"].to_numpy(float)
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    if len(x) > 2:
        resid = y - A @ coef
        s2 = float(resid @ resid) / (len(x) - 2)
        cov = s2 * np.linalg.inv(A.T @ A)
        se = math.sqrt(cov[0, 0])
    else:
        se = None
    return float(coef[0]), float(coef[1]), se
