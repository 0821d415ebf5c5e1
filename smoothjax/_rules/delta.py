"""The `delta` family: first-order linearisation. The mean is the primitive at the input means;
the variance is sum_i (df/dx_i)^2 v_i + 2 (df/da)(df/db) cov(a, b), with the partial derivatives
from `jax.jvp` and the covariance from the affine correlation (the operands' gradients with
respect to the smoothed inputs), so chains of delta nodes propagate the exact Jacobian. Exact for
affine parts of a program (camera geometry, D1); blind to the kinks and jumps of non-smooth
primitives (their derivative is 0 or undefined there)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._registry import register_generic_family
from .._values import is_random
from ._dorn_sigma import plain_on_means


def delta_rule(node, *invals, **params):
    means = plain_on_means(node, invals)
    real = [i for i, v in enumerate(invals) if is_random(v) and not v.is_bool]
    if node.entry.boolean or not real or not jnp.issubdtype(node.avals[0].dtype, jnp.inexact):
        return [node.output(m, jnp.zeros_like(m), k) for k, m in enumerate(means)]
    args = [v.mean if is_random(v) and not v.is_bool else v for v in invals]
    args = [(v.mean >= 0.5).astype(v.dtype) if is_random(v) and v.is_bool else a
            for v, a in zip(invals, args)]

    def partial(i):
        def f(x):
            local = list(args)
            local[i] = x
            return node.bind(*local)[0]

        return jax.jvp(f, (args[i],), (jnp.ones_like(args[i]),))[1]

    grads = {i: partial(i) for i in real}
    # (f' sigma)^2, not f'^2 v, and 0 where sigma is 0: a steep point (f' = 1e30, or an infinite
    # f' = -1e60 for 1/x at 1e-30 in float32) of an exact input gives 0, not inf * 0.
    spreads = {i: jnp.where(invals[i].var > 0, grads[i] * invals[i].std, 0.0) for i in real}
    var = sum(jnp.square(spreads[i]) for i in real)
    if len(real) == 2:
        a, b = (invals[i] for i in real)
        # Linearisation's own correlation: the affine one (gradients of the unsmoothed operands),
        # whatever the gene says, so that affine sub-programs come out exactly.
        rho = 1.0 if a is b else node.affine_rho(a, b)
        var = var + 2.0 * rho * spreads[real[0]] * spreads[real[1]]
    return [node.output(means[0], var)]


register_generic_family(
    "delta",
    delta_rule,
    lambda entry, invals: entry.elementwise and entry.name != "select_n",
)
