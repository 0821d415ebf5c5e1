"""Compact-kernel smoothing: the box kernel U[mu - r, mu + r] (r = sqrt(3) sigma) and the tent
kernel on [mu - w, mu + w] (w = sqrt(6) sigma), both with the variance of the Gaussian they stand
in for.

Functions with a singular or undefined point (1/x, log, sqrt and fractional powers, tan) use the
distance-to-singularity truncation of the paper's section 4.6: the half-width is capped at
lambda d (lambda = 1/2, d = distance from mu to the nearest singular point), so the kernel never
reaches the singularity. With the cap, f is analytic on a neighbourhood twice as wide as the
kernel, and Gauss-Legendre quadrature over the kernel converges geometrically (8 nodes give about
1e-9 relative error at the worst ratio); it is used in place of the antiderivative differences,
which cancel catastrophically for narrow kernels.

Every function returns `(mean, var)`.
"""

from __future__ import annotations

from typing import Any, Callable

import jax.numpy as jnp
import numpy as np
from jax import lax

from .._math import SQRT3, SQRT6, legendre_nodes, safe_sqrt
from . import _series

LAMBDA = 0.5
_GL_ORDER = 8


def small_width(dtype: Any) -> float:
    """Below this half-width (relative to the function's scale) the Taylor series is used."""
    return 0.1 if jnp.finfo(dtype).bits <= 32 else 1e-3


def _box_nodes(dtype=None):
    x, w = legendre_nodes(_GL_ORDER)
    return (2.0 * x - 1.0).tolist(), w.tolist()


def _tent_nodes(dtype=None):
    # The tent density (1 - |t|) on [-1, 1]: Gauss-Legendre on each half, weighted by the density.
    x, w = legendre_nodes(_GL_ORDER)
    t = np.concatenate([-x[::-1], x])
    weights = np.concatenate([w[::-1], w]) * (1.0 - np.abs(t))
    return t.tolist(), (weights / weights.sum()).tolist()


def _quadrature(f, mu, half_width, nodes):
    """Weighted mean and variance of f over the nodes, unrolled (elementwise code fuses on
    XLA:CPU; a small leading axis with reductions does not)."""
    t, w = nodes
    values = [f(mu + half_width * ti) for ti in t]
    # Moments of the deviations from the first node's value: a kernel of width 0 gives exactly
    # 0, where the rounding noise of the plain mean (eps |f|, 1e23 for 1/x at 1e-30 in float32)
    # squared would overflow the variance.
    ref = values[0]
    devs = [val - ref for val in values]
    dev_mean = sum(wi * d for wi, d in zip(w, devs))
    var = sum(wi * jnp.square(d - dev_mean) for wi, d in zip(w, devs))
    return ref + dev_mean, var


def truncated_box(f: Callable, mu, v, distance, lam: float = LAMBDA):
    """Box kernel with half-width min(sqrt(3) sigma, lam d): at d = 0 it is f(mu), never NaN
    where f(mu) is defined."""
    r = jnp.minimum(SQRT3 * safe_sqrt(v), lam * distance)
    return _quadrature(f, mu, r, _box_nodes(jnp.result_type(mu)))


def truncated_tent(f: Callable, mu, v, distance, lam: float = LAMBDA):
    w = jnp.minimum(SQRT6 * safe_sqrt(v), lam * distance)
    return _quadrature(f, mu, w, _tent_nodes(jnp.result_type(mu)))


# Distances to the nearest singular or undefined point.
def distance_positive(mu):
    """For functions defined on x > 0 (log, sqrt, fractional powers)."""
    return jnp.maximum(mu, 0.0)


def distance_zero(mu):
    """For functions singular at 0 on both sides (1/x, x^-n, cbrt's derivative)."""
    return jnp.abs(mu)


def distance_tan_pole(mu):
    u = (mu - 0.5 * np.pi) / np.pi
    return np.pi * jnp.abs(u - jnp.round(u))


# ---------------------------------------------------------------------------------------------
# Closed forms for analytic functions (no truncation), with the series for narrow kernels.


def _with_series(closed, f, mu, width, kernel, scale=1.0):
    """Use the closed form, or the Taylor series where width < threshold * scale."""
    small = width < small_width(jnp.result_type(mu)) * scale
    safe_width = jnp.where(small, 1.0, width)
    mean_c, var_c = closed(mu, safe_width)
    mean_s, var_s = _series.series_moments(f, mu, width, kernel)
    return jnp.where(small, mean_s, mean_c), jnp.maximum(jnp.where(small, var_s, var_c), 0.0)


def _sinc(x):
    return jnp.sinc(x / np.pi)


