"""Effect ``laminar_leakage``: cross-piston leakage linear in the pressure difference.

``Q_lam = k_lam (p_R - p_C)``  in parallel with the thesis's orifice (2.21).

A narrow annular gap past a worn or under-energised piston seal leaks laminarly
(Hagen-Poiseuille in a slit: ``k = pi d h^3 / (12 mu l)``).  Set the orifice area
``cylinder_leak_area_m2`` to 0 to have a purely laminar leak.

The fit starts ``k_lam`` across its active range (about 0.003 %, 1 % and 8 % of the
pump flow at 1400 rpm and the lift's 5 bar across the piston): at the baseline the
orifice, a free nuisance, already carries the leak, and from a start where the
laminar share is negligible the data hardly depend on it (plant mc-005: from 1e-14
the fit stayed there; from 3e-13 it moved to 3.4e-13 with the orifice shrinking).
"""

from __future__ import annotations

from hafo_id._jit import kernel
from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


@kernel
def leak_flow(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b):
    """Hook ``rod_cap_leak_flow``: ``k_lam (p_R - p_C)`` and its derivatives (``p[b]`` = k_lam)."""
    k = p[b]
    return k * (pressure_rod_Pa - pressure_cap_Pa), k, -k, 0.0, 0.0


EFFECT = register(Effect(
    name="laminar_leakage",
    summary="cross-piston leakage linear in p_R - p_C (laminar gap)",
    physics=__doc__,
    parameters=(
        Parameter("coefficient_m3_s_Pa", "m3/(s Pa)", "laminar conductance k_lam", value=2e-12, lower=0.0,
                  upper=1e-9, off=0.0, hint=Hint(1e-14, 1e-17, 1e-10, starts=(1e-14, 3e-13, 2e-12)),
                  slot="laminar_leak_coefficient_m3_s_Pa"),
    ),
    hook="rod_cap_leak_flow",
    kernel=leak_flow,
    on_slot="laminar_leak_on",
))
