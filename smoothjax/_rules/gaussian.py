"""The adaptive Gaussian family (the paper's section 4.4): each node fits a Gaussian to its inputs
and integrates its primitive exactly against it (closed forms in `_closed_forms`).

Where the Gaussian integral does not exist (1/x, log, sqrt and fractional powers, tan) the box
kernel with the distance-to-singularity truncation is used. tanh and the logistic, whose Gaussian
integrals have no closed form, use Gauss-Hermite quadrature for moderate sigma and an asymptotic
expansion for wide kernels (see `_closed_forms.tanh`).
"""

from __future__ import annotations

from typing import Any, Callable

import jax.numpy as jnp
import numpy as np

from .._errors import UnsupportedPrimitiveError
from .._registry import register_family
from .._math import normal_cdf, normal_sf, safe_div, safe_sqrt
from .._values import is_random, mean_of, var_of
from . import _closed_forms as cf
from . import _kernel_forms as kf

FAMILY = "gaussian"


def guarded(moments: Callable, x, *extra, plain: Callable | None = None) -> tuple[Any, Any]:
    """Apply `moments(mu, v, *extra)` where v > 0 and `plain(mu)` (variance 0) where v == 0, with
    a harmless v in the unused branch so that values and gradients stay finite. Without `plain`,
    the v -> 0 limit of `moments` itself is used."""
    positive = x.var > 0
    v = jnp.where(positive, x.var, 1.0)
    mean, var = moments(x.mean, v, *extra)
    exact = (plain(x.mean) if plain is not None
             else moments(x.mean, jnp.full_like(v, _TINY), *extra)[0])
    return jnp.where(positive, mean, exact), jnp.where(positive, var, 0.0)


_TINY = 1e-30



def unary(name: str, moments: Callable) -> None:
    """Register `moments(mu, v)` as the Gaussian rule of a unary elementwise primitive."""

    @register_family(name, FAMILY, elementwise=True)
    def rule(node, x, **params):
        return [node.output(*guarded(moments, x, plain=lambda y: node.bind(y)[0]))]


unary("sin", cf.sin)
unary("cos", cf.cos)
unary("exp", cf.exp)
unary("exp2", cf.exp2)
unary("expm1", cf.expm1)
unary("sinh", cf.sinh)
unary("cosh", cf.cosh)
unary("abs", cf.abs_)
unary("sign", cf.sign)
unary("floor", cf.floor)
unary("ceil", cf.ceil)
unary("erf", cf.erf_)
unary("square", cf.square)
unary("one_minus_square", cf.one_minus_square)
unary("tanh", cf.tanh)
unary("logistic", cf.logistic)


@register_family("round", FAMILY, elementwise=True)
def _round(node, x, **params):
    return [node.output(*guarded(cf.round_, x, plain=lambda y: node.bind(y)[0]))]


@register_family("erfc", FAMILY, elementwise=True)
def _erfc(node, x, **params):
    mean, var = guarded(cf.erf_, x, plain=lambda y: 1.0 - node.bind(y)[0])
    return [node.output(1.0 - mean, var)]


# -- singular functions: truncated box -----------------------------------------------------------


def truncated(name: str, distance: Callable) -> None:
    @register_family(name, FAMILY, elementwise=True)
    def rule(node, x, **params):
        f = lambda y: node.bind(y)[0]  # noqa: E731
        return [node.output(*kf.truncated_box(f, x.mean, x.var, distance(x.mean)))]


truncated("log", kf.distance_positive)
truncated("log2", kf.distance_positive)
truncated("log1p", lambda mu: kf.distance_positive(mu + 1.0))
truncated("sqrt", kf.distance_positive)
truncated("rsqrt", kf.distance_positive)
truncated("cbrt", kf.distance_zero)
truncated("tan", kf.distance_tan_pole)


def power_moments(node, x, exponent: Any) -> tuple[Any, Any]:
    """X^p for an exact exponent: Gaussian moments for a concrete integer p >= 2, the identity for
    p = 1, the truncated box otherwise (distance to 0: |mu| for negative integers, max(mu, 0) for
    fractional or traced exponents)."""
    p = _concrete_scalar(exponent)
    if p is not None and float(p).is_integer():
        n = int(p)
        if n == 0:
            return jnp.ones_like(x.mean), jnp.zeros_like(x.mean)
        if n == 1:
            return x.mean, x.var
        if n >= 2:
            return guarded(cf.integer_power, x, n, plain=lambda y: y**n)
        if n == -1:
            return kf.truncated_reciprocal(x.mean, x.var, "box")
        f = lambda y: y**n  # noqa: E731
        return kf.truncated_box(f, x.mean, x.var, kf.distance_zero(x.mean))
    f = lambda y: jnp.power(y, exponent)  # noqa: E731
    return kf.truncated_box(f, x.mean, x.var, kf.distance_positive(x.mean))


