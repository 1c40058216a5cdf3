"""Named, documented model extensions the identification switches on when the data
call for them.  With every effect off the model is exactly the thesis's.  Each effect
is one module (see :mod:`hafo_id.effects.registry` and docs/effects.md).

>>> from hafo_id.effects import EFFECTS, get_effect, list_effects
>>> get_effect("seal_friction").defaults()["F_coulomb_N"]
20.0
"""

from importlib import import_module

from hafo_id.effects.registry import (
    EFFECTS,
    HOOKS,
    Effect,
    get_effect,
    list_effects,
    register,
    registered,
    resolve_effects,
    term_effects,
    unregister,
)
from hafo_id.parameters.vocabulary import Hint, LabPrior, Parameter

#: the effect modules, registered in this order: the order of the term effects' slot
#: blocks and of the diagnosis's candidates (it decides between equally good ones)
MODULES = ("seal_friction", "entrained_air", "entrained_air_by_load", "laminar_leakage",
           "speed_dependent_seal_leakage", "speed_proportional_flow_loss", "check_valve_cracking",
           "motor_torque_limit", "pressure_dependent_leakage", "load_inertia")
for _module in MODULES:
    import_module(f"hafo_id.effects.{_module}")

__all__ = ["EFFECTS", "HOOKS", "Effect", "Hint", "LabPrior", "MODULES", "Parameter", "get_effect", "list_effects",
           "register", "registered", "resolve_effects", "term_effects", "unregister"]
