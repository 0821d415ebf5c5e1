"""The `dorn` family: Dorn et al. 2015 as the paper improves it (D3). The mean of a non-linear
primitive is its Gaussian closed form fed with the input variances (x**2 gives mu**2 + sigma**2);
the four arithmetic operations take the op of the means; sigma follows `dorn_sigma`."""

from __future__ import annotations

import jax.numpy as jnp

from .._registry import register_generic_family
from ._dorn_sigma import ARITHMETIC, dorn_sigma, plain_on_means


def dorn_rule(node, *invals, **params):
    if node.name in ARITHMETIC:
        means = plain_on_means(node, invals)
    else:
        means = [out.mean for out in node.entry.families["gaussian"](node, *invals, **params)]
    var = jnp.square(dorn_sigma(node.name, invals))
    return [node.output(m, var, k) for k, m in enumerate(means)]


register_generic_family(
    "dorn", dorn_rule, lambda entry, invals: entry.elementwise and "gaussian" in entry.families
)
