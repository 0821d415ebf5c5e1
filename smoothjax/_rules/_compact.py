"""Registration of the compact-kernel families (`box`, `tent`): the closed forms of
`_kernel_forms`, and the distance-to-singularity truncation for the singular functions."""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp

from .._registry import register_family
from .._values import is_random, mean_of, var_of
from . import _kernel_forms as kf
from .gaussian import covariance, guarded, quotient


def register_compact(kernel: str) -> None:
    closed = {
        "sin": kf.box_sin if kernel == "box" else kf.tent_sin,
        "cos": kf.box_cos if kernel == "box" else kf.tent_cos,
        "exp": kf.box_exp if kernel == "box" else kf.tent_exp,
        "sinh": kf.box_sinh if kernel == "box" else kf.tent_sinh,
        "cosh": kf.box_cosh if kernel == "box" else kf.tent_cosh,
        "abs": kf.box_abs if kernel == "box" else kf.tent_abs,
        "sign": lambda mu, v: kf.sign(mu, v, kernel),
    }
    if kernel == "box":
        closed.update({"tanh": kf.box_tanh, "logistic": kf.box_logistic, "erf": kf.box_erf})
    fract = kf.fract_box if kernel == "box" else kf.fract_tent
    truncate = kf.truncated_box if kernel == "box" else kf.truncated_tent

    def unary(name: str, moments: Callable) -> None:
        @register_family(name, kernel, elementwise=True)
        def rule(node, x, **params):
            return [node.output(*guarded(moments, x, plain=lambda y: node.bind(y)[0]))]

    for name, moments in closed.items():
        unary(name, moments)
    unary("exp2", lambda mu, v: closed["exp"](mu * 0.6931471805599453, v * 0.4804530139182014))
    unary("expm1", kf.box_expm1 if kernel == "box" else kf.tent_expm1)
    unary("floor", lambda mu, v: kf.floor_from_fract(mu, v, fract, kernel))
    unary("ceil", lambda mu, v: _negate(kf.floor_from_fract(-mu, v, fract, kernel)))
    unary("round", lambda mu, v: kf.floor_from_fract(mu + 0.5, v, fract, kernel))

    def singular(name: str, distance: Callable) -> None:
        @register_family(name, kernel, elementwise=True)
        def rule(node, x, **params):
            f = lambda y: node.bind(y)[0]  # noqa: E731
            return [node.output(*truncate(f, x.mean, x.var, distance(x.mean)))]

    singular("log", kf.distance_positive)
    singular("log2", kf.distance_positive)
    singular("log1p", lambda mu: kf.distance_positive(mu + 1.0))
    singular("sqrt", kf.distance_positive)
    singular("rsqrt", kf.distance_positive)
    singular("cbrt", kf.distance_zero)
    singular("tan", kf.distance_tan_pole)

    power = kf.box_power if kernel == "box" else kf.tent_power

    def power_moments(x, exponent):
        p = _concrete(exponent)
        if p is not None and float(p).is_integer() and p >= 2:
            n = int(p)
            return guarded(power, x, n, plain=lambda y: y**n)
        if p == -1:
            return kf.truncated_reciprocal(x.mean, x.var, kernel)
        if p is not None and float(p).is_integer() and p < 0:
            n = int(p)
            return truncate(lambda y: y**n, x.mean, x.var, kf.distance_zero(x.mean))
        f = lambda y: jnp.power(y, exponent)  # noqa: E731
        return truncate(f, x.mean, x.var, kf.distance_positive(x.mean))

    @register_family("integer_pow", kernel, elementwise=True)
    def _integer_pow(node, x, *, y, **params):
        return [node.output(*power_moments(x, y))]

    @register_family("pow", kernel, elementwise=True)
    def _pow(node, x, y, **params):
        if is_random(y):
            return node.entry.families["gaussian"](node, x, y, **params)
        return [node.output(*power_moments(x, y))]

    @register_family("div", kernel, elementwise=True)
    def _div(node, a, b, **params):
        return quotient(node, a, b, kernel)

    @register_family("square", kernel, elementwise=True)
    def _square(node, x, **params):
        return [node.output(*guarded(power, x, 2, plain=jnp.square))]

    @register_family("jit:remainder", kernel, elementwise=True)
    def _remainder(node, x, c, **params):
        def moments(mu, v, c):
            m, var = fract(mu / c, v / jnp.square(c))
            return c * m, jnp.square(c) * var

        return [node.output(*guarded(moments, x, c, plain=lambda y: node.bind(y, c)[0]))]

    @register_family("sub", kernel, elementwise=True)
    def _sub(node, a, b, **params):
        if b.cache.get("floor_of") is a:  # x - floor(x) = fract(x)
            return [node.output(*guarded(fract, a, plain=lambda y: y - jnp.floor(y)))]
        return node.entry.families["gaussian"](node, a, b, **params)

    def difference(node, a, b):
        """mu and variance of a - b, with the node's correlation."""
        cov = covariance(node, a, b) if is_random(a) and is_random(b) else 0.0
        return mean_of(a) - mean_of(b), var_of(a) + var_of(b) - 2.0 * cov

    def comparison(name: str, strict: bool, flip: bool) -> None:
        @register_family(name, kernel, elementwise=True, boolean=True)
        def rule(node, a, b, **params):
            if flip:
                a, b = b, a
            diff, var = difference(node, a, b)
            positive = var > 0
            p, _ = kf.step(diff, jnp.where(positive, var, 1.0), kernel)
            hard = ((diff > 0) if strict else (diff >= 0)).astype(p.dtype)
            p = jnp.where(positive, p, hard)
            return [node.output(p, p * (1.0 - p))]

    comparison("gt", True, False)
    comparison("ge", False, False)
    comparison("lt", True, True)
    comparison("le", False, True)

    def max_moments(node, a, b):
        """max(c, X) = c + relu(X - c) exactly for an exact c. For two random operands,
        max(A, B) = B + relu(A - B) with Cov(B, relu(D)) taken as Cov(B, D) P(D > 0) (exact for
        Gaussians by Stein's lemma, an approximation under a compact kernel)."""
        if not is_random(b):
            a, b = b, a
        if not is_random(a):
            positive = b.var > 0
            vs = jnp.where(positive, b.var, 1.0)
            r_mean, r_var = kf.relu(b.mean - a, vs, kernel)
            mean = jnp.where(positive, a + r_mean, jnp.maximum(a, b.mean))
            return mean, jnp.where(positive, r_var, 0.0)
        diff, var = difference(node, a, b)
        positive = var > 0
        vs = jnp.where(positive, var, 1.0)
        r_mean, r_var = kf.relu(diff, vs, kernel)
        p, _ = kf.step(diff, vs, kernel)
        cov_bd = covariance(node, a, b) - b.var
        mean = jnp.where(positive, b.mean + r_mean, jnp.maximum(a.mean, b.mean))
        total = b.var + r_var + 2.0 * cov_bd * p
        return mean, jnp.where(positive, total, jnp.where(diff > 0, a.var, b.var))

    @register_family("max", kernel, elementwise=True)
    def _max(node, a, b, **params):
        return [node.output(*max_moments(node, a, b))]

    @register_family("min", kernel, elementwise=True)
    def _min(node, a, b, **params):
        from .gaussian import _negate as negate

        mean, var = max_moments(node, negate(a), negate(b))
        return [node.output(-mean, var)]

    @register_family("clamp", kernel, elementwise=True)
    def _clamp(node, lo, x, hi, **params):
        if is_random(lo) or is_random(hi):
            return node.entry.families["gaussian"](node, lo, x, hi, **params)
        moments = lambda mu, v, lo, hi: kf.clip(mu, v, lo, hi, kernel)  # noqa: E731
        plain = lambda y: jnp.clip(y, lo, hi)  # noqa: E731
        return [node.output(*guarded(moments, x, lo, hi, plain=plain))]


def _negate(moments):
    mean, var = moments
    return -mean, var


def _concrete(value):
    from .gaussian import _concrete_scalar

    return _concrete_scalar(value)
