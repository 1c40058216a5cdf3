"""Component figures: pump (thesis Figs 3.11-3.13) and motor (Fig 3.14, efficiency).

Every function takes the identification result document (what
``identified/<stage>.json`` holds) and the points table (what
``tables/<stage>_points.csv`` holds, contract columns only), draws data as markers
and the identified model as lines (evaluated from the document's parameters,
never refitted), and writes ``<out>.pdf`` and ``<out>.png``.  Returns the paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hafo_id.identify.motor import model_current, model_speed
from hafo_id.identify.pump import cluster_pressures, model_flow, model_torque
from hafo_id.io.units import PSI_PA, RPM_RAD_S
from hafo_id.report import style

#: file stem -> caption: what each component figure shows (the PNG's Description; the
#: reports' caption, also for a figure drawn before captions were written)
CAPTIONS = {
    "fig_pump_torque_pressure": "Pump shaft torque against outlet pressure at each shaft speed: the pump "
                                "stand's steady plateaus (markers) and the identified pump model (lines), "
                                "as Fig. 3.11 of the reference thesis.",
    "fig_pump_flow_speed": "Pump outlet flow (left) and volumetric efficiency Q / (D w) (right) against "
                           "shaft speed at each pressure level: plateaus (markers) and the identified "
                           "model (lines), as Fig. 3.12 of the reference thesis.",
    "fig_pump_efficiency_power": "Pump total efficiency against hydraulic output power: plateaus "
                                 "(markers), the identified model at the nominal speed and the mean "
                                 "efficiencies the stage reports, as Fig. 3.13 of the reference thesis.",
    "fig_motor_torque_speed": "Motor shaft speed against brake torque at each commanded speed, cw (left) "
                              "and ccw (right) rotation: dynamometer plateaus (markers) and the identified "
                              "motor and speed-controller model (lines), as Fig. 3.14 of the reference "
                              "thesis.",
    "fig_motor_efficiency": "Motor and speed-controller efficiency w T / (V I) (eq. 2.23) against brake "
                            "torque at each commanded speed, cw (left) and ccw (right): dynamometer "
                            "plateaus (markers) and the identified model (lines).",
}


def _save(fig, out: str | Path) -> list[Path]:
    return style.save(fig, out, caption=CAPTIONS.get(Path(out).name))


def _values(doc: dict) -> dict[str, float]:
    return {k: v["value"] for k, v in doc["parameters"].items() if isinstance(v, dict) and v.get("value") is not None}


# ------------------------------------------------------------------ pump
def pump_torque_pressure(doc: dict, points: pd.DataFrame, out: str | Path) -> list[Path]:
    """Shaft torque versus outlet pressure at each speed (Fig 3.11)."""
    pv, D = _values(doc), float(doc["model"]["displacement_m3_rad"])
    fig, ax = style.figure()
    groups = list(points.groupby(["dataset", "run"], sort=True))
    for color, (_key, g) in zip(style.series_colors(len(groups)), groups, strict=True):
        w = float(g.speed_rpm.mean()) * RPM_RAD_S
        ax.plot(g.pressure_Pa / 1e6, g.torque_Nm, style.MARKER_DATA, color=color,
                label=f"{g.speed_rpm.mean():.0f} rpm (data)", ls="none")
        p = np.linspace(0.0, float(g.pressure_Pa.max()) * 1.05, 50)
        ax.plot(p / 1e6, model_torque(pv, w, p, D), style.LINESTYLE_MODEL_AFTER, color=color, lw=1.0)
    ax.plot([], [], style.LINESTYLE_MODEL_AFTER, color=style.DATA, label="identified model")
    ax.set_xlabel("outlet pressure p [MPa]")
    ax.set_ylabel("shaft torque T [N m]")
    ax.set_title("Pump torque versus pressure")
    ax.legend()
    return _save(fig, out)


def pump_flow_speed(doc: dict, points: pd.DataFrame, out: str | Path) -> list[Path]:
    """Outlet flow versus shaft speed at each pressure level (Fig 3.12); right: the
    same as volumetric efficiency Q / (D w), where the levels separate."""
    pv, D = _values(doc), float(doc["model"]["displacement_m3_rad"])
    labels = cluster_pressures(points.pressure_Pa.to_numpy())
    levels = np.unique(labels)
    fig, (ax, ax2) = style.figure(1, 2, figsize=(9.0, 3.8))
    n = np.linspace(max(float(points.speed_rpm.min()) * 0.8, 1.0), float(points.speed_rpm.max()) * 1.05, 50)
    for color, lab in zip(style.series_colors(len(levels)), levels, strict=True):
        g = points[labels == lab]
        p = float(g.pressure_Pa.mean())
        w = g.speed_rpm.to_numpy() * RPM_RAD_S
        ax.plot(g.speed_rpm, g.flow_m3_s * 6e4, style.MARKER_DATA, color=color, ls="none",
                label=f"{p / PSI_PA:.0f} psi (data)")
        ax2.plot(g.speed_rpm, g.flow_m3_s / (D * w), style.MARKER_DATA, color=color, ls="none")
        q = model_flow(pv, n * RPM_RAD_S, p, D)
        ax.plot(n, q * 6e4, style.LINESTYLE_MODEL_AFTER, color=color, lw=1.0)
        ax2.plot(n, q / (D * n * RPM_RAD_S), style.LINESTYLE_MODEL_AFTER, color=color, lw=1.0)
    ax.plot([], [], style.LINESTYLE_MODEL_AFTER, color=style.DATA, label="identified model")
    ax.set_xlabel("shaft speed n [rpm]")
    ax.set_ylabel("outlet flow Q [L/min]")
    ax.set_title("Pump flow versus speed")
    ax.legend()
    ax2.set_xlabel("shaft speed n [rpm]")
    ax2.set_ylabel("volumetric efficiency Q / (D w) [1]")
    ax2.set_title("Volumetric efficiency")
    return _save(fig, out)


def pump_efficiency_power(doc: dict, points: pd.DataFrame, out: str | Path) -> list[Path]:
    """Total efficiency versus output power (Fig 3.13): data and the identified model
    at the nominal speed."""
    fig, ax = style.figure()
    ax.plot(points.power_out_W, points.eta_total, style.MARKER_DATA, color=style.DATA, ls="none",
            label="plateaus (data)")
    curve = doc.get("efficiency_curve_nominal")
    if curve:
        ax.plot(curve["power_out_W"], curve["eta_total"], style.LINESTYLE_MODEL_AFTER, color=style.MODEL_AFTER,
                label=f"identified model at {curve['speed_rpm']:.0f} rpm")
    par = doc["parameters"]
    for key, x, txt in (("eta_total_above_75W", None, "mean above 75 W"), ("eta_total_at_50W", 50.0, "mean 30-70 W")):
        v = par.get(key, {}).get("value")
        if v is None:
            continue
        if x is None:
            ax.hlines(v, 75.0, float(points.power_out_W.max()), colors=style.HIGHLIGHT, linestyles=":",
                      label=f"{txt}: {v:.2f}")
        else:
            ax.plot([x], [v], "D", color=style.HIGHLIGHT, label=f"{txt}: {v:.2f}")
    ax.set_xlabel("output power p Q [W]")
    ax.set_ylabel("total efficiency [1]")
    ax.set_ylim(0.0, 1.0)
    ax.set_title("Pump total efficiency versus output power")
    ax.legend(loc="lower right")
    return _save(fig, out)


# ------------------------------------------------------------------ motor
def _motor_model_curve(pv: dict[str, float], w_cmd: float, direction: str, V: float, tmax: float):
    """The identified model's speed against torque; a limit the stage did not identify
    (no value: no plateau reached it) limits nothing."""
    T = np.linspace(0.0, tmax, 120)
    pv = {"modulation_max_cw": np.inf, "modulation_max_ccw": np.inf, "current_limit": np.inf,
          "current_limit_droop": 0.0} | pv
    w = model_speed(pv, w_cmd, T, V, np.full(T.shape, direction))
    return T, w


def _motor_series(axes, points: pd.DataFrame, pv: dict[str, float], tmax: float):
    """Per rotation direction (one axis each, cw then ccw) and commanded speed: ``(ax,
    direction, color, command rpm, plateaus by torque, mean voltage, model T, model w)``,
    the model curve at the plateaus' mean supply voltage up to ``tmax``."""
    for ax, d in zip(axes, ("cw", "ccw"), strict=True):
        sub = points[points.direction == d]
        cmds = sorted(sub.speed_command_rpm.unique())
        for color, c in zip(style.series_colors(len(cmds)), cmds, strict=True):
            g = sub[sub.speed_command_rpm == c].sort_values("torque_Nm")
            V = float(g.voltage_V.mean())
            yield (ax, d, color, c, g, V, *_motor_model_curve(pv, c * RPM_RAD_S, d, V, tmax))


