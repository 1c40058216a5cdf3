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
from hafo_id.effects.registry import Effect, EffectParameter, register


@kernel
def leak_area_m2(base_area_m2, pressure_rod_Pa, reference_pressure_Pa):
    """Returns (A_eff, dA_eff/dp_R)."""
    r, dr = soft_ramp(pressure_rod_Pa, 1000.0)
    d = 1.0 + r / reference_pressure_Pa
    return base_area_m2 / d, -base_area_m2 * dr / reference_pressure_Pa / (d * d)


def _apply(slots: dict, v: dict) -> None:
    slots["leak_pressure_dependence_on"] = 1.0
    slots["leak_reference_pressure_Pa"] = v["reference_pressure_Pa"]


EFFECT = register(Effect(
    name="pressure_dependent_leakage",
    summary="cross-piston orifice area shrinking with rod pressure, A0/(1 + p_R/p_ref)",
    physics=__doc__,
    parameters=(
        EffectParameter("reference_pressure_Pa", "Pa", 2e6, 1e4, 1e9, "pressure that halves the area"),
    ),
    apply=_apply,
))
