"""The plant's truth in the registry's terms: the committed mapping table and floors.

``plant_mapping.yaml`` lists every plant mechanism with the registry effect(s) that
name it, how its value maps to registry parameters, and its frozen detectability
floor (docs/plant-truth.md justifies each).  ``classify(truth_doc)`` reads a lift
dataset's truth document (``hafo_id.bench.lift_test``) and says, per mechanism, its
magnitude and status:

- ``truth``: in the registry and at or above its floor: the diagnosis should name it;
- ``outside_registry``: above its floor but no registry effect describes it;
- ``neutral``: present at the plant's nominal level or below its floor (selecting
  the matching effect is neither a hit nor a false claim);
- ``absent``.

Everything here works from the truth document only (plain dicts), so scoring never
re-simulates the plant.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

import yaml

from hafo_id.io.units import LBF_N, RPM_RAD_S

MAPPING_FILE = Path(__file__).with_name("plant_mapping.yaml")


@cache
def mapping_table() -> dict[str, Any]:
    """The committed table (``plant_mapping.yaml``)."""
    return yaml.safe_load(MAPPING_FILE.read_text(encoding="utf-8"))


def _hw(doc: dict, part: str, name: str) -> float:
    return float(doc["hardware"][part][name]["value"])


def _steady(doc: dict) -> list[dict[str, float]]:
    return [r["steady"] for r in doc["runs"]]


def _viscosity(doc: dict, temperature_degC: float) -> float:
    nu_ref = _hw(doc, "pump", "viscosity_ref")
    return nu_ref * math.exp(-_hw(doc, "pump", "viscosity_temp_coeff")
                             * (temperature_degC - _hw(doc, "pump", "temperature_ref")))


def _mean_load_N(doc: dict) -> float:
    loads = doc["protocol"]["loads_lbf"]
    return sum(loads) / len(loads) * LBF_N


def _d_w_mid(doc: dict) -> float:
    speeds = sorted(doc["protocol"]["speeds_rpm"])
    w = speeds[len(speeds) // 2] * RPM_RAD_S
    return _hw(doc, "pump", "displacement_cc_rev") * 1e-6 / (2 * math.pi) * w


def _areas(doc: dict) -> tuple[float, float]:
    bore = _hw(doc, "rig", "bore_m")
    rod = _hw(doc, "rig", "rod_diameter_m")
    a_c = math.pi * bore**2 / 4
    return a_c, a_c - math.pi * rod**2 / 4


def _kinetic_level_N(doc: dict, p_r: float, p_c: float, v: float) -> float:
    """The plant's seal friction while sliding, viscous part excluded: preload and its
    pressure-proportional piston and rod seal parts times the Stribeck factor at ``v``
    (``LiftRig.friction_kinetic_N``)."""
    f_c = (_hw(doc, "rig", "friction_preload_N") + _hw(doc, "rig", "friction_piston_seal_m2") * abs(p_r - p_c)
           + _hw(doc, "rig", "friction_rod_seal_m2") * max(p_r, 0.0))
    return f_c * (1 + (_hw(doc, "rig", "friction_breakaway_ratio") - 1) * math.exp(
        -((v / _hw(doc, "rig", "friction_stribeck_speed_m_s")) ** 2)))


def steady_friction_N(doc: dict) -> float:
    """Kinetic seal friction (preload + pressure parts + Stribeck at the steady speed),
    mean over the runs' steady lifting points; the viscous part excluded (the model
    has its own damping D)."""
    out = [_kinetic_level_N(doc, s["pressure_rod_Pa"], s["pressure_cap_Pa"], max(s["velocity_m_s"], 0.0))
           for s in _steady(doc)]
    return sum(out) / len(out)


#: a steady point slides (its friction is kinetic) above this speed
SLIDING_SPEED_M_S = 1e-3


def _friction_points(doc: dict) -> tuple[list[list[float]], list[float]]:
    """At each run's steady point while it slides up: the registry's seal-friction
    regressors ``[1, |p_R - p_C| + |p_R|, v]`` and the plant's kinetic friction (N)."""
    visc, nu_ref = _hw(doc, "rig", "friction_viscous_N_s_m"), _hw(doc, "pump", "viscosity_ref")
    rows, target = [], []
    for r in doc["runs"]:
        s = r["steady"]
        p_r, p_c, v = s["pressure_rod_Pa"], s["pressure_cap_Pa"], s["velocity_m_s"]
        if v <= SLIDING_SPEED_M_S:
            continue
        nu = _viscosity(doc, r["temperature_degC"])
        target.append(_kinetic_level_N(doc, p_r, p_c, v) + visc * nu / nu_ref * v)
        rows.append([1.0, abs(p_r - p_c) + abs(p_r), v])
    if not rows:
        raise ValueError(f"{doc.get('dataset', 'lift truth')}: no run slides at its steady point; the plant's "
                         "kinetic seal friction is not defined there")
    return rows, target