def _concrete_scalar(value: Any) -> float | None:
    try:
        arr = np.asarray(value)
    except Exception:  # a tracer: not known at trace time
        return None
    if arr.size != 1:
        return None
    return float(arr.reshape(()))


@register_family("integer_pow", FAMILY, elementwise=True)
def _integer_pow(node, x, *, y, **params):
    return [node.output(*power_moments(node, x, y))]


@register_family("pow", FAMILY, elementwise=True)
def _pow(node, x, y, **params):
    if not is_random(y):
        return [node.output(*power_moments(node, x, y))]
    # A random exponent: x^y = exp(y ln x), through the log, product and exp rules.
    if is_random(x):
        lmean, lvar = kf.truncated_box(jnp.log, x.mean, x.var, kf.distance_positive(x.mean))
    else:
        lmean, lvar = jnp.log(x), jnp.zeros_like(jnp.log(x))
    prod_mean, prod_var = product_moments(lmean, lvar, y.mean, y.var, 0.0)
    positive = prod_var > 0
    mean, var = cf.exp(prod_mean, jnp.where(positive, prod_var, 1.0))
    return [node.output(jnp.where(positive, mean, jnp.exp(prod_mean)),
                        jnp.where(positive, var, 0.0))]


# -- arithmetic -----------------------------------------------------------------------------------


def covariance(node, a, b) -> Any:
    rho = node.rho(a, b)
    if isinstance(rho, float) and rho == 0.0:  # the zero mode: no 0 * inf for unbounded stds
        return 0.0
    return rho * a.std * b.std


@register_family("add", FAMILY, elementwise=True)
def _add(node, a, b, **params):
    cov = covariance(node, a, b)
    return [node.output(a.mean + b.mean, a.var + b.var + 2.0 * cov)]


@register_family("add_any", FAMILY, elementwise=True)
def _add_any(node, a, b, **params):
    return _add(node, a, b)


@register_family("sub", FAMILY, elementwise=True)
def _sub(node, a, b, **params):
    floor_input = b.cache.get("floor_of")
    if floor_input is a:  # x - floor(x) is fract(x), whatever the correlation mode
        return [node.output(*guarded(cf.fract, a, plain=lambda y: y - jnp.floor(y)))]
    cov = covariance(node, a, b)
    return [node.output(a.mean - b.mean, a.var + b.var - 2.0 * cov)]


def product_moments(ma, va, mb, vb, cov):
    """A B for jointly Gaussian A, B: E = ma mb + c;
    Var = ma^2 vb + mb^2 va + 2 ma mb c + va vb + c^2 (= va vb (1 + rho^2) + ...).

    The terms are formed as (ma sb)^2 and (ma sb)(mb sa) rho, never ma^2 vb: with an exact
    factor (vb = 0) and a huge mean (1e30 in float32) that would be inf * 0."""
    mean = ma * mb + cov
    sa, sb = safe_sqrt(va), safe_sqrt(vb)
    ta, tb = ma * sb, mb * sa
    cross = 0.0 if _is_zero(cov) else 2.0 * ta * tb * safe_div(cov, sa * sb)
    var = jnp.square(ta) + jnp.square(tb) + cross + va * vb + jnp.square(cov)
    return mean, var


def _is_zero(value) -> bool:
    return isinstance(value, float) and value == 0.0


@register_family("mul", FAMILY, elementwise=True)
def _mul(node, a, b, **params):
    cov = covariance(node, a, b)
    return [node.output(*product_moments(a.mean, a.var, b.mean, b.var, cov))]


def quotient(node, a, b, kernel: str = "box") -> list:
    """a / b = a (1/b), 1/b from a truncated compact kernel (the box for this family); the
    correlation of a with 1/b is minus that of a with b (1/b decreases where b increases), so
    x / x comes out near 1."""
    inv_mean, inv_var = kf.truncated_reciprocal(b.mean, b.var, kernel)
    if not is_random(a):
        return [node.output(a * inv_mean, jnp.square(a) * inv_var)]
    rho = -node.rho(a, b)
    cov = 0.0 if _is_zero(rho) else rho * a.std * safe_sqrt(inv_var)
    return [node.output(*product_moments(a.mean, a.var, inv_mean, inv_var, cov))]


