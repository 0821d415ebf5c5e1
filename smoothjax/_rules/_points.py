"""Evaluating a primitive at many points of its inputs' distributions (Monte Carlo samples,
Gauss-Hermite nodes), safely for primitives with a restricted domain.

A point drawn from a fitted Gaussian can fall outside the domain of sqrt, log, a fractional power
or a division that the true input never leaves. There, the primitive is evaluated at the input's
mean instead (with the gradient stopped), so values and gradients stay finite, and the point is
reported invalid: quadrature leaves such nodes out of its weighted average. Samples that come
from a Monte Carlo group (values of the actual program) need no such guard."""

from __future__ import annotations

from typing import Any, Sequence

import jax
import jax.numpy as jnp

from .._interpreter import slot_map
from .._values import is_random

_DOMAIN_LIMITED = {"sqrt", "rsqrt", "log", "log1p", "log2", "pow", "div", "acos", "asin", "atanh"}


def domain_limited(node) -> bool:
    if node.name == "integer_pow":
        return node.params.get("y", 1) < 0
    return node.name in _DOMAIN_LIMITED and node.entry.elementwise


def _guarded(node, invals, args, valid_shape_fn):
    probe = node.bind(*[jax.lax.stop_gradient(a) for a in args])
    valid = jnp.all(jnp.stack([jnp.isfinite(o) for o in probe]), axis=0)
    safe = []
    for v, a in zip(invals, args):
        if is_random(v):
            fallback = jax.lax.stop_gradient(jnp.broadcast_to(v.mean, jnp.shape(a)).astype(a.dtype))
            safe.append(jnp.where(valid_shape_fn(valid, a), a, fallback))
        else:
            safe.append(a)
    return node.bind(*safe), valid


def _reduce_to(valid, a):
    """A scalar operand of an elementwise op is valid where all its outputs are."""
    if valid.shape == jnp.shape(a):
        return valid
    lead = jnp.ndim(a)
    axes = tuple(range(lead, valid.ndim)) if lead else tuple(range(valid.ndim))
    return jnp.all(valid, axis=axes) if axes else valid


def evaluate_samples(node, invals: Sequence[Any], points: Sequence[Any], guard: Any = True,
                     count: Any = None):
    """The primitive on Monte Carlo samples (a leading sample axis on the random inputs).
    `guard`: whether any input holds fresh draws from a fitted Gaussian (a Python bool).
    `count`: evaluate only the first `count` slots (a traced integer: a dynamic node's count),
    zeros in the rest."""
    axes = [0 if is_random(v) else None for v in invals]
    args = [p if is_random(v) else v for v, p in zip(invals, points)]
    if guard and domain_limited(node):
        def one(*xs):
            outs, _ = _guarded(node, invals, xs, _reduce_to)
            return outs
    else:
        def one(*xs):
            return node.bind(*xs)
    if count is None:
        return jax.vmap(one, in_axes=axes)(*args)
    slots = next(p.shape[0] for v, p in zip(invals, points) if is_random(v))
    like = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in node.avals]
    return slot_map(lambda k: one(*[a[k] if axis == 0 else a for a, axis in zip(args, axes)]),
                    count, slots, like)


def evaluate_points(node, invals: Sequence[Any], points: Sequence[Any]) -> tuple[list, Any]:
    """Evaluate the node's primitive at `points` (one array per random input, with a leading
    points axis; exact inputs are passed as they are), vectorised over the points (quadrature:
    its 9 to 49 points unrolled would multiply the compiled program's size). Returns (outputs,
    valid) with `valid` the mask of points inside the domain (None when the primitive has no
    restricted domain)."""
    axes = [0 if is_random(v) else None for v in invals]
    args = [p if is_random(v) else v for v, p in zip(invals, points)]

    def run(arguments):
        return jax.vmap(lambda *xs: node.bind(*xs), in_axes=axes)(*arguments)

    if not (domain_limited(node) and node.entry.elementwise):
        return run(args), None
    probe = run([jax.lax.stop_gradient(a) for a in args])
    valid = jnp.all(jnp.stack([jnp.isfinite(o) for o in probe]), axis=0)
    safe = []
    for v, a in zip(invals, args):
        if is_random(v):
            fallback = jax.lax.stop_gradient(jnp.broadcast_to(v.mean, a.shape[1:]).astype(a.dtype))
            # A scalar operand of an elementwise op is valid where all its outputs are.
            mask = valid if valid.shape == a.shape else jnp.all(
                valid.reshape(valid.shape[:1] + (-1,)), axis=1
            ).reshape(a.shape[:1] + (1,) * (a.ndim - 1))
            safe.append(jnp.where(mask, a, fallback))
        else:
            safe.append(a)
    return run(safe), valid
