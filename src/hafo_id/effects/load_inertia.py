"""Effect ``load_inertia``: the lifted weight's mass moves with the piston.

``M = m_piston + phi F_load / g``

The thesis's eq. (2.9) uses the piston mass only (Table 2.3: 0.06 kg) and the load
as a force.  On the bench the weight hangs on the rod and is accelerated with it;
``phi`` is the fraction of its mass that moves rigidly with the rod (1 for a rigid
hanger).  It lowers the hydro-mechanical natural frequency from ~2 kHz to ~70 Hz.
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Parameter


def _apply(slots: dict, v: dict) -> None:
    slots["load_mass_fraction"] = v["mass_fraction"]


EFFECT = register(Effect(
    name="load_inertia",
    summary="the weight's mass added to the moving mass",
    physics=__doc__,
    parameters=(
        Parameter("mass_fraction", "1", "fraction of load mass moving with the rod", value=1.0, lower=0.0,
                  upper=1.0, off=0.0),
    ),
    apply=_apply,
    sets=("load_mass_fraction",),
))
