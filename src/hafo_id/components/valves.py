"""Orifices and check valves (Swagelok B-4CPA2-150 set to 125 psi, B-4CP2-1 at 1 psi).

Orifice law, eq. (2.21):  ``Q = C_d A sqrt(2 |dp| / rho) sign(dp)``.  The square root
is regularised (C-infinity) as ``dp / (dp^2 + p_tr^2)^(1/4)``, linear below the
transition pressure ``p_tr`` (default 1 kPa; relative deviation at 1 MPa 2.5e-7),
which gives a finite conductance at ``dp = 0`` and a well-defined Jacobian.

Check valve: an orifice whose area opens from the leakage area ``A_leak`` (closed)
to ``A_max`` as the pressure difference in the forward direction rises from the
cracking pressure ``p_crack`` to ``p_crack + p_range``:
``A = A_leak + (A_max - A_leak) clip((dp - p_crack) / p_range)`` with a C1 clip.
Assumptions: quasi-static poppet (no poppet dynamics, no hysteresis), turbulent
orifice flow through the opening, reverse flow only through ``A_leak``.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel
from hafo_id.components.smoothing import signed_sqrt, soft_unit_clip


@kernel
def orifice_flow_m3_s(pressure_difference_Pa, area_m2, discharge_coefficient, density_kg_m3,
                      transition_pressure_Pa):
    """Eq. (2.21), regularised.  Returns (Q, dQ/d dp, dQ/dA)."""
    k = discharge_coefficient * math.sqrt(2.0 / density_kg_m3)
    r, dr = signed_sqrt(pressure_difference_Pa, transition_pressure_Pa)
    return k * area_m2 * r, k * area_m2 * dr, k * r


@kernel
def check_valve_area_m2(pressure_difference_Pa, cracking_pressure_Pa, opening_range_Pa,
                        area_max_m2, area_leak_m2, smoothing):
    """Opening area of a check valve.  Returns (A, dA/d dp)."""
    h, dh = soft_unit_clip((pressure_difference_Pa - cracking_pressure_Pa) / opening_range_Pa, smoothing)
    return area_leak_m2 + (area_max_m2 - area_leak_m2) * h, (area_max_m2 - area_leak_m2) * dh / opening_range_Pa


@kernel
def check_valve_flow_m3_s(pressure_difference_Pa, cracking_pressure_Pa, opening_range_Pa,
                          area_max_m2, area_leak_m2, discharge_coefficient, density_kg_m3,
                          transition_pressure_Pa, smoothing):
    """Forward flow of a check valve at forward pressure difference ``dp``.

    Returns (Q, dQ/d dp).
    """
    a, da = check_valve_area_m2(pressure_difference_Pa, cracking_pressure_Pa, opening_range_Pa,
                                area_max_m2, area_leak_m2, smoothing)
    q, dq_dp, dq_da = orifice_flow_m3_s(pressure_difference_Pa, a, discharge_coefficient,
                                        density_kg_m3, transition_pressure_Pa)
    return q, dq_dp + dq_da * da