def _even_moments(kernel: str, count: int) -> list[float]:
    """E[T^(2j)], j = 0..count, of the unit box (1 / (2j + 1)) or tent (2 / ((2j + 1)(2j + 2)))."""
    if kernel == "box":
        return [1.0 / (2 * j + 1) for j in range(count + 1)]
    return [2.0 / ((2 * j + 1) * (2 * j + 2)) for j in range(count + 1)]


def _trig_series(kernel: str, count: int = 10):
    """Power-series coefficients in u = x^2 of C(x) = E[cos(xT)], A(x) = E[sin^2(xT)] =
    (1 - C(2x)) / 2 and B(x) = Var[cos(xT)] = (1 + C(2x)) / 2 - C(x)^2 (B starts at u^2)."""
    mom = _even_moments(kernel, count)
    fact = [float(np.prod(np.arange(1, 2 * j + 1))) for j in range(count + 1)]
    c = np.array([(-1) ** j * mom[j] / fact[j] for j in range(count + 1)])
    c2 = c * 4.0 ** np.arange(count + 1)
    a = -0.5 * c2
    a[0] = 0.0
    b = 0.5 * c2 - np.convolve(c, c)[: count + 1]
    b[0] = 0.0
    return c.tolist(), a.tolist(), b.tolist()


_TRIG_SERIES = {kernel: _trig_series(kernel) for kernel in ("box", "tent")}


def _horner(coefs, u):
    out = coefs[-1]
    for co in reversed(coefs[:-1]):
        out = out * u + co
    return out


def _reciprocal_series(kernel: str, count: int) -> tuple[list[float], list[float]]:
    """Coefficients in s = u^2 of E[1 / (1 + uT)] = sum_j m_j s^j and of
    Var[1 / (1 + uT)] / s = sum_(k>=1) c_k s^(k-1), with m_j the kernel's even moments and
    E[1 / (1 + uT)^2] = sum_j (2j + 1) m_j s^j. The variance's constant term cancels exactly, so
    it is never formed as a difference of two numbers near 1."""
    m = np.array(_even_moments(kernel, count))
    second = (2.0 * np.arange(count + 1) + 1.0) * m
    var = second - np.convolve(m, m)[: count + 1]
    return m.tolist(), var[1:].tolist()


def truncated_reciprocal(mu, v, kernel: str, lam: float = LAMBDA):
    """1/x under the truncated box or tent (half-width min(k sigma, lam |mu|)), in closed form:
    with u = half-width / mu (|u| <= lam = 0.5), 1/x = (1/mu) / (1 + uT) is a power series in u^2
    that converges like 4^-j, so 13 terms (float32) or 27 (float64) are exact to rounding. It
    replaces 8-point quadrature: the same moments, a fraction of the operations and compile time.
    At mu = 0 (the pole) it gives 1/mu with no spread."""
    scale = SQRT3 if kernel == "box" else SQRT6
    half = jnp.minimum(scale * safe_sqrt(v), lam * jnp.abs(mu))
    count = 13 if jnp.finfo(jnp.result_type(mu)).bits <= 32 else 27
    mean_coefs, var_coefs = _RECIPROCAL_SERIES[kernel, count]
    pole = mu == 0
    inv = 1.0 / jnp.where(pole, 1.0, mu)
    u = half * inv
    s = jnp.square(u)
    mean = jnp.where(pole, 1.0 / mu, inv * _horner(mean_coefs, s))
    var = jnp.square(u * inv) * _horner(var_coefs, s)
    return mean, jnp.where(pole, 0.0, var)


_RECIPROCAL_SERIES = {
    (kernel, count): _reciprocal_series(kernel, count)
    for kernel in ("box", "tent") for count in (13, 27)
}


def _trig_parts(x, kernel: str):
    """(C, A, B) of `_trig_series` at the kernel half-width x: the series below x = 1/2 (where
    the closed forms' B = (1 + C(2x)) / 2 - C(x)^2 loses every digit: B = O(x^4)), the closed
    forms above (B >= 1e-3 there)."""
    small = x < 0.5
    xs, xc = jnp.where(small, x, 0.0), jnp.where(small, 1.0, x)
    u = jnp.square(xs)
    cs, as_, bs = (_horner(co, u) for co in _TRIG_SERIES[kernel])
    if kernel == "box":
        char, char2 = _sinc(xc), _sinc(2.0 * xc)
    else:
        char, char2 = jnp.square(_sinc(0.5 * xc)), jnp.square(_sinc(xc))
    a_c = 0.5 * (1.0 - char2)
    b_c = 0.5 * (1.0 + char2) - jnp.square(char)
    return jnp.where(small, cs, char), jnp.where(small, as_, a_c), jnp.where(small, bs, b_c)


