"""Dorn et al. 2015's propagation of standard deviations, as the paper improves it (D3); used by
the `dorn` and `none` families.

+ and - add sigmas; * and / by an exact value are exact (not nodes); * of two random values
multiplies sigmas, / divides them (sigma_a where sigma_b is 0); every other primitive takes the mean
of its non-zero input sigmas, and one input passes its sigma through."""

from __future__ import annotations

from typing import Any, Sequence

import jax.numpy as jnp

from .._math import safe_div
from .._values import is_random, mean_of
from . import _closed_forms as cf

ARITHMETIC = ("add", "add_any", "sub", "mul", "div")


def dorn_sigma(name: str, invals: Sequence[Any]) -> Any:
    sigmas = [v.std if is_random(v) else None for v in invals]
    if name in ("add", "add_any", "sub"):
        return sum(s for s in sigmas if s is not None)
    if name == "mul":
        return sigmas[0] * sigmas[1]
    if name == "div":
        sa, sb = sigmas
        if sa is None:
            return jnp.zeros_like(sb)
        return jnp.where(sb > 0, safe_div(sa, sb), sa)
    present = [s for s in sigmas if s is not None]
    if len(present) == 1:
        return present[0]
    stacked = jnp.stack(jnp.broadcast_arrays(*present))
    nonzero = stacked > 0
    count = jnp.sum(nonzero, axis=0)
    return safe_div(jnp.sum(jnp.where(nonzero, stacked, 0.0), axis=0), count)


def plain_on_means(node, invals: Sequence[Any]) -> list[Any]:
    """The primitive applied to the means (the `none` family's mean). Selection by a random
    predicate is the lerp of the branch means (the original's arithmetic select); logic on
    Bernoullis uses the probabilities."""
    if node.name == "select_n" and is_random(invals[0]):
        pred, *cases = invals
        fdt = node.float_dtype
        m0, m1 = (jnp.asarray(mean_of(c)).astype(fdt) for c in cases)
        return [m0 + pred.mean * (m1 - m0)]
    args = []
    for v in invals:
        if is_random(v) and v.is_bool:
            args.append((v.mean >= 0.5).astype(v.dtype))
        else:
            args.append(mean_of(v))
    outs = node.bind(*args)
    return [o.astype(node.float_dtype) if o.dtype == jnp.bool_ else o for o in outs]


__all__ = ["ARITHMETIC", "dorn_sigma", "plain_on_means", "cf"]