def motor_torque_speed(doc: dict, points: pd.DataFrame, out: str | Path) -> list[Path]:
    """Speed versus brake torque at each commanded speed, cw and ccw (Fig 3.14)."""
    pv = _values(doc)
    fig, axes = style.figure(1, 2, figsize=(9.0, 3.8), sharey=True)
    tmax = float(points.torque_Nm.max()) * 1.1
    for ax, _d, color, c, g, _V, T, w in _motor_series(axes, points, pv, tmax):
        ax.plot(g.torque_Nm, g.speed_rpm, style.MARKER_DATA, color=color, ls="none",
                label=f"{c:.0f} rpm command")
        ax.plot(T, w / RPM_RAD_S, style.LINESTYLE_MODEL_AFTER, color=color, lw=1.0)
    knee = pv.get("max_continuous_torque")
    if knee is not None:
        for ax in axes:
            ax.axvline(knee, color=style.HIGHLIGHT, ls=":", lw=1.0,
                       label=f"max continuous torque {knee:.3f} N m")
    return _finish_motor_figure(fig, axes, "shaft speed n [rpm]", out)


def motor_efficiency(doc: dict, points: pd.DataFrame, out: str | Path) -> list[Path]:
    """Motor + controller efficiency w T / (V I) (eq 2.23) over the operating range."""
    pv = _values(doc)
    fig, axes = style.figure(1, 2, figsize=(9.0, 3.8), sharey=True)
    tmax = float(points.torque_Nm.max()) * 1.05
    for ax, _d, color, c, g, V, T, w in _motor_series(axes, points, pv, tmax):
        ax.plot(g.torque_Nm, g.efficiency, style.MARKER_DATA, color=color, ls="none",
                label=f"{c:.0f} rpm command")
        T, w = T[1:], w[1:]
        eta = w * T / (V * model_current(pv, w, T, V))
        ax.plot(T, eta, style.LINESTYLE_MODEL_AFTER, color=color, lw=1.0)
    for ax in axes:
        ax.set_ylim(0.0, 1.0)
    return _finish_motor_figure(fig, axes, "efficiency w T / (V I) [1]", out)