def _kernel_trig(mu, width, kernel: str, cosine: bool):
    """sin or cos of mu + width T: with y = width T, sin(mu + y) = sin(mu) cos(y) + cos(mu) sin(y)
    and E[sin(y)] = E[sin(y) cos(y)] = 0, so E = sin(mu) C and Var = sin^2(mu) B + cos^2(mu) A
    (cos: E = cos(mu) C, Var = cos^2(mu) B + sin^2(mu) A): two positive terms, nothing cancels."""
    c1, a, b = _trig_parts(width, kernel)
    sn, cs = jnp.sin(mu), jnp.cos(mu)
    lead, other = (cs, sn) if cosine else (sn, cs)
    return lead * c1, jnp.square(lead) * b + jnp.square(other) * a


def box_sin(mu, v):
    return _kernel_trig(mu, SQRT3 * safe_sqrt(v), "box", cosine=False)


def box_cos(mu, v):
    return _kernel_trig(mu, SQRT3 * safe_sqrt(v), "box", cosine=True)


def tent_sin(mu, v):
    return _kernel_trig(mu, SQRT6 * safe_sqrt(v), "tent", cosine=False)


def tent_cos(mu, v):
    return _kernel_trig(mu, SQRT6 * safe_sqrt(v), "tent", cosine=True)


def _shr(x):
    """sinh(x) / x."""
    small = jnp.abs(x) < 1e-3
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 + jnp.square(x) / 6.0, jnp.sinh(xs) / xs)


def _log_shr_coefficients(count: int = 7) -> list[float]:
    """log(sinh(x) / x) = sum_n 2^(2n) B_2n x^(2n) / (2n (2n)!), n = 1..count."""
    bernoulli = [1 / 6, -1 / 30, 1 / 42, -1 / 30, 5 / 66, -691 / 2730, 7 / 6][:count]
    return [
        2.0 ** (2 * n) * b / (2 * n * float(np.prod(np.arange(1, 2 * n + 1))))
        for n, b in enumerate(bernoulli, 1)
    ]


_LOG_SHR = _log_shr_coefficients()


def _log_shr(x):
    """log(sinh(x) / x) for x >= 0 without overflow: x - log(2x) + log1p(-e^(-2x)) above 1/2,
    the series below (relative error 1e-14; the closed form's few-eps absolute error would be a
    large relative one on a small result, which expm1 of it would show)."""
    small = x < 0.5
    xs, xc = jnp.where(small, x, 0.0), jnp.where(small, 1.0, x)
    series = jnp.square(xs) * _horner(_LOG_SHR, jnp.square(xs))
    return jnp.where(small, series, xc - jnp.log(2.0 * xc) + jnp.log1p(-jnp.exp(-2.0 * xc)))


def _box_exp_closed(minus_one: bool):
    """E = e^m shr(r) (expm1: e^(m + log shr(r)) - 1 by expm1, exact for small means),
    Var = e^(2m) (shr(2r) - shr(r)^2) = e^(2m) shr(2r) (1 - tanh(r) / r), the factors summed
    in the exponent: e^m underflows where shr(r) overflows (m = -1e6 with r = 1.7e3), and
    0 * inf would be NaN."""

    def closed(m, r):
        lead = m + _log_shr(r)
        mean = jnp.expm1(lead) if minus_one else jnp.exp(lead)
        var = jnp.exp(2.0 * m + _log_shr(2.0 * r)) * (1.0 - jnp.tanh(r) / r)
        return mean, var

    return closed


def _tent_exp_closed(minus_one: bool):
    """E = e^m shr(w/2)^2, Var = e^(2m) (shr(w)^2 - shr(w/2)^4)
    = e^(2m) shr(w)^2 (1 - (tanh(w/2) / (w/2))^2), in the exponent as for the box."""

    def closed(m, w):
        half = 0.5 * w
        lead = m + 2.0 * _log_shr(half)
        mean = jnp.expm1(lead) if minus_one else jnp.exp(lead)
        var = jnp.exp(2.0 * m + 2.0 * _log_shr(w)) * (1.0 - jnp.square(jnp.tanh(half) / half))
        return mean, var

    return closed


def box_exp(mu, v):
    return _with_series(_box_exp_closed(False), jnp.exp, mu, SQRT3 * safe_sqrt(v), _series.BOX)


def tent_exp(mu, v):
    return _with_series(_tent_exp_closed(False), jnp.exp, mu, SQRT6 * safe_sqrt(v), _series.TENT)


def box_expm1(mu, v):
    return _with_series(_box_exp_closed(True), jnp.expm1, mu, SQRT3 * safe_sqrt(v), _series.BOX)


