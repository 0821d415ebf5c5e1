"""Exact rules for the operand patterns in which a primitive is linear (not nodes: every family
would give the same answer). Each returns a list of (mean, variance) pairs, or None when the
pattern is not linear and the equation is a node."""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

from .._errors import CUSTOM_RULE_HINT, IntegerSmoothingError
from .._registry import register_linear
from .._values import is_random, mean_of


def _neg(x, **params):
    return [(-x.mean, x.var)]


def _add(a, b, **params):
    if is_random(a) and is_random(b):
        return None
    x, c = (a, b) if is_random(a) else (b, a)
    return [(x.mean + c, x.var)]


def _sub(a, b, **params):
    if is_random(a) and is_random(b):
        return None
    if is_random(a):
        return [(a.mean - b, a.var)]
    return [(a - b.mean, b.var)]


def _mul(a, b, **params):
    if is_random(a) and is_random(b):
        return None
    x, c = (a, b) if is_random(a) else (b, a)
    if x.is_bool:
        return None
    return [(x.mean * c, x.var * jnp.square(c))]


def _div(a, b, **params):
    if is_random(b):
        return None
    return [(a.mean / b, a.var / jnp.square(b))]


def _integer_pow(x, *, y, **params):
    if y == 1:
        return [(x.mean, x.var)]
    if y == 0:
        return [(jnp.ones_like(x.mean), jnp.zeros_like(x.var))]
    return None


def _reduce_sum(x, *, axes, **params):
    # Elements are taken as independent: variances add.
    return [(jnp.sum(x.mean, axis=axes), jnp.sum(x.var, axis=axes))]


def _cumsum(x, *, axis, reverse=False, **params):
    def run(v):
        return lax.cumsum(v, axis=axis, reverse=reverse)

    return [(run(x.mean), run(x.var))]


def _convert(x, *, new_dtype, **params):
    if jnp.issubdtype(new_dtype, jnp.floating):
        return [(x.mean.astype(new_dtype), x.var.astype(new_dtype))]
    if x.is_bool:  # bool -> int: still a Bernoulli (a cond index, say)
        return [(x.mean, x.var)]
    if jnp.issubdtype(new_dtype, jnp.complexfloating):
        raise IntegerSmoothingError(
            f"a smoothed value is converted to {jnp.dtype(new_dtype).name}: smoothing propagates "
            "real (mean, variance) statistics, and complex values have none. Work on real and "
            "imaginary parts, or give the computation a rule with `@smoothjax.custom_smooth`."
        )
    raise IntegerSmoothingError(
        f"a smoothed value is converted to {jnp.dtype(new_dtype).name}. {CUSTOM_RULE_HINT}"
    )


def _not(x, **params):
    if not x.is_bool:
        raise IntegerSmoothingError(f"bitwise `not` on a smoothed integer. {CUSTOM_RULE_HINT}")
    return [(1.0 - x.mean, x.var)]


def _dot_general(a, b, *, dimension_numbers, precision=None, preferred_element_type=None, **params):
    if is_random(a) and is_random(b):
        return None

    def dot(x, y):
        return lax.dot_general(
            x, y, dimension_numbers, precision=precision,
            preferred_element_type=preferred_element_type,
        )

    if is_random(a):
        return [(dot(a.mean, b), dot(a.var, jnp.square(b)))]
    return [(dot(a, b.mean), dot(jnp.square(a), b.var))]


def _select_n(pred, *cases, **params):
    if is_random(pred):
        return None
    fdt = next(jnp.result_type(c.mean) for c in cases if is_random(c))
    means = [jnp.asarray(mean_of(c)).astype(fdt) for c in cases]
    variances = [c.var if is_random(c) else jnp.zeros(jnp.shape(c), fdt) for c in cases]
    return [(lax.select_n(pred, *means), lax.select_n(pred, *variances))]


def _copy(x, **params):
    return [(x.mean, x.var)]


for _name, _rule in {
    "neg": _neg,
    "add": _add,
    "add_any": _add,
    "sub": _sub,
    "mul": _mul,
    "div": _div,
    "integer_pow": _integer_pow,
    "reduce_sum": _reduce_sum,
    "cumsum": _cumsum,
    "convert_element_type": _convert,
    "not": _not,
    "dot_general": _dot_general,
    "select_n": _select_n,
    "copy": _copy,
    "copy_p": _copy,
    "optimization_barrier": None,
}.items():
    if _rule is not None:
        register_linear(_name, _rule)