@register_family("div", FAMILY, elementwise=True)
def _div(node, a, b, **params):
    return quotient(node, a, b)


# -- max, min, clamp -------------------------------------------------------------------------------


def max_moments(node, a, b) -> tuple[Any, Any]:
    if not is_random(b):
        a, b = b, a
    if not is_random(a):  # max(c, X) = c + relu(X - c)
        positive = b.var > 0
        mean, var = cf.relu(b.mean - a, jnp.where(positive, b.var, 1.0))
        return (
            jnp.where(positive, a + mean, jnp.maximum(a, b.mean)),
            jnp.where(positive, var, 0.0),
        )
    cov = covariance(node, a, b)
    return cf.maximum(a.mean, a.var, b.mean, b.var, cov)


@register_family("max", FAMILY, elementwise=True)
def _max(node, a, b, **params):
    return [node.output(*max_moments(node, a, b))]


@register_family("min", FAMILY, elementwise=True)
def _min(node, a, b, **params):
    mean, var = max_moments(node, _negate(a), _negate(b))
    return [node.output(-mean, var)]


def _negate(x):
    from .._values import Random

    if not is_random(x):
        return -x
    neg = Random(-x.mean, x.var, dtype=x.dtype, uid=x.uid)
    neg._lin = None if x.lin is None else (-x.lin[0], None if x.lin[1] is None else -x.lin[1])
    neg.cache["negation_of"] = x
    return neg


@register_family("clamp", FAMILY, elementwise=True)
def _clamp(node, lo, x, hi, **params):
    if is_random(x) and not is_random(lo) and not is_random(hi):
        plain = lambda y: jnp.clip(y, lo, hi)  # noqa: E731
        return [node.output(*guarded(cf.clip, x, lo, hi, plain=plain))]
    # Random bounds: min(max(x, lo), hi), each by Clark's formula.
    inner_mean, inner_var = max_moments(node, lo, x) if is_random(x) or is_random(lo) else (
        jnp.maximum(lo, x), 0.0
    )
    from .._values import Random

    inner = Random(inner_mean, inner_var, dtype=node.avals[0].dtype)
    mean, var = max_moments(node, _negate(inner), _negate(hi))
    return [node.output(-mean, var)]


# -- comparisons and logic -----------------------------------------------------------------------


def compare_probability(node, a, b) -> tuple[Any, Any, Any, Any]:
    """P(A > B) for jointly Gaussian A, B: Phi((mu_a - mu_b) / t), t^2 = va + vb - 2 cov.
    Returns (t > 0, p, 1 - p, mu_a - mu_b)."""
    va, vb = var_of(a), var_of(b)
    cov = covariance(node, a, b) if is_random(a) and is_random(b) else 0.0
    t2 = va + vb - 2.0 * cov
    diff = mean_of(a) - mean_of(b)
    positive = t2 > 0
    z = diff / jnp.sqrt(jnp.where(positive, t2, 1.0))
    return positive, normal_cdf(z), normal_sf(z), diff


def _comparison(name: str, strict: bool, flip: bool) -> None:
    @register_family(name, FAMILY, elementwise=True, boolean=True)
    def rule(node, a, b, **params):
        if flip:
            a, b = b, a
        positive, p, q, diff = compare_probability(node, a, b)
        hard = (diff > 0) if strict else (diff >= 0)
        p = jnp.where(positive, p, hard.astype(p.dtype))
        return [node.output(p, jnp.where(positive, p * q, 0.0))]


_comparison("gt", strict=True, flip=False)
_comparison("ge", strict=False, flip=False)
_comparison("lt", strict=True, flip=True)
_comparison("le", strict=False, flip=True)


def _hard_equality(name: str) -> None:
    """eq / ne with a random operand: the original's rule, a hard comparison of the means
    (P(A == B) is 0 for continuous values, which would make every == useless)."""

    @register_family(name, FAMILY, elementwise=True, boolean=True)
    def rule(node, a, b, **params):
        fdt = node.float_dtype
        ma = jnp.asarray(mean_of(a)).astype(fdt)
        mb = jnp.asarray(mean_of(b)).astype(fdt)
        p = (ma == mb) if name == "eq" else (ma != mb)
        p = p.astype(fdt)
        return [node.output(p, jnp.zeros_like(p))]


_hard_equality("eq")
_hard_equality("ne")


def bernoulli_p(value) -> Any:
    return value.mean if is_random(value) else jnp.asarray(value).astype(jnp.float32)


