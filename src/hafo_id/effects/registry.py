"""Registry of named model extensions ("effects") the identification can switch on.

An effect is one module (one file) that declares everything about it:

* its physics (the module docstring, :attr:`Effect.physics`);
* its parameters (:class:`~hafo_id.parameters.vocabulary.Parameter`, the one
  vocabulary of the prototype set, the effects and the fits: unit, default, bounds,
  the value ``off`` at which the effect vanishes, and a
  :class:`~hafo_id.parameters.vocabulary.Hint` for the diagnosis: start, log scale,
  fit bounds, multi-starts, a prior from what the lab states) -- the diagnosis's
  candidates (:func:`hafo_id.diagnose.candidates.candidate_parameters`) are built
  from these declarations (a parameter's ``slot``: its slot name in the parameter
  vector, default ``"<effect>.<name>"``);
* how it changes the model, in one of two ways:

  - a **term effect** names a :data:`HOOKS` entry (a place in the circuit where terms
    add, e.g. the piston's force balance) and gives the compiled ``kernel`` of its
    term with the term's analytic derivatives.  It gets a block of slots of its own in
    the flat parameter vector (its parameters in declaration order, then its
    ``constants``, then an "on" slot), allocated from the declaration by
    :mod:`hafo_id.circuit.layout`; the kernel reads its block as ``p[b + k]``.
    Switching it on or changing a value never recompiles;
  - a **re-parameterising effect** (no kernel) sets base slots of the thesis's model
    in ``apply(slots, values)`` (the gas content of eq. 2.22, the drive's current
    limit, the pump's speed loss, the cracking pressure, the moving mass).

With every effect off the model is exactly the thesis's: a term effect's "on" slot
is 0 (its term is skipped) and the base slots hold the thesis's values.

An effect registered from anywhere (a test, a notebook) is part of the compiled model
from the next simulation on: the model is rebuilt for the registry's term effects and
its on-disk cache key covers the source of every registered kernel
(:func:`hafo_id._jit.stable_key`).  :func:`registered` registers one for a ``with``
block; :func:`unregister` removes one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

from hafo_id.parameters.vocabulary import Parameter

#: places in the circuit where term effects add (hook -> the kernel's signature and
#: what it returns); see :mod:`hafo_id.circuit.rhs`.  ``p`` is the parameter vector
#: and ``b`` the index of the effect's first slot; states are gauge pressures [Pa],
#: the retraction stroke ``x`` [m] and the piston velocity ``v`` [m/s].
HOOKS = {
    "piston_force": (
        "kernel(p_R, p_C, x, v, p, b) -> (F, dF/dp_R, dF/dp_C, dF/dx, dF/dv): a force [N] on the piston "
        "in the direction of retraction (positive v), added in eq. (2.9); friction returns minus its "
        "magnitude. The sum over the hook's terms is reported as friction_force_N with the opposite sign."),
    "rod_cap_leak_flow": (
        "kernel(p_R, p_C, x, v, p, b) -> (Q, dQ/dp_R, dQ/dp_C, dQ/dx, dQ/dv): a flow [m3/s] from the rod "
        "to the cap chamber, in parallel with the cross-piston orifice (2.21); part of flow_leak_m3_s."),
    "rod_cap_leak_area": (
        "kernel(A, dA/dp_R, dA/dp_C, p_R, p_C, p, b) -> (A', dA'/dp_R, dA'/dp_C): replaces the "
        "cross-piston orifice area [m2] of (2.21) by A' (apply the chain rule to the incoming "
        "derivatives: terms of this hook are applied one after the other)."),
}


@dataclass(frozen=True)
class Effect:
    """A named model extension (see the module docstring).

    ``hook``/``kernel``: a term effect's place in the circuit (:data:`HOOKS`) and its
    compiled term; ``constants``: further slots of its block (name, value) after the
    parameters; ``on_slot``: the name of its "on" slot (default ``"<name>.on"``).
    ``apply(slots, values)``: writes base slots (re-parameterising effects; a term
    effect may use it for slots of its block derived from several values).
    ``sets``: the slots ``apply`` writes.  ``set_from_runs(runs) -> {parameter: value}``:
    parameters the diagnosis does not fit but sets from the training runs.
    """

    name: str
    summary: str
    physics: str
    parameters: tuple[Parameter, ...]
    apply: Callable[[dict, dict], None] | None = field(default=None, repr=False)
    #: effects that model the same physics and must not be on together
    excludes: tuple[str, ...] = ()
    #: optional ``(values, loads_N) -> sentence``: what the fitted values mean for the
    #: runs (for effects whose value differs from run to run)
    describe_runs: Callable[[dict, list[float]], str] | None = field(default=None, repr=False)
    hook: str | None = None
    kernel: object = field(default=None, repr=False)
    constants: tuple[tuple[str, float], ...] = ()
    on_slot: str | None = None
    set_from_runs: Callable[[list], dict[str, float]] | None = field(default=None, repr=False)
    #: the base slots (or packing inputs) ``apply`` writes (tests/test_effects.py checks it)
    sets: tuple[str, ...] = ()
    #: ``(parameter, base key)``: the effect's parameter takes over the role of a base
    #: parameter while it is on (``apply`` zeroes the base); a fit starts it at the
    #: base's value, so switching the effect on changes nothing at the start
    takes_over: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if (self.hook is None) != (self.kernel is None):
            raise ValueError(f"effect {self.name}: a term effect needs both a hook and a kernel")
        if self.hook is not None and self.hook not in HOOKS:
            raise ValueError(f"effect {self.name}: unknown hook {self.hook!r}; hooks: {sorted(HOOKS)}")
        if self.hook is None and self.apply is None:
            raise ValueError(f"effect {self.name}: neither a term (hook + kernel) nor an apply")
        if self.apply is not None and not self.sets:
            raise ValueError(f"effect {self.name}: an apply must declare the slots it sets (sets=...)")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"effect {self.name}: parameter names repeat: {names}")
        owned = []
        for p in self.parameters:
            if p.value is None:
                raise ValueError(f"effect {self.name}: parameter {p.name} needs a default value")
            if p.effect not in (None, self.name):
                raise ValueError(f"effect {self.name}: parameter {p.name} is declared for effect {p.effect}")
            problem = p.hint_problem()
            if problem is not None:
                raise ValueError(f"effect {self.name}: {problem}")
            owned.append(p if p.effect == self.name else replace(p, effect=self.name))
        # the effect owns its parameters: their keys are ``<effect>.<name>``
        object.__setattr__(self, "parameters", tuple(owned))

    @property
    def is_term(self) -> bool:
        """Whether the effect adds a compiled term at a hook (else it sets base slots)."""
        return self.kernel is not None

    def defaults(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters}

    def resolve(self, values: Mapping[str, float] | None) -> dict[str, float]:
        """Defaults updated with ``values``, checked against the bounds."""
        out = self.defaults()
        by_name = {p.name: p for p in self.parameters}
        for k, v in (values or {}).items():
            if k not in by_name:
                raise KeyError(f"effect {self.name} has no parameter {k!r}; it has {list(by_name)}")
            p = by_name[k]
            if not p.contains(v):
                raise ValueError(
                    f"effect {self.name}: parameter {k} = {v!r} [{p.unit}] outside "
                    f"{p.range_text()} ({p.description})")
            out[k] = float(v)
        return out

    def block(self) -> tuple[tuple[str, float], ...]:
        """A term effect's slots (name, value when off): its parameters (at their
        ``off`` value, else their default), its constants, then its "on" slot (0)."""
        if not self.is_term:
            return ()
        params = tuple((p.slot or p.key, p.value if p.off is None else p.off)
                       for p in self.parameters)
        return (*params, *self.constants, (self.on_slot or f"{self.name}.on", 0.0))

    def switch_on(self, slots: dict, values: Mapping[str, float]) -> None:
        """Write the switched-on effect with ``values`` (resolved) into ``slots``."""
        if self.is_term:
            for p in self.parameters:
                slots[p.slot or p.key] = values[p.name]
            slots[self.on_slot or f"{self.name}.on"] = 1.0
        if self.apply is not None:
            self.apply(slots, dict(values))


EFFECTS: dict[str, Effect] = {}


def register(effect: Effect) -> Effect:
    """Add ``effect`` to the registry (its name must be new).

    The registration order is the order of the term effects' slot blocks and of the
    diagnosis's candidates."""
    if effect.name in EFFECTS:
        raise ValueError(f"effect {effect.name} registered twice")
    EFFECTS[effect.name] = effect
    return effect


def unregister(name: str) -> Effect:
    """Remove the effect ``name`` from the registry (returns it)."""
    try:
        return EFFECTS.pop(name)
    except KeyError:
        raise KeyError(f"unknown effect {name!r}; known: {list_effects()}") from None


@contextmanager
def registered(effect: Effect) -> Iterator[Effect]:
    """``with registered(effect):`` -- the effect is in the registry for the block."""
    register(effect)
    try:
        yield effect
    finally:
        if EFFECTS.get(effect.name) is effect:
            unregister(effect.name)


def term_effects() -> tuple[Effect, ...]:
    """The registered term effects, in registration order (they make the compiled model)."""
    return tuple(e for e in EFFECTS.values() if e.is_term)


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
