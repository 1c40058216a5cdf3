"""The truth inside the virtual test bench: mechanisms, parameter values, instruments.

Every dataclass field carries ``metadata={"unit": ..., "doc": ...}`` so that the
truth can be written as a self-describing JSON document (``truth_document``) that
tests compare identified values against.  The identification pipeline never reads
it.  All values are SI unless the unit says otherwise.

Defaults are sized so that the reference thesis's own analysis (eqs 2.13-2.16 and
2.23) applied to the records gives its published numbers; see ``docs/bench.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def _f(default: Any, unit: str, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc})


# --------------------------------------------------------------------------- instruments
@dataclass
class ChannelSpec:
    """One measurement channel, in the lab unit in which it is recorded.

    recorded = quantise(gain * lag(x_true) + offset + drift(t) + noise, quantum)
    """

    column: str  # CSV column name, e.g. "torque_ozin"
    noise_std: float = 0.0  # white noise, lab unit
    noise_rel: float = 0.0  # white noise proportional to |reading|, fraction
    noise_corr_s: float = 0.0  # noise correlation time (first-order coloured noise), s
    quantum: float = 0.0  # ADC / display resolution, lab unit (0: none)
    decimals: int = 4  # digits written to the CSV
    offset_std: float = 0.0  # residual zero offset after tare, drawn per run, lab unit
    gain_std: float = 0.0  # calibration gain error, drawn per dataset, fraction
    drift_std: float = 0.0  # random-walk drift, lab unit per sqrt(s)
    lag_s: float = 0.0  # first-order sensor/filter time constant, s


@dataclass
class Effects:
    """Switches for the bench's effects (all on by default)."""

    noise: bool = True
    quantisation: bool = True
    offsets: bool = True
    calibration_gain: bool = True
    drift: bool = True
    jitter: bool = True
    sensor_lag: bool = True
    temperature: bool = True  # oil heating and the viscosity that follows it (pump stand)


# --------------------------------------------------------------------------- motor
@dataclass
class MotorTruth:
    """maxon EC 45 flat 50 W (370426) with its integrated 1-Q speed controller, on a
    Magtrol HD-710 hysteresis dynamometer."""

    torque_constant: float = _f(0.0357, "N m/A", "torque constant k_t = back-EMF constant k_e (SI), datasheet 35.7 mNm/A (268 rpm/V)")
    resistance_motor: float = _f(0.567, "ohm", "terminal resistance, datasheet")
    resistance_drive: float = _f(0.15, "ohm", "output stage MOSFETs + current shunt, in series with the winding")
    inductance: float = _f(0.413e-3, "H", "terminal inductance, datasheet (electrical time constant 0.7 ms, treated as quasi-static)")
    inertia_rotor: float = _f(193e-7, "kg m2", "rotor inertia, datasheet 193 g cm2")
    inertia_dyno: float = _f(1.0e-5, "kg m2", "dynamometer rotor and coupling inertia")
    friction_coulomb: float = _f(0.0040, "N m", "bearing and seal Coulomb friction torque")
    friction_viscous: float = _f(4.5e-6, "N m s/rad", "speed-proportional loss torque (iron/eddy losses, windage)")
    quiescent_current: float = _f(0.060, "A", "supply current of the integrated electronics at zero motor current")
    modulation_max_cw: float = _f(0.735, "1", "maximum effective output voltage / supply voltage, clockwise")
    modulation_max_ccw: float = _f(0.830, "1", "maximum effective output voltage / supply voltage, counter-clockwise")
    current_limit: float = _f(3.8, "A", "motor current at which the current limiter starts (datasheet max current 3.8 A)")
    current_limit_droop: float = _f(0.0088, "A s/rad", "finite gain of the proportional current-limit clamp: i <= I_lim + g (w_cmd - w)")
    speed_kp: float = _f(0.09, "A s/rad", "speed PI controller proportional gain (current per speed error): the thesis's P 0.09 read as A per rad/s")
    speed_ti: float = _f(0.12, "s", "speed PI controller integral time: kp / ti = 0.75 A/rad, the thesis's I 0.75")
    supply_voltage: float = _f(24.0, "V", "bench supply open-circuit voltage")
    supply_resistance: float = _f(0.05, "ohm", "supply and lead resistance ahead of the voltage sense point")
    brake_residual_torque: float = _f(0.0014, "N m", "hysteresis brake drag at zero excitation (about 0.2 oz in)")
    brake_ramp_s: float = _f(0.25, "s", "duration of the dynamometer's torque ramp between steps")
    brake_tau_s: float = _f(0.03, "s", "dynamometer torque loop time constant")

    @property
    def resistance(self) -> float:
        return self.resistance_motor + self.resistance_drive


def default_dyno_channels() -> dict[str, ChannelSpec]:
    return {
        "speed": ChannelSpec("speed_rpm", noise_std=1.2, noise_corr_s=0.02, quantum=0.1, decimals=1, gain_std=2e-4, lag_s=0.005),
        "torque": ChannelSpec("torque_ozin", noise_std=0.10, noise_corr_s=0.02, quantum=0.01, decimals=2, offset_std=0.01, gain_std=1e-3, drift_std=0.003, lag_s=0.01),
        "voltage": ChannelSpec("voltage_V", noise_std=0.02, quantum=0.01, decimals=2, offset_std=0.005, gain_std=5e-4),
        "current": ChannelSpec("current_A", noise_std=0.02, noise_rel=0.004, noise_corr_s=0.01, quantum=0.001, decimals=3, offset_std=0.002, gain_std=1e-3, lag_s=0.01),
    }


