"""Effect ``seal_friction``: piston and rod seal friction.

``F_f = (F_C + c_p (|p_R - p_C| + |p_R|) + F_S exp(-(v/v_S)^2)) tanh(v/v_tanh) + b v``

Coulomb level ``F_C``, Stribeck excess ``F_S`` decaying with the Stribeck speed
``v_S``, viscous ``b``, and an optional pressure-dependent Coulomb part ``c_p``: a
lip seal's contact force grows with the pressure it seals, which for the piston seal
is the difference across the piston, ``|p_R - p_C|``, and for the rod seal the rod
chamber's gauge pressure ``|p_R|`` (the cap chamber has no rod seal); one
coefficient for both, as far as the lift's data can tell them apart.  ``tanh`` regularises the
sign at ``v = 0`` (no stick state: a Karnopp-type stiction is not modelled).  It
opposes the velocity and is subtracted in eq. (2.9).  The thesis notes that the
missing seal friction is the likeliest cause of its load-dependent rise times (§4).

The viscous part ``b`` is the whole viscous friction of the piston: while the effect
is on it *replaces* the damping ``D`` of eq. (2.9), which the thesis assumes ("a
general estimate", §4; the prototype's 100 N s/m) rather than measures.  The seals
are the piston's only sliding contacts, so ``D`` is their viscous part; an extra
``b >= 0`` on top of an assumed ``D`` could never find less viscous drag than the
assumption, and a measured Coulomb level ``F_C`` would then be traded against the
excess (at the lift's few steady speeds ``F_C`` and ``D v`` differ only by the
speeds' spread).  ``b`` starts at the base ``D`` (``takes_over``), so switching the
effect on changes nothing until the data ask.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel
from hafo_id.components.smoothing import smooth_abs
from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


@kernel
def seal_friction_force_N(velocity_m_s, pressure_rod_Pa, pressure_cap_Pa, coulomb_N, stribeck_N,
                          stribeck_speed_m_s, viscous_N_s_m, pressure_coefficient_m2,
                          smoothing_speed_m_s, pressure_smoothing_Pa):
    """Returns (F, dF/dv, dF/dp_R, dF/dp_C)."""
    ar, dar = smooth_abs(pressure_rod_Pa, pressure_smoothing_Pa)
    ad, dad = smooth_abs(pressure_rod_Pa - pressure_cap_Pa, pressure_smoothing_Pa)
    th = math.tanh(velocity_m_s / smoothing_speed_m_s)
    q = velocity_m_s / stribeck_speed_m_s
    st = math.exp(-q * q)
    level = coulomb_N + pressure_coefficient_m2 * (ad + ar) + stribeck_N * st
    f = level * th + viscous_N_s_m * velocity_m_s
    dfv = (level * (1.0 - th * th) / smoothing_speed_m_s
           + stribeck_N * st * (-2.0 * q / stribeck_speed_m_s) * th + viscous_N_s_m)
    return f, dfv, pressure_coefficient_m2 * (dad + dar) * th, -pressure_coefficient_m2 * dad * th


def _apply(slots: dict, v: dict) -> None:
    slots["cylinder_damping_N_s_m"] = 0.0  # the viscous part b takes D's place


@kernel
def piston_force(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b):
    """Hook ``piston_force``: minus the seal friction and its derivatives.  Block
    ``p[b:]``: the parameters in declaration order, then the pressure smoothing."""
    f, dfv, dfpr, dfpc = seal_friction_force_N(
        velocity_m_s, pressure_rod_Pa, pressure_cap_Pa, p[b], p[b + 3], p[b + 4], p[b + 2], p[b + 1],
        p[b + 5], p[b + 6])
    return -f, -dfpr, -dfpc, 0.0, -dfv


EFFECT = register(Effect(
    name="seal_friction",
    summary="Coulomb + Stribeck + viscous seal friction with an optional pressure-dependent part",
    physics=__doc__,
    parameters=(
        # the seal family the diagnosis frees: preload, pressure-proportional part, viscous
        # part (the data separate them as far as they can; a flat one is flagged, not fatal)
        # starts across the range seals of such cylinders have (a few to tens of newtons):
        # from 2 N alone, a friction of 25 N whose plateau a transducer gain took at the
        # baseline (on its bound) is out of reach of a local fit
        Parameter("F_coulomb_N", "N", "Coulomb friction level", value=20.0, lower=0.0, upper=500.0, off=0.0,
                  hint=Hint(2.0, 0.05, 400.0, starts=(2.0, 10.0, 40.0)), slot="seal_coulomb_N"),
        # started where it acts (3e-7 N/Pa: 0.3-1.5 N at a lift's 1-5 MPa of sealed
        # pressure, below the preload's starts): fitted in log space, from 1e-9 N/Pa
        # (a millinewton) the data did not depend on it and it never moved; the preload
        # took its part and predicted other loads worse (plants mc-029, mc-045: 9.5 N
        # and 6.1 N against 1.35 N and 4.1 N, held-out error 3.5 % and 4.8 % higher)
        Parameter("pressure_coefficient_m2", "N/Pa", "Coulomb increase per Pa of sealed pressure |p_R - p_C| + |p_R|",
                  value=0.0, lower=0.0, upper=1e-4, off=0.0, hint=Hint(3e-7, 1e-11, 1e-4),
                  slot="seal_pressure_coefficient_m2"),
        Parameter("viscous_N_s_m", "N s/m", "viscous seal friction (replaces the damping D of eq. 2.9)",
                  value=100.0, lower=0.0, upper=1e5, hint=Hint(100.0, 1e-2, 5e3),
                  slot="seal_viscous_N_s_m"),
        Parameter("F_stribeck_N", "N", "breakaway excess over Coulomb", value=0.0, lower=0.0, upper=500.0,
                  off=0.0, slot="seal_stribeck_N"),
        Parameter("v_stribeck_m_s", "m/s", "Stribeck decay speed", value=5e-3, lower=1e-5, upper=0.1,
                  slot="seal_stribeck_speed_m_s"),
        Parameter("v_smoothing_m_s", "m/s", "tanh regularisation speed", value=1e-4, lower=1e-7, upper=1e-2,
                  slot="seal_smoothing_speed_m_s"),
    ),
    hook="piston_force",
    kernel=piston_force,
    apply=_apply,
    sets=("cylinder_damping_N_s_m",),
    takes_over=(("viscous_N_s_m", "cylinder_damping_N_s_m"),),
    constants=(("seal_pressure_smoothing_Pa", 1000.0),),
    on_slot="seal_on",
))