def _logic(name: str, combine: Callable) -> None:
    @register_family(name, FAMILY, elementwise=True, boolean=True)
    def rule(node, a, b, **params):
        _require_bool(node, a, b)
        if a is b:
            p = bernoulli_p(a) if name != "xor" else jnp.zeros_like(a.mean)
        else:
            p = combine(_p(node, a), _p(node, b))
        return [node.output(p, p * (1.0 - p))]


def _p(node, value):
    if is_random(value):
        return value.mean
    return jnp.asarray(value).astype(node.float_dtype)


def _require_bool(node, *values) -> None:
    for v in values:
        if is_random(v) and not jnp.issubdtype(v.dtype, jnp.bool_):
            from .._errors import CUSTOM_RULE_HINT, IntegerSmoothingError

            raise IntegerSmoothingError(
                f"bitwise `{node.name}` on a smoothed integer (at {node.source()}). "
                f"{CUSTOM_RULE_HINT}"
            )


_logic("and", lambda p, q: p * q)
_logic("or", lambda p, q: p + q - p * q)
_logic("xor", lambda p, q: p + q - 2.0 * p * q)


# -- select ----------------------------------------------------------------------------------------


def mixture_moments(node, pred, cases) -> tuple[Any, Any]:
    if len(cases) != 2:
        raise UnsupportedPrimitiveError(
            f"select_n with a random predicate and {len(cases)} cases (at {node.source()}): only "
            "two-way selection by a smoothed boolean is supported"
        )
    p = pred.mean
    fdt = node.float_dtype
    m0, m1 = (jnp.asarray(mean_of(c)).astype(fdt) for c in cases)
    v0, v1 = (var_of(c) for c in cases)
    return cf.mixture(p, m0, v0, m1, v1)


@register_family("select_n", FAMILY, elementwise=True)
def _select_n(node, pred, *cases, **params):
    return [node.output(*mixture_moments(node, pred, cases))]


# -- remainders ----------------------------------------------------------------------------------


@register_family("rem", FAMILY, elementwise=True)
def _rem(node, x, c, **params):
    if is_random(c):
        raise UnsupportedPrimitiveError(
            f"`rem` with a smoothed divisor (at {node.source()}) has no smoothing rule"
        )
    return [node.output(*guarded(cf.truncated_remainder, x, c, plain=lambda y: node.bind(y, c)[0]))]


@register_family("jit:remainder", FAMILY, elementwise=True)
def _remainder(node, x, c, **params):
    """Python's `%` with an exact divisor: c fract(x / c)."""
    return [node.output(*guarded(cf.remainder, x, c, plain=lambda y: node.bind(y, c)[0]))]


# -- reductions and contractions ------------------------------------------------------------------


@register_family("reduce_max", FAMILY)
def _reduce_max(node, x, *, axes, **params):
    return [node.output(*_reduce_extreme(x.mean, x.var, axes))]


@register_family("reduce_min", FAMILY)
def _reduce_min(node, x, *, axes, **params):
    mean, var = _reduce_extreme(-x.mean, x.var, axes)
    return [node.output(-mean, var)]


def _reduce_extreme(mean, var, axes):
    """Clark's max folded pairwise over the reduced axes (elements taken as independent)."""
    axes = tuple(a % jnp.ndim(mean) for a in axes)
    keep = [d for d in range(jnp.ndim(mean)) if d not in axes]
    mean = jnp.transpose(mean, keep + list(axes)).reshape(
        tuple(jnp.shape(mean)[d] for d in keep) + (-1,)
    )
    var = jnp.transpose(var, keep + list(axes)).reshape(jnp.shape(mean))
    while mean.shape[-1] > 1:
        n = mean.shape[-1]
        half = n // 2
        ma, va = mean[..., :half], var[..., :half]
        mb, vb = mean[..., half : 2 * half], var[..., half : 2 * half]
        m, v = cf.maximum(ma, va, mb, vb, 0.0)
        if n % 2:
            m = jnp.concatenate([m, mean[..., -1:]], axis=-1)
            v = jnp.concatenate([v, var[..., -1:]], axis=-1)
        mean, var = m, v
    return mean[..., 0], var[..., 0]


@register_family("dot_general", FAMILY)
def _dot_general(node, a, b, **params):
    """Both operands random and independent: E = <ma, mb>,
    Var = <ma^2, vb> + <va, mb^2> + <va, vb>."""
    dot = lambda x, y: node.bind(x, y)[0]  # noqa: E731
    mean = dot(a.mean, b.mean)
    var = dot(jnp.square(a.mean), b.var) + dot(a.var, jnp.square(b.mean)) + dot(a.var, b.var)
    return [node.output(mean, var)]
