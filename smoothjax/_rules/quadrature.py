"""The `quadrature` family: Gauss-Hermite quadrature with k in {3, 5, 7} nodes per random input
(a tensor product for two inputs, correlated through the node's correlation mode). It is the
deterministic cousin of the unscented transform: exact for polynomials of degree 2k - 1, and free
of Monte Carlo noise."""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from .._math import hermite_nodes, safe_sqrt
from .._interpreter import masked_moments, per_slot
from .._registry import register_generic_family
from .._values import is_random
from ._points import evaluate_points


def _moments(node, invals, k):
    z, w = hermite_nodes(k)
    real = [i for i, v in enumerate(invals) if is_random(v)]
    fdt = node.float_dtype
    if len(real) == 1:
        points = [z[:, None]]
        weights = w
    else:
        zi, zj = np.meshgrid(z, z, indexing="ij")
        points = [zi.reshape(-1, 1), zj.reshape(-1, 1)]
        weights = np.outer(w, w).reshape(-1)
    weights = jnp.asarray(weights, fdt)
    args = [None] * len(invals)
    first = invals[real[0]]
    z1 = jnp.asarray(points[0][:, 0], fdt)
    m1, s1 = first.mean, first.std
    args[real[0]] = per_slot(lambda zk: _node_point(m1, s1, zk), z1)
    if len(real) == 2:
        second = invals[real[1]]
        rho = jnp.asarray(node.rho(first, second), fdt)
        z2 = jnp.asarray(points[1][:, 0], fdt)
        m2, s2, c = second.mean, second.std, safe_sqrt(1.0 - rho**2)
        args[real[1]] = per_slot(lambda ak, bk: _node_point(m2, s2, ak * rho + bk * c), z1, z2)
    outs, valid = evaluate_points(node, invals, args)
    values = outs[0].astype(fdt)
    wr = jnp.broadcast_to(weights.reshape((-1,) + (1,) * (values.ndim - 1)), values.shape)
    # Nodes outside the primitive's domain (sqrt of a negative node) are left out.
    keep = jnp.isfinite(values) if valid is None else valid & jnp.isfinite(values)
    # Deviations from the central node (z = 0): the extreme nodes' values can be further apart
    # than the dtype's range (a product at 1e30 * 1.7e8 in float32) where each is representable.
    center = values.shape[0] // 2
    mean, var = masked_moments(values, keep, wr, shift_index=center)
    return _with_overflow(mean, var, values, wr, valid, [invals[i].var for i in real])


def _with_overflow(mean, var, values, weights, valid, input_vars):
    """Overflow is not a point outside the domain: where a node's value overflows (x**25 at a
    node past 34 in float32) or an input's variance did (its outer nodes are at +-inf), `keep`
    leaves those nodes out, but the sum they belong to overflows. The variance is then inf, and
    the mean +-inf with the sign of the overflowing nodes' signed weights, unless they cancel
    (symmetric nodes at +-inf), where the other nodes' mean stands."""
    over = jnp.isinf(values) if valid is None else valid & jnp.isinf(values)
    signed = jnp.sum(jnp.where(over, weights * jnp.sign(values), 0.0), axis=0)
    # Symmetric nodes' weights agree to rounding only.
    one_sided = jnp.abs(signed) > 1e-3 * jnp.sum(jnp.where(over, weights, 0.0), axis=0)
    overflowed = functools.reduce(
        jnp.logical_or, [jnp.isinf(v) for v in input_vars] + [jnp.any(over, axis=0)])
    inf = jnp.asarray(jnp.inf, mean.dtype)
    return jnp.where(one_sided, jnp.sign(signed) * inf, mean), jnp.where(overflowed, inf, var)


def _node_point(mean, std, offset):
    """mean + std * offset, exactly the mean at a zero offset (the central node) even where the
    std has overflowed to inf (inf * 0 would make it NaN)."""
    return mean + jnp.where(offset == 0, 0.0, std * offset).astype(mean.dtype)


def quadrature_rule(node, *invals, **params):
    return [node.output(*_moments(node, invals, node.quadrature_order))]


def _applies(entry, invals):
    randoms = [v for v in invals if is_random(v)]
    return entry.elementwise and 1 <= len(randoms) <= 2 and not any(v.is_bool for v in randoms)


register_generic_family("quadrature", quadrature_rule, _applies)
