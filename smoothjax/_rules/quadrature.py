"""The `quadrature` family: Gauss-Hermite quadrature with k in {3, 5, 7} nodes per random input
(a tensor product for two inputs, correlated through the node's correlation mode). It is the
deterministic cousin of the unscented transform: exact for polynomials of degree 2k - 1, and free
of Monte Carlo noise."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .._math import hermite_nodes, safe_sqrt
from .._policy import QUADRATURE_ORDERS
from .._registry import register_generic_family
from .._values import is_random
from ._points import evaluate_point_list


def _moments(node, invals, k):
    """Gauss-Hermite with k nodes per random input (a tensor product for two, correlated through
    the node's correlation mode), unrolled over the nodes."""
    z, w = hermite_nodes(k)
    real = [i for i, v in enumerate(invals) if is_random(v)]
    fdt = node.float_dtype
    first = invals[real[0]]
    points, weights = [], []
    if len(real) == 1:
        for zi, wi in zip(z.tolist(), w.tolist()):
            args = list(invals)
            args[real[0]] = first.mean + first.std * zi
            points.append(args)
            weights.append(wi)
    else:
        second = invals[real[1]]
        rho = jnp.asarray(node.rho(first, second), fdt)
        ortho = safe_sqrt(1.0 - rho**2)
        for zi, wi in zip(z.tolist(), w.tolist()):
            for zj, wj in zip(z.tolist(), w.tolist()):
                args = list(invals)
                args[real[0]] = first.mean + first.std * zi
                args[real[1]] = second.mean + second.std * (rho * zi + ortho * zj)
                points.append(args)
                weights.append(wi * wj)
    outs, valid = evaluate_point_list(node, invals, points)
    values = [o[0].astype(fdt) for o in outs]
    # Nodes outside the primitive's domain (sqrt of a negative node) are left out.
    keep = [jnp.isfinite(val) if valid is None else valid[i] & jnp.isfinite(val) for i, val in enumerate(values)]
    return _weighted_moments(values, keep, weights)


def _weighted_moments(values, keep, weights):
    total = sum(jnp.where(kp, wt, 0.0) for kp, wt in zip(keep, weights))
    safe_total = jnp.where(total > 0, total, 1.0)
    clean = [jnp.where(kp, val, 0.0) for kp, val in zip(keep, values)]
    mean = sum(jnp.where(kp, wt, 0.0) * c for kp, wt, c in zip(keep, weights, clean)) / safe_total
    var = sum(jnp.where(kp, wt * jnp.square(c - mean), 0.0) for kp, wt, c in zip(keep, weights, clean))
    var = var / safe_total
    nan = jnp.asarray(jnp.nan, mean.dtype)
    return jnp.where(total > 0, mean, nan), jnp.where(total > 0, var, nan)


def quadrature_rule(node, *invals, **params):
    k = node.quadrature_order
    if k is not None:
        return [node.output(*_moments(node, invals, k))]
    by_order = {order: _moments(node, invals, order) for order in QUADRATURE_ORDERS}
    mean = node.select_by_count({o: m for o, (m, _) in by_order.items()})
    var = node.select_by_count({o: v for o, (_, v) in by_order.items()})
    return [node.output(mean, var)]


def _applies(entry, invals):
    randoms = [v for v in invals if is_random(v)]
    return entry.elementwise and 1 <= len(randoms) <= 2 and not any(v.is_bool for v in randoms)


register_generic_family("quadrature", quadrature_rule, _applies)
