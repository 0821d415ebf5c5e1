"""The `none` family: the plain primitive on the input means, with the variance passed on the
Dorn way (the original's section 7.1), so that later nodes can still smooth."""

from __future__ import annotations

import jax.numpy as jnp

from .._registry import register_generic_family
from ._dorn_sigma import dorn_sigma, plain_on_means


def none_rule(node, *invals, **params):
    means = plain_on_means(node, invals)
    var = jnp.square(dorn_sigma(node.name, invals))
    return [node.output(m, var, k) for k, m in enumerate(means)]


register_generic_family("none", none_rule, lambda entry, invals: entry.elementwise)