def tent_expm1(mu, v):
    return _with_series(
        _tent_exp_closed(True), jnp.expm1, mu, SQRT6 * safe_sqrt(v), _series.TENT
    )


def _kernel_hyperbolic(fn, factor):
    """sinh / cosh under a kernel whose transform at frequency i is `factor(width)`."""

    def closed(m, width):
        mean = fn(m) * factor(width)
        cosh2 = jnp.cosh(2.0 * m) * factor(2.0 * width)
        second = 0.5 * (cosh2 - 1.0) if fn is jnp.sinh else 0.5 * (cosh2 + 1.0)
        return mean, second - jnp.square(mean)

    return closed


def box_sinh(mu, v):
    closed = _kernel_hyperbolic(jnp.sinh, _shr)
    return _with_series(closed, jnp.sinh, mu, SQRT3 * safe_sqrt(v), _series.BOX)


def box_cosh(mu, v):
    closed = _kernel_hyperbolic(jnp.cosh, _shr)
    return _with_series(closed, jnp.cosh, mu, SQRT3 * safe_sqrt(v), _series.BOX)


def tent_sinh(mu, v):
    closed = _kernel_hyperbolic(jnp.sinh, lambda w: jnp.square(_shr(0.5 * w)))
    return _with_series(closed, jnp.sinh, mu, SQRT6 * safe_sqrt(v), _series.TENT)


def tent_cosh(mu, v):
    closed = _kernel_hyperbolic(jnp.cosh, lambda w: jnp.square(_shr(0.5 * w)))
    return _with_series(closed, jnp.cosh, mu, SQRT6 * safe_sqrt(v), _series.TENT)


def _log_cosh(x):
    ax = jnp.abs(x)
    return ax + jnp.log1p(jnp.exp(-2.0 * ax)) - np.log(2.0)


def box_tanh(mu, v):
    """E = (ln cosh(mu + r) - ln cosh(mu - r)) / 2r, E[tanh^2] = 1 - (tanh(mu+r) - tanh(mu-r))/2r,
    with |x| split off ln cosh so that saturated arguments do not cancel."""

    def closed(m, r):
        a, b = m + r, m - r
        lead = (jnp.abs(a) - jnp.abs(b)) / (2.0 * r)
        tail = (jnp.log1p(jnp.exp(-2.0 * jnp.abs(a))) - jnp.log1p(jnp.exp(-2.0 * jnp.abs(b))))
        mean = lead + tail / (2.0 * r)
        second = 1.0 - (jnp.tanh(a) - jnp.tanh(b)) / (2.0 * r)
        return mean, second - jnp.square(mean)

    return _saturated(closed, jnp.tanh, mu, SQRT3 * safe_sqrt(v), 20.0)


def _saturated(closed, f, mu, r, level):
    """A box over which f is +-1 to within 1e-17 (|mu| - r > level) gives (sign(mu), 0): there
    the antiderivative differences cancel (mu = 1e30 rounds mu +- r to mu, and a mean of 0
    comes out). Elsewhere the closed form, at a mean clipped to where it is used, so that the
    unused branch stays finite (and its gradient too)."""
    sat = jnp.abs(mu) - r > level
    bound = level + 1.0 + r
    mean, var = _with_series(closed, f, jnp.clip(mu, -bound, bound), r, _series.BOX)
    return jnp.where(sat, jnp.sign(mu), mean), jnp.where(sat, 0.0, var)


def box_logistic(mu, v):
    """logistic(x) = (1 + tanh(x / 2)) / 2."""
    mean, var = box_tanh(0.5 * mu, 0.25 * v)
    return 0.5 * (1.0 + mean), 0.25 * var


def box_erf(mu, v):
    """Antiderivatives: int erf = x erf + e^(-x^2)/sqrt(pi);
    int erf^2 = x erf^2 + (2/sqrt pi) e^(-x^2) erf - sqrt(2/pi) erf(sqrt(2) x)."""
    from jax.scipy.special import erf

    def g1(x):
        return x * erf(x) + jnp.exp(-jnp.square(x)) / np.sqrt(np.pi)

    def g2(x):
        e = erf(x)
        return (
            x * jnp.square(e)
            + 2.0 / np.sqrt(np.pi) * jnp.exp(-jnp.square(x)) * e
            - np.sqrt(2.0 / np.pi) * erf(np.sqrt(2.0) * x)
        )

    def closed(m, r):
        mean = (g1(m + r) - g1(m - r)) / (2.0 * r)
        second = (g2(m + r) - g2(m - r)) / (2.0 * r)
        return mean, second - jnp.square(mean)

    return _saturated(closed, erf, mu, SQRT3 * safe_sqrt(v), 6.0)


