"""Double-acting single-rod cylinder (Bimba H-092-DUZ, 1-1/16" bore, 500 psi).

Coordinates: ``x`` is the retraction stroke, 0 at the fully extended end stop (the
weight at its lowest), positive as the rod retracts and lifts the weight; ``v = dx/dt``.

Piston dynamics, eq. (2.9):   ``M dv/dt = p_R A_R - p_C A_C - F_load - D v`` (+ friction
                                 and end-stop forces when those are present)
Rod force, eq. (2.18):        ``F = A_R p_R - A_C p_C``
Chamber pressure, eq. (2.10): ``dp_R/dt = E_eff / V_R (Q_R - A_R v)`` and, for the cap
                                 side, ``dp_C/dt = E_eff / V_C (Q_C + A_C v)``
Chamber volumes, eq. (2.20):  ``V_R = V_0R + A_R x``,  ``V_C = V_0C + A_C (s - x)``
Cross-piston leakage, (2.21): an orifice ``C_d A sqrt(2 (p_R - p_C) / rho)`` in
                                 parallel with the perfectly sealed cylinder.

Assumptions (thesis): rigid walls, uniform pressure in each chamber (dead volumes
lump hoses and pump), rod and piston rigid with mass ``M``; the thesis's rod force
(2.18) has no seal friction (the ``seal_friction`` effect adds it).  End stops are
stiff spring-dampers (not in the thesis, which never reaches them) with a C1
contact law so that the piston can rest on the extended stop before the lift.
"""

from __future__ import annotations

from hafo_id._jit import inline_kernel, kernel
from hafo_id.components.smoothing import smoothstep, soft_ramp


@kernel
def chamber_volumes_m3(position_m, area_rod_m2, area_cap_m2, dead_volume_rod_m3,
                       dead_volume_cap_m3, stroke_m):
    """Eq. (2.20): (V_R, V_C)."""
    return (dead_volume_rod_m3 + area_rod_m2 * position_m,
            dead_volume_cap_m3 + area_cap_m2 * (stroke_m - position_m))


@kernel
def pressure_rate_Pa_s(bulk_modulus_Pa, volume_m3, net_inflow_m3_s):
    """Eq. (2.10): ``dp/dt = E / V * (net inflow - volume growth)`` (flows net of dV/dt)."""
    return bulk_modulus_Pa / volume_m3 * net_inflow_m3_s


@kernel
def hydraulic_force_N(pressure_rod_Pa, pressure_cap_Pa, area_rod_m2, area_cap_m2):
    """Eq. (2.18): ``F = A_R p_R - A_C p_C`` (positive retracts, i.e. lifts)."""
    return area_rod_m2 * pressure_rod_Pa - area_cap_m2 * pressure_cap_Pa


@kernel
def piston_acceleration_m_s2(hydraulic_N, load_N, damping_N_s_m, velocity_m_s, other_N, mass_kg):
    """Eq. (2.9): ``(A_R p_R - A_C p_C - F_load - D v + other) / M``."""
    return (hydraulic_N - load_N - damping_N_s_m * velocity_m_s + other_N) / mass_kg


@inline_kernel
def end_stop_force_N(position_m, velocity_m_s, stroke_m, stiffness_N_m, damping_N_s_m, smoothing_m):
    """Contact force of the two end stops (at x = 0 and x = stroke), positive = retracting.

    Spring ``k * ramp(penetration)`` (C1 ramp) plus a damper ``c v`` faded in with a
    C1 smoothstep over the first ``smoothing_m`` of penetration.
    Returns (F, dF/dx, dF/dv).
    """
    f = 0.0
    dfx = 0.0
    dfv = 0.0
    u = -position_m
    if u > 0.0:
        r, dr = soft_ramp(u, smoothing_m)
        s, ds = smoothstep(u / smoothing_m)
        f += stiffness_N_m * r - damping_N_s_m * velocity_m_s * s
        dfx += -stiffness_N_m * dr + damping_N_s_m * velocity_m_s * ds / smoothing_m
        dfv += -damping_N_s_m * s
    u = position_m - stroke_m
    if u > 0.0:
        r, dr = soft_ramp(u, smoothing_m)
        s, ds = smoothstep(u / smoothing_m)
        f -= stiffness_N_m * r + damping_N_s_m * velocity_m_s * s
        dfx -= stiffness_N_m * dr + damping_N_s_m * velocity_m_s * ds / smoothing_m
        dfv -= damping_N_s_m * s
    return f, dfx, dfv


def end_stop_rest_position_m(load_N, stiffness_N_m, smoothing_m):
    """Position at which the extended end stop carries ``load_N`` at zero pressure."""
    if load_N <= 0.0:
        return 0.0
    d = load_N / stiffness_N_m
    if d <= 0.5 * smoothing_m:
        u = (2.0 * smoothing_m * d) ** 0.5
    else:
        u = d + 0.5 * smoothing_m
    return -u
