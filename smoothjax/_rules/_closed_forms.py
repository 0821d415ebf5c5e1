"""Closed forms of E[f(X)] and Var[f(X)] for X ~ N(mu, v), written to be stable in float32.

Each function takes `(mu, v)` with v > 0 (the callers handle v == 0 exactly) and returns
`(mean, var)`. Where E[f^2] - E[f]^2 would cancel, the variance is written in a form without the
cancellation (see each docstring). These are shared by the Gaussian and Dorn families.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._math import (
    SQRT2,
    hermite_nodes,
    interval_from_tails,
    legendre_nodes,
    normal_tails,
    SQRT_2_OVER_PI,
    erf,
    erfc,
    normal_cdf,
    normal_interval,
    normal_pdf,
    normal_sf,
    owen_t,
)
from . import _series


def sin(mu, v):
    """E = sin(mu) e^(-v/2); Var = (1 - e^-v)(1 + cos(2 mu) e^-v) / 2, with
    1 + cos(2 mu) e^-v = 2 cos^2(mu) e^-v + (1 - e^-v) so that nothing cancels."""
    damp = jnp.exp(-0.5 * v)
    one_minus = -jnp.expm1(-v)
    mean = jnp.sin(mu) * damp
    var = 0.5 * one_minus * (2.0 * jnp.square(jnp.cos(mu) * damp) + one_minus)
    return mean, var


def cos(mu, v):
    """E = cos(mu) e^(-v/2); Var = (1 - e^-v)(1 - cos(2 mu) e^-v) / 2, with
    1 - cos(2 mu) e^-v = 2 sin^2(mu) e^-v + (1 - e^-v)."""
    damp = jnp.exp(-0.5 * v)
    one_minus = -jnp.expm1(-v)
    mean = jnp.cos(mu) * damp
    var = 0.5 * one_minus * (2.0 * jnp.square(jnp.sin(mu) * damp) + one_minus)
    return mean, var


def _log_expm1(v):
    """log(e^v - 1) for v > 0 without overflow: v + log1p(-e^-v) for v > 1 (expm1 overflows at
    v = 89 in float32, long before exp(2 mu + v) (e^v - 1) does when mu is very negative)."""
    big = v > 1.0
    small = jnp.log(jnp.expm1(jnp.where(big, 1.0, v)))
    return jnp.where(big, v + jnp.log1p(-jnp.exp(-jnp.where(big, v, 1.0))), small)


def _exp_var(mu, v):
    # exp(2 mu + v) (e^v - 1), summed in the exponent so that inf * 0 never happens.
    return jnp.exp(2.0 * mu + v + _log_expm1(v))


def exp(mu, v):
    return jnp.exp(mu + 0.5 * v), _exp_var(mu, v)


def expm1(mu, v):
    return jnp.expm1(mu + 0.5 * v), _exp_var(mu, v)


def exp2(mu, v):
    ln2 = float(np.log(2.0))
    return exp(mu * ln2, v * ln2 * ln2)


def _log_abs_sinh(x):
    """log|sinh(x)| for x != 0, without overflow for large |x|."""
    ax = jnp.abs(x)
    big = ax >= 1.0
    small = jnp.log(jnp.sinh(jnp.where(big, 1.0, ax)))
    large = ax - np.log(2.0) + jnp.log1p(-jnp.exp(-2.0 * jnp.where(big, ax, 1.0)))
    return jnp.where(big, large, small)


def sinh(mu, v):
    """E = sinh(mu) e^(v/2); Var = (e^v - 1)(cosh(2 mu) e^v + 1) / 2. Where e^(v/2) overflows
    the mean is sign(mu) exp(log|sinh mu| + v/2): 0 at mu = 0 (not 0 * inf = NaN), and finite
    for tiny means."""
    half = 0.5 * v
    cap = 0.5 * float(np.log(jnp.finfo(jnp.result_type(mu)).max))
    huge = half > cap
    plain = jnp.sinh(mu) * jnp.exp(jnp.where(huge, 0.0, half))
    nonzero = mu != 0
    logged = jnp.sign(mu) * jnp.exp(
        _log_abs_sinh(jnp.where(nonzero, mu, 1.0)) + jnp.where(huge, half, 0.0)
    )
    mean = jnp.where(huge, jnp.where(nonzero, logged, 0.0), plain)
    var = 0.5 * jnp.expm1(v) * (jnp.cosh(2.0 * mu) * jnp.exp(v) + 1.0)
    return mean, var


def cosh(mu, v):
    """E = cosh(mu) e^(v/2); Var = (e^v - 1)(cosh(2 mu) e^v - 1) / 2, with
    cosh(2 mu) e^v - 1 = 2 sinh^2(mu) e^v + (e^v - 1)."""
    mean = jnp.cosh(mu) * jnp.exp(0.5 * v)
    grow = jnp.expm1(v)
    var = 0.5 * grow * (2.0 * jnp.square(jnp.sinh(mu)) * jnp.exp(v) + grow)
    return mean, var


def _excess_moments(mu, v, n: int) -> dict[int, Any]:
    """d_k = E[X^k] - mu^k for k = 0..n, by d_k = mu d_(k-1) + (k-1) v m_(k-2) (with the raw
    moments m_k = mu m_(k-1) + (k-1) v m_(k-2)).

    The recurrence never forms binomial coefficients (they overflow float32 for the specular
    exponents 25 and 50, whose variances need moments of degree 100). It is unrolled: a few hundred
    elementwise operations that XLA fuses into one loop are much faster on a CPU than a rolled
    loop over whole-frame arrays."""
    zero = jnp.zeros_like(mu + v)
    ds = {0: zero, 1: zero}
    m_prev2, m_prev = jnp.ones_like(zero), mu + zero
    d_prev = zero
    for k in range(2, n + 1):
        coef = (k - 1) * v
        d_k = mu * d_prev + coef * m_prev2
        m_k = mu * m_prev + coef * m_prev2
        ds[k] = d_k
        d_prev, m_prev2, m_prev = d_k, m_prev, m_k
    return ds


def integer_power(mu, v, n: int):
    """Gaussian moments of X^n (n >= 2): E = mu^n + d_n and Var = d_2n - 2 mu^n d_n - d_n^2,
    with d the excess moments; the leading mu^2n terms cancel analytically, not numerically."""
    ds = _excess_moments(mu, v, 2 * n)
    d_n, d_2n = ds[n], ds[2 * n]
    mu_n = lax.integer_pow(mu, n)
    mean = mu_n + d_n
    var = d_2n - 2.0 * mu_n * d_n - jnp.square(d_n)
    return mean, var


def square(mu, v):
    return jnp.square(mu) + v, 4.0 * jnp.square(mu) * v + 2.0 * jnp.square(v)


def one_minus_square(mu, v):
    mean, var = square(mu, v)
    return 1.0 - mean, var


def abs_(mu, v):
    """E = |mu| + delta, Var = v - 2 |mu| delta - delta^2, with
    delta = s sqrt(2/pi) e^(-mu^2/2v) - |mu| erfc(|mu| / (s sqrt 2)) (tiny far from 0)."""
    s = jnp.sqrt(v)
    a = jnp.abs(mu)
    delta = s * SQRT_2_OVER_PI * jnp.exp(-0.5 * jnp.square(mu) / v) - a * erfc(a / (s * SQRT2))
    return a + delta, v - 2.0 * a * delta - jnp.square(delta)


def sign(mu, v):
    """E = erf(mu / (s sqrt 2)); Var = 1 - E^2 = erfc(|z|)(2 - erfc(|z|))."""
    z = mu / (jnp.sqrt(v) * SQRT2)
    tail = erfc(jnp.abs(z))
    return erf(z), tail * (2.0 - tail)


def step(mu, v, strict: bool = False):
    """Bernoulli H(X): p = Phi(mu/s), Var = Phi(z) Phi(-z)."""
    z = mu / jnp.sqrt(v)
    p, q = normal_cdf(z), normal_sf(z)
    return p, p * q


def relu(m, v):
    """E[max(D, 0)] = m Phi + s phi, Var from the truncated moments without cancellation:
    m^2 Phi Q + v Phi - m s phi (1 - 2 Q) - v phi^2 (Q = 1 - Phi, at alpha = m / s)."""
    s = jnp.sqrt(v)
    # Beyond |alpha| = 40, Phi is 0 or 1 and phi is 0 in every float format: clipping keeps
    # alpha finite (m / s overflows float32 for m = 1e30, s = 1e-12), and the variance, written
    # as v times a function of alpha, has no m^2 Phi Q = inf * 0.
    alpha = jnp.clip(m / s, -40.0, 40.0)
    cdf, sf, pdf = normal_cdf(alpha), normal_sf(alpha), normal_pdf(alpha)
    mean = m * cdf + s * pdf
    var = v * (
        jnp.square(alpha) * cdf * sf + cdf - alpha * pdf * (1.0 - 2.0 * sf) - jnp.square(pdf)
    )
    return mean, var


def maximum(mu_a, v_a, mu_b, v_b, cov):
    """Clark (1961): max(A, B) = B + relu(A - B) for jointly Gaussian A, B (covariance cov), with
    Var = v_b + Var[relu(D)] + 2 (cov - v_b) Phi(alpha) (Stein's lemma for Cov(B, relu(D)))."""
    t2 = v_a + v_b - 2.0 * cov
    ok = t2 > 0
    t2s = jnp.where(ok, t2, 1.0)
    m = mu_a - mu_b
    r_mean, r_var = relu(m, t2s)
    cdf = normal_cdf(jnp.clip(m / jnp.sqrt(t2s), -40.0, 40.0))
    mean = jnp.where(ok, mu_b + r_mean, jnp.maximum(mu_a, mu_b))
    var = jnp.where(ok, v_b + r_var + 2.0 * (cov - v_b) * cdf, jnp.where(m > 0, v_a, v_b))
    return mean, var


def clip(mu, v, lo, hi):
    """X clipped to [lo, hi], from the moments of clip(X) - c about c = clip(mu) (nothing
    cancels whether mu is inside or far outside): with a, b the standardised bounds,
    E[clip - c] = (lo - c) Phi(a) + (hi - c) Q(b) + (mu - c) P_in + s (phi(a) - phi(b)),
    E[(clip - c)^2] = (lo - c)^2 Phi(a) + (hi - c)^2 Q(b)
                      + (mu - c)^2 P_in + 2 (mu - c) s (phi(a) - phi(b))
                      + v (P_in + a phi(a) - b phi(b))."""
    s = jnp.sqrt(v)
    c = jnp.clip(mu, lo, hi)
    # Standardised bounds beyond +-40 change nothing (Phi is 0 or 1, phi is 0) but would overflow
    # (1e30 / 1e-12 in float32) and give a * phi(a) = inf * 0.
    a = jnp.clip((lo - mu) / s, -40.0, 40.0)
    b = jnp.clip((hi - mu) / s, -40.0, 40.0)
    pa, qb = normal_cdf(a), normal_sf(b)
    fa, fb = normal_pdf(a), normal_pdf(b)
    p_in = normal_interval(a, b)
    # Infinite bounds contribute nothing (guard the inf * 0).
    finite_lo, finite_hi = jnp.isfinite(lo), jnp.isfinite(hi)
    dlo = jnp.where(finite_lo, lo - c, 0.0)
    dhi = jnp.where(finite_hi, hi - c, 0.0)
    afa = jnp.where(finite_lo, a * fa, 0.0)
    bfb = jnp.where(finite_hi, b * fb, 0.0)
    dm = mu - c
    first = s * (fa - fb)
    inner1 = dm * p_in + first  # E[(X - c) 1_in]
    inner2 = jnp.square(dm) * p_in + 2.0 * dm * first + v * (p_in + afa - bfb)  # E[(X - c)^2 1_in]
    # Where the interval is narrow against sigma those terms cancel (a kernel 1e8 wide over
    # [0, 1] loses every digit of v E[Z^2 1_in]; a mean 1e6 away adds dm^2 P_in): there the two
    # integrals over [lo, hi] come from Gauss-Legendre in x, with x - c formed from the bounds.
    narrow = (b - a) < 1.0
    n1, n2 = _narrow_interval_moments(
        jnp.where(narrow, a, 0.0), jnp.where(narrow, b, 1.0),
        jnp.where(narrow, lo - c, 0.0), jnp.where(narrow, hi - lo, 0.0),
    )
    e1 = dlo * pa + dhi * qb + jnp.where(narrow, n1, inner1)
    e2 = jnp.square(dlo) * pa + jnp.square(dhi) * qb + jnp.where(narrow, n2, inner2)
    return c + e1, e2 - jnp.square(e1)


def _narrow_interval_moments(a, b, lo_minus_c, width):
    """E[(X - c) 1{lo < X < hi}] and E[(X - c)^2 1{...}] for X = mu + s Z with standardised
    bounds a, b (0 <= b - a <= 1), by 8-point Gauss-Legendre over the interval (the integrands
    are entire there: the rule is exact to rounding)."""
    x, w = legendre_nodes(8)
    first = second = 0.0
    for xi, wi in zip(x.tolist(), w.tolist()):
        dens = (b - a) * wi * normal_pdf(a + (b - a) * xi)
        d = lo_minus_c + width * xi
        first = first + dens * d
        second = second + dens * jnp.square(d)
    return first, second


def erf_(mu, v):
    """E[erf(X)] = erf(mu / sqrt(1 + 2v)) exactly; Var = 4 Phi(h)(1 - Phi(h)) - 8 T(h, alpha) with
    h = sqrt(2) mu / sqrt(1 + 2v), alpha = 1 / sqrt(1 + 4v) (Owen's T, from the bivariate normal).
    For small v the series is used (the exact form cancels)."""
    scale = jnp.sqrt(1.0 + 2.0 * v)
    mean = erf(mu / scale)
    h = SQRT2 * mu / scale
    alpha = 1.0 / jnp.sqrt(1.0 + 4.0 * v)
    var_exact = 4.0 * normal_cdf(h) * normal_sf(h) - 8.0 * owen_t(h, alpha)
    _, var_series = _series.series_moments(jax.scipy.special.erf, mu, jnp.sqrt(v), _series.GAUSSIAN)
    small = v < 1e-3
    return mean, jnp.where(small, var_series, var_exact)


_TANH_SWITCH = 1.75
_ETA2 = np.pi**2 / 12.0  # eta(2)
_ETA4 = 7.0 * np.pi**4 / 720.0  # eta(4)


def tanh(mu, v):
    """tanh has no closed-form Gaussian integral. For sigma < 1.75: Gauss-Hermite with 24 nodes
    (tanh is analytic in a strip, so the rule converges fast while sigma is moderate). Above:
    tanh = sign + g with g odd and concentrated near 0, so with p the density of X and p^(k)
    its derivatives at 0, E[tanh] = erf(mu / (s sqrt 2)) - eta(2) p^(1) - (3/2) eta(4) p^(3) / 6
    + O(s^-7) and E[sech^2] = 2 p + (pi^2/12) p^(2) + (7 pi^4/120) p^(4) / 24 (the moments of
    tanh - sign and of sech^2 are values of the Dirichlet eta function). Error at most about
    4e-3 near the switch, under 1e-4 for sigma <= 1 and 2e-4 for sigma >= 3."""
    s = jnp.sqrt(v)
    z, w = hermite_nodes(24)
    s_gh = jnp.minimum(s, _TANH_SWITCH)
    vals = [jnp.tanh(mu + s_gh * zi) for zi in z.tolist()]
    gh_mean = sum(wi * val for wi, val in zip(w.tolist(), vals))
    gh_var = sum(wi * jnp.square(val - gh_mean) for wi, val in zip(w.tolist(), vals))
    s_as = jnp.maximum(s, _TANH_SWITCH)
    # Beyond |a| = 40 the density terms vanish; clipping keeps a^4 (and a^4 * pdf) finite: an
    # unclipped a^4 overflows for |mu| > 1e10 in float32, and that unused branch's NaN reaches
    # the gradient through the `where`.
    a = jnp.clip(mu / s_as, -40.0, 40.0)
    pdf = normal_pdf(a)
    he2, he3, he4 = a * a - 1.0, a**3 - 3.0 * a, a**4 - 6.0 * a * a + 3.0

    def p(k, he):  # k-th derivative of the density at 0
        return he * pdf / s_as ** (k + 1)

    as_mean = erf(a / SQRT2) - _ETA2 * p(1, a) - 1.5 * _ETA4 * p(3, he3) / 6.0
    sech2 = 2.0 * p(0, 1.0) + (np.pi**2 / 12.0) * p(2, he2) + (7.0 * np.pi**4 / 2880.0) * p(4, he4)
    as_var = 1.0 - sech2 - jnp.square(as_mean)
    small = s < _TANH_SWITCH
    return jnp.where(small, gh_mean, as_mean), jnp.maximum(jnp.where(small, gh_var, as_var), 0.0)


def logistic(mu, v):
    """logistic(x) = (1 + tanh(x / 2)) / 2."""
    mean, var = tanh(0.5 * mu, 0.25 * v)
    return 0.5 * (1.0 + mean), 0.25 * var


# ---------------------------------------------------------------------------------------------
# floor / fract / round / rem: piecewise-linear functions on the integer grid.
# Everything is computed in local coordinates: mu = n0 + r with n0 = floor(mu), r in [0, 1), so
# huge means (1e30 in float32) and means on an integer are handled exactly.

_WINDOW = 2  # intervals n0 - 2 .. n0 + 2 (the outermost extend to infinity): 8 sigma at 0.25
_SWITCH_SIGMA = 0.25  # below: exact sums over intervals; above: Fourier series
_FOURIER_TERMS = 5  # e^(-2 pi^2 k^2 sigma^2) < 4e-14 for k > 5 at sigma >= 0.25


def _interval_sums(r, s, window: int = _WINDOW, split=None):
    """For the intervals [k, k + 1) of X - n0 (k = -window .. window, the outermost ones
    extended to infinity), X = n0 + r + s Z: lists of k, P_k and E[Z 1_k]. One erfc per
    boundary, unrolled into elementwise code."""
    ks = list(range(-window, window + 1))
    if split is None:
        bounds = [(k - r) / s for k in range(-window + 1, window + 1)]  # inner boundaries
    else:  # r = shift + r1 with r1 exact: k - r = (k - shift) - r1 rounds once
        shift, r1 = split
        bounds = [((k - shift) - r1) / s for k in range(-window + 1, window + 1)]
    tails = [normal_tails(z) for z in bounds]
    pdfs = [normal_pdf(z) for z in bounds]
    zero, one = jnp.zeros_like(r), jnp.ones_like(r)
    probs, firsts = [], []
    for i in range(len(ks)):
        lo_inf, hi_inf = i == 0, i == len(ks) - 1
        cdf_a, sf_a = (zero, one) if lo_inf else tails[i - 1]
        cdf_b, sf_b = (one, zero) if hi_inf else tails[i]
        a = -jnp.inf * one if lo_inf else bounds[i - 1]
        b = jnp.inf * one if hi_inf else bounds[i]
        probs.append(interval_from_tails(cdf_a, sf_a, cdf_b, sf_b, a, b))
        pdf_a = zero if lo_inf else pdfs[i - 1]
        pdf_b = zero if hi_inf else pdfs[i]
        firsts.append(pdf_a - pdf_b)  # E[Z 1{a <= Z < b}]
    return ks, probs, firsts


def _window_sawtooth(r, s, offsets, window, split=None):
    """Moments of X - n0 - offset(floor(X) - n0) for X = n0 + r + s Z, where offset(k) is an
    exact integer per interval (0 on the central one): with D the offset, E = r - E[D] and
    Var = v - 2 s E[Z D] + Var[D], free of cancellation when the kernel is narrow."""
    ks, probs, firsts = _interval_sums(r, s, window, split)
    ds = [offsets(k) for k in ks]
    d_mean = sum(d * p for d, p in zip(ds, probs))
    d_var = jnp.maximum(sum(jnp.square(d - d_mean) * p for d, p in zip(ds, probs)), 0.0)
    zd = sum(d * f for d, f in zip(ds, firsts))
    return r - d_mean, jnp.square(s) - 2.0 * s * zd + d_var, d_mean, d_var


def _fourier(r, v, terms: int = _FOURIER_TERMS):
    """sin(2 pi k r), cos(2 pi k r) by the Chebyshev recurrence and the damping
    e^(-2 pi^2 k^2 v) = q^(k^2) by products, for k = 1..terms: two trig calls and one exp."""
    c1, s1 = jnp.cos(2.0 * np.pi * r), jnp.sin(2.0 * np.pi * r)
    q = jnp.exp(-2.0 * np.pi**2 * v)
    sines, cosines, damps = [s1], [c1], [q]
    q2 = jnp.square(q)
    step = q * q2  # q^(2k + 1) from k = 1
    for _ in range(terms - 1):
        sines.append(sines[-1] * c1 + cosines[-1] * s1)
        cosines.append(cosines[-1] * c1 - sines[-2] * s1)
        damps.append(damps[-1] * step)  # q^((k+1)^2) = q^(k^2) q^(2k + 1)
        step = step * q2
    return sines, cosines, damps


def floor_fract(mu, v):
    """Moments of floor(X) and fract(X) = X - floor(X) for X ~ N(mu, v).

    Returns `(floor_mean, floor_var, fract_mean, fract_var)`.

    Small sigma: exact sums over the nearby intervals; with K = floor(X) - n0 and Z the
    standardised X, Var[fract] = v - 2 s E[Z K] + Var[K].
    Large sigma: the Fourier series of fract, and Var[floor] = Var[fract] + v (2 S - 1) with
    S = sum_n pdf_X(n) = 1 + 2 sum_k cos(2 pi k r) e^(-2 pi^2 k^2 v) (Stein's lemma gives
    Cov(X, fract X) = v (1 - S)).

    The distances to the jumps come from r1 = mu - round(mu), which is exact: r = mu - floor(mu)
    rounds for small negative means (-1e-30 + 1 = 1), losing the distance to the jump at 0."""
    n0 = jnp.floor(mu)
    split = _split(mu, n0)
    r = split[0] + split[1]
    s = jnp.sqrt(v)
    # Small-sigma branch (evaluated at a clamped sigma so that both branches stay finite).
    s_small = jnp.minimum(s, _SWITCH_SIGMA)
    fract_mean_a, fract_var_a, k_mean, k_var = _window_sawtooth(
        r, s_small, lambda k: k, _WINDOW, split
    )
    # Large-sigma branch.
    v_large = jnp.maximum(v, _SWITCH_SIGMA**2)
    sines, cosines, damps = _fourier(r, v_large)
    sin_terms = [sn * d / (np.pi * k) for k, (sn, d) in enumerate(zip(sines, damps), 1)]
    cos_terms = [cs * d for cs, d in zip(cosines, damps)]
    fract_mean_b = 0.5 - sum(sin_terms)
    second = 1.0 / 3.0 + sum(
        ct / (np.pi**2 * k * k) - st for k, (ct, st) in enumerate(zip(cos_terms, sin_terms), 1)
    )
    fract_var_b = second - jnp.square(fract_mean_b)
    density_sum = 1.0 + 2.0 * sum(cos_terms)
    large = s >= _SWITCH_SIGMA
    fract_mean = jnp.where(large, fract_mean_b, fract_mean_a)
    fract_var = jnp.maximum(jnp.where(large, fract_var_b, fract_var_a), 0.0)
    floor_mean = n0 + jnp.where(large, r - fract_mean_b, k_mean)
    floor_var_b = fract_var_b + v_large * (2.0 * density_sum - 1.0)
    floor_var = jnp.maximum(jnp.where(large, floor_var_b, k_var), 0.0)
    return floor_mean, floor_var, fract_mean, fract_var


def _split(mu, n0):
    """(shift, r1) with mu - n0 = shift + r1: shift = round(mu) - n0 an exact small integer and
    r1 = mu - round(mu) exact (|r1| <= 1/2)."""
    n1 = jnp.round(mu)
    return n1 - n0, mu - n1


def floor(mu, v):
    m, var, _, _ = floor_fract(mu, v)
    return m, var


def fract(mu, v):
    _, _, m, var = floor_fract(mu, v)
    return m, var


def ceil(mu, v):
    m, var = floor(-mu, v)
    return -m, var


def round_(mu, v):
    """round(x) = floor(x + 1/2) almost everywhere (ties have probability zero)."""
    return floor(mu + 0.5, v)


def truncated_remainder(mu, v, c):
    """C's fmod: rem(x, c) = |c| (y - trunc(y)) with y = x / |c|; on [n, n + 1) the offset is
    trunc = n + 1{n < 0}, so rem is continuous through 0 (rem(x, c) = x for |x| < |c|).

    Exact for sigma / |c| < 1 (sums over the 17 nearest intervals); for wider kernels the mean is
    exact (|c| (E[fract] - P(y < 0))) and the covariance of fract(y) and the sign is neglected in
    the variance."""
    c = jnp.abs(c)
    mu_y, v_y = mu / c, v / jnp.square(c)
    s_y = jnp.sqrt(v_y)
    n0 = jnp.floor(mu_y)
    split = _split(mu_y, n0)  # exact distances to the jumps (see floor_fract)
    r = split[0] + split[1]
    s_w = jnp.minimum(s_y, 1.0)
    centre = n0 + (n0 < 0)

    def offsets(k):
        n = n0 + k
        return (n + (n < 0)) - centre

    w_mean, w_var, _, _ = _window_sawtooth(r, s_w, offsets, 8, split)
    narrow_mean = w_mean + n0 - centre
    f_mean, f_var = fract(mu_y, v_y)
    p_neg = normal_cdf(-mu_y / s_y)
    wide_mean = f_mean - p_neg
    wide_var = f_var + p_neg * normal_sf(-mu_y / s_y)
    narrow = s_y < 1.0
    mean = jnp.where(narrow, narrow_mean, wide_mean)
    var = jnp.where(narrow, w_var, wide_var)
    return c * mean, jnp.square(c) * jnp.maximum(var, 0.0)


def remainder(mu, v, c):
    """Python's x % c = c fract(x / c) (the result has the sign of c)."""
    m, var = fract(mu / c, v / jnp.square(c))
    return c * m, jnp.square(c) * var


# ---------------------------------------------------------------------------------------------
# Mixtures and Bernoulli logic.


def mixture(p, m0, v0, m1, v1):
    """X = B ? X1 : X0 with B ~ Bernoulli(p): E = m0 + p (m1 - m0),
    Var = (1 - p) v0 + p v1 + p (1 - p) (m1 - m0)^2."""
    diff = m1 - m0
    mean = m0 + p * diff
    # (p diff)((1 - p) diff), not p (1 - p) diff^2: a certain branch (p = 0) with a huge
    # difference (2e30 in float32) gives 0, not 0 * inf.
    var = (1.0 - p) * v0 + p * v1 + (p * diff) * ((1.0 - p) * diff)
    return mean, var


def bernoulli_var(p):
    return p * (1.0 - p)


