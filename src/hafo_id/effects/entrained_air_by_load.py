"""Effect ``entrained_air_by_load``: gas content that differs between the load set-ups.

``a(F) = a_ref exp(kappa (F / F_ref - 1))``, then eq. (2.22) as in ``entrained_air``

The gas content of a closed circuit is not a property of the oil alone but of the
rig's history: air comes in when the circuit is opened (to hang a different weight,
to re-route a line) and is worked out of the oil as it circulates through the
reservoir.  When a session runs its loads in order, the free-gas content of a run
then trends with its load.  ``a_ref`` is the relative gas volume (at atmospheric
pressure) of a run at the reference load ``F_ref``; ``kappa`` is the logarithmic
slope of the gas content with load (``kappa < 0``: less air in the heavier-load
runs).  ``kappa = 0`` is ``entrained_air`` with ``alpha = a_ref``.

Its signature is the thesis's §4.3 mismatch: with one gas content, heavier loads
reach their steady rod pressure later (they have more to compress); when the
light-load runs carry more air, they rise later instead.  A selected
``entrained_air_by_load`` says "bleed the circuit and randomise the run order",
not "the oil is different".  It depends on the run's load only (a measured input),
so a fit on some loads predicts the runs at another.
"""

from __future__ import annotations

import math

from hafo_id.effects.registry import Effect, register
from hafo_id.io.units import LBF_N
from hafo_id.parameters.vocabulary import Hint, Parameter


def gas_fraction(alpha_ref: float, load_slope: float, load_N: float, reference_load_N: float) -> float:
    """Relative gas volume of a run at ``load_N``."""
    return alpha_ref * math.exp(load_slope * (load_N / reference_load_N - 1.0))


def _apply(slots: dict, v: dict) -> None:
    a = gas_fraction(v["alpha_ref"], v["load_slope"], slots["load_N"], v["reference_load_N"])
    slots["gas_fraction"] = min(a, 0.3)
    slots["polytropic_index"] = v["polytropic_index"]


def _reference_load(runs) -> dict[str, float]:
    """The reference load is the mean load of the training runs: ``alpha_ref`` is then the
    gas content of a typical run, and nearly uncorrelated with the slope."""
    return {"reference_load_N": sum(r.load_N for r in runs) / len(runs)}


def _describe(values: dict, loads_N: list[float]) -> str:
    v = {"reference_load_N": 356.0, **values}
    parts = [f"{100 * gas_fraction(v['alpha_ref'], v['load_slope'], f, v['reference_load_N']):.3g} % at "
             f"{f / LBF_N:.0f} lbf" for f in sorted(set(loads_N))]
    return "gas content of the runs " + ", ".join(parts)


EFFECT = register(Effect(
    name="entrained_air_by_load",
    summary="entrained gas whose content trends with the run's load (rig history), eq. (2.22)",
    physics=__doc__,
    parameters=(
        Parameter("alpha_ref", "1", "relative gas content of a run at the reference load", value=0.01,
                  lower=0.0, upper=0.3, off=0.0, hint=Hint(1e-3, 1e-6, 0.1)),
        Parameter("load_slope", "1", "d ln(alpha) / d(F/F_ref): trend of the gas content", value=0.0,
                  lower=-5.0, upper=5.0, hint=Hint(0.0, -5.0, 5.0, log=False)),
        Parameter("reference_load_N", "N", "reference load F_ref (80 lbf by default)", value=356.0, lower=1.0,
                  upper=1e5),
        Parameter("polytropic_index", "1", "gas polytropic index n", value=1.4, lower=1.0, upper=1.4),
    ),
    apply=_apply,
    sets=("gas_fraction", "polytropic_index"),
    excludes=("entrained_air",),
    describe_runs=_describe,
    set_from_runs=_reference_load,
))
