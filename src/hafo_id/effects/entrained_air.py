"""Effect ``entrained_air``: gas content in the oil, effective bulk modulus of eq. (2.22).

``E_eff(p) = E_l (1 + a (p_a/(p_a+p))^(1/n)) / (1 + a p_a^(1/n) E_l / (n (p_a+p)^((n+1)/n)))``

in both chambers, at each chamber's gauge pressure.  ``a`` is the relative gas
volume at atmospheric pressure, ``n`` the polytropic index (1 isothermal, 1.4
adiabatic).  Off means ``a = 0`` and ``E_eff = E_l`` (the thesis's prototype runs).
A little air makes the pressure rise slow at low pressure and stiffen as the gas
compresses: the rise time of the lift test is its signature.
"""

from __future__ import annotations

from hafo_id.effects.registry import Effect, register
from hafo_id.parameters.vocabulary import Hint, Parameter


def _apply(slots: dict, v: dict) -> None:
    slots["gas_fraction"] = v["alpha"]
    slots["polytropic_index"] = v["polytropic_index"]


EFFECT = register(Effect(
    name="entrained_air",
    summary="entrained gas in the oil: pressure-dependent effective bulk modulus (eq. 2.22)",
    physics=__doc__,
    parameters=(
        Parameter("alpha", "1", "relative gas content at atmospheric pressure", value=0.01, lower=0.0,
                  upper=0.3, off=0.0, hint=Hint(1e-3, 1e-6, 0.1)),
        Parameter("polytropic_index", "1", "gas polytropic index n", value=1.4, lower=1.0, upper=1.4),
    ),
    apply=_apply,
    sets=("gas_fraction", "polytropic_index"),
    excludes=("entrained_air_by_load",),
))