def _homogeneous_sums(a, b, n):
    """h_k = sum_j a^j b^(k-j), k = 0..n, by h_k = a h_(k-1) + b^k."""
    h, b_pow = [jnp.ones_like(a)], jnp.ones_like(b)
    for _ in range(n):
        b_pow = b_pow * b
        h.append(a * h[-1] + b_pow)
    return h


def box_power(mu, v, n: int):
    """E[(mu + rU)^k] = h_k(mu + r, mu - r) / (k + 1); series for r < 0.1 |mu|."""

    def closed(m, r):
        h = _homogeneous_sums(m + r, m - r, 2 * n)
        mean = h[n] / (n + 1)
        return mean, h[2 * n] / (2 * n + 1) - jnp.square(mean)

    r = SQRT3 * safe_sqrt(v)
    return _with_series(closed, lambda x: x**n, mu, r, _series.BOX, scale=jnp.abs(mu))


def tent_power(mu, v, n: int):
    """G2 = x^(k+2) / ((k+1)(k+2)) for the second difference; series for w < 0.1 |mu|. The
    difference is formed in units of s = max(|mu|, w) and scaled by s^k: unscaled, (mu + w)^(k+2)
    overflows (x^3 at w = 2e8 in float32: w^5) or underflows (w^8 at w = 2e-6) where the moment
    itself does not. s^k multiplies the difference before the division by (w / s)^2, so that
    reverse mode does not form s^k / (w / s)^4 (inf for x^50 at mu = -1e6 in float64)."""

    def moment(m, w, k):
        g = lambda x: x ** (k + 2) / ((k + 1) * (k + 2))  # noqa: E731
        s = jnp.maximum(jnp.abs(m), w)
        mu_s, w_s = m / s, w / s
        diff = g(mu_s + w_s) - 2.0 * g(mu_s) + g(mu_s - w_s)
        return (lax.integer_pow(s, k) * diff) / jnp.square(w_s)

    def closed(m, w):
        mean = moment(m, w, n)
        return mean, moment(m, w, 2 * n) - jnp.square(mean)

    w = SQRT6 * safe_sqrt(v)
    return _with_series(closed, lambda x: x**n, mu, w, _series.TENT, scale=jnp.abs(mu))


def _unit_offset(mu, width):
    """(width or 1, mu / width clipped to [-1, 1]): the kernel-unit position used by the
    formulas that apply only where the kernel holds the kink (|mu| < width). In these units
    nothing overflows (mu^2 or |mu + w|^3 at mu = 1e30 in float32, whose gradient would be NaN
    through the unused branch) or underflows (w^4 at w = 1e-12)."""
    ws = jnp.where(width > 0, width, 1.0)
    return ws, jnp.clip(mu / ws, -1.0, 1.0)


def box_abs(mu, v):
    r = SQRT3 * safe_sqrt(v)
    a = jnp.abs(mu)
    inside = a < r
    rs, t = _unit_offset(mu, r)
    t2 = jnp.square(t)
    m_unit = 0.5 * (t2 + 1.0)  # E|t + U| for |t| < 1
    mean = jnp.where(inside, rs * m_unit, a)
    var = jnp.square(rs) * (t2 + 1.0 / 3.0 - jnp.square(m_unit))
    return mean, jnp.where(inside, var, jnp.square(r) / 3.0)


def tent_abs(mu, v):
    w = SQRT6 * safe_sqrt(v)
    a = jnp.abs(mu)
    inside = a < w
    ws, t = _unit_offset(mu, w)
    cube = lambda x: jnp.abs(x) ** 3  # noqa: E731
    m_unit = (cube(t + 1.0) - 2.0 * cube(t) + cube(t - 1.0)) / 6.0
    mean = jnp.where(inside, ws * m_unit, a)
    var = jnp.square(ws) * (jnp.square(t) + 1.0 / 6.0 - jnp.square(m_unit))
    return mean, jnp.where(inside, var, jnp.square(w) / 6.0)


def box_cdf(t):
    """P(U < t) for U uniform on [-1, 1]."""
    return jnp.clip(0.5 * (t + 1.0), 0.0, 1.0)


def tent_cdf(t):
    """P(T < t) for the tent density 1 - |t| on [-1, 1]."""
    t = jnp.clip(t, -1.0, 1.0)
    return jnp.where(t < 0, 0.5 * jnp.square(1.0 + t), 1.0 - 0.5 * jnp.square(1.0 - t))