def _friction_projection(doc: dict) -> tuple[float, float, float] | tuple[None, None, None]:
    """The registry's seal friction closest to the plant's at the runs' steady points:
    the non-negative least-squares fit of ``F_C + c_p (|p_R - p_C| + |p_R|) + b v``
    (``effects/seal_friction.py`` while sliding up at a steady speed, where its tanh is
    1 and it has no Stribeck part) to the plant's kinetic friction there (preload and
    its two pressure-proportional seal parts times the Stribeck factor, plus the
    viscous part at the run's viscosity).  A misspecified fit converges to this
    projection (the pseudo-true parameters), not to any one of the plant's own
    numbers: the plant's rod and piston seals have two pressure coefficients where the
    registry has one, so the plant's preload alone is not the registry's ``F_C``.
    ``None`` each (no truth to cover) with fewer than three sliding steady points."""
    import numpy as np
    from scipy.optimize import nnls

    rows, target = _friction_points(doc)
    if len(rows) < 3:  # three terms: fewer points do not determine them
        return None, None, None
    a = np.asarray(rows)
    scale = np.linalg.norm(a, axis=0)
    x, _ = nnls(a / scale, np.asarray(target))
    f_c, c_p, b = (x / scale).tolist()
    return f_c, c_p, b


def plant_friction_at_steady_N(doc: dict) -> float:
    """The plant's kinetic seal friction, viscous part included, mean over the steady
    points where the runs slide (the projection's target)."""
    target = _friction_points(doc)[1]
    return sum(target) / len(target)


def registry_friction_at_steady_N(doc: dict, coulomb_N: float, pressure_coefficient_m2: float,
                                  viscous_N_s_m: float) -> float:
    """The registry's seal friction with the given parameters at the same steady points
    (the plant's pressures and speeds), mean: what a fitted friction law says the
    plant's friction is where the lifts run."""
    rows = _friction_points(doc)[0]
    return sum(coulomb_N + pressure_coefficient_m2 * s + viscous_N_s_m * v for _, s, v in rows) / len(rows)


def friction_coulomb_projected_N(doc: dict) -> float | None:
    """``seal_friction.F_coulomb_N`` of the projection (:func:`_friction_projection`)."""
    return _friction_projection(doc)[0]


def friction_pressure_coefficient_projected_m2(doc: dict) -> float | None:
    """``seal_friction.pressure_coefficient_m2`` of the projection (N/Pa)."""
    return _friction_projection(doc)[1]


def friction_viscous_projected_N_s_m(doc: dict) -> float | None:
    """``seal_friction.viscous_N_s_m`` of the projection (it replaces the damping D)."""
    return _friction_projection(doc)[2]


def mean_gas_fraction(doc: dict) -> float:
    g = [r["free_gas_fraction"] for r in doc["runs"]]
    return sum(g) / len(g)


def bypass_conductance_m3_s_Pa(doc: dict) -> float:
    """Plane-Poiseuille conductance of the by-pass at the session's mean temperature."""
    c = _hw(doc, "rig", "bypass_gap_m")
    if c <= 0:
        return 0.0
    temps = [r["temperature_degC"] for r in doc["runs"]]
    mu = _viscosity(doc, sum(temps) / len(temps)) * _hw(doc, "pump", "density")
    return _hw(doc, "rig", "bypass_width_m") * c**3 / (12 * mu * _hw(doc, "rig", "bypass_land_m"))


def _mean_dp(doc: dict) -> float:
    s = _steady(doc)
    return sum(x["pressure_rod_Pa"] - x["pressure_cap_Pa"] for x in s) / len(s)


def carryover_fraction(doc: dict) -> float:
    return _hw(doc, "rig", "manifold_carryover")


def cap_cracking_Pa(doc: dict) -> float:
    return _hw(doc, "rig", "cap_valve_cracking_Pa")


