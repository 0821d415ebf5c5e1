"""The rule registry: one entry per primitive, keyed by the primitive's canonical name.

A primitive is one of
- *structural* (reshape, slice, broadcast, ...): the op is applied to the mean and the variance
  (and the samples) alike; it is never a node;
- *linear* in some operand pattern (negation, adding an exact value, scaling by an exact value,
  sums): an exact rule, no choice to make, so not a node; a linear rule returns `None` when the
  operand pattern is not linear (two random factors of a product) and the primitive is then a node;
- a *node*: it has one rule per approximation family (`register_family`), and a policy picks one.

Some families (Monte Carlo, linearisation, quadrature, "none", Dorn) are *generic*: they work for
any node primitive from its plain definition, and register a predicate saying where they apply.
Control-flow and call primitives have handlers of their own (`register_control`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

from ._policy import FAMILIES

# A family rule: rule(node, *invals, **params) -> list of output values.
FamilyRule = Callable[..., list]


@dataclasses.dataclass
class PrimitiveRule:
    name: str
    structural: bool = False
    # For structural primitives: which operand positions are data (get a variance); None = all.
    data_operands: Callable[[int], Sequence[int]] | None = None
    linear: Callable[..., Any] | None = None
    families: dict[str, FamilyRule] = dataclasses.field(default_factory=dict)
    # Elementwise primitives admit the generic pointwise families (delta, quadrature).
    elementwise: bool = False
    # True for primitives whose outputs are booleans (comparisons, logical ops).
    boolean: bool = False

    @property
    def is_node(self) -> bool:
        return bool(self.families)


@dataclasses.dataclass(frozen=True)
class GenericFamily:
    name: str
    rule: FamilyRule
    applies: Callable[[PrimitiveRule, Sequence[Any]], bool]


_RULES: dict[str, PrimitiveRule] = {}
_GENERIC: dict[str, GenericFamily] = {}
_CONTROL: dict[str, Callable[..., list]] = {}


def _entry(name: str) -> PrimitiveRule:
    if name not in _RULES:
        _RULES[name] = PrimitiveRule(name)
    return _RULES[name]


def register_structural(
    name: str, data_operands: Callable[[int], Sequence[int]] | None = None
) -> None:
    """Declare `name` structural: applied alike to means, variances and samples."""
    entry = _entry(name)
    entry.structural = True
    entry.data_operands = data_operands


def register_linear(name: str, rule: Callable[..., Any]) -> None:
    """Give `name` an exact rule for the operand patterns in which it is linear.

    `rule(*invals, **params)` returns the outputs, or `None` where the pattern is not linear.
    """
    _entry(name).linear = rule


def register_family(
    name: str, family: str, *, elementwise: bool | None = None, boolean: bool | None = None
) -> Callable[[FamilyRule], FamilyRule]:
    """Decorator: register `rule(node, *invals, **params)` as `family`'s rule for `name`."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}")

    def decorate(rule: FamilyRule) -> FamilyRule:
        entry = _entry(name)
        entry.families[family] = rule
        if elementwise is not None:
            entry.elementwise = elementwise
        if boolean is not None:
            entry.boolean = boolean
        return rule

    return decorate


def register_generic_family(
    family: str, rule: FamilyRule, applies: Callable[[PrimitiveRule, Sequence[Any]], bool]
) -> None:
    """Register a family that works for any node primitive where `applies(entry, invals)`."""
    _GENERIC[family] = GenericFamily(family, rule, applies)


def register_control(name: str) -> Callable:
    """Decorator: `handler(interpreter, eqn, invals, path) -> outvals` for a control primitive."""

    def decorate(handler):
        _CONTROL[name] = handler
        return handler

    return decorate


def lookup(name: str) -> PrimitiveRule | None:
    return _RULES.get(name)


def control_handler(name: str) -> Callable[..., list] | None:
    return _CONTROL.get(name)


def families_for(entry: PrimitiveRule, invals: Sequence[Any]) -> dict[str, FamilyRule]:
    """The rules of every family that applies to this node, in the canonical family order."""
    available = dict(entry.families)
    for generic in _GENERIC.values():
        if generic.name not in available and generic.applies(entry, invals):
            available[generic.name] = generic.rule
    return {name: available[name] for name in FAMILIES if name in available}


def supported_primitives() -> list[str]:
    """Every primitive name with a smoothing rule or handler (named rules of jax.numpy
    functions traced as `jit` calls, such as `jit:remainder`, are internal and not listed).

    !!! Example
        ```python
        "sin" in smoothjax.supported_primitives()  # True
        ```
    """
    names = {n for n, e in _RULES.items()
             if (e.structural or e.linear or e.families) and not n.startswith("jit:")}
    return sorted(names | set(_CONTROL))
