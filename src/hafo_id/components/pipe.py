"""Pipeline between the pump outlet and the rod-side port (Table 2.3: ID 2.4 mm, 2 m).

Pressure drop, eq. (2.17) [40] (the thesis writes it in psi; here in Pa, without the
6895 Pa/psi factor):

    ``dp = f(Re) (L / D) rho w |w| / 2``,   ``w = Q / (pi D^2 / 4)``,   ``Re = |w| D / nu``

with the Darcy friction factor ``f = 64 / Re`` (laminar, Hagen-Poiseuille) below
``Re_lam`` (2000), Blasius ``f = 0.3164 Re^-0.25`` (turbulent, smooth pipe) above
``Re_turb`` (4000), and a C1 cubic blend of the two pressure drops in between.
Assumptions (thesis): steady, fully developed flow in a rigid circular pipe; no
fluid inertia (an inertance ``rho L / A`` is available below but not used in the
lift-test circuit) and no pipe volume (the thesis lumps hose volume in the dead
volumes ``V_0``).  At the prototype's flows (Re ~ 200) the pipe is laminar.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel
from hafo_id.components.smoothing import smoothstep


@kernel
def pipe_area_m2(diameter_m):
    return 0.25 * math.pi * diameter_m * diameter_m


@kernel
def reynolds_number(flow_m3_s, diameter_m, viscosity_m2_s):
    """``Re = |w| D / nu``."""
    return abs(flow_m3_s) / pipe_area_m2(diameter_m) * diameter_m / viscosity_m2_s


@kernel
def friction_factor(reynolds, reynolds_laminar, reynolds_turbulent):
    """Darcy friction factor: 64/Re, Blasius 0.3164 Re^-0.25, blended in between.

    (For reporting; the pressure drop below blends the drops themselves so that the
    laminar branch stays linear through Q = 0.)
    """
    s, _ = smoothstep((reynolds - reynolds_laminar) / (reynolds_turbulent - reynolds_laminar))
    f_lam = 64.0 / reynolds
    f_turb = 0.3164 * reynolds**-0.25
    return (1.0 - s) * f_lam + s * f_turb


@kernel
def pipe_pressure_drop_Pa(flow_m3_s, diameter_m, length_m, density_kg_m3, viscosity_m2_s,
                          reynolds_laminar, reynolds_turbulent):
    """Eq. (2.17) in SI, signed with the flow.  Returns (dp, d dp / dQ)."""
    area = pipe_area_m2(diameter_m)
    w = flow_m3_s / area
    mu = viscosity_m2_s * density_kg_m3
    k_lam = 32.0 * mu * length_m / (diameter_m * diameter_m)  # dp_lam = k_lam w
    re = abs(w) * diameter_m / viscosity_m2_s
    if re <= reynolds_laminar:
        return k_lam * w, k_lam / area
    s, ds = smoothstep((re - reynolds_laminar) / (reynolds_turbulent - reynolds_laminar))
    ds_dw = ds / (reynolds_turbulent - reynolds_laminar) * diameter_m / viscosity_m2_s
    if w < 0.0:
        ds_dw = -ds_dw
    # Blasius: 0.3164 Re^-0.25 (L/D) rho w|w|/2 = c * w |w|^0.75
    c = 0.3164 * (diameter_m / viscosity_m2_s) ** -0.25 * length_m / diameter_m * 0.5 * density_kg_m3
    aw = abs(w)
    dp_t = c * w * aw**0.75
    ddp_t = 1.75 * c * aw**0.75
    dp_l = k_lam * w
    dp = (1.0 - s) * dp_l + s * dp_t
    ddp_dw = (1.0 - s) * k_lam + s * ddp_t + ds_dw * (dp_t - dp_l)
    return dp, ddp_dw / area


@kernel
def pipe_inertance_kg_m4(diameter_m, length_m, density_kg_m3):
    """Fluid inertance ``rho L / A`` (not used by the lift-test circuit)."""
    return density_kg_m3 * length_m / pipe_area_m2(diameter_m)
