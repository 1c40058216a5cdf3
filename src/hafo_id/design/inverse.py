"""The inverse design-requirements method (thesis §2.1, eqs 2.1-2.8; Appendix A).

Starting from the ankle kinetics over one gait cycle (torque ``T1`` and angular
velocity ``omega1``, plantarflexion positive), each component of the transmission
battery -> motor -> pump -> cylinder -> moment arm -> ankle is worked backwards:
what must the driving component supply so that the driven one delivers what is
asked of it?  Every stage maps the (through, across) pair of its output to the pair
at its input by one geometric parameter and one efficiency:

====================  ==========================================  ======
stage                 relation                                    thesis
====================  ==========================================  ======
moment arm -> piston  ``F = T1 / r``,  ``v = r * omega1``         2.1, 2.2
cylinder -> pump      ``P = F / (A eta_f1)``, ``Q = v A / eta_v1`` 2.3, 2.4
pump -> motor         ``T2 = P D / (2 pi eta_f2)``,               2.5, 2.6
                      ``omega2 = 2 pi Q / (D eta_v2)``
motor -> battery      ``i = T2 / (K_M eta_m)``,                   2.7, 2.8
                      ``U = 30 omega2 / (pi K_N)``
====================  ==========================================  ======

Units: SI inside (``D`` in m^3/rev, ``omega`` in rad/s, ``K_M`` in N m/A);
``K_N`` is kept in the datasheet unit rpm/V because eq 2.8 is written for it
(``30 omega / pi`` is omega in rpm).  Every column and field name carries its unit.

Sign conventions: the ankle torque and angular velocity are plantarflexion
positive (as the raw-data contract and the ingested frame have them).  Force,
velocity, pressure, flow, motor torque and speed, current and voltage inherit
that sign: positive force = the chamber that drives plantarflexion is loaded,
positive velocity/flow/speed = moving in the plantarflexion direction.  Power at
every stage is the product of its pair, positive when the transmission delivers
power to the ankle, negative when the ankle back-drives it.

Deliberate choices where the thesis is inconsistent (see ``docs/design-method.md``):

* eq 2.6 / Table 2.1 give ``D_p`` in m^3/rad but eq 2.5 divides by 2 pi, which
  only makes sense for m^3/rev; Appendix A uses cc/rev throughout and gives the
  speed in rpm.  Here ``D`` is m^3/rev and eq 2.6 is ``omega2 = 2 pi Q / (D
  eta_v2)`` (rad/s) -- the same numbers as Appendix A.
* eq 2.8 has no efficiency; Appendix A divides the voltage by ``eta_m`` as well
  as the current (so the battery power carries ``1/eta_m**2``).  Default: the
  equation; ``motor_efficiency_on_voltage=True`` reproduces Appendix A.
* Appendix A's comments write ``Force = Torque*100/r*cos(theta)`` but the code
  does not apply the cosine (and the comment's form would break power
  conservation).  Default: no cosine (eq 2.1 and the code).
  ``cos_angle=True`` uses the effective arm ``r cos(theta)`` in both 2.1 and 2.2,
  which conserves power; the angle here is at most 18.6 deg, so it changes the
  force by at most 5.5 %.
* The method uses the cap-side area for the whole cycle, although the prototype
  drives plantarflexion by *retracting* the piston (rod side, §2.5).  Default:
  cap area throughout; give ``rod_diameter_m`` and ``plantarflexion_side`` to use
  the side that carries the load (rod-side annulus for the retraction side).
* The thesis divides by every efficiency at all times, also while the ankle
  back-drives the transmission.  Default: the same (``efficiency_mode="thesis"``);
  ``"power_flow"`` multiplies by the efficiency of a stage whenever its power
  flows backwards (a quasi-static loss model that never creates energy).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from hafo_id.io.units import INCH_M, RPM_RAD_S

#: bore of the prototype cylinder (Bimba H-092-DUZ, 1-1/16 in) in m.
THESIS_BORE_DIAMETER_M = 1.0625 * INCH_M
#: the two moment arms compared in Figs 3.2-3.5 (m).
MOMENT_ARM_LONG_M = 0.14
MOMENT_ARM_SHORT_M = 0.10
#: pump displacements compared in Fig 3.6 (m^3/rev): Takako TFH-040 and
#: Parker Oildyne cartridge piston pump.
PUMP_TAKAKO_TFH040_M3_REV = 0.40e-6
PUMP_OILDYNE_M3_REV = 0.21e-6

#: motors compared in Fig 3.7 (maxon EC 45 flat): torque constant (N m/A) and
#: speed constant (rpm/V) as quoted in §3.1.  Both pairs satisfy
#: ``K_M * K_N * pi / 30 = 1`` to 0.3 %, as a real motor's constants must.
MOTORS: dict[str, dict[str, float]] = {
    "Maxon 370426": {"K_M_Nm_A": 35.7e-3, "K_N_rpm_V": 268.0},
    "Maxon 339286": {"K_M_Nm_A": 47.5e-3, "K_N_rpm_V": 201.0},
    # §3.1 (Fig 3.5) and Table 2.3: "36 mNm/A and 600 rpm/V".  600 rpm/V is the
    # speed-controller's set-value scale on the datasheet (line 38), not the
    # motor's speed constant; K_M * K_N * pi / 30 = 2.26 for this pair, so the
    # battery power it implies is not the motor power.  Kept only to reproduce
    # the thesis's Fig 3.5.
    "thesis Fig 3.5 constants": {"K_M_Nm_A": 36.0e-3, "K_N_rpm_V": 600.0},
}

EfficiencyMode = Literal["thesis", "power_flow"]


@dataclass(frozen=True)
class TransmissionDesign:
    """Component parameters of one transmission configuration (SI, units in names).

    ``cap_area_m2`` overrides ``bore_diameter_m`` when given.  ``rod_diameter_m``
    is only needed with ``plantarflexion_side="rod"`` (or to have the annulus
    area used for the dorsiflexion side with ``"cap"``).  Efficiencies default
    to 1 (ideal components); ``with_identified`` takes them from identified
    parameters.  Defaults are the thesis's prototype: 14 cm arm, 1-1/16 in bore,
    0.40 cc/rev pump, maxon 370426 motor.
    """

    name: str = "prototype"
    moment_arm_m: float = MOMENT_ARM_LONG_M
    bore_diameter_m: float = THESIS_BORE_DIAMETER_M
    cap_area_m2: float | None = None
    rod_diameter_m: float | None = None
    pump_displacement_m3_rev: float = PUMP_TAKAKO_TFH040_M3_REV
    K_M_Nm_A: float = MOTORS["Maxon 370426"]["K_M_Nm_A"]
    K_N_rpm_V: float = MOTORS["Maxon 370426"]["K_N_rpm_V"]
    eta_f1: float = 1.0
    eta_v1: float = 1.0
    eta_f2: float = 1.0
    eta_v2: float = 1.0
    eta_m: float = 1.0
    plantarflexion_side: Literal["cap", "rod"] = "cap"
    cos_angle: bool = False
    motor_efficiency_on_voltage: bool = False
    efficiency_mode: EfficiencyMode = "thesis"

    def __post_init__(self) -> None:
        positive = [
            "moment_arm_m",
            "bore_diameter_m",
            "pump_displacement_m3_rev",
            "K_M_Nm_A",
            "K_N_rpm_V",
        ]
        for key in positive:
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a positive number, got {value!r}")
        for key in ("eta_f1", "eta_v1", "eta_f2", "eta_v2", "eta_m"):
            value = getattr(self, key)
            if not (0.0 < value <= 1.0):
                raise ValueError(f"{key} must be in (0, 1], got {value!r}")
        if self.cap_area_m2 is not None and not self.cap_area_m2 > 0:
            raise ValueError(f"cap_area_m2 must be positive, got {self.cap_area_m2!r}")
        if self.plantarflexion_side not in ("cap", "rod"):
            raise ValueError("plantarflexion_side must be 'cap' or 'rod'")
        if self.plantarflexion_side == "rod" and self.rod_diameter_m is None:
            raise ValueError("plantarflexion_side='rod' needs rod_diameter_m")
        if self.rod_diameter_m is not None and not (0 < self.rod_area_m2 < self.area_cap_m2):
            raise ValueError("rod_diameter_m must be positive and smaller than the bore")
        if self.efficiency_mode not in ("thesis", "power_flow"):
            raise ValueError("efficiency_mode must be 'thesis' or 'power_flow'")

    # -- geometry -----------------------------------------------------------
    @property
    def area_cap_m2(self) -> float:
        """Cap-side piston area ``A`` of eqs 2.3-2.4 (m^2)."""
        if self.cap_area_m2 is not None:
            return float(self.cap_area_m2)
        return math.pi * self.bore_diameter_m**2 / 4.0

    @property
    def rod_area_m2(self) -> float:
        """Cross-section of the rod (m^2); 0 without a rod diameter."""
        return 0.0 if self.rod_diameter_m is None else math.pi * self.rod_diameter_m**2 / 4.0

    @property
    def area_rod_side_m2(self) -> float:
        """Rod-side (annulus) area (m^2); the cap area when no rod is given."""
        return self.area_cap_m2 - self.rod_area_m2

    @property
    def pump_displacement_m3_rad(self) -> float:
        """Displacement per radian, ``D / (2 pi)`` (m^3/rad), Table 2.1's unit."""
        return self.pump_displacement_m3_rev / (2.0 * math.pi)

    @property
    def motor_constant_mismatch(self) -> float:
        """``K_M K_N pi / 30`` (dimensionless): 1 for a physically consistent motor.

        An ideal motor has ``K_M [N m/A] = 30 / (pi K_N [rpm/V])``; when the pair
        does not satisfy it, the battery power of eqs 2.7-2.8 is the motor power
        divided by this number (``i U = T2 omega2 / mismatch`` with unit efficiency).
        """
        return self.K_M_Nm_A * self.K_N_rpm_V * math.pi / 30.0

    # -- variants -----------------------------------------------------------
    def replace(self, **changes: Any) -> TransmissionDesign:
        """Copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)

    def with_motor(self, model: str, name: str | None = None) -> TransmissionDesign:
        """Copy with the constants of one of ``MOTORS``."""
        return replace(self, name=name or model, **MOTORS[model])

    def with_identified(self, pump=None, motor=None, cylinder=None) -> TransmissionDesign:
        """Copy with efficiencies from identified parameters (see ``efficiencies_from_identified``)."""
        return replace(
            self, **efficiencies_from_identified(pump=pump, motor=motor, cylinder=cylinder)
        )


#: accepted names of identified parameters -> the design's efficiency field.
_IDENTIFIED_KEYS: dict[str, dict[str, str]] = {
    "pump": {
        "eta_vol": "eta_v2",
        "eta_v": "eta_v2",
        "eta_mech": "eta_f2",
        "eta_force": "eta_f2",
        "eta_f": "eta_f2",
    },
    "cylinder": {
        "eta_vol": "eta_v1",
        "eta_v": "eta_v1",
        "eta_force": "eta_f1",
        "eta_f": "eta_f1",
        "eta_mech": "eta_f1",
        "eta_p": "eta_f1",
    },
    "motor": {"eta_m": "eta_m", "eta": "eta_m", "eta_motor": "eta_m", "efficiency": "eta_m"},
}


def _identified_values(source: Any) -> dict[str, float]:
    if isinstance(source, str | Path):
        source = json.loads(Path(source).read_text())
    if not isinstance(source, Mapping):
        raise TypeError(
            f"identified parameters must be a mapping or a JSON path, got {type(source)}"
        )
    params = source.get("parameters", source)
    out: dict[str, float] = {}
    for key, entry in params.items():
        if isinstance(entry, Mapping):
            if "value" not in entry:
                continue
            entry = entry["value"]
        if isinstance(entry, int | float) and not isinstance(entry, bool):
            out[key] = float(entry)
    return out


def efficiencies_from_identified(pump=None, motor=None, cylinder=None) -> dict[str, float]:
    """Efficiency fields of ``TransmissionDesign`` from identified parameters.

    Each argument is the parsed content of an identification result, or the path
    of its JSON file, shaped like ``identified/pump.json``::

        {"parameters": {"eta_vol": {"value": 0.99, ...}, "eta_mech": {"value": 0.70, ...}}}

    (a flat ``{"eta_vol": 0.99}`` works too).  Mapping: pump ``eta_vol`` ->
    ``eta_v2`` and ``eta_mech`` -> ``eta_f2`` (eqs 2.5-2.6); cylinder ``eta_vol``
    -> ``eta_v1`` and ``eta_force``/``eta_mech``/``eta_p`` -> ``eta_f1`` (2.3-2.4);
    motor ``eta_m``/``eta`` -> ``eta_m`` (2.7).  Parameters with other names are
    ignored; a recognised one outside (0, 1] is an error.  Only constant
    efficiencies fit the method: a pump whose mechanical efficiency depends on
    speed (the thesis's 62-76 %) must be reduced to one operating value first.
    """
    out: dict[str, float] = {}
    for part, source in (("pump", pump), ("cylinder", cylinder), ("motor", motor)):
        if source is None:
            continue
        values = _identified_values(source)
        for key, value in values.items():
            target = _IDENTIFIED_KEYS[part].get(key)
            if target is None:
                continue
            if not (0.0 < value <= 1.0):
                raise ValueError(f"{part} {key} = {value!r} is not an efficiency in (0, 1]")
            out[target] = value
    return out


# -- the stages ---------------------------------------------------------------------


def _loss(value, power, eta: float, mode: EfficiencyMode):
    """Divide by ``eta`` (power delivered forwards), or multiply (power flowing back)."""
    if mode == "thesis":
        return value / eta
    return np.where(np.asarray(power) < 0.0, value * eta, value / eta)


def piston_force_velocity(torque_Nm, angular_velocity_rad_s, moment_arm_m: float, angle_rad=None):
    """Piston force (N) and velocity (m/s) from the ankle: eqs 2.1 and 2.2.

    ``F = T1 / r`` (2.1), ``v = r omega1`` (2.2).  With ``angle_rad`` the arm is
    the effective ``r cos(theta)`` in both (the cosine that Appendix A's comments
    mention and its code leaves out); ``F v = T1 omega1`` either way.
    """
    r = moment_arm_m if angle_rad is None else moment_arm_m * np.cos(angle_rad)
    torque = np.asarray(torque_Nm, dtype=float)
    omega = np.asarray(angular_velocity_rad_s, dtype=float)
    return torque / r, r * omega


def pump_pressure_flow(
    force_N,
    velocity_m_s,
    area_m2,
    eta_f1: float = 1.0,
    eta_v1: float = 1.0,
    mode: EfficiencyMode = "thesis",
):
    """Pressure (Pa) and flow (m^3/s) the pump must supply: eqs 2.3 and 2.4.

    ``P = F / (A eta_f1)`` (2.3), ``Q = v A / eta_v1`` (2.4).  ``area_m2`` may be
    an array (the loaded side's area at each sample).
    """
    force = np.asarray(force_N, dtype=float)
    velocity = np.asarray(velocity_m_s, dtype=float)
    power = force * velocity
    return (
        _loss(force / area_m2, power, eta_f1, mode),
        _loss(velocity * area_m2, power, eta_v1, mode),
    )


def motor_torque_speed(
    pressure_Pa,
    flow_m3_s,
    displacement_m3_rev: float,
    eta_f2: float = 1.0,
    eta_v2: float = 1.0,
    mode: EfficiencyMode = "thesis",
):
    """Motor (pump-shaft) torque (N m) and speed (rad/s): eqs 2.5 and 2.6.

    ``T2 = P D / (2 pi eta_f2)`` (2.5) with ``D`` in m^3/rev;
    ``omega2 = 2 pi Q / (D eta_v2)`` (2.6, i.e. ``Q / (D_rad eta_v2)`` with
    Table 2.1's ``D_rad = D / 2 pi`` in m^3/rad).
    """
    pressure = np.asarray(pressure_Pa, dtype=float)
    flow = np.asarray(flow_m3_s, dtype=float)
    power = pressure * flow
    return (
        _loss(pressure * displacement_m3_rev / (2.0 * math.pi), power, eta_f2, mode),
        _loss(2.0 * math.pi * flow / displacement_m3_rev, power, eta_v2, mode),
    )


def battery_current_voltage(
    motor_torque_Nm,
    motor_speed_rad_s,
    K_M_Nm_A: float,
    K_N_rpm_V: float,
    eta_m: float = 1.0,
    efficiency_on_voltage: bool = False,
    mode: EfficiencyMode = "thesis",
):
    """Battery current (A) and voltage (V) the motor needs: eqs 2.7 and 2.8.

    ``i = T2 / (K_M eta_m)`` (2.7); ``U = 30 omega2 / (pi K_N)`` (2.8, ``K_N`` in
    rpm/V so ``30 omega2 / pi`` is the speed in rpm).  ``efficiency_on_voltage``
    also divides ``U`` by ``eta_m`` as Appendix A's code does (not eq 2.8).
    """
    torque = np.asarray(motor_torque_Nm, dtype=float)
    speed = np.asarray(motor_speed_rad_s, dtype=float)
    power = torque * speed
    current = _loss(torque / K_M_Nm_A, power, eta_m, mode)
    voltage = speed / RPM_RAD_S / K_N_rpm_V
    if efficiency_on_voltage:
        voltage = _loss(voltage, power, eta_m, mode)
    return current, voltage


# -- the whole chain ----------------------------------------------------------------

#: requirement columns of ``requirements``: (column, description).
REQUIREMENT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("ankle_torque_Nm", "ankle torque T1 (plantarflexion +)"),
    ("ankle_angular_velocity_rad_s", "ankle angular velocity omega1"),
    ("ankle_power_W", "ankle power T1 omega1"),
    ("piston_force_N", "piston force F (2.1)"),
    ("piston_velocity_m_s", "piston velocity v (2.2)"),
    ("piston_power_W", "piston power F v"),
    ("pump_pressure_Pa", "pump pressure P (2.3)"),
    ("pump_flow_m3_s", "pump flow Q (2.4)"),
    ("pump_power_W", "hydraulic power P Q"),
    ("motor_torque_Nm", "motor torque T2 (2.5)"),
    ("motor_speed_rad_s", "motor speed omega2 (2.6)"),
    ("motor_speed_rpm", "motor speed omega2 (2.6)"),
    ("motor_power_W", "motor shaft power T2 omega2"),
    ("battery_current_A", "battery current i (2.7)"),
    ("battery_voltage_V", "battery voltage U (2.8)"),
    ("battery_power_W", "battery power i U"),
)


def _column(frame: pd.DataFrame, *names: str) -> np.ndarray:
    for name in names:
        if name in frame.columns:
            return frame[name].to_numpy(dtype=float)
    raise KeyError(f"gait frame has none of the columns {names}")


def requirements(gait_frame: pd.DataFrame, design: TransmissionDesign) -> pd.DataFrame:
    """Requirements of every component over the gait cycle (eqs 2.1-2.8).

    ``gait_frame`` is the SI frame of an ingested ``gait`` run: ``torque_Nm`` and
    ``angular_velocity_rad_s`` (plantarflexion positive), and ``gait_percent``,
    ``time_s`` and ``angle_rad`` when available.  Returns one row per sample with
    ``gait_percent``, ``time_s``, ``ankle_angle_rad``, ``effective_moment_arm_m``,
    ``piston_area_m2`` (the area used in 2.3-2.4 at that sample) and the columns of
    ``REQUIREMENT_COLUMNS``; ``frame.attrs["design"]`` holds the design as a dict.
    """
    torque = _column(gait_frame, "torque_Nm")
    omega = _column(gait_frame, "angular_velocity_rad_s")
    n = len(torque)
    angle = _column(gait_frame, "angle_rad") if "angle_rad" in gait_frame.columns else None
    if design.cos_angle and angle is None:
        raise KeyError("cos_angle=True needs angle_rad in the gait frame")
    pct = (
        _column(gait_frame, "gait_percent")
        if "gait_percent" in gait_frame.columns
        else np.arange(n) * 100.0 / n
    )
    time = _column(gait_frame, "time_s") if "time_s" in gait_frame.columns else np.full(n, np.nan)

    force, velocity = piston_force_velocity(
        torque, omega, design.moment_arm_m, angle if design.cos_angle else None
    )
    loaded_pf = force >= 0.0  # the plantarflexion chamber carries the load
    if design.plantarflexion_side == "cap":
        area = np.where(loaded_pf, design.area_cap_m2, design.area_rod_side_m2)
    else:
        area = np.where(loaded_pf, design.area_rod_side_m2, design.area_cap_m2)
    mode = design.efficiency_mode
    pressure, flow = pump_pressure_flow(force, velocity, area, design.eta_f1, design.eta_v1, mode)
    t2, w2 = motor_torque_speed(
        pressure, flow, design.pump_displacement_m3_rev, design.eta_f2, design.eta_v2, mode
    )
    current, voltage = battery_current_voltage(
        t2,
        w2,
        design.K_M_Nm_A,
        design.K_N_rpm_V,
        design.eta_m,
        design.motor_efficiency_on_voltage,
        mode,
    )
    out = pd.DataFrame(
        {
            "gait_percent": pct,
            "time_s": time,
            "ankle_angle_rad": angle if angle is not None else np.full(n, np.nan),
            "ankle_torque_Nm": torque,
            "ankle_angular_velocity_rad_s": omega,
            "ankle_power_W": torque * omega,
            "effective_moment_arm_m": (
                design.moment_arm_m * np.cos(angle)
                if design.cos_angle
                else np.full(n, design.moment_arm_m)
            ),
            "piston_force_N": force,
            "piston_velocity_m_s": velocity,
            "piston_power_W": force * velocity,
            "piston_area_m2": area,
            "pump_pressure_Pa": pressure,
            "pump_flow_m3_s": flow,
            "pump_power_W": pressure * flow,
            "motor_torque_Nm": t2,
            "motor_speed_rad_s": w2,
            "motor_speed_rpm": w2 / RPM_RAD_S,
            "motor_power_W": t2 * w2,
            "battery_current_A": current,
            "battery_voltage_V": voltage,
            "battery_power_W": current * voltage,
        }
    )
    out.attrs["design"] = design_dict(design)
    return out


def design_dict(design: TransmissionDesign) -> dict[str, Any]:
    """The design's fields plus derived geometry, JSON-serialisable."""
    d = {f.name: getattr(design, f.name) for f in fields(design)}
    d["area_cap_m2_used"] = design.area_cap_m2
    d["area_rod_side_m2"] = design.area_rod_side_m2
    d["motor_constant_mismatch"] = design.motor_constant_mismatch
    return d


# -- peaks and comparisons ----------------------------------------------------------

#: quantities reported by ``peak_requirements``: column -> (display unit, factor from SI).
PEAK_QUANTITIES: dict[str, tuple[str, float]] = {
    "ankle_torque_Nm": ("N m", 1.0),
    "ankle_angular_velocity_rad_s": ("rad/s", 1.0),
    "ankle_power_W": ("W", 1.0),
    "piston_force_N": ("N", 1.0),
    "piston_velocity_m_s": ("m/s", 1.0),
    "piston_power_W": ("W", 1.0),
    "pump_pressure_Pa": ("MPa", 1e-6),
    "pump_flow_m3_s": ("cc/min", 6e7),
    "pump_power_W": ("W", 1.0),
    "motor_torque_Nm": ("N m", 1.0),
    "motor_speed_rpm": ("rpm", 1.0),
    "motor_power_W": ("W", 1.0),
    "battery_current_A": ("A", 1.0),
    "battery_voltage_V": ("V", 1.0),
    "battery_power_W": ("W", 1.0),
}


def peak_requirements(frame: pd.DataFrame, quantities=None) -> dict[str, dict[str, Any]]:
    """Peak of each requirement: the sample of largest magnitude (sign kept).

    Returns ``{column: {"peak_value", "unit", "gait_percent_at_peak", "peak_value_si",
    "max_value", "min_value"}}``; ``peak_value`` is in the display unit of
    ``PEAK_QUANTITIES`` (MPa, cc/min, rpm ...), ``peak_value_si`` in the column's
    SI unit.  ``max_value``/``min_value`` (display unit) give both directions.
    """
    out: dict[str, dict[str, Any]] = {}
    for col in quantities or PEAK_QUANTITIES:
        unit, factor = PEAK_QUANTITIES[col]
        values = frame[col].to_numpy(dtype=float)
        i = int(np.nanargmax(np.abs(values)))
        out[col] = {
            "peak_value": float(values[i] * factor),
            "unit": unit,
            "gait_percent_at_peak": float(frame["gait_percent"].iloc[i]),
            "peak_value_si": float(values[i]),
            "max_value": float(np.nanmax(values) * factor),
            "min_value": float(np.nanmin(values) * factor),
        }
    return out


def peak_table(frames: Mapping[str, pd.DataFrame], quantities=None) -> pd.DataFrame:
    """Long table of peaks: configuration, quantity, peak_value, unit, gait_percent_at_peak, ...."""
    rows = []
    for config, frame in frames.items():
        for quantity, peak in peak_requirements(frame, quantities).items():
            rows.append({"configuration": config, "quantity": quantity, **peak})
    cols = [
        "configuration",
        "quantity",
        "peak_value",
        "unit",
        "gait_percent_at_peak",
        "peak_value_si",
        "max_value",
        "min_value",
    ]
    return pd.DataFrame(rows, columns=cols)


def write_peak_table_csv(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a peak table (``inverse.peak_table`` / ``comparison_peak_table``) as CSV.

    Columns: [comparison,] configuration, quantity, peak_value, unit,
    gait_percent_at_peak, then the SI value and both extremes; values are
    written with 6 significant digits.
    """
    required = ["configuration", "quantity", "peak_value", "unit", "gait_percent_at_peak"]
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise KeyError(f"peak table lacks columns {missing}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(path, index=False, float_format="%.6g", lineterminator="\n")
    return path


def compare(
    gait_frame: pd.DataFrame, designs: Mapping[str, TransmissionDesign]
) -> dict[str, pd.DataFrame]:
    """``requirements`` for each named design, in the given order (first = solid line)."""
    return {label: requirements(gait_frame, d) for label, d in designs.items()}


def thesis_designs(
    base: TransmissionDesign | None = None,
) -> dict[str, dict[str, TransmissionDesign]]:
    """The thesis's three one-parameter comparisons, built on ``base``.

    * ``"moment_arm"`` (Figs 3.2-3.5): 14 cm (solid) vs 10 cm (dashed);
    * ``"pump_displacement"`` (Fig 3.6): 0.40 cc/rev (solid) vs 0.21 cc/rev (dashed);
    * ``"motor"`` (Fig 3.7): maxon 370426 (solid) vs 339286 (dashed).

    ``base`` defaults to the prototype (14 cm, 1-1/16 in bore, 0.40 cc/rev, maxon
    370426, ideal efficiencies).  The thesis's Fig 3.5 used K_M = 36 mN m/A with
    K_N = 600 rpm/V; pass ``base.with_motor("thesis Fig 3.5 constants")`` to
    reproduce that (inconsistent) pair.
    """
    b = base or TransmissionDesign()
    return {
        "moment_arm": {
            "r = 14 cm": b.replace(name="r = 14 cm", moment_arm_m=MOMENT_ARM_LONG_M),
            "r = 10 cm": b.replace(name="r = 10 cm", moment_arm_m=MOMENT_ARM_SHORT_M),
        },
        "pump_displacement": {
            "0.40 cc/rev": b.replace(
                name="0.40 cc/rev", pump_displacement_m3_rev=PUMP_TAKAKO_TFH040_M3_REV
            ),
            "0.21 cc/rev": b.replace(
                name="0.21 cc/rev", pump_displacement_m3_rev=PUMP_OILDYNE_M3_REV
            ),
        },
        "motor": {
            "Maxon 370426": b.with_motor("Maxon 370426"),
            "Maxon 339286": b.with_motor("Maxon 339286"),
        },
    }


def thesis_comparisons(
    gait_frame: pd.DataFrame, base: TransmissionDesign | None = None
) -> dict[str, dict[str, pd.DataFrame]]:
    """Requirement frames of the three thesis comparisons (see ``thesis_designs``)."""
    return {key: compare(gait_frame, designs) for key, designs in thesis_designs(base).items()}


def comparison_peak_table(
    comparisons: Mapping[str, Mapping[str, pd.DataFrame]], quantities=None
) -> pd.DataFrame:
    """``peak_table`` of every comparison, with a ``comparison`` column first."""
    parts = []
    for key, frames in comparisons.items():
        t = peak_table(frames, quantities)
        t.insert(0, "comparison", key)
        parts.append(t)
    return pd.concat(parts, ignore_index=True)


__all__ = [
    "MOMENT_ARM_LONG_M",
    "MOMENT_ARM_SHORT_M",
    "MOTORS",
    "PEAK_QUANTITIES",
    "PUMP_OILDYNE_M3_REV",
    "PUMP_TAKAKO_TFH040_M3_REV",
    "REQUIREMENT_COLUMNS",
    "THESIS_BORE_DIAMETER_M",
    "TransmissionDesign",
    "battery_current_voltage",
    "compare",
    "comparison_peak_table",
    "design_dict",
    "efficiencies_from_identified",
    "motor_torque_speed",
    "peak_requirements",
    "peak_table",
    "piston_force_velocity",
    "pump_pressure_flow",
    "requirements",
    "thesis_comparisons",
    "thesis_designs",
    "write_peak_table_csv",
]
