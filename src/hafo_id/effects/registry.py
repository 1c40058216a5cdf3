"""Registry of named model extensions ("effects") the identification can switch on.

An :class:`Effect` documents its physics and its parameters (unit, default, bounds)
and knows how it modifies the model: ``apply(slots, values)`` writes into the named
slots of the flat parameter vector (see :mod:`hafo_id.circuit.layout`).  With every
effect off the slots hold the values that make the model exactly the thesis's
(zero friction, zero gas, zero laminar leakage, no speed loss, nominal cracking
pressure, no current limit, constant leakage area, piston-only moving mass).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class EffectParameter:
    name: str
    unit: str
    default: float
    lower: float
    upper: float
    description: str

    def check(self, effect: str, value: float) -> float:
        v = float(value)
        if not (math.isfinite(v) and self.lower <= v <= self.upper):
            raise ValueError(
                f"effect {effect}: parameter {self.name} = {value!r} [{self.unit}] outside "
                f"[{self.lower:g}, {self.upper:g}] ({self.description})")
        return v


@dataclass(frozen=True)
class Effect:
    name: str
    summary: str
    physics: str
    parameters: tuple[EffectParameter, ...]
    apply: Callable[[dict, dict], None] = field(repr=False)
    #: effects that model the same physics and must not be on together
    excludes: tuple[str, ...] = ()
    #: optional ``(values, loads_N) -> sentence``: what the fitted values mean for the
    #: runs (for effects whose value differs from run to run)
    describe_runs: Callable[[dict, list[float]], str] | None = field(default=None, repr=False)

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    def resolve(self, values: Mapping[str, float] | None) -> dict[str, float]:
        """Defaults updated with ``values``, checked against the bounds."""
        out = self.defaults()
        by_name = {p.name: p for p in self.parameters}
        for k, v in (values or {}).items():
            if k not in by_name:
                raise KeyError(f"effect {self.name} has no parameter {k!r}; it has {list(by_name)}")
            out[k] = by_name[k].check(self.name, v)
        return out


EFFECTS: dict[str, Effect] = {}


def register(effect: Effect) -> Effect:
    if effect.name in EFFECTS:
        raise ValueError(f"effect {effect.name} registered twice")
    EFFECTS[effect.name] = effect
    return effect


def list_effects() -> list[str]:
    """Names of the registered effects."""
    return sorted(EFFECTS)


def get_effect(name: str) -> Effect:
    try:
        return EFFECTS[name]
    except KeyError:
        raise KeyError(f"unknown effect {name!r}; known: {list_effects()}") from None


EffectsSpec = None | Iterable[str] | Mapping[str, Mapping[str, float] | bool | None]


def resolve_effects(effects: EffectsSpec) -> dict[str, dict[str, float]]:
    """Normalise an effects argument to ``{name: {parameter: value}}`` (switched-on only).

    Accepts ``None``, an iterable of names (defaults), or a mapping name -> parameter
    values (``{}``/``None``/``True`` for the defaults, ``False`` for off).
    """
    if effects is None:
        return {}
    if isinstance(effects, str):
        effects = [effects]
    out: dict[str, dict[str, float]] = {}
    if isinstance(effects, Mapping):
        for name, values in effects.items():
            eff = get_effect(name)
            if values is False:
                continue
            out[name] = eff.resolve(None if values is True else values)
    else:
        for name in effects:
            out[name] = get_effect(name).resolve(None)
    for name in out:
        clash = [other for other in get_effect(name).excludes if other in out]
        if clash:
            raise ValueError(f"effects {name} and {clash[0]} model the same physics; switch on one of them")
    return out
