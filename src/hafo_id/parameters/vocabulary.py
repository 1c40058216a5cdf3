"""One parameter vocabulary: the prototype set's parameters, the effects' and the fits'.

Modelled on lmfit's ``Parameter`` (name, value, min, max, vary, user data), a
:class:`Parameter` says what a quantity is (name, unit, meaning), its value (the
default; ``None`` where a parameter set gives it, as ``prototype.yaml`` does), its
physical range (``lower``/``upper``, ``lower_inclusive``), for an effect's parameter
the value ``off`` at which the effect vanishes, and in one :class:`Hint` how a fit
treats it (start, fit bounds, log scale, further starts, prior).

The same type serves three places:

* the prototype set (:data:`hafo_id.parameters.spec.SPECS`): the thesis's model
  parameters, Table 2.3; values in ``prototype.yaml``;
* an effect's parameters (:class:`hafo_id.effects.registry.Effect`, which sets
  ``effect`` to its own name);
* a fit's free parameters (``ModelSpec.free`` of :mod:`hafo_id.identify.transient`):
  a parameter with its hint resolved (:meth:`Parameter.varied`): ``vary`` is True,
  ``value`` is the start, ``lower``/``upper`` are the fit bounds (the hint's within
  the physical ones), and the hint's prior, if any, is a ``(mean, sd)``.

>>> from hafo_id.parameters.spec import SPEC_BY_NAME
>>> bulk = SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.6e9)
>>> bulk.vary, bulk.value, bulk.lower, bulk.upper, bulk.hint.log, bulk.key
(True, 600000000.0, 50000000.0, 2500000000.0, True, 'fluid_bulk_modulus_Pa')
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

INF = float("inf")


@dataclass(frozen=True)
class LabPrior:
    """A prior stated by the lab, resolved per dataset (:meth:`resolve`).

    ``sd_option``: the metadata option (``hafo_id.io.contract.lift_option``) giving
    one standard deviation.  With ``mean_parameter`` (a parameter of the rig's set)
    the mean is that parameter's value and the option is relative to it (a datasheet
    tolerance: the cap-side cracking pressure); without, the mean is 0 and the option
    is the standard deviation itself (a transducer's gain error from its calibration
    accuracy).
    """

    sd_option: str
    mean_parameter: str | None = None

    def resolve(self, params, metadata: dict) -> tuple[float, float]:
        """``(mean, sd)`` for the rig's parameter set ``params`` and the dataset's
        SI ``metadata``."""
        from hafo_id.io.contract import lift_option

        sd = lift_option(metadata, self.sd_option)
        if self.mean_parameter is None:
            return 0.0, sd
        mean = float(getattr(params, self.mean_parameter))
        return mean, sd * mean


@dataclass(frozen=True)
class Hint:
    """How a fit treats a parameter.

    ``start`` is where the fit starts (for an effect: small, the effect nearly off,
    so that a candidate only moves away from the baseline if the data ask for it).
    ``lower``/``upper``: the fit bounds (intersected with the physical range when
    resolved, :meth:`Parameter.varied`).  ``log``: the fit varies ``log(value)``
    (positive quantities spanning decades).  ``starts``: further starting values
    tried (a threshold parameter from a start where the threshold is never reached
    gives a flat profile; the best start is kept).  ``prior``: what the lab knows,
    ``(mean, sd)`` in the parameter's unit or a :class:`LabPrior` that resolves to
    one; a fit with a resolved prior is MAP, the prior a penalty residual.
    """

    start: float
    lower: float = -INF
    upper: float = INF
    log: bool = True
    starts: tuple[float, ...] = ()
    prior: tuple[float, float] | LabPrior | None = None


@dataclass(frozen=True)
class Parameter:
    """A named SI parameter: meaning, value, physical range and fit hints.

    ``value``: the default (``None`` where a parameter set gives the value; a free
    parameter's start).  ``lower``/``upper``: the physical range, closed unless
    ``lower_inclusive`` is False (a resistance must be > 0); a free parameter's are
    its fit bounds.  ``off``: the value at which an effect vanishes (the thesis's
    model), ``None`` for a shape parameter or a threshold.  ``hint``: the fit's
    :class:`Hint`, ``None`` when no fit varies it by default.  ``vary``: whether a fit
    varies it (as lmfit's).  ``effect``: whose parameter it is -- ``None`` for the
    model's set, an effect's name, or ``"sensor"`` for a transducer's gain error --
    which makes its :attr:`key`.  ``slot``: a term effect's slot name in the parameter
    vector (default: the key).
    """

    name: str
    unit: str
    description: str = ""
    value: float | None = None
    lower: float = 0.0
    upper: float = INF
    lower_inclusive: bool = True
    off: float | None = None
    hint: Hint | None = None
    vary: bool = False
    effect: str | None = None
    slot: str | None = None

    def __post_init__(self) -> None:
        if self.vary and self.hint is None:
            raise ValueError(f"parameter {self.key}: a varied parameter needs its hint (see Parameter.varied)")

    @property
    def key(self) -> str:
        """``<effect>.<name>``, or the name of a parameter of the model's set."""
        return f"{self.effect}.{self.name}" if self.effect else self.name

    # ------------------------------------------------------------ physical range
    def contains(self, value: float) -> bool:
        """Whether ``value`` is a finite number inside the range."""
        v = float(value)
        if not math.isfinite(v) or v > self.upper:
            return False
        return v >= self.lower if self.lower_inclusive else v > self.lower

    def range_text(self) -> str:
        """The range as an interval, e.g. ``(0, 1]`` or ``[0, inf)``."""
        lo = "(-inf" if self.lower == -INF else ("[" if self.lower_inclusive else "(") + f"{self.lower:g}"
        hi = "inf)" if self.upper == INF else f"{self.upper:g}]"
        return f"{lo}, {hi}"

    def hint_problem(self) -> str | None:
        """Why the declared value or hint cannot work (``None`` when they can): a default
        outside the range, a start outside the fit bounds, a log scale over bounds that
        are not positive."""
        if self.value is not None and not self.contains(self.value):
            return f"default of {self.name} outside its bounds"
        if self.hint is None:
            return None
        lo, hi = self.fit_bounds()
        h = self.hint
        if not lo <= h.start <= hi or not all(lo <= s <= hi for s in h.starts):
            return f"fit start of {self.name} outside its fit bounds"
        if h.log and lo <= 0.0:
            return (f"{self.name} is fitted on a log scale, so its fit bounds must be positive "
                    f"(lower {lo:g})")
        return None

    def fit_bounds(self) -> tuple[float, float]:
        """The hint's fit bounds intersected with the physical range."""
        h = self.hint
        if h is None:
            return self.lower, self.upper
        return max(h.lower, self.lower), min(h.upper, self.upper)

    # ------------------------------------------------------------ what a fit varies
    def varied(self, start: float | None = None, lower: float | None = None, upper: float | None = None,
               log: bool | None = None, prior: tuple[float, float] | None = None) -> Parameter:
        """This parameter as a fit's free parameter: its hint resolved (``vary``).

        The value is ``start`` (default: the hint's start), the bounds ``lower``/``upper``
        as given (a fit's own range), else the hint's fit bounds within the physical
        range; ``log`` likewise.  ``prior``: a resolved ``(mean, sd)``; a hint's
        :class:`LabPrior` is dropped here (it is resolved per dataset:
        ``hafo_id.diagnose.candidates.nuisance_priors`` and ``ModelSpec.with_priors``).

        Raises
        ------
        ValueError
            Neither ``start`` nor a hint; a log scale over bounds that are not positive;
            a start outside the bounds.
        """
        h = self.hint
        if h is None and start is None:
            raise ValueError(f"parameter {self.key} has no fit hint: give its start and bounds")
        lo_h, hi_h = self.fit_bounds()
        lo = float(lower) if lower is not None else lo_h
        hi = float(upper) if upper is not None else hi_h
        x0 = float(start) if start is not None else float(h.start)
        use_log = log if log is not None else (h.log if h is not None else True)
        if use_log and lo <= 0.0:
            raise ValueError(f"parameter {self.key} is fitted on a log scale, so its fit bounds must be "
                             f"positive (lower {lo:g})")
        if not lo <= x0 <= hi:
            raise ValueError(f"parameter {self.key}: start {x0:g} outside its fit bounds [{lo:g}, {hi:g}]")
        if prior is None and h is not None and not isinstance(h.prior, LabPrior):
            prior = h.prior
        resolved = Hint(x0, lo, hi, use_log, h.starts if h is not None else (), prior)
        return dataclasses.replace(self, value=x0, lower=lo, upper=hi, lower_inclusive=True,
                                   hint=resolved, vary=True)

    def with_prior(self, prior: tuple[float, float] | None) -> Parameter:
        """The same free parameter with the resolved prior ``(mean, sd)`` (or none)."""
        return dataclasses.replace(self, hint=dataclasses.replace(self.hint, prior=prior))

    def to_u(self, x: float) -> float:
        """The fitted coordinate of the value ``x`` (its log on a log scale)."""
        return math.log(x) if self.hint.log else x

    def from_u(self, u: float) -> float:
        """The value at the fitted coordinate ``u``, within the fit bounds."""
        # exp(log(bound)) can land an ulp outside the bound (exp(log(0.1)) > 0.1); a fit
        # that ends on its bound must realise a value the effect's range check accepts
        x = math.exp(u) if self.hint.log else u
        return min(max(x, self.lower), self.upper)

    def bounds_u(self) -> tuple[float, float]:
        """The fit bounds in the fitted coordinate."""
        return self.to_u(self.lower), self.to_u(self.upper)
