"""The `mc` family: Monte Carlo with n in {2, 4, 8, 16, 32} samples (paper section 4.5, D6).

The primitive is evaluated, unsmoothed, on n samples of its inputs. An input produced by a Monte
Carlo node with the same n contributes its own samples (connected Monte Carlo nodes form one group
and share samples); any other random input is sampled afresh from its (mean, variance), with a key
folded from the user's key and the input's id, so results are reproducible and all the consumers of
a value see the same draws. If every node is Monte Carlo with n samples the program is MSAA with n
samples. The mean's standard error is about sqrt(variance / n) (paper eq. 4.12).

A sample outside the domain of sqrt, log, a fractional power or a division (a fitted Gaussian has
tails the true input may not) is evaluated at the input's mean instead (`_points`)."""

from __future__ import annotations

import jax.numpy as jnp

from .._registry import register_generic_family
from .._values import is_random
from ._points import evaluate_samples


def mc_rule(node, *invals, **params):
    drawn = [node.samples_of(v) if is_random(v) else (None, False) for v in invals]
    points = [d[0] for d in drawn]
    fresh = any(d[1] is not False for d in drawn)
    _log_correlation(node, invals, points)
    outs = evaluate_samples(node, invals, points, guard=fresh, count=node.loop_count)
    results = []
    for k, samples in enumerate(outs):
        mean, var = node.sample_reduce(samples)
        results.append(node.output(mean, var, k, samples=samples, mc_n=node.n))
    return results


def _log_correlation(node, invals, points) -> None:
    """For `smoothjax.calibrate`: pooled within-point covariance and variances of the two random
    operands of a binary node (D4), accumulated on the interpreter."""
    log = getattr(node.interp, "correlations", None)
    pairs = [p for v, p in zip(invals, points) if is_random(v) and not v.is_bool]
    if log is None or len(pairs) != 2:
        return
    a, b = (p.astype(jnp.float32) for p in pairs)
    da, db = a - jnp.mean(a, axis=0), b - jnp.mean(b, axis=0)
    stats = jnp.stack([jnp.sum(da * db), jnp.sum(da * da), jnp.sum(db * db)])
    log[node.path] = log.get(node.path, 0.0) + stats


register_generic_family("mc", mc_rule, lambda entry, invals: True)
