"""Effect ``speed_dependent_seal_leakage``: cross-piston leakage that grows with piston speed.

``Q_film = k_v |v| (p_R - p_C)``  in parallel with the orifice (2.21) and ``laminar_leakage``.

A reciprocating seal rides on a hydrodynamic oil film whose thickness grows with
sliding speed (inverse hydrodynamic lubrication: ``h ~ sqrt(mu u / (dp/dx)_max)``);
the flow through the film past the seal is laminar (Hagen-Poiseuille in a slit,
``~ h^3 dp``).  To first order in speed the conductance grows linearly with |v|,
so the leakage is linear in the pressure difference and in the sliding speed.  The
thesis saw exactly this signature without a name for it: its leakage orifice area
"was dependent on pressure across the cylinder and piston speed" (§2.4.3, Table
2.4), and "a tight seal would leak less at low speeds" (§4.1).  At rest the film
collapses and the term vanishes (|v| is rounded off below 0.1 mm/s:
``|v| ~ sqrt(v^2 + v_0^2) - v_0``).

Range: ``k_v`` 0 (off) to 1e-8 m3/(s Pa) per m/s; 1e-10 leaks 2e-6 m3/s at 20 mm/s and
1 MPa, about 15 % of the prototype pump's flow at 2000 rpm.

The fit starts ``k_v`` across its active range (about 0.15 %, 1.5 % and 12 % of that
flow): at the baseline the orifice, a free nuisance, already carries the leak, and
from the smallest start alone the data hardly depend on ``k_v`` (a forward
difference of 1e-3 in log k_v changes the flow by about 1e-6 of the pump's, the
integrator's own tolerance): on the bundled lift test at 257f30f the fit from 1e-12
ended at 9.99e-13, held-out 0.9 %, ΔBIC +3.5, where at 269f465 the same fit had
reached 1.9e-10 (held-out 17 %) -- which way such a fit leaves depends on the
integrator's rounding.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel
from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter

#: speed below which the seal film's speed dependence is rounded off (C1 |v|)
SEAL_FILM_SPEED_SMOOTHING_M_S = 1e-4


@kernel
def leak_flow(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b):
    """Hook ``rod_cap_leak_flow``: ``k_v |v| (p_R - p_C)`` and its derivatives (``p[b]`` = k_v)."""
    k = p[b]
    v0 = SEAL_FILM_SPEED_SMOOTHING_M_S
    sv = math.sqrt(velocity_m_s * velocity_m_s + v0**2) - v0
    dsv = velocity_m_s / (sv + v0)
    kl = k * sv
    dp = pressure_rod_Pa - pressure_cap_Pa
    return kl * dp, kl, -kl, 0.0, k * dsv * dp


EFFECT = register(Effect(
    name="speed_dependent_seal_leakage",
    summary="cross-piston leakage linear in p_R - p_C and in piston speed (seal film)",
    physics=__doc__,
    parameters=(
        Parameter("coefficient_m3_s_Pa_per_m_s", "m3/(s Pa) per m/s",
                  "film conductance per unit sliding speed k_v", value=1e-10, lower=0.0, upper=1e-8,
                  off=0.0, hint=Hint(1e-12, 1e-14, 5e-9, starts=(1e-12, 1e-11, 8e-11)),
                  slot="seal_film_leak_coefficient_m3_s_Pa_per_m_s"),
    ),
    hook="rod_cap_leak_flow",
    kernel=leak_flow,
    on_slot="seal_film_leak_on",
))
