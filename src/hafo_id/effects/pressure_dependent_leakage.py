"""Effect ``pressure_dependent_leakage``: leakage orifice that closes as the seals energise.

``A_eff = A_0 / (1 + max(p_R, 0) / p_ref)``

Lip seals are pressed harder onto the bore by the pressure behind them, so the
cross-piston leakage path narrows as the rod-side pressure rises.  ``A_0`` is
``cylinder_leak_area_m2``; at ``p_R = p_ref`` the area is halved.  This is what the
thesis suspects behind the faster pressure rise of the heavier loads (§4).
``max(., 0)`` is a C1 ramp with a 1 kPa corner.
"""

from __future__ import annotations

from hafo_id._jit import kernel
from hafo_id.components.smoothing import soft_ramp
from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


@kernel
def leak_area(area_m2, darea_dpr, darea_dpc, pressure_rod_Pa, pressure_cap_Pa, p, b):
    """Hook ``rod_cap_leak_area``: ``A / (1 + ramp(p_R)/p_ref)`` with the chain rule on the
    incoming derivatives (``p[b]`` = p_ref)."""
    r, dr = soft_ramp(pressure_rod_Pa, 1000.0)
    d = 1.0 + r / p[b]
    return (area_m2 / d, darea_dpr / d - area_m2 * dr / p[b] / (d * d), darea_dpc / d)


EFFECT = register(Effect(
    name="pressure_dependent_leakage",
    summary="cross-piston orifice area shrinking with rod pressure, A0/(1 + p_R/p_ref)",
    physics=__doc__,
    parameters=(
        Parameter("reference_pressure_Pa", "Pa", "pressure that halves the area", value=2e6, lower=1e4,
                  upper=1e9, hint=Hint(5e7, 1e4, 1e9), slot="leak_reference_pressure_Pa"),
    ),
    hook="rod_cap_leak_area",
    kernel=leak_area,
    on_slot="leak_pressure_dependence_on",
))