def step(mu, v, kernel: str):
    """Bernoulli H(X) under a compact kernel: p = P(X > 0)."""
    if kernel == "box":
        width, cdf = SQRT3 * safe_sqrt(v), box_cdf
    else:
        width, cdf = SQRT6 * safe_sqrt(v), tent_cdf
    ws = jnp.where(width > 0, width, 1.0)
    p = jnp.where(width > 0, 1.0 - cdf(-mu / ws), (mu > 0).astype(jnp.result_type(mu)))
    return p, p * (1.0 - p)


def sign(mu, v, kernel: str):
    p, _ = step(mu, v, kernel)
    mean = 2.0 * p - 1.0
    return mean, 4.0 * p * (1.0 - p)


def relu(m, v, kernel: str):
    """max(X, 0) under a compact kernel, from the antiderivatives of relu and relu^2; exact
    (m, width-variance) when the kernel lies above 0."""
    if kernel == "box":
        width = SQRT3 * safe_sqrt(v)
        kernel_var = jnp.square(width) / 3.0
    else:
        width = SQRT6 * safe_sqrt(v)
        kernel_var = jnp.square(width) / 6.0
    ws, t = _unit_offset(m, width)  # in kernel units (see `_unit_offset`)
    pos = lambda x, p: jnp.maximum(x, 0.0) ** p  # noqa: E731
    if kernel == "box":
        mean_in = pos(t + 1.0, 2) / 4.0
        second_in = pos(t + 1.0, 3) / 6.0
    else:
        mean_in = (pos(t + 1.0, 3) - 2.0 * pos(t, 3)) / 6.0
        second_in = (pos(t + 1.0, 4) - 2.0 * pos(t, 4)) / 12.0
    above = m >= width
    below = m <= -width
    mean = jnp.where(above, m, jnp.where(below, 0.0, ws * mean_in))
    var = jnp.where(
        above, kernel_var,
        jnp.where(below, 0.0, jnp.square(ws) * (second_in - jnp.square(mean_in))),
    )
    return mean, jnp.maximum(var, 0.0)


def clip(mu, v, lo, hi, kernel: str):
    """Clip to [lo, hi] under a compact kernel, through clip = lo + relu(x - lo) - relu(x - hi):
    E[(clip - lo)^2] = E[relu(x-lo)^2] - E[relu(x-hi)^2] - 2 (hi - lo) E[relu(x-hi)].
    Moments are taken about the bound nearer to mu (mirroring when it is hi), so the active bound
    is the reference point and nothing cancels; a kernel inside [lo, hi] is exact."""
    mirror = (hi - mu) < (mu - lo)
    m = jnp.where(mirror, -mu, mu)
    lo_, hi_ = jnp.where(mirror, -hi, lo), jnp.where(mirror, -lo, hi)
    width = (SQRT3 if kernel == "box" else SQRT6) * safe_sqrt(v)
    m_lo, _ = relu(m - lo_, v, kernel)
    m_hi, _ = relu(m - hi_, v, kernel)
    e1 = m_lo - m_hi
    span = jnp.where(jnp.isfinite(hi_ - lo_), hi_ - lo_, 0.0)
    e2 = _relu_second(m - lo_, width, kernel) - _relu_second(m - hi_, width, kernel)
    e2 = e2 - 2.0 * span * m_hi
    mean = jnp.where(mirror, -(lo_ + e1), lo_ + e1)
    var = e2 - jnp.square(e1)
    # A kernel wider than the interval: the relu differences above cancel (both relus are about
    # width / 4 at a width of 1e8 over [0, 1]); there the moments come about the interval's
    # centre instead.
    wide = width > hi - lo
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    w_mean, w_var = _clip_wide(
        mu, width, jnp.where(finite, lo, 0.0), jnp.where(finite, hi, 1.0), kernel
    )
    mean = jnp.where(wide, w_mean, mean)
    var = jnp.where(wide, w_var, var)
    inside = (mu - width >= lo) & (mu + width <= hi)
    kernel_var = jnp.square(width) / (3.0 if kernel == "box" else 6.0)
    return jnp.where(inside, mu, mean), jnp.maximum(jnp.where(inside, kernel_var, var), 0.0)