def steady_relief_points(doc: dict) -> list[tuple[float, float]]:
    """At each run's steady point while it slides up: the plant's cap pressure [Pa] and
    the flow its cap-side valve relieves [m^3/s].  At a steady lift the cap chamber
    takes ``A_C v`` from the piston and the rod-to-cap leak, and the pump draws what it
    delivers to the rod (``A_R v`` plus that leak; its internal leak and the manifold's
    carry-over stay inside it), so the valve passes ``(A_C - A_R) v``.  A fitted
    cracking pressure is the one whose valve law gives this cap pressure at this flow
    (the scorer's projection, ``diagnose.benchmark.cracking_projected_Pa``).

    A point whose cap pressure is below the valve's seat ease-off (the spring's cracking
    pressure less 5 % of its full-lift range; the seat eases over 1 %) is left out: the
    valve does not relieve there (a run still pressurising at its steady window, e.g.
    one the drive's limit slowed)."""
    a_c, a_r = _areas(doc)
    shut_below = cap_cracking_Pa(doc) - 0.05 * _hw(doc, "rig", "cap_valve_full_lift_Pa")
    return [(s["pressure_cap_Pa"], (a_c - a_r) * s["velocity_m_s"]) for s in _steady(doc)
            if s["velocity_m_s"] > SLIDING_SPEED_M_S and s["pressure_cap_Pa"] >= shut_below]


def motor_current_limit_A(doc: dict) -> float:
    return _hw(doc, "motor", "current_limit")


def film_conductance_per_speed(doc: dict) -> float:
    """Film leakage / (v dp), mean over the runs' steady points (the registry's k_v)."""
    vals = [s["flow_leak_film_m3_s"]
            / (max(s["velocity_m_s"], 1e-6) * max(s["pressure_rod_Pa"] - s["pressure_cap_Pa"], 1.0))
            for s in _steady(doc)]
    return sum(vals) / len(vals)


MAPPINGS = {f.__name__: f for f in (steady_friction_N, friction_coulomb_projected_N,
                                     friction_pressure_coefficient_projected_m2, friction_viscous_projected_N_s_m,
                                     mean_gas_fraction, bypass_conductance_m3_s_Pa,
                                     carryover_fraction, cap_cracking_Pa, motor_current_limit_A,
                                     film_conductance_per_speed)}


def magnitudes(doc: dict) -> dict[str, float | None]:
    """Each mechanism's magnitude in the fraction its floor is stated in."""
    film = [s["flow_leak_film_m3_s"] for s in _steady(doc)]
    declared = float(doc["declared"]["cap_cracking_Pa"])
    runs = doc["runs"]
    return {
        "seal_friction": steady_friction_N(doc) / _mean_load_N(doc),
        "free_gas": mean_gas_fraction(doc),
        "bypass_leak": bypass_conductance_m3_s_Pa(doc) * _mean_dp(doc) / _d_w_mid(doc),
        "manifold_carryover": carryover_fraction(doc),
        "cracking_shift": abs(cap_cracking_Pa(doc) - declared) / declared,
        "drive_current_limit": max(r["current_limited_s"] for r in runs),
        "seal_film_leakage": (sum(film) / len(film)) / _d_w_mid(doc),
        "weight_inertia": None,
        "pressure_transducer_lag": float(doc["protocol"]["pressure_lag_s"]),
        "oil_warming": _hw(doc, "rig", "external_warming_K_per_run") * (len(runs) - 1),
    }


def classify(doc: dict, nominal: dict[str, bool] | None = None) -> dict[str, dict[str, Any]]:
    """Per mechanism: magnitude, floor, status and the registry parameters' truth.

    ``nominal`` marks mechanisms present only at the plant's always-present nominal
    level (a scenario's drawing says which); they are neutral whatever their size.
    """
    table = mapping_table()["mechanisms"]
    mags = magnitudes(doc)
    nominal = nominal or {}
    out = {}
    for name, row in table.items():
        mag, floor = mags[name], row["floor"]
        present = mag is None or mag > 0
        if not present:
            status = "absent"
        elif mag is None or nominal.get(name, False) or mag < floor:
            status = "neutral"
        elif not row["registry"]:
            status = "outside_registry"
        else:
            status = "truth"
        out[name] = {
            "status": status, "magnitude": mag, "floor": floor, "registry": list(row["registry"]),
            "balance": row["balance"],
            "parameters": {k: MAPPINGS[f](doc) for k, f in row["parameters"].items()},
        }
    return out


def effect_sets(classified: dict[str, dict[str, Any]]) -> dict[str, set[str]]:
    """Registry effects that name a truth mechanism, and the neutral ones."""
    truth = {e for m in classified.values() if m["status"] == "truth" for e in m["registry"]}
    neutral = {e for m in classified.values() if m["status"] == "neutral" for e in m["registry"]} - truth
    return {"truth": truth, "neutral": neutral}
