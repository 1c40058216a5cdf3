"""Effect ``speed_proportional_flow_loss``: volumetric loss proportional to shaft speed.

``Q_pump = D_p w (1 - beta) - k_leak dp``

A loss that scales with speed rather than pressure: incomplete filling of the
cylinders at speed, compressibility of the trapped volume at port transition, a
speed-dependent valve-plate leak.  ``beta`` is the fraction of the displacement lost.
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, EffectParameter, Fit, register


def _apply(slots: dict, v: dict) -> None:
    slots["pump_speed_loss_fraction"] = v["loss_fraction"]


EFFECT = register(Effect(
    name="speed_proportional_flow_loss",
    summary="pump volumetric loss that scales with shaft speed",
    physics=__doc__,
    parameters=(
        EffectParameter("loss_fraction", "1", 0.02, 0.0, 0.5, "fraction beta of D_p w lost", off=0.0,
                        fit=Fit(5e-3, 1e-5, 0.5)),
    ),
    apply=_apply,
    sets=("pump_speed_loss_fraction",),
))