def _clip_wide(mu, width, lo, hi, kernel):
    """Moments of clip(X) - c, c the centre of [lo, hi] (half-length h), for a compact kernel of
    half-width `width`: E[(clip - c)^k] = (-h)^k P(X < lo) + h^k P(X > hi) + the integral of
    (x - c)^k K(x) over [lo, hi], by 2-point Gauss-Legendre on the two pieces split at mu (the
    integrand is a polynomial of degree <= 3 on each: exact). Every term is at most h^k."""
    ws = jnp.where(width > 0, width, 1.0)
    cdf = box_cdf if kernel == "box" else tent_cdf
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    p_lo = cdf((lo - mu) / ws)
    p_hi = cdf((mu - hi) / ws)  # the kernels are symmetric: P(X > hi) = F((mu - hi) / w)
    a = jnp.clip(mu - ws, lo, hi)  # [a, b]: the kernel's support within [lo, hi]
    b = jnp.clip(mu + ws, lo, hi)
    split = jnp.clip(mu, a, b)
    g = 0.5 / np.sqrt(3.0)
    m1 = m2 = 0.0
    for left, right in ((a, split), (split, b)):
        length = right - left
        for node in (0.5 - g, 0.5 + g):
            x = left + length * node
            u = (x - mu) / ws
            dens = 0.5 / ws if kernel == "box" else jnp.maximum(1.0 - jnp.abs(u), 0.0) / ws
            weight = 0.5 * length * dens
            d = x - c
            m1 = m1 + weight * d
            m2 = m2 + weight * jnp.square(d)
    e1 = h * (p_hi - p_lo) + m1
    e2 = jnp.square(h) * (p_lo + p_hi) + m2
    return c + e1, e2 - jnp.square(e1)


def _relu_second(m, width, kernel):
    ws, t = _unit_offset(m, width)  # in kernel units (see `_unit_offset`)
    pos = lambda x, p: jnp.maximum(x, 0.0) ** p  # noqa: E731
    if kernel == "box":
        inner = jnp.square(ws) * pos(t + 1.0, 3) / 6.0
        full = jnp.square(m) + jnp.square(ws) / 3.0
    else:
        inner = jnp.square(ws) * (pos(t + 1.0, 4) - 2.0 * pos(t, 4)) / 12.0
        full = jnp.square(m) + jnp.square(ws) / 6.0
    return jnp.where(m >= width, full, jnp.where(m <= -width, 0.0, inner))


# ---------------------------------------------------------------------------------------------
# fract and friends under compact kernels (the paper's Appendix C), in local coordinates around
# the nearest integer so that huge means and means next to an integer stay exact.


def _periodic_f1(y, power):
    """int_0^y fract^p = floor(y) / (p + 1) + fract(y)^(p+1) / (p + 1)."""
    q = jnp.floor(y)
    return (q + (y - q) ** (power + 1)) / (power + 1)


def _periodic_f2(y, power):
    """Second antiderivative (Appendix C): F2 = F_p(T)(T (q-1) q / 2 + (y - Tq) q) + F_p2(T) q +
    F_p2(y - T q), with T = 1, F_p(1) = 1/(p+1) and F_p2(x) = x^(p+2) / ((p+1)(p+2))."""
    q = jnp.floor(y)
    frac = y - q
    fp1 = 1.0 / (power + 1)
    fp2 = lambda x: x ** (power + 2) / ((power + 1) * (power + 2))  # noqa: E731
    return fp1 * (0.5 * (q - 1.0) * q + frac * q) + fp2(1.0) * q + fp2(frac)


def _fract_box_moments(local, r):
    """E[fract], E[fract^2] over U[local - r, local + r] (r > 0)."""
    a, b = local - r, local + r
    mean = (_periodic_f1(b, 1) - _periodic_f1(a, 1)) / (2.0 * r)
    second = (_periodic_f1(b, 2) - _periodic_f1(a, 2)) / (2.0 * r)
    return mean, second


def _second_difference(f2, lo, hi, power):
    """E[fract^p] under the tent fitted to [lo, hi], from the second antiderivative."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return (f2(hi, power) - 2.0 * f2(mid, power) + f2(lo, power)) / jnp.square(half)


def _local(mu):
    """mu = n0 + local with n0 the nearest integer, local in [-1/2, 1/2]."""
    n0 = jnp.round(mu)
    return n0, mu - n0


def fract_box(mu, v):
    """fract under the box. Narrow (r < 1/2): the box holds at most the integer 0 (in local
    coordinates), and fract is a mixture of two uniforms, exact and without cancellation; wider:
    Appendix C's periodic antiderivative."""
    _, local = _local(mu)
    r = SQRT3 * safe_sqrt(v)
    rs = jnp.where(r > 0, r, 1.0)
    a, b = local - rs, local + rs
    straddles = (a < 0.0) & (b >= 0.0) & (r > 0)
    # No integer inside: fract is linear over the kernel.
    linear_mean = jnp.where(local < 0, local + 1.0, local)
    # One integer (0) inside: uniform on [1 + a, 1) with mass -a / 2r, uniform on [0, b) else.
    p_left = jnp.clip(-a / (2.0 * rs), 0.0, 1.0)
    mix_mean, mix_var = _closed_mixture(
        p_left, 0.5 * b, jnp.square(b) / 12.0, 1.0 + 0.5 * a, jnp.square(a) / 12.0
    )
    wide_mean, wide_second = _fract_box_moments(local, rs)
    wide = r >= 0.5
    mean = jnp.where(wide, wide_mean, jnp.where(straddles, mix_mean, linear_mean))
    var = jnp.where(
        wide,
        wide_second - jnp.square(wide_mean),
        jnp.where(straddles, mix_var, jnp.square(r) / 3.0),
    )
    return mean, jnp.maximum(var, 0.0)


