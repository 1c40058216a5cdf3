"""Figures of the design-requirements method (thesis Figs 3.2-3.7), the optimisation
and the model exploration.

Every function takes requirement frames made by ``hafo_id.design.inverse.requirements``
(or ``thesis_comparisons``) and only draws them: the physics is not recomputed
here, only SI values scaled to display units (MPa, L/min, 10³ rpm).

Each component figure has the thesis's four panels: A and B the component's two
requirement variables against time over the gait cycle, C one against the other,
D the component's power against time.  Panel order follows the thesis's captions
(Fig 3.2 force, velocity; 3.3 pressure, flow; 3.4 torque, speed; 3.5 current,
voltage).  Several configurations share the axes; the first is drawn solid, the
second dashed (as in the thesis), further ones dotted and dash-dotted.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot (no global
state, no display needed, whatever the pyplot backend; saving renders with Agg
for PNG); ``save_figure`` writes PDF and PNG.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from hafo_id.io.units import PSI_PA

#: component -> (panel A, panel B, power): (column, axis label, factor from SI).
COMPONENTS: dict[
    str, tuple[tuple[str, str, float], tuple[str, str, float], tuple[str, str, float]]
] = {
    "piston": (
        ("piston_force_N", "piston force F (N)", 1.0),
        ("piston_velocity_m_s", "piston velocity v (m/s)", 1.0),
        ("piston_power_W", "piston power F·v (W)", 1.0),
    ),
    "pump": (
        ("pump_pressure_Pa", "pump pressure P (MPa)", 1e-6),
        ("pump_flow_m3_s", "pump flow rate Q (L/min)", 6e4),
        ("pump_power_W", "hydraulic power P·Q (W)", 1.0),
    ),
    "motor": (
        ("motor_torque_Nm", "motor torque T₂ (N·m)", 1.0),
        ("motor_speed_rpm", "motor speed ω₂ (10³ rpm)", 1e-3),
        ("motor_power_W", "motor power T₂·ω₂ (W)", 1.0),
    ),
    "battery": (
        ("battery_current_A", "battery current i (A)", 1.0),
        ("battery_voltage_V", "battery voltage U (V)", 1.0),
        ("battery_power_W", "battery power i·U (W)", 1.0),
    ),
}

#: x axes: column -> (label, factor).
X_AXES = {
    "time_s": ("time in gait cycle (s)", 1.0),
    "gait_percent": ("gait cycle (%)", 1.0),
}

LINESTYLES = ("-", "--", ":", "-.")
COLORS = ("#1f4e79", "#b03a2e", "#2e7d32", "#6a1b9a")

#: the thesis figures: file stem -> (comparison key, component, title).
THESIS_FIGURES: dict[str, tuple[str, str, str]] = {
    "fig3_2_piston": (
        "moment_arm",
        "piston",
        "Fig 3.2 — force and velocity at the piston, 14 cm vs 10 cm arm",
    ),
    "fig3_3_pump": (
        "moment_arm",
        "pump",
        "Fig 3.3 — pressure and flow out of the pump, 14 cm vs 10 cm arm",
    ),
    "fig3_4_motor": (
        "moment_arm",
        "motor",
        "Fig 3.4 — torque and speed out of the motor, 14 cm vs 10 cm arm",
    ),
    "fig3_5_battery": (
        "moment_arm",
        "battery",
        "Fig 3.5 — current and voltage out of the battery, 14 cm vs 10 cm arm",
    ),
    "fig3_6_motor_pump_displacement": (
        "pump_displacement",
        "motor",
        "Fig 3.6 — motor torque and speed, 0.40 vs 0.21 cc/rev pump",
    ),
    "fig3_7_battery_motor": (
        "motor",
        "battery",
        "Fig 3.7 — battery current and voltage, maxon 370426 vs 339286",
    ),
}


def component_figure(
    frames: Mapping[str, pd.DataFrame], component: str, title: str | None = None, x: str = "time_s"
) -> Figure:
    """Four-panel figure of one component for several configurations (label -> frame)."""
    if component not in COMPONENTS:
        raise KeyError(f"component must be one of {sorted(COMPONENTS)}, got {component!r}")
    if not frames:
        raise ValueError("no requirement frames to plot")
    (a_col, a_label, a_f), (b_col, b_label, b_f), (p_col, p_label, p_f) = COMPONENTS[component]
    x_label, x_f = X_AXES[x]
    fig = Figure(figsize=(9.0, 6.8), layout="constrained")
    axes = fig.subplots(2, 2)
    ax_a, ax_b, ax_c, ax_d = axes.ravel()
    for k, (label, frame) in enumerate(frames.items()):
        style = {
            "linestyle": LINESTYLES[k % len(LINESTYLES)],
            "color": COLORS[k % len(COLORS)],
            "linewidth": 1.6,
            "label": label,
        }
        xs = frame[x].to_numpy(float) * x_f
        a = frame[a_col].to_numpy(float) * a_f
        b = frame[b_col].to_numpy(float) * b_f
        p = frame[p_col].to_numpy(float) * p_f
        ax_a.plot(xs, a, **style)
        ax_b.plot(xs, b, **style)
        ax_c.plot(b, a, **style)
        ax_d.plot(xs, p, **style)
    for ax, ylab, xlab, tag in (
        (ax_a, a_label, x_label, "A"),
        (ax_b, b_label, x_label, "B"),
        (ax_c, a_label, b_label, "C"),
        (ax_d, p_label, x_label, "D"),
    ):
        ax.set_xlabel(xlab)
        ax.set_ylabel(ylab)
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.set_title(tag, loc="left", fontweight="bold")
    ax_c.axvline(0.0, color="0.6", linewidth=0.6)
    ax_a.legend(loc="best", fontsize="small", frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig: Figure, stem: str | Path, dpi: int = 150, caption: str | None = None) -> list[Path]:
    """Write ``<stem>.pdf`` and ``<stem>.png`` fitted for print (``report.style``);
    ``caption`` (or the thesis figure's title) goes into the PNG's ``Description``.
    Returns the paths."""
    from hafo_id.report import style

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    style.fit_for_print(fig)
    if caption is None and stem.name in THESIS_FIGURES:
        caption = THESIS_FIGURES[stem.name][2]
    pdf, png = stem.with_suffix(".pdf"), stem.with_suffix(".png")
    fig.savefig(pdf, metadata={"CreationDate": None, "ModDate": None})
    fig.savefig(png, dpi=dpi, metadata=style.png_metadata(fig, caption))
    return [pdf, png]


def thesis_figures(
    comparisons: Mapping[str, Mapping[str, pd.DataFrame]], out_dir: str | Path, x: str = "time_s"
) -> dict[str, list[Path]]:
    """Figs 3.2-3.7 from ``inverse.thesis_comparisons(...)``; returns stem -> written paths.

    ``comparisons`` needs the keys ``moment_arm`` (Figs 3.2-3.5),
    ``pump_displacement`` (3.6) and ``motor`` (3.7); a missing key skips its figures.
    """
    out_dir = Path(out_dir)
    written: dict[str, list[Path]] = {}
    for stem, (key, component, title) in THESIS_FIGURES.items():
        if key not in comparisons:
            continue
        fig = component_figure(comparisons[key], component, title=title, x=x)
        written[stem] = save_figure(fig, out_dir / stem)
    return written


def pareto_figure(sample, sweep, front, optima=None, prototype=None) -> Figure:
    """Battery power against mass: the Latin-hypercube sample (feasible / not), the
    sweep designs, the Pareto front and the thesis-constrained optima.

    ``sample``/``sweep``/``front`` are the frames of ``hafo_id.design.optimise``
    (columns ``avg_battery_power_W``, ``mass_kg``, ``feasible``); ``optima`` maps a
    label to an evaluated design row; ``prototype`` is drawn when it is given.
    """
    fig = Figure(figsize=(7.5, 5.2), layout="constrained")
    ax = fig.subplots()
    infeas = sample[~sample["feasible"].astype(bool)]
    feas = sample[sample["feasible"].astype(bool)]
    ax.scatter(infeas["mass_kg"], infeas["avg_battery_power_W"], s=2, color="0.85",
               label=f"LHS, infeasible ({len(infeas)})", rasterized=True)
    ax.scatter(feas["mass_kg"], feas["avg_battery_power_W"], s=6, color="#6a9fd4",
               label=f"LHS, feasible ({len(feas)})")
    if sweep is not None and len(sweep):
        sf = sweep[sweep["feasible"].astype(bool)]
        ax.scatter(sf["mass_kg"], sf["avg_battery_power_W"], s=10, marker="x", color="#2e7d32",
                   label=f"sweep, locally non-dominated ({len(sf)})")
    ax.plot(front["mass_kg"], front["avg_battery_power_W"], "o-", color="#b03a2e",
            label=f"Pareto front ({len(front)})")
    markers = ("*", "D", "s", "^")
    for k, (label, row) in enumerate((optima or {}).items()):
        ax.plot(row["mass_kg"], row["avg_battery_power_W"], markers[k % 4], ms=11,
                color="#6a1b9a", label=f"§4.5-constrained optimum, min {label}")
    if prototype is not None:
        ax.annotate(
            f"prototype: {prototype['avg_battery_power_W']:.0f} W, infeasible",
            xy=(0.02, 0.97), xycoords="axes fraction", va="top", fontsize="small",
        )
    ax.set_xlabel("mass proxy: motor + pump + cylinder (kg)")
    ax.set_ylabel("cycle-average battery power (W)")
    ax.set_yscale("log")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(fontsize="x-small", frameon=False, loc="upper right")
    fig.suptitle("Design optimisation: battery power vs mass")
    return fig


def exploration_figure(table, traces) -> Figure:
    """Figs 3.21-3.26 in one figure: (a) cylinder efficiency (eq 2.25) vs cracking
    pressure, (b) vs bore, (c) steady flow and motor torque vs pump displacement,
    (d) rod pressure rise for several bulk moduli, (e) steady flow vs density and
    viscosity, (f) the gait's maximum demand (rod/cap pressure against time).

    ``table`` is the exploration table (``hafo_id.design.explore``); ``traces``
    maps (study, value) to a time-series frame.
    """
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    ax = fig.subplots(2, 3).ravel()
    t = table
    for k, (study, xlabel) in enumerate((("cracking", "cracking pressure (psi)"),
                                         ("bore", "bore diameter (in)"))):
        s = t[t["study"] == study]
        ax[k].plot(s["value"], s["cylinder_efficiency_eq2_25"], "o-", label="simulated, eq 2.25")
        ax[k].plot(s["value"], s["cylinder_efficiency_closed_form"], "--",
                   label="F / (F + p_crack A_C)")
        ax[k].plot(s["value"], s["cylinder_efficiency_overall"], "s:",
                   label="F v / (p_R Q) incl. leakage")
        ax[k].set_xlabel(xlabel)
        ax[k].set_ylabel("cylinder efficiency (-)")
        ax[k].legend(fontsize="x-small", frameon=False)
    ax[0].set_title("Fig 3.22 cracking pressure", loc="left")
    ax[1].set_title("Fig 3.23 bore", loc="left")
    s = t[t["study"] == "displacement"]
    ax[2].plot(s["value"], s["pump_flow_ss_m3_s"] * 6e7, "o-", label="pump flow (cc/min)")
    ax2 = ax[2].twinx()
    ax2.plot(s["value"], s["motor_torque_ss_Nm"], "s--", color="#b03a2e", label="motor torque")
    ax2.set_ylabel("motor torque (N·m)")
    ax[2].set_xlabel("pump displacement (cc/rev)")
    ax[2].set_ylabel("pump flow (cc/min)")
    ax[2].set_title("Fig 3.24 displacement", loc="left")
    for (study, value), tr in sorted(traces.items()):
        if study == "bulk_modulus":
            ax[3].plot(tr["time_s"], tr["pressure_rod_Pa"] * 1e-6, label=f"E = {value:g} GPa")
    ax[3].set_xlabel("time (s)")
    ax[3].set_ylabel("rod-side pressure (MPa)")
    ax[3].set_title("Fig 3.25 bulk modulus", loc="left")
    ax[3].legend(fontsize="x-small", frameon=False)
    for study, marker in (("density", "o-"), ("viscosity", "s--")):
        s = t[t["study"] == study]
        if len(s):
            base = s["velocity_ss_m_s"].max()
            ax[4].plot(s["value"] / s["value"].max(), s["velocity_ss_m_s"] / base, marker,
                       label=f"{study} ({s['value'].min():g}-{s['value'].max():g} {s['unit'].iloc[0]})")
    ax[4].set_xlabel("value / largest value")
    ax[4].set_ylabel("steady piston velocity / largest")
    ax[4].set_title("Fig 3.26 density and viscosity", loc="left")
    ax[4].legend(fontsize="x-small", frameon=False)
    for (study, _value), tr in traces.items():
        if study == "gait_demand":
            ax[5].plot(tr["time_s"], tr["pressure_rod_Pa"] / PSI_PA, label="rod side")
            ax[5].plot(tr["time_s"], tr["pressure_cap_Pa"] / PSI_PA, "--", label="cap side")
    ax[5].set_xlabel("time (s)")
    ax[5].set_ylabel("pressure (psi)")
    ax[5].set_title("Fig 3.21 gait maximum demand", loc="left")
    ax[5].legend(fontsize="x-small", frameon=False)
    for a in ax:
        a.grid(True, linewidth=0.4, alpha=0.5)
    fig.suptitle("Model exploration (thesis §3.5) with the transient simulator")
    return fig


__all__ = [
    "COMPONENTS",
    "THESIS_FIGURES",
    "component_figure",
    "exploration_figure",
    "pareto_figure",
    "save_figure",
    "thesis_figures",
]
