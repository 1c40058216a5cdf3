"""Scenarios of the Monte-Carlo benchmark of the diagnosis: drawn hardware, hidden
mechanisms, channel sets and noise seeds, each recorded on the plant.

A scenario is one hardware set (motor drive, pump, lift rig) drawn within ranges,
with 0, 1 or 2 hidden mechanisms at magnitudes from their frozen floor up
(``plant_mapping.yaml``), the lift test's channel set ("thesis": position and rod
pressure; "all": every channel of the raw-data contract) and its noise seeds.
``write_scenario`` records its dynamometer, pump-stand and lift datasets from that one
truth, and returns the truth in the registry's terms (``mapping.classify``).

The design is balanced, not left to chance: every in-registry mechanism appears in at
least 20 scenarios of the full size (singles and pairs), both outside-registry
mechanisms appear, and controls carry none.  Everything is deterministic given the
scenario id.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hafo_id.bench.dynamometer import record_dynamometer
from hafo_id.bench.lift_rig import Hardware, LiftRigTruth
from hafo_id.bench.lift_test import (
    CHANNEL_SETS,
    PLANT_VERSION,
    LiftProtocol,
    plant_source_sha256,
    record_lift_test,
)
from hafo_id.bench.mapping import mapping_table
from hafo_id.bench.pump_stand import PumpProtocol, record_pump_stand
from hafo_id.bench.truth import MotorTruth, PumpTruth
from hafo_id.io.units import INCH_M, LBF_N, PSI_PA, RPM_RAD_S

IN_REGISTRY = ("seal_friction", "free_gas", "bypass_leak", "manifold_carryover", "cracking_shift",
               "drive_current_limit")
OUTSIDE = ("pressure_transducer_lag", "oil_warming")
SIZES = {"quick": 60, "full": 180, "test": 6}
BASE_SEED = 20261214


def _design(n: int) -> list[tuple[tuple[str, ...], str]]:
    """Balanced list of (mechanisms, channel set) for ``n`` scenarios: 1/12 controls,
    then singles and pairs cycling through the mechanisms, channel sets alternating
    (two thirds "all")."""
    rng = np.random.default_rng(BASE_SEED)
    singles = [(m,) for m in IN_REGISTRY + OUTSIDE]
    pairs = [(a, b) for i, a in enumerate(IN_REGISTRY) for b in IN_REGISTRY[i + 1:]]
    pairs += [(a, b) for a in IN_REGISTRY for b in OUTSIDE]
    combos: list[tuple[str, ...]] = []
    k_single = k_pair = 0
    perm_p = rng.permutation(len(pairs))
    for i in range(n):
        if i % 12 == 0:
            combos.append(())
        elif i % 2 == 1:
            combos.append(singles[k_single % len(singles)])
            k_single += 1
        else:
            combos.append(pairs[perm_p[k_pair % len(pairs)]])
            k_pair += 1
    sets = ["all" if i % 3 else "thesis" for i in range(n)]
    order = rng.permutation(n)
    return [(combos[j], sets[(j + i) % n]) for i, j in enumerate(order)]


def scenario_ids(size: str) -> list[str]:
    if size not in SIZES:
        raise ValueError(f"unknown benchmark size {size!r}; choose one of {sorted(SIZES)}")
    return [f"mc-{i:03d}" for i in range(SIZES[size])]


@dataclass
class Scenario:
    id: str
    seed: int
    mechanisms: tuple[str, ...]
    channel_set: str
    hardware: Hardware = field(default_factory=Hardware)
    protocol: LiftProtocol = field(default_factory=LiftProtocol)
    nominal: dict[str, bool] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "seed": self.seed, "mechanisms": list(self.mechanisms),
                "channel_set": self.channel_set, "nominal": dict(self.nominal),
                "hardware": {p: dataclasses.asdict(getattr(self.hardware, p)) for p in ("motor", "pump", "rig")},
                "protocol": dataclasses.asdict(self.protocol)}


def _log_uniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


#: mechanisms that ``draw_scenario`` can set above their floor on request, beyond the
#: design's: a worn piston seal whose film leaks (``seal_film_leakage``; the registry's
#: ``speed_dependent_seal_leakage`` is shown on these records, benchmarks/registry_effects.py)
ON_REQUEST = ("seal_film_leakage",)


def draw_scenario(scenario_id: str, mechanisms: tuple[str, ...] | None = None,
                  channel_set: str | None = None) -> Scenario:
    """The scenario ``mc-NNN`` (deterministic).  The design index is the number; the
    full design (180) contains the quick (60) and test (6) ones as prefixes.

    ``mechanisms`` / ``channel_set`` replace the design's (the hardware, drawn first
    from the same seed, is unchanged): an experiment on one mechanism over the design's
    hardware (benchmarks/registry_effects.py).  ``mechanisms`` may name ``ON_REQUEST``
    ones."""
    index = int(scenario_id.split("-")[1])
    design = _design(SIZES["full"] if index < SIZES["full"] else index + 1)
    drawn, drawn_set = design[index]
    mechanisms = tuple(drawn if mechanisms is None else mechanisms)
    channel_set = drawn_set if channel_set is None else channel_set
    unknown = [m for m in mechanisms if m not in IN_REGISTRY + OUTSIDE + ON_REQUEST]
    if unknown or channel_set not in CHANNEL_SETS:
        raise ValueError(f"scenario {scenario_id}: unknown mechanism(s) {unknown} or channel set {channel_set!r}; "
                         f"mechanisms: {IN_REGISTRY + OUTSIDE + ON_REQUEST}, channel sets: {sorted(CHANNEL_SETS)}")
    seed = BASE_SEED + 7919 * index
    rng = np.random.default_rng([seed, 11])
    floors = {k: v["floor"] for k, v in mapping_table()["mechanisms"].items()}
    # ---------------------------------------------------------------- hardware
    disp_cc = rng.uniform(0.2, 0.6)
    bore = rng.uniform(0.5, 1.0) * INCH_M
    rod = bore * rng.uniform(0.3, 0.45)
    a_c = math.pi * bore**2 / 4
    a_r = a_c - math.pi * rod**2 / 4
    disp_rad = disp_cc * 1e-6 / (2 * math.pi)
    # loads: pump pressure differences that the nominal drive (3.8 A) can hold at speed,
    # 35-75 % of what its torque allows (eq. 2.16 with eta_mech about 0.7), less the
    # cap side's share p_c (A_C / A_R - 1) of the rod pressure
    dp_max = (0.0357 * 3.8 - 0.025) * 0.7 / disp_rad
    p_cap = 125 * PSI_PA
    loads_lbf = tuple(max(round(float(a_r * (f * dp_max - p_cap * (a_c / a_r - 1)) / LBF_N), 1), 5.0)
                      for f in np.linspace(rng.uniform(0.3, 0.4), rng.uniform(0.65, 0.8), 3))
    d_w_max = disp_cc * 1e-6 / (2 * math.pi) * 2000 * RPM_RAD_S
    v_max = d_w_max / a_r
    stroke = float(np.clip(rng.uniform(2.2, 3.0) * v_max, 0.0254, 0.2032))
    duration = 0.5 + 2.5
    motor = MotorTruth(speed_kp=rng.uniform(0.05, 0.12), speed_ti=rng.uniform(0.06, 0.18))
    pump = PumpTruth(
        displacement_cc_rev=disp_cc,
        leak_hp=1.36e-16 * rng.uniform(0.6, 1.6) * (disp_cc / 0.4),
        speed_loss=0.005 * rng.uniform(0.5, 1.5),
        friction_pressure_inf=0.275 * rng.uniform(0.8, 1.2),
        torque_coulomb=0.010 * rng.uniform(0.7, 1.3),
    )
    rig = LiftRigTruth(
        bore_m=bore, rod_diameter_m=rod, stroke_m=stroke,
        dead_volume_cap_m3=rng.uniform(20, 120) * 1e-6, dead_volume_rod_m3=rng.uniform(20, 120) * 1e-6,
        line_length_m=rng.uniform(0.2, 2.0), line_diameter_m=rng.choice([2.0, 2.4, 3.2]) * 1e-3,
        # nominal, always present: a little friction, a little gas, a healthy seal film
        friction_preload_N=rng.uniform(0.5, 2.0), friction_piston_seal_m2=0.3e-6 * (bore / 0.027),
        friction_rod_seal_m2=0.2e-6 * (rod / 0.0098), friction_viscous_N_s_m=rng.uniform(5, 30),
        free_gas_fraction=rng.uniform(0.5, 2.5) * 1e-4,
        seal_film_m=rng.uniform(2.0, 6.0) * 1e-6,
        cap_valve_cracking_Pa=125 * PSI_PA * (1 + rng.uniform(-0.02, 0.02)),
        initial_temperature_degC=rng.uniform(24, 34), ambient_temperature_degC=rng.uniform(20, 26),
        battery_voltage_V=rng.uniform(22.0, 24.5),
    )
    # the nominal drive limit (3.8 A) stays: where a start transient reaches it, that is the
    # hardware's nominal behaviour (neutral), not a drawn mechanism
    protocol = LiftProtocol(loads_lbf=loads_lbf, duration_s=duration, channels=CHANNEL_SETS[channel_set])
    nominal = {"seal_friction": True, "free_gas": True, "seal_film_leakage": True, "cracking_shift": True,
               "drive_current_limit": True}
    mean_load = float(np.mean(loads_lbf)) * LBF_N
    d_w_mid = disp_cc * 1e-6 / (2 * math.pi) * 1400 * RPM_RAD_S
    # the leaks' sizing point: the mean steady pressure across the piston, the oil at ambient
    dp_mean = mean_load / a_r + p_cap * (a_c / a_r - 1)
    mu_ambient = 40e-6 * 870 * math.exp(0.035 * (40 - rig.ambient_temperature_degC))
    for mech in mechanisms:
        scale = _log_uniform(rng, 1.5, 4.0)
        nominal[mech] = False
        if mech == "seal_friction":
            total = floors[mech] * scale * mean_load
            share = rng.uniform(0.4, 0.8)
            p_mean = mean_load / a_r
            rig.friction_preload_N = share * total
            rig.friction_piston_seal_m2 = (1 - share) * total * 0.5 / max(p_mean * 0.5, 1.0)
            rig.friction_rod_seal_m2 = (1 - share) * total * 0.5 / p_mean
            rig.friction_breakaway_ratio = rng.uniform(1.2, 1.6)
        elif mech == "free_gas":
            rig.free_gas_fraction = floors[mech] * scale * 1.5
            rig.gas_absorption_time_s = rng.uniform(15, 80)
        elif mech == "bypass_leak":
            q = floors[mech] * scale * d_w_mid
            rig.bypass_gap_m = (q * 12 * mu_ambient * rig.bypass_land_m / (rig.bypass_width_m * dp_mean)) ** (1 / 3)
        elif mech == "manifold_carryover":
            rig.manifold_carryover = floors[mech] * scale
        elif mech == "cracking_shift":
            sign = 1.0 if rng.random() < 0.5 else -1.0
            rig.cap_valve_cracking_Pa = 125 * PSI_PA * (1 + sign * floors[mech] * _log_uniform(rng, 1.1, 3.0))
        elif mech == "drive_current_limit":
            # a limit below what the start transient asks at the heaviest load
            t_steady = disp_cc * 1e-6 / (2 * math.pi) * (loads_lbf[-1] * LBF_N / a_r) / 0.7
            i_steady = t_steady / motor.torque_constant
            motor = dataclasses.replace(
                motor, current_limit=float(np.clip(i_steady * rng.uniform(1.15, 1.6), 0.6, 3.8)))
        elif mech == "pressure_transducer_lag":
            protocol = dataclasses.replace(protocol, pressure_lag_s=floors[mech] * _log_uniform(rng, 1.3, 5.0))
        elif mech == "oil_warming":
            rig.external_warming_K_per_run = floors[mech] * scale / 8.0
        elif mech == "seal_film_leakage":
            # a worn piston seal: the film gap at the reference speed and viscosity that
            # leaks floor x scale of D w at the middle speed, at the mean steady point
            # (plane Poiseuille through the film, h ~ (mu u)^n: LiftRig.seal_leak_m3_s)
            q = floors[mech] * scale * d_w_mid
            mu_ref = pump.viscosity_ref * pump.density
            u = (d_w_mid / a_r) / rig.seal_film_reference_speed_m_s
            h3 = q * 12 * mu_ambient * rig.seal_land_m / (math.pi * bore * dp_mean)
            rig.seal_film_m = h3 ** (1 / 3) / (u * mu_ambient / mu_ref) ** rig.seal_film_exponent
    return Scenario(scenario_id, seed, tuple(mechanisms), channel_set, Hardware(motor, pump, rig), protocol, nominal)


def write_scenario(sc: Scenario, raw_dir: str | Path) -> dict[str, Any]:
    """Record the scenario's three datasets into ``raw_dir`` and return its truth in
    the registry's terms (JSON-able)."""
    raw_dir = Path(raw_dir)
    ids = {"motor": f"dyno-{sc.id}", "pump": f"pump-{sc.id}", "lift": f"lift-{sc.id}"}
    dyno = record_dynamometer(sc.hardware.motor, seed=sc.seed + 1, dataset_id=ids["motor"])
    pump_protocol = PumpProtocol(model="micro axial piston pump")
    pump = record_pump_stand(sc.hardware.pump, pump_protocol, seed=sc.seed + 2, dataset_id=ids["pump"])
    lift = record_lift_test(ids["lift"], sc.hardware, seed=sc.seed + 3, protocol=sc.protocol,
                            characterization={"motor": ids["motor"], "pump": ids["pump"]}, nominal=sc.nominal)
    for rec in (dyno, pump, lift):
        rec.write(raw_dir)
    mechanisms = lift.truth["registry_terms"]
    return {
        "id": sc.id, "plant_version": PLANT_VERSION, "plant_hash": plant_source_sha256(),
        "channel_set": sc.channel_set, "channels": list(sc.protocol.channels), "lift_dataset": ids["lift"],
        "drawn_mechanisms": list(sc.mechanisms), "mechanisms": mechanisms, "scenario": sc.to_dict(),
        "lift_truth": lift.truth,
    }