def _finish_motor_figure(fig, axes, ylabel: str, out: str | Path) -> list[Path]:
    """Titles (cw, ccw), axis labels and the shared legend below of a motor figure;
    saved to ``out``."""
    for ax, d in zip(axes, ("cw", "ccw"), strict=True):
        ax.set_title(f"{d} rotation")
        ax.set_xlabel("brake torque T [N m]")
    axes[0].set_ylabel(ylabel)
    axes[0].plot([], [], style.LINESTYLE_MODEL_AFTER, color=style.DATA, label="identified model")
    axes[0].legend(loc="upper center", bbox_to_anchor=(1.05, -0.16), ncol=4)
    return _save(fig, out)


def all_component_figures(motor: tuple[dict, pd.DataFrame] | None, pump: tuple[dict, pd.DataFrame] | None,
                          out_dir: str | Path) -> list[Path]:
    """Every component figure into ``out_dir`` (names fig_pump_*, fig_motor_*)."""
    out_dir = Path(out_dir)
    paths: list[Path] = []
    if pump is not None:
        paths += pump_torque_pressure(*pump, out_dir / "fig_pump_torque_pressure")
        paths += pump_flow_speed(*pump, out_dir / "fig_pump_flow_speed")
        paths += pump_efficiency_power(*pump, out_dir / "fig_pump_efficiency_power")
    if motor is not None:
        paths += motor_torque_speed(*motor, out_dir / "fig_motor_torque_speed")
        paths += motor_efficiency(*motor, out_dir / "fig_motor_efficiency")
    return paths
