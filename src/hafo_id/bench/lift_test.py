"""Lift-test records on the plant (thesis §2.5, Fig. 2.8): instruments and protocol.

The physics is ``hafo_id.bench.lift_rig`` (written apart from the model); this
module is the rig's data acquisition and the test protocol:

- a linear potentiometer on the piston and a rod-side pressure transducer (and
  optionally a cap-side one, each optionally with its own first-order lag), recorded
  as voltages by a 12-bit DAQ over 0-10 V at 100 Hz with timing jitter;
- the drive's speed monitor (quantised), a supply-current sensor and an oil
  thermometer (slow), recorded in engineering units;
- true calibrations that differ from the declared ones (zero offsets, gain errors
  within the lab's stated accuracy), noise, slow drift;
- the session: loads hung in increasing order, the speeds in increasing order at
  each load; the oil's gas content and temperature carried from run to run.

``record_lift_test(dataset_id, hardware, seed)`` returns a ``BenchRecord`` in the
raw-data contract; its truth document lists every mechanism in the plant's own
terms, and ``hafo_id.bench.mapping`` says what each is in the registry's terms.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hafo_id.bench.instruments import draw_gain_errors, first_order_lag, measure, sample_times
from hafo_id.bench.lift_rig import Hardware, simulate_session
from hafo_id.bench.mapping import classify
from hafo_id.bench.truth import ChannelSpec, Effects
from hafo_id.bench.writer import BenchRecord, BenchRun
from hafo_id.io.units import PSI_PA, RPM_RAD_S

#: version of the plant (lift_rig + this module); bump when its physics changes
PLANT_VERSION = "1.1"

#: the thesis's test matrix (§2.5): commanded speeds (rpm) and loads (lbf).
SPEEDS_RPM = (800, 1400, 2000)
LOADS_LBF = (55, 80, 105)

#: declared calibrations (what dataset.yaml says).
POSITION_MM_PER_V = 10.16
POSITION_V_AT_ZERO = 0.0
PRESSURE_PSI_PER_V = 125.0
PRESSURE_V_AT_ZERO = 0.5

#: channel sets: the thesis's two, or every channel the raw-data contract allows
CHANNEL_SETS = {
    "thesis": ("position", "pressure_rod"),
    "reference": ("position", "pressure_rod", "motor_speed", "current", "temperature"),
    "all": ("position", "pressure_rod", "pressure_cap", "motor_speed", "current", "temperature"),
}


def plant_source_sha256() -> str:
    """sha256 over the plant's source files (its physics, instruments and writer)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in ("lift_rig.py", "lift_test.py", "pump_stand.py", "truth.py", "instruments.py", "writer.py"):
        h.update(name.encode())
        h.update((here / name).read_bytes())
    return h.hexdigest()


def lift_channels(pressure_lag_s: float = 0.0, cap_pressure_lag_s: float = 0.0) -> dict[str, ChannelSpec]:
    """The lift rig's instruments.  DAQ: 12 bit over 0-10 V (2.44 mV)."""
    q = 10.0 / 4096
    return {
        "position": ChannelSpec("position_V", noise_std=1.0e-3, quantum=q, decimals=5,
                                offset_std=2e-3, gain_std=0.004, drift_std=2e-4),
        "pressure_rod": ChannelSpec("pressure_V", noise_std=2.0e-3, noise_corr_s=0.02, quantum=q, decimals=5,
                                    offset_std=3e-3, gain_std=0.004, drift_std=3e-4, lag_s=pressure_lag_s),
        "pressure_cap": ChannelSpec("pressure_cap_V", noise_std=2.0e-3, noise_corr_s=0.02, quantum=q, decimals=5,
                                    offset_std=3e-3, gain_std=0.004, drift_std=3e-4, lag_s=cap_pressure_lag_s),
        # the drive's speed monitor: an analogue output read by the DAQ, 5 rpm steps
        "motor_speed": ChannelSpec("motor_speed_rpm", noise_std=2.0, noise_corr_s=0.01, quantum=5.0, decimals=1,
                                   gain_std=0.002, lag_s=0.004),
        "current": ChannelSpec("current_A", noise_std=0.008, noise_rel=0.003, noise_corr_s=0.005, quantum=0.001,
                               decimals=3, offset_std=0.004, gain_std=0.008, lag_s=0.002),
        "temperature": ChannelSpec("temperature_degC", noise_std=0.05, quantum=0.1, decimals=1, offset_std=0.2,
                                   lag_s=4.0),
    }