# --------------------------------------------------------------------------- pump
@dataclass
class PumpTruth:
    """Takako TFH-040 micro axial piston pump on a VFD-driven stand with needle valve."""

    displacement_cc_rev: float = _f(0.40, "cc/rev", "geometric displacement (datasheet)")
    leak_hp: float = _f(1.36e-16, "m3", "Hagen-Poiseuille coefficient k_HP: laminar leakage Q = k_HP p / (nu rho)")
    speed_loss: float = _f(0.005, "1", "speed-proportional flow loss (incomplete filling / valve-plate cross-porting): fraction of D w")
    compression_loss: float = _f(1.0 / 1.8e9, "1/Pa", "compression of the trapped piston volume per pressure: flow loss c p D w (dead volume ratio / bulk modulus)")
    torque_coulomb: float = _f(0.010, "N m", "Coulomb friction torque (shaft seal, bearings)")
    torque_viscous: float = _f(4.0e-5, "N m s/rad", "viscous drag torque per speed at the reference viscosity (scales with nu)")
    friction_pressure_inf: float = _f(0.275, "1", "pressure-proportional friction (slippers, swash plate, valve plate) at high speed: T = D p/(2 pi) f(w)")
    friction_pressure_stribeck: float = _f(0.65, "1", "additional low-speed pressure friction (mixed lubrication): f(w) = f_inf + f_s exp(-w/w_s)")
    friction_stribeck_speed: float = _f(700.0 * 2.0 * math.pi / 60.0, "rad/s", "speed scale w_s of the lubrication transition (700 rpm)")
    density: float = _f(870.0, "kg/m3", "oil density")
    viscosity_ref: float = _f(40e-6, "m2/s", "kinematic viscosity at the reference temperature (40 cSt)")
    temperature_ref: float = _f(40.0, "degC", "reference temperature of viscosity_ref")
    viscosity_temp_coeff: float = _f(0.035, "1/K", "exponential viscosity-temperature law nu = nu_ref exp(-a (T - T_ref))")
    oil_heat_capacity: float = _f(900.0, "J/K", "heat capacity of the oil circuit")
    oil_heat_conductance: float = _f(1.0, "W/K", "heat loss to ambient")
    ambient_temperature: float = _f(30.0, "degC", "ambient temperature")
    initial_temperature: float = _f(38.0, "degC", "oil temperature at the start of the first run")
    vfd_droop: float = _f(6.0, "rpm/(N m)", "VFD steady speed droop under shaft torque (incomplete slip compensation)")
    vfd_tau_s: float = _f(0.12, "s", "VFD speed response time constant")
    open_valve_resistance: float = _f(1.5e10, "Pa s/m3", "pressure drop of the fully open needle valve and lines per flow")
    valve_settle_s: float = _f(0.4, "s", "time constant of the operator's final pressure correction")
    valve_set_rel_std: float = _f(0.015, "1", "relative scatter of the pressure the operator sets about the target")
    valve_creep_rel_std: float = _f(0.004, "1", "relative pressure creep over one dwell (valve and temperature)")

    @property
    def displacement_rad(self) -> float:
        """Displacement per radian, m3/rad."""
        return self.displacement_cc_rev * 1e-6 / (2.0 * math.pi)

    def viscosity(self, temperature_degC):
        import numpy as np

        return self.viscosity_ref * np.exp(-self.viscosity_temp_coeff * (np.asarray(temperature_degC) - self.temperature_ref))


def default_pump_channels() -> dict[str, ChannelSpec]:
    return {
        "speed": ChannelSpec("speed_rpm", noise_std=0.8, noise_corr_s=0.03, quantum=0.1, decimals=1, gain_std=2e-4, lag_s=0.01),
        "torque": ChannelSpec("torque_lbfin", noise_std=0.05, noise_corr_s=0.02, quantum=0.01, decimals=3, offset_std=0.01, gain_std=1e-3, drift_std=0.002, lag_s=0.02),
        "flow": ChannelSpec("flow_cc_min", noise_std=0.3, noise_rel=0.002, noise_corr_s=0.05, quantum=0.1, decimals=1, offset_std=0.1, gain_std=1e-3, drift_std=0.02, lag_s=0.15),
        "pressure": ChannelSpec("pressure_psi", noise_std=1.5, noise_rel=0.002, noise_corr_s=0.01, quantum=0.5, decimals=1, offset_std=0.5, gain_std=1e-3, lag_s=0.005),
        "temperature": ChannelSpec("temperature_degC", noise_std=0.03, quantum=0.1, decimals=1, offset_std=0.1, lag_s=2.0),
    }


# --------------------------------------------------------------------------- documents
def _params(obj: Any) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for f in dataclasses.fields(obj):
        out[f.name] = {"value": getattr(obj, f.name), "unit": f.metadata.get("unit", ""), "description": f.metadata.get("doc", "")}
    return out


def truth_document(
    dataset_id: str,
    kind: str,
    seed: int,
    truth: Any,
    channels: dict[str, ChannelSpec],
    effects: Effects,
    mechanisms: dict[str, str],
    protocol: dict[str, Any],
    derived: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON truth document of one bench dataset."""
    return {
        "dataset": dataset_id,
        "kind": kind,
        "seed": seed,
        "generator": "hafo_id.bench",
        "mechanisms": mechanisms,
        "parameters": _params(truth),
        "derived": derived or {},
        "instruments": {k: dataclasses.asdict(v) for k, v in channels.items()},
        "effects": dataclasses.asdict(effects),
        "protocol": protocol,
    }


def write_truth(doc: dict[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def load_truth(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def truth_value(doc: dict[str, Any], name: str) -> float:
    """A parameter (or derived quantity) value from a truth document."""
    if name in doc["parameters"]:
        return float(doc["parameters"][name]["value"])
    return float(doc["derived"][name]["value"])