def _closed_mixture(p1, m0, v0, m1, v1):
    diff = m1 - m0
    return m0 + p1 * diff, (1.0 - p1) * v0 + p1 * v1 + p1 * (1.0 - p1) * jnp.square(diff)


def fract_tent(mu, v):
    """D7, the original's tent rule with bimodal truncation. Support [a, b], width L = 2w.
    If L < 1/2 and the support straddles an integer f_b, keep the side holding most of the mass
    (p = (f_b - a) / L >= 1/2 keeps [a, f_b]); for L < 1/4 use the tent fitted to the kept interval
    (fract is linear there: exact); for 1/4 <= L < 1/2 move the cut end towards the far end by
    alpha = (L - 1/4) / (1/4). Otherwise the plain tent (Appendix C)."""
    _, local = _local(mu)
    w = SQRT6 * safe_sqrt(v)
    ws = jnp.where(w > 0, w, 1.0)
    a, b = local - ws, local + ws
    length = b - a
    straddles = (a < 0.0) & (b >= 0.0) & (w > 0)
    keep_left = -a / jnp.where(length > 0, length, 1.0) >= 0.5
    # Narrow single-side case: fract is linear on the kept side.
    mid = jnp.where(keep_left, 0.5 * a, 0.5 * b)
    half = jnp.where(keep_left, -0.5 * a, 0.5 * b)
    side_mean = jnp.where(keep_left, 1.0 + mid, mid)
    side_var = jnp.square(half) / 6.0
    # Blended case (on a harmless interval where it is not used: a second difference over a
    # rounding-sized interval is 0 / 0, and its NaN would reach the gradient through the `where`).
    blended = straddles & (length >= 0.25) & (length < 0.5)
    alpha = jnp.clip((length - 0.25) / 0.25, 0.0, 1.0)
    lo = jnp.where(blended, jnp.where(keep_left, a, alpha * a), -0.25)
    hi = jnp.where(blended, jnp.where(keep_left, alpha * b, b), 0.25)
    blend_mean = _second_difference(_periodic_f2, lo, hi, 1)
    blend_var = _second_difference(_periodic_f2, lo, hi, 2) - jnp.square(blend_mean)
    # Plain tent (the same guard).
    plain = length >= 0.5
    a_p, b_p = jnp.where(plain, a, -0.5), jnp.where(plain, b, 0.5)
    plain_mean = _second_difference(_periodic_f2, a_p, b_p, 1)
    plain_var = _second_difference(_periodic_f2, a_p, b_p, 2) - jnp.square(plain_mean)
    linear_mean = jnp.where(local < 0, local + 1.0, local)
    mean = jnp.where(
        length >= 0.5,
        plain_mean,
        jnp.where(~straddles, linear_mean, jnp.where(length < 0.25, side_mean, blend_mean)),
    )
    var = jnp.where(
        length >= 0.5,
        plain_var,
        jnp.where(
            ~straddles, jnp.square(w) / 6.0, jnp.where(length < 0.25, side_var, blend_var)
        ),
    )
    return mean, jnp.maximum(var, 0.0)


def floor_from_fract(mu, v, fract_fn, kernel: str):
    """floor = x - fract, so E[floor] = mu - E[fract]. Var: for a narrow kernel (support < 1)
    floor takes two values, a Bernoulli split at the integer nearest to mu; for a wide one,
    Var[x] + Var[fract] (the covariance of x and fract is neglected there)."""
    f_mean, f_var = fract_fn(mu, v)
    _, local = _local(mu)
    width = (SQRT3 if kernel == "box" else SQRT6) * safe_sqrt(v)
    ws = jnp.where(width > 0, width, 1.0)
    cdf = box_cdf if kernel == "box" else tent_cdf
    p_above = jnp.where(width > 0, 1.0 - cdf(-local / ws), (local >= 0).astype(local.dtype))
    narrow = width < 0.5
    var = jnp.where(narrow, p_above * (1.0 - p_above), v + f_var)
    return mu - f_mean, jnp.maximum(var, 0.0)
