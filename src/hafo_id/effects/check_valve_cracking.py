"""Effect ``check_valve_cracking``: a cap-side cracking pressure other than nominal.

The B-4CPA2 valve's cracking pressure is adjustable; the thesis sets 125 psi
(Table 2.3).  In the steady lift the cap pressure sits at the cracking pressure and
the rod pressure is ``(F_load + p_crack A_C + D v) / A_R`` (eq. 2.9), so the rod
pressure plateau identifies ``p_crack`` once the load is known.
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, LabPrior, Parameter


def _apply(slots: dict, v: dict) -> None:
    slots["check_valve_cap_cracking_Pa"] = v["cracking_pressure_Pa"]


EFFECT = register(Effect(
    name="check_valve_cracking",
    summary="cap-side check-valve cracking pressure other than the nominal 125 psi",
    physics=__doc__,
    parameters=(
        Parameter("cracking_pressure_Pa", "Pa", "cracking pressure", value=861844.66, lower=0.0, upper=3.5e6,
                  # the datasheet tolerance around the rig's nominal setting is a prior
                  hint=Hint(8.6e5, 5e4, 3.0e6, prior=LabPrior("check_valve.cracking_tolerance_rel",
                                                              mean_parameter="check_valve_cap_cracking_Pa"))),
    ),
    apply=_apply,
    sets=("check_valve_cap_cracking_Pa",),
))