@dataclass
class LiftProtocol:
    speeds_rpm: tuple[float, ...] = SPEEDS_RPM
    loads_lbf: tuple[float, ...] = LOADS_LBF
    command_start_s: float = 0.5
    duration_s: float = 3.0
    sample_rate_Hz: float = 100.0
    jitter_std_s: float = 1e-4
    channels: tuple[str, ...] = CHANNEL_SETS["reference"]
    pressure_lag_s: float = 0.0  # rod-side transducer and amplifier lag (outside the model)
    cap_pressure_lag_s: float = 0.0
    date: str = "2012-07-02"

    def plan(self) -> list[tuple[float, float]]:
        """Run order of the session: loads in increasing order, speeds at each load."""
        return [(s, ld) for ld in sorted(self.loads_lbf) for s in sorted(self.speeds_rpm)]


def run_name(speed_rpm: float, load_lbf: float) -> str:
    return f"s{int(round(speed_rpm)):04d}_l{int(round(load_lbf)):03d}"


def _declared(value: float, ndigits: int = 6) -> float | int:
    v = float(f"{value:.{ndigits}g}")
    return int(v) if v.is_integer() else v


def record_lift_test(
    dataset_id: str,
    hardware: Hardware | None = None,
    seed: int = 0,
    protocol: LiftProtocol | None = None,
    characterization: dict[str, str] | None = None,
    effects: Effects | None = None,
    declared: dict[str, Any] | None = None,
    nominal: dict[str, bool] | None = None,
) -> BenchRecord:
    """Record the lift-test protocol on the plant (deterministic for a seed).

    ``declared`` overrides what ``dataset.yaml`` states about the hardware (the lab's
    knowledge: datasheet values by default); ``nominal`` marks mechanisms present only
    at the plant's nominal level (neutral in the registry terms, ``mapping.classify``)."""
    hw = hardware or Hardware()
    protocol = protocol or LiftProtocol()
    effects = effects or Effects()
    ch_all = lift_channels(protocol.pressure_lag_s, protocol.cap_pressure_lag_s)
    ch = {k: ch_all[k] for k in protocol.channels}
    ss = np.random.SeedSequence([int(seed), 3])
    plan = protocol.plan()
    children = ss.spawn(1 + len(plan))
    gains = draw_gain_errors(ch, np.random.default_rng(children[0]))
    if not effects.calibration_gain:
        gains = dict.fromkeys(gains, 0.0)
    session = simulate_session(hw, plan, protocol.command_start_s, protocol.duration_s)
    runs: dict[str, BenchRun] = {}
    run_truth = []
    for (cond, sig), child in zip(session, children[1:], strict=True):
        rng = np.random.default_rng(child)
        ts = sample_times(protocol.duration_s, protocol.sample_rate_Hz, rng, protocol.jitter_std_s, effects.jitter)
        ts = ts[ts <= protocol.duration_s]
        t_f = sig["time_s"]
        true_lab = {
            "position": POSITION_V_AT_ZERO + sig["position_m"] * 1e3 / POSITION_MM_PER_V,
            "pressure_rod": PRESSURE_V_AT_ZERO + sig["pressure_rod_Pa"] / PSI_PA / PRESSURE_PSI_PER_V,
            "pressure_cap": PRESSURE_V_AT_ZERO + sig["pressure_cap_Pa"] / PSI_PA / PRESSURE_PSI_PER_V,
            "motor_speed": sig["motor_speed_rad_s"] / RPM_RAD_S,
            "current": sig["current_supply_A"],
            "temperature": np.full(len(t_f), cond.temperature_degC),
        }
        cols: dict[str, np.ndarray] = {"time_s": ts}
        for key in protocol.channels:
            spec = ch[key]
            # the sensor's lag acts on the true signal (fine grid), then the DAQ samples
            lagged = first_order_lag(t_f, true_lab[key], spec.lag_s) if effects.sensor_lag else true_lab[key]
            y = np.interp(ts, t_f, lagged)
            y = measure(ts, y, dataclasses.replace(spec, lag_s=0.0), rng, effects, gains[key],
                        nonnegative=key in ("motor_speed", "current"))
            if spec.column.endswith("_V"):
                y = np.clip(y, 0.0, 10.0)
            cols[spec.column] = y
        name = run_name(cond.speed_command_rpm, cond.load_lbf)
        runs[name] = BenchRun(
            name=name,
            meta={"file": f"{name}.csv", "speed_command_rpm": int(cond.speed_command_rpm),
                  "load_lbf": _declared(cond.load_lbf), "command_start_s": protocol.command_start_s},
            columns=cols,
            decimals={"time_s": 5, **{ch[k].column: ch[k].decimals for k in protocol.channels}},
        )
        clamped = (sig["current_clamped_A"] > 1e-3) & (t_f >= cond.command_start_s)
        run_truth.append({"run": name, "order": len(run_truth), "temperature_degC": cond.temperature_degC,
                          "free_gas_fraction": cond.free_gas_fraction,
                          "current_limited_s": float(np.sum(clamped) * (t_f[1] - t_f[0])),
                          "steady": _steady_summary(sig, cond)})
    ordered = [runs[run_name(s, ld)] for s in sorted(protocol.speeds_rpm) for ld in sorted(protocol.loads_lbf)]
    metadata = lift_metadata(dataset_id, hw, protocol, seed, characterization, declared)
    truth_doc = lift_truth_document(dataset_id, hw, protocol, seed, gains, run_truth, effects)
    truth_doc["declared"] = {"cap_cracking_Pa": float(metadata["check_valve"]["cap_cracking_psi"]) * PSI_PA}
    truth_doc["nominal"] = dict(nominal or {})
    truth_doc["registry_terms"] = classify(truth_doc, nominal)
    return BenchRecord(id=dataset_id, kind="lift_test", metadata=metadata, runs=ordered, truth=truth_doc)


