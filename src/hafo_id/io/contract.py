"""The raw-data contract as data: kinds, their required keys and columns.

This is the single description of what a valid dataset is; ``validate.py`` checks
against it and ``docs/raw-data-format.md`` explains it to users.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hafo_id.io.dataset import METADATA_UNITS
from hafo_id.io.units import UNITS

DATASET_ID = re.compile(r"^[a-z0-9_-]+$")
KINDS = ("dynamometer", "pump_stand", "lift_test", "gait")
COMMON_KEYS = ("id", "kind", "description", "date", "runs")

#: quantity of a column (its name without the unit) -> the unit category it needs.
QUANTITY_CATEGORY = {
    "time": "time",
    "speed": "speed",
    "motor_speed": "speed",
    "torque": "torque",
    "pressure": "pressure",
    "pressure_cap": "voltage",
    "flow": "flow",
    "force": "force",
    "position": "position",
    "voltage": "voltage",
    "current": "current",
    "temperature": "temperature",
    "angle": "angle",
    "angular_velocity": "angular velocity",
    "gait": "fraction of a cycle",
}


@dataclass(frozen=True)
class ColumnSpec:
    """A required (or optional) column: its quantity and the unit categories allowed."""

    quantity: str
    categories: tuple[str, ...]
    required: bool = True


def _c(q, *cats, required=True):
    return ColumnSpec(q, tuple(cats), required)


#: columns of each kind.  ``time`` is checked separately (first column).
COLUMNS: dict[str, tuple[ColumnSpec, ...]] = {
    "dynamometer": (
        _c("speed", "speed"),
        _c("torque", "torque"),
        _c("voltage", "voltage"),
        _c("current", "current"),
    ),
    "pump_stand": (
        _c("speed", "speed"),
        _c("torque", "torque"),
        _c("flow", "flow"),
        _c("pressure", "pressure"),
        _c("temperature", "temperature", required=False),
    ),
    "lift_test": (
        _c("position", "voltage"),
        _c("pressure", "voltage"),
        _c("pressure_cap", "voltage", required=False),
        _c("motor_speed", "speed", required=False),
        _c("current", "current", required=False),
        _c("temperature", "temperature", required=False),
    ),
    "gait": (
        _c("angle", "angle"),
        _c("torque", "torque"),
        _c("angular_velocity", "angular velocity", required=False),
    ),
}

#: required keys of each run entry, beyond ``file`` (key prefix -> unit category).
RUN_KEYS: dict[str, tuple[tuple[str, str], ...]] = {
    "dynamometer": (("speed_command", "speed"),),
    "pump_stand": (("speed_command", "speed"),),
    "lift_test": (("speed_command", "speed"), ("load", "force"), ("command_start", "time")),
    "gait": (),
}

#: the largest raw CSV file read by default (MiB); a test record is a few MiB.
DEFAULT_MAX_FILE_MB = 64.0


# --------------------------------------------------------------------------- lift-test channels

#: the channel name of a column quantity where it differs from the quantity (the lift test's
#: rod-side pressure is ``pressure_V`` in the file and ``pressure_rod`` everywhere after).
CHANNEL_NAMES: dict[str, dict[str, str]] = {"lift_test": {"pressure": "pressure_rod"}}


def channel_name(kind: str, quantity: str) -> str:
    return CHANNEL_NAMES.get(kind, {}).get(quantity, quantity)


# --------------------------------------------------------------------------- optional values


@dataclass(frozen=True)
class OptionalValue:
    """An optional number of ``dataset.yaml`` with the value the pipeline uses when it is absent.

    ``path`` is the key's place in ``dataset.yaml``; ``lower``/``upper`` the possible range
    (``*_inclusive`` says whether the end itself is possible); ``channel`` the column quantity
    the value belongs to, when it matters only for records that have that channel.
    """

    path: tuple[str, ...]
    default: float
    unit: str
    description: str
    lower: float
    upper: float
    lower_inclusive: bool = False
    upper_inclusive: bool = False
    channel: str | None = None

    @property
    def key(self) -> str:
        return ".".join(self.path)

    def range_text(self) -> str:
        lo = "<=" if self.lower_inclusive else "<"
        hi = "<=" if self.upper_inclusive else "<"
        return f"{self.lower:g} {lo} {self.path[-1]} {hi} {self.upper:g}"

    def possible(self, value: float) -> bool:
        lo_ok = value >= self.lower if self.lower_inclusive else value > self.lower
        hi_ok = value <= self.upper if self.upper_inclusive else value < self.upper
        return lo_ok and hi_ok


def _acc(sensor: str, default: float, what: str, channel: str | None = None) -> OptionalValue:
    return OptionalValue(("calibration", sensor, "accuracy_rel"), default, "1",
                         f"the relative accuracy (one standard deviation) of the {what}",
                         0.0, 0.5, channel=channel)


#: The optional lift-test values that describe the lab's instruments and parts, with the
#: pipeline's documented instrument-class defaults (docs/raw-data-format.md).  This table
#: is the one place these defaults are defined; read a value through ``lift_option``.
LIFT_OPTIONAL: tuple[OptionalValue, ...] = (
    _acc("position", 0.005, "position calibration (potentiometer)"),
    _acc("pressure", 0.005, "rod-side pressure calibration"),
    _acc("pressure_cap", 0.005, "cap-side pressure calibration", channel="pressure_cap"),
    _acc("motor_speed", 0.002, "motor speed monitor", channel="motor_speed"),
    _acc("current", 0.01, "drive supply current measurement", channel="current"),
    OptionalValue(("check_valve", "cracking_tolerance_rel"), 0.10, "1",
                  "the relative tolerance (one standard deviation) of the stated cracking pressures",
                  0.0, 1.0, lower_inclusive=True),
    OptionalValue(("fluid", "reference_temperature_degC"), 40.0, "degC",
                  "the temperature T_ref at which the stated viscosity holds", -40.0, 150.0,
                  lower_inclusive=True, upper_inclusive=True, channel="temperature"),
    OptionalValue(("fluid", "viscosity_temperature_coeff_per_K"), 0.03, "1/K",
                  "the coefficient c of nu(T) = nu_ref exp(-c (T - T_ref))", 0.0, 0.2,
                  lower_inclusive=True, channel="temperature"),
)
LIFT_OPTIONAL_BY_KEY: dict[str, OptionalValue] = {o.key: o for o in LIFT_OPTIONAL}


def lift_option(metadata: dict, key: str) -> float:
    """The value of an optional lift-test key (``"fluid.reference_temperature_degC"``):
    as ``dataset.yaml`` states it, else the documented default of ``LIFT_OPTIONAL``."""
    spec = LIFT_OPTIONAL_BY_KEY[key]
    node = metadata
    for part in spec.path:
        node = node.get(part) if isinstance(node, dict) else None
    return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else spec.default


#: lift-test metadata (``dataset.yaml`` converted by ``metadata_to_si``) -> model parameter:
#: (section, SI key, parameter, factor).  The transient stage takes these parameters from
#: the dataset; each one the dataset leaves out keeps its prototype value, and ingestion
#: lists it in ``ingest.json`` ``fallbacks``.
LIFT_PARAMETERS: tuple[tuple[str, str, str, float], ...] = (
    ("cylinder", "area_cap_m2", "cylinder_area_cap_m2", 1.0),
    ("cylinder", "area_rod_m2", "cylinder_area_rod_m2", 1.0),
    ("cylinder", "stroke_m", "cylinder_stroke_m", 1.0),
    ("cylinder", "piston_mass_kg", "piston_mass_kg", 1.0),
    ("dead_volume_m3", "cap", "cylinder_dead_volume_cap_m3", 1.0),
    ("dead_volume_m3", "rod", "cylinder_dead_volume_rod_m3", 1.0),
    ("pipe", "inner_diameter_m", "pipe_diameter_m", 1.0),
    ("pipe", "length_m", "pipe_length_m", 1.0),
    ("check_valve", "cap_cracking_Pa", "check_valve_cap_cracking_Pa", 1.0),
    ("check_valve", "rod_cracking_Pa", "check_valve_rod_cracking_Pa", 1.0),
    ("fluid", "density_kg_m3", "fluid_density_kg_m3", 1.0),
    ("fluid", "viscosity_m2_s", "fluid_viscosity_m2_s", 1.0),
    ("fluid", "bulk_modulus_Pa", "fluid_bulk_modulus_Pa", 1.0),
    ("motor", "supply_voltage_V", "supply_voltage_V", 1.0),
    # cc/rev -> m3/rad
    ("pump", "displacement_m3_rev", "pump_displacement_m3_rad", 1.0 / (2.0 * math.pi)),
)


# --------------------------------------------------------------------------- the keys


@dataclass(frozen=True)
class UnitKey:
    """A key ``<prefix>_<unit>`` of ``dataset.yaml`` whose unit is one of ``units``."""

    prefix: str
    units: tuple[str, ...]

    def names(self) -> list[str]:
        return [f"{self.prefix}_{u}" for u in self.units]

    def text(self) -> str:
        return f"{self.prefix}_<{'|'.join(self.units)}>"


@dataclass(frozen=True)
class SlopeKey:
    """A calibration slope ``<unit>_per_volt`` with a unit of ``quantity``."""

    quantity: str
    units: tuple[str, ...]

    def names(self) -> list[str]:
        return [f"{u}_per_volt" for u in self.units]

    def text(self) -> str:
        return f"<{'|'.join(self.units)}>_per_volt"


def _units_of(quantity: str) -> tuple[str, ...]:
    return tuple(u.suffix for u in UNITS.values() if u.quantity == quantity)


def _metadata_units(si: str) -> tuple[str, ...]:
    return tuple(s for s, (si_, _) in METADATA_UNITS.items() if si_ == si)


def _u(prefix: str, quantity: str | None = None, si: str | None = None) -> UnitKey:
    return UnitKey(prefix, _units_of(quantity) if quantity else _metadata_units(si))


#: a key whose value is free (text, a number, a list) and holds no keys of its own.
LEAF = None

_SAMPLE_RATE = _u("sample_rate", si="Hz")
_DISPLACEMENT = _u("displacement", si="m3_rev")
_FLUID = {"name": LEAF, _u("density", si="kg_m3"): LEAF, _u("viscosity", si="m2_s"): LEAF,
          _u("bulk_modulus", "pressure"): LEAF}


def _sensor(quantity: str) -> dict:
    return {"volts_at_zero": LEAF, SlopeKey(quantity, _units_of(quantity)): LEAF,
            "range_V": LEAF, "accuracy_rel": LEAF}


#: keys every kind has; ``runs`` is a list of mappings given per kind below.
_COMMON_SCHEMA = {"id": LEAF, "kind": LEAF, "description": LEAF, "date": LEAF, "source": LEAF,
                  "generator": {"name": LEAF, "version": LEAF, "source_sha256": LEAF}}

#: Every key ``dataset.yaml`` may hold, per kind: a mapping of key -> ``LEAF``, a nested
#: mapping, or ``[mapping]`` (a list of mappings, the runs).  A key that is not here is an
#: error: a misspelled optional key would otherwise be ignored and its default used.
SCHEMA: dict[str, dict] = {
    "dynamometer": {
        **_COMMON_SCHEMA,
        "motor": {"model": LEAF, _u("nominal_voltage", "voltage"): LEAF,
                  _u("torque_constant", si="Nm_A"): LEAF},
        _u("supply_voltage", "voltage"): LEAF,
        _u("torque_program", "torque"): LEAF,
        _u("dwell", "time"): LEAF,
        _SAMPLE_RATE: LEAF,
        "runs": [{"file": LEAF, "direction": LEAF, _u("speed_command", "speed"): LEAF}],
    },
    "pump_stand": {
        **_COMMON_SCHEMA,
        "pump": {"model": LEAF, _DISPLACEMENT: LEAF},
        "fluid": _FLUID,
        _u("pressure_program", "pressure"): LEAF,
        _SAMPLE_RATE: LEAF,
        "runs": [{"file": LEAF, _u("speed_command", "speed"): LEAF}],
    },
    "lift_test": {
        **_COMMON_SCHEMA,
        "characterization": {"motor": LEAF, "pump": LEAF},
        "motor": {"model": LEAF, _u("supply_voltage", "voltage"): LEAF},
        "pump": {"model": LEAF, _DISPLACEMENT: LEAF},
        "cylinder": {"model": LEAF, _u("area_cap", si="m2"): LEAF, _u("area_rod", si="m2"): LEAF,
                     _u("stroke", "position"): LEAF, _u("piston_mass", si="kg"): LEAF},
        _u("dead_volume", si="m3"): {"cap": LEAF, "rod": LEAF},
        "pipe": {_u("inner_diameter", "position"): LEAF, _u("length", "position"): LEAF},
        "check_valve": {_u("cap_cracking", "pressure"): LEAF, _u("rod_cracking", "pressure"): LEAF,
                        "cracking_tolerance_rel": LEAF},
        "fluid": {**_FLUID, _u("reference_temperature", "temperature"): LEAF,
                  "viscosity_temperature_coeff_per_K": LEAF},
        "calibration": {
            "position": _sensor("position"),
            "pressure": _sensor("pressure"),
            "pressure_cap": _sensor("pressure"),
            "motor_speed": {"accuracy_rel": LEAF},
            "current": {"accuracy_rel": LEAF},
        },
        _SAMPLE_RATE: LEAF,
        "runs": [{"file": LEAF, _u("speed_command", "speed"): LEAF, _u("load", "force"): LEAF,
                  _u("command_start", "time"): LEAF}],
    },
    "gait": {
        **_COMMON_SCHEMA,
        "subject": {_u("mass", si="kg"): LEAF},
        _u("stride_time", "time"): LEAF,
        _u("cadence", si="steps_s"): LEAF,
        "runs": [{"file": LEAF}],
    },
}
