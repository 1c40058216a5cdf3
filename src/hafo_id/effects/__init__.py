"""Named, documented model extensions the identification switches on when the data
call for them.  With every effect off the model is exactly the thesis's.

>>> from hafo_id.effects import EFFECTS, get_effect, list_effects
>>> get_effect("seal_friction").defaults()["F_coulomb_N"]
20.0
"""

from hafo_id.effects import (  # noqa: F401  (registration side effect)
    check_valve_cracking,
    entrained_air,
    entrained_air_by_load,
    laminar_leakage,
    load_inertia,
    motor_torque_limit,
    pressure_dependent_leakage,
    seal_friction,
    speed_dependent_seal_leakage,
    speed_proportional_flow_loss,
)
from hafo_id.effects.registry import (
    EFFECTS,
    Effect,
    EffectParameter,
    get_effect,
    list_effects,
    resolve_effects,
)

__all__ = ["EFFECTS", "Effect", "EffectParameter", "get_effect", "list_effects", "resolve_effects"]
