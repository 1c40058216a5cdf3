"""Effect ``speed_proportional_flow_loss``: volumetric loss proportional to shaft speed.

``Q_pump = D_p w (1 - beta) - k_leak dp``

A loss that scales with speed rather than pressure: incomplete filling of the
cylinders at speed, compressibility of the trapped volume at port transition, a
speed-dependent valve-plate leak.  ``beta`` is the fraction of the displacement lost.

The fit starts ``beta`` at 0.5 %, 2 % and 6 %: at the baseline a transducer gain or
the orifice leak carries a flow deficit, and from a small start the fit stays in that
basin (plant mc-009: a 3.9 % loss fitted as 0.5 % beside a position gain 6 prior
standard deviations low).
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


def _apply(slots: dict, v: dict) -> None:
    slots["pump_speed_loss_fraction"] = v["loss_fraction"]


EFFECT = register(Effect(
    name="speed_proportional_flow_loss",
    summary="pump volumetric loss that scales with shaft speed",
    physics=__doc__,
    parameters=(
        Parameter("loss_fraction", "1", "fraction beta of D_p w lost", value=0.02, lower=0.0, upper=0.5,
                  off=0.0, hint=Hint(5e-3, 1e-5, 0.5, starts=(5e-3, 0.02, 0.06))),
    ),
    apply=_apply,
    sets=("pump_speed_loss_fraction",),
))