def _steady_summary(sig: dict[str, np.ndarray], cond) -> dict[str, float]:
    """Mean true signals over the last 20 % of the run before it ends (or the stop)."""
    t = sig["time_s"]
    sel = t >= cond.command_start_s + 0.8 * (cond.duration_s - cond.command_start_s)
    return {k: float(np.mean(v[sel])) for k, v in sig.items() if k != "time_s"}


def lift_metadata(dataset_id, hw: Hardware, protocol: LiftProtocol, seed: int, characterization, declared) -> dict:
    """``dataset.yaml`` content: what the lab states about its rig (datasheet values,
    declared calibrations, the lab's instrument accuracies)."""
    rig = hw.rig
    meta: dict[str, Any] = {
        "description": "Lift tests of the HAFO transmission on the project's emulated lift rig (the plant, "
                       "hafo_id.bench.lift_rig): retraction against a hanging weight; potentiometer and pressure "
                       "voltages at 100 Hz, drive speed monitor, supply current and oil temperature. "
                       "Emulated, not measured.",
        "date": protocol.date,
        "source": f"hafo-id plant {PLANT_VERSION}, seed {int(seed)}; truth in its truth document",
        "generator": {"name": "hafo_id.bench.lift_test", "version": PLANT_VERSION,
                      "source_sha256": plant_source_sha256()},
    }
    if characterization:
        meta["characterization"] = dict(characterization)
    d = {
        "displacement_cc_rev": _declared(hw.pump.displacement_cc_rev),
        "area_cap_m2": _declared(rig.area_cap_m2, 4),
        "area_rod_m2": _declared(rig.area_rod_m2, 4),
        "dead_volume_cap_mL": _declared(rig.dead_volume_cap_m3 * 1e6, 3),
        "dead_volume_rod_mL": _declared(rig.dead_volume_rod_m3 * 1e6, 3),
        "pipe_length_m": _declared(rig.line_length_m, 3),
        "pipe_diameter_mm": _declared(rig.line_diameter_m * 1e3, 3),
        "cap_cracking_psi": 125, "rod_cracking_psi": 1,
        "stroke_mm": _declared(rig.stroke_m * 1e3, 4),
    }
    d.update(declared or {})
    meta.update({
        "motor": {"model": "maxon EC 45 flat 50 W, 370426", "supply_voltage_V": _declared(rig.battery_voltage_V)},
        "pump": {"model": "Takako TFH-040" if abs(hw.pump.displacement_cc_rev - 0.4) < 1e-9 else "micro axial piston pump",
                 "displacement_cc_rev": d["displacement_cc_rev"]},
        "cylinder": {"model": "Bimba H-092-DUZ" if abs(rig.bore_m - 0.0269875) < 1e-6 else "double-acting cylinder",
                     "area_cap_m2": d["area_cap_m2"], "area_rod_m2": d["area_rod_m2"],
                     "stroke_mm": d["stroke_mm"], "piston_mass_kg": _declared(rig.piston_mass_kg)},
        "dead_volume_mL": {"cap": d["dead_volume_cap_mL"], "rod": d["dead_volume_rod_mL"]},
        "pipe": {"inner_diameter_mm": d["pipe_diameter_mm"], "length_m": d["pipe_length_m"]},
        "check_valve": {"cap_cracking_psi": d["cap_cracking_psi"], "rod_cracking_psi": d["rod_cracking_psi"],
                        "cracking_tolerance_rel": 0.10},
        "fluid": {"name": "mineral oil", "density_kg_m3": 870, "viscosity_cSt": 40, "bulk_modulus_Pa": 1.8e9,
                  "reference_temperature_degC": 40, "viscosity_temperature_coeff_per_K": 0.03},
    })
    cal: dict[str, Any] = {
        "position": {"volts_at_zero": POSITION_V_AT_ZERO, "mm_per_volt": POSITION_MM_PER_V, "accuracy_rel": 0.005},
        "pressure": {"volts_at_zero": PRESSURE_V_AT_ZERO, "psi_per_volt": PRESSURE_PSI_PER_V, "accuracy_rel": 0.005},
    }
    if "pressure_cap" in protocol.channels:
        cal["pressure_cap"] = {"volts_at_zero": PRESSURE_V_AT_ZERO, "psi_per_volt": PRESSURE_PSI_PER_V,
                               "accuracy_rel": 0.005}
    if "motor_speed" in protocol.channels:
        cal["motor_speed"] = {"accuracy_rel": 0.002}
    if "current" in protocol.channels:
        cal["current"] = {"accuracy_rel": 0.01}
    meta["calibration"] = cal
    meta["sample_rate_Hz"] = _declared(protocol.sample_rate_Hz)
    return meta


def hardware_document(hw: Hardware) -> dict[str, Any]:
    """Every truth field of the hardware, with unit and description."""
    out = {}
    for part in ("motor", "pump", "rig"):
        obj = getattr(hw, part)
        out[part] = {f.name: {"value": getattr(obj, f.name), "unit": f.metadata.get("unit", ""),
                              "description": f.metadata.get("doc", "")} for f in dataclasses.fields(obj)}
    return out


def lift_truth_document(dataset_id, hw: Hardware, protocol: LiftProtocol, seed, gains, run_truth, effects) -> dict:
    proto = dataclasses.asdict(protocol)
    return {
        "dataset": dataset_id,
        "kind": "lift_test",
        "seed": int(seed),
        "generator": "hafo_id.bench.lift_test (plant)",
        "plant_version": PLANT_VERSION,
        "plant_sha256": plant_source_sha256(),
        "hardware": hardware_document(hw),
        "protocol": proto,
        "instruments": {k: dataclasses.asdict(v) for k, v in lift_channels(
            protocol.pressure_lag_s, protocol.cap_pressure_lag_s).items() if k in protocol.channels},
        "gain_errors": gains,
        "effects": dataclasses.asdict(effects),
        "runs": run_truth,
    }
