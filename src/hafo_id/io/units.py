"""Units of the raw-data contract and their conversion to SI.

Column names and YAML keys are ``<quantity>_<unit>``.  The contract's vocabulary
(the table in ``docs/raw-data-format.md``) maps each unit suffix to one SI unit by
an affine map ``si = factor * value + offset`` (only ``degC`` has an offset; it
stays in degrees Celsius, the SI-derived unit for temperature differences and
readings alike, so its map is the identity).

Everything inside the package is SI; conversion happens here, at the edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: 1 lbf in N (exact by definition of the avoirdupois pound and g_n).
LBF_N = 4.4482216152605
#: 1 pound (avoirdupois) in kg (exact).
LB_KG = 0.45359237
#: 1 inch in m (exact).
INCH_M = 0.0254
#: 1 psi in Pa.
PSI_PA = LBF_N / INCH_M**2
#: 1 ounce-force inch in N m.
OZIN_NM = LBF_N / 16.0 * INCH_M
#: standard atmosphere in Pa.
ATM_PA = 101_325.0
#: 1 rpm in rad/s.
RPM_RAD_S = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class Unit:
    """One unit suffix of the contract: ``si = factor * value``."""

    suffix: str
    quantity: str
    si_suffix: str
    factor: float


def _units() -> dict[str, Unit]:
    table = [
        ("s", "time", "s", 1.0),
        ("rpm", "speed", "rad_s", RPM_RAD_S),
        ("rad_s", "speed", "rad_s", 1.0),
        ("Nm", "torque", "Nm", 1.0),
        ("mNm", "torque", "Nm", 1e-3),
        ("ozin", "torque", "Nm", OZIN_NM),
        ("lbfin", "torque", "Nm", LBF_N * INCH_M),
        ("Pa", "pressure", "Pa", 1.0),
        ("kPa", "pressure", "Pa", 1e3),
        ("MPa", "pressure", "Pa", 1e6),
        ("bar", "pressure", "Pa", 1e5),
        ("psi", "pressure", "Pa", PSI_PA),
        ("m3_s", "flow", "m3_s", 1.0),
        ("L_min", "flow", "m3_s", 1e-3 / 60.0),
        ("cc_min", "flow", "m3_s", 1e-6 / 60.0),
        ("N", "force", "N", 1.0),
        ("lbf", "force", "N", LBF_N),
        ("m", "position", "m", 1.0),
        ("mm", "position", "m", 1e-3),
        ("in", "position", "m", INCH_M),
        ("V", "voltage", "V", 1.0),
        ("A", "current", "A", 1.0),
        ("degC", "temperature", "degC", 1.0),
        ("deg", "angle", "rad", math.pi / 180.0),
        ("rad", "angle", "rad", 1.0),
        ("deg_s", "angular velocity", "rad_s", math.pi / 180.0),
        ("percent", "fraction of a cycle", "percent", 1.0),
    ]
    return {s: Unit(s, q, si, f) for s, q, si, f in table}


#: every unit suffix the contract accepts, by suffix.
UNITS: dict[str, Unit] = _units()

# Two-part suffixes first, so that ``speed_rad_s`` splits as (speed, rad_s), not
# (speed_rad, s), and ``flow_cc_min`` as (flow, cc_min).
_SUFFIXES_LONGEST_FIRST = sorted(UNITS, key=lambda s: (-s.count("_"), -len(s)))


def split_name(name: str) -> tuple[str, Unit] | None:
    """Split a column name or YAML key ``<quantity>_<unit>`` into (quantity, unit).

    Returns ``None`` when the name ends in no unit of the contract.  The longest
    matching unit wins (``angular_velocity_rad_s`` -> ``angular_velocity``, ``rad_s``).
    """
    for suffix in _SUFFIXES_LONGEST_FIRST:
        tail = "_" + suffix
        if name.endswith(tail) and len(name) > len(tail):
            return name[: -len(tail)], UNITS[suffix]
    return None


def to_si(value, unit: str | Unit):
    """Convert ``value`` (scalar or array) from ``unit`` to SI."""
    u = UNITS[unit] if isinstance(unit, str) else unit
    return value * u.factor


def from_si(value, unit: str | Unit):
    """Convert ``value`` from SI to ``unit`` (used by the bench and the reports)."""
    u = UNITS[unit] if isinstance(unit, str) else unit
    return value / u.factor


def si_name(name: str) -> str:
    """The SI column name for a contract column name (``torque_ozin`` -> ``torque_Nm``)."""
    parts = split_name(name)
    if parts is None:
        raise KeyError(f"{name!r} does not end in a unit of the raw-data contract")
    quantity, unit = parts
    return f"{quantity}_{unit.si_suffix}"
