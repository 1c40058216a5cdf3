"""Model exploration (thesis §3.5, Figs 3.21-3.26) with the transient lift-test simulator.

Each *study* varies one parameter of the prototype set (``load_parameters
("prototype")``, Table 2.3) in a lift test (``LiftExperiment``: a step of motor
speed, a constant load, piston retracting = plantarflexion) and reads the
steady state (mean over the last ``STEADY_FRACTION`` of the run) and the rise:

==============  =========================================  ==========================
study           parameter(s) changed                       thesis
==============  =========================================  ==========================
``cracking``    cap-side check valve cracking pressure     Fig 3.22 (efficiency)
``bore``        bore (cap area; rod scaled with the bore   Fig 3.23 (efficiency)
                at the prototype's rod/bore ratio)
``displacement``pump displacement                          Fig 3.24 (flow, torque)
``bulk_modulus``oil bulk modulus                           Fig 3.25 (rise)
``density``     oil density                                Fig 3.26 (flow)
``viscosity``   oil viscosity                              Fig 3.26 (flow)
``gait_demand`` load = peak piston force of the gait at    Fig 3.21
                the 14 cm arm, command = the motor speed
                the gait's peak velocity needs, unlimited
                supply voltage
==============  =========================================  ==========================

Cylinder force efficiency is eq 2.25, ``eta_p = F_load / (p_R A_R)``; at steady
state eq 2.18 gives ``p_R A_R = F_load + p_C A_C + D v`` with ``p_C`` the cap
pressure the check valve holds (its cracking pressure plus the small opening
overpressure), so ``eta_p ~ F / (F + p_crack A_C)``.  Both the simulated value
and that closed form are reported.  The "overall" cylinder efficiency
``F v / (p_R Q_R)`` (power out over hydraulic power into the rod side) includes
cross-piston leakage as well.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from hafo_id.io.units import INCH_M, PSI_PA, RPM_RAD_S

#: fraction of the run at its end averaged as the steady state.
STEADY_FRACTION = 0.15
#: the thesis's heaviest lift-test load (105 lbf = 467 N) and a mid speed.
LOAD_N = 467.0
SPEED_RPM = 2000.0

#: study -> (unit of the swept value, default values, experiment duration s).
STUDIES: dict[str, tuple[str, tuple[float, ...], float]] = {
    "cracking": ("psi", (10.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0), 3.0),
    "bore": ("in", (0.5, 0.625, 0.75, 0.875, 1.0625, 1.25, 1.5), 1.5),
    "displacement": ("cc/rev", (0.1, 0.21, 0.4, 0.6, 0.8), 2.0),
    "bulk_modulus": ("GPa", (0.5, 1.0, 1.8, 3.0), 3.0),
    "density": ("kg/m3", (700.0, 870.0, 1000.0), 3.0),
    "viscosity": ("cSt", (10.0, 20.0, 40.0, 80.0), 3.0),
    "gait_demand": ("cm arm", (14.0,), 0.28),
}


def _prototype():
    """The prototype parameter set (``parameters/prototype.yaml``, Table 2.3)."""
    from hafo_id.parameters import load_parameters

    return load_parameters("prototype")


def overrides_for(study: str, value: float, base=None) -> dict[str, float]:
    """Parameter overrides (SI) of one study point."""
    if study == "cracking":
        return {"check_valve_cap_cracking_Pa": value * PSI_PA}
    if study == "bore":
        proto = _prototype()  # the rod scales with the bore at the prototype's area ratio
        a_cap = math.pi * (value * INCH_M) ** 2 / 4.0
        return {"cylinder_area_cap_m2": a_cap, "cylinder_area_rod_m2":
                a_cap * proto.cylinder_area_rod_m2 / proto.cylinder_area_cap_m2}
    if study == "displacement":
        return {"pump_displacement_m3_rad": value * 1e-6 / (2.0 * math.pi)}
    if study == "bulk_modulus":
        return {"fluid_bulk_modulus_Pa": value * 1e9}
    if study == "density":
        return {"fluid_density_kg_m3": value}
    if study == "viscosity":
        return {"fluid_viscosity_m2_s": value * 1e-6}
    if study == "gait_demand":
        return {"supply_voltage_V": 1.0e4}
    raise KeyError(f"unknown study {study!r}; known: {sorted(STUDIES)}")


def gait_demand_point(moment_arm_m: float = 0.14, demand=None) -> tuple[float, float]:
    """(load N, motor speed rad/s) the gait's maximum demand asks of the prototype
    (Fig 3.21): the peak piston force and the pump speed for the peak retraction
    velocity on the rod-side area, ideal pump (eqs 2.1-2.6)."""
    if demand is None:
        from hafo_id.design.gait_source import load_bundled_gait
        from hafo_id.design.optimise import demand_from_gait

        demand = demand_from_gait(load_bundled_gait())
    force = demand.peak_torque_Nm / moment_arm_m
    v = moment_arm_m * float(np.max(demand.angular_velocity_rad_s))
    proto = _prototype()
    speed = proto.cylinder_area_rod_m2 * v / proto.pump_displacement_m3_rad
    return force, speed


def experiment_for(study: str, value: float, demand=None):
    """The lift test of one study point."""
    from hafo_id.circuit import LiftExperiment

    duration = STUDIES[study][2]
    if study == "gait_demand":
        load, speed = gait_demand_point(value / 100.0, demand)
        return LiftExperiment(speed_command_rad_s=speed, load_N=load, duration_s=duration,
                              command_start_s=0.02, sample_rate_Hz=2000.0)
    return LiftExperiment(speed_command_rad_s=SPEED_RPM * RPM_RAD_S, load_N=LOAD_N,
                          duration_s=duration, sample_rate_Hz=500.0)


def summarise(result, study: str, value: float, params) -> dict[str, Any]:
    """Steady-state and rise metrics of one simulated lift test."""
    t = result["time_s"]
    n = len(t)
    tail = slice(int(n * (1.0 - STEADY_FRACTION)), n)
    p_r = result["pressure_rod_Pa"]
    p_c = result["pressure_cap_Pa"]
    v = result["velocity_m_s"]
    q_pump = result["pump_flow_m3_s"]
    load = result.experiment.load_N
    a_r = params.cylinder_area_rod_m2
    a_c = params.cylinder_area_cap_m2
    p_crack = params.check_valve_cap_cracking_Pa
    pr_ss, pc_ss, v_ss = (float(np.mean(x[tail])) for x in (p_r, p_c, v))
    t0 = result.experiment.command_start_s
    after = t >= t0
    reach = np.nonzero(after & (p_r >= 0.9 * pr_ss))[0]
    rise = float(t[reach[0]] - t0) if reach.size else float("nan")
    qreach = np.nonzero(after & (q_pump >= 0.9 * float(np.mean(q_pump[tail]))))[0]
    q_rise = float(t[qreach[0]] - t0) if qreach.size else float("nan")
    return {
        "study": study,
        "value": float(value),
        "unit": STUDIES[study][0],
        "load_N": float(load),
        "speed_command_rpm": float(result.experiment.speed_command_rad_s / RPM_RAD_S),
        "area_cap_m2": float(a_c),
        "area_rod_m2": float(a_r),
        "cracking_pressure_Pa": float(p_crack),
        "pressure_rod_ss_Pa": pr_ss,
        "pressure_cap_ss_Pa": pc_ss,
        "velocity_ss_m_s": v_ss,
        "pump_flow_ss_m3_s": float(np.mean(q_pump[tail])),
        "flow_check_cap_ss_m3_s": float(np.mean(result["flow_check_cap_m3_s"][tail])),
        "flow_leak_ss_m3_s": float(np.mean(result["flow_leak_m3_s"][tail])),
        "motor_torque_ss_Nm": float(np.mean(result["motor_torque_Nm"][tail])),
        "pump_torque_ss_Nm": float(np.mean(result["pump_torque_Nm"][tail])),
        "electrical_power_ss_W": float(np.mean(result["power_electrical_W"][tail])),
        "cylinder_efficiency_eq2_25": float(load / (pr_ss * a_r)),
        "cylinder_efficiency_closed_form": float(load / (load + p_crack * a_c)),
        "cylinder_efficiency_closed_form_sim_pc": float(load / (load + pc_ss * a_c)),
        "cylinder_efficiency_overall": float(load * v_ss / (pr_ss * float(np.mean(q_pump[tail]))))
        if abs(float(np.mean(q_pump[tail]))) > 0 else float("nan"),
        "pressure_rise_time_s": rise,
        "flow_rise_time_s": q_rise,
        "max_pressure_rod_Pa": float(np.max(p_r)),
    }


def run_study_point(study: str, value: float, params_base="prototype") -> tuple[dict, Any]:
    """Simulate one study point; returns (summary, SimulationResult)."""
    from hafo_id.circuit.simulation import simulate
    from hafo_id.parameters import load_parameters

    params = load_parameters(params_base, overrides_for(study, value))
    exp = experiment_for(study, value)
    t0 = time.perf_counter()
    res = simulate(params, exp)
    summary = summarise(res, study, value, params)
    summary["elapsed_s"] = time.perf_counter() - t0
    return summary, res


def run_studies(studies: Mapping[str, Sequence[float]] | None = None, n_jobs: int = 2):
    """Every point of ``studies`` (default ``STUDIES``) with ``simulate_batch``.

    Returns (table, results): one summary row per point and the simulation results
    in the same order.
    """
    from hafo_id.circuit.simulation import simulate_batch
    from hafo_id.parameters import load_parameters

    studies = studies or {k: v[1] for k, v in STUDIES.items()}
    points = [(s, float(v)) for s, values in studies.items() for v in values]
    params = [load_parameters("prototype", overrides_for(s, v)) for s, v in points]
    exps = [experiment_for(s, v) for s, v in points]
    results = simulate_batch(params, exps, n_jobs=n_jobs)
    rows = [summarise(r, s, v, p) for r, (s, v), p in zip(results, points, params, strict=True)]
    return pd.DataFrame(rows), results


def study_frame(studies: Mapping[str, Sequence[float]] | None = None) -> pd.DataFrame:
    """Paramspace frame (columns ``study``, ``value``) of the exploration points."""
    studies = studies or {k: v[1] for k, v in STUDIES.items()}
    for s in studies:
        if s not in STUDIES:
            raise KeyError(f"unknown exploration study {s!r}; known: {sorted(STUDIES)}")
    rows = [(s, float(v)) for s, values in studies.items() for v in values]
    return pd.DataFrame(rows, columns=["study", "value"])


__all__ = [
    "LOAD_N",
    "SPEED_RPM",
    "STUDIES",
    "experiment_for",
    "gait_demand_point",
    "overrides_for",
    "run_studies",
    "run_study_point",
    "study_frame",
    "summarise",
]
