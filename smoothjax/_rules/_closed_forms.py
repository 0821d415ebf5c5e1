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
    SQRT_2_OVER_PI,
    erf,
    erfc,
    normal_cdf,
    normal_interval,
    normal_pdf,
    normal_sf,
    owen_t,
    safe_div,
)
from . import _series


def sin(mu, v):
    """E = sin(mu) e^(-v/2); Var = (1 - e^-v)(1 + cos(2 mu) e^-v) / 2."""
    damp = jnp.exp(-0.5 * v)
    mean = jnp.sin(mu) * damp
    var = -0.5 * jnp.expm1(-v) * (1.0 + jnp.cos(2.0 * mu) * jnp.square(damp))
    return mean, var


def cos(mu, v):
    """E = cos(mu) e^(-v/2); Var = (1 - e^-v)(1 - cos(2 mu) e^-v) / 2."""
    damp = jnp.exp(-0.5 * v)
    mean = jnp.cos(mu) * damp
    var = -0.5 * jnp.expm1(-v) * (1.0 - jnp.cos(2.0 * mu) * jnp.square(damp))
    return mean, var


def _exp_var(mu, v):
    # exp(2 mu + v) (e^v - 1), summed in the exponent so that inf * 0 never happens.
    return jnp.exp(2.0 * mu + v + jnp.log(jnp.expm1(v)))


def exp(mu, v):
    return jnp.exp(mu + 0.5 * v), _exp_var(mu, v)


def expm1(mu, v):
    return jnp.expm1(mu + 0.5 * v), _exp_var(mu, v)


def exp2(mu, v):
    ln2 = float(np.log(2.0))
    return exp(mu * ln2, v * ln2 * ln2)


def sinh(mu, v):
    """E = sinh(mu) e^(v/2); Var = (e^v - 1)(cosh(2 mu) e^v + 1) / 2."""
    mean = jnp.sinh(mu) * jnp.exp(0.5 * v)
    var = 0.5 * jnp.expm1(v) * (jnp.cosh(2.0 * mu) * jnp.exp(v) + 1.0)
    return mean, var


def cosh(mu, v):
    """E = cosh(mu) e^(v/2); Var = (e^v - 1)(cosh(2 mu) e^v - 1) / 2."""
    mean = jnp.cosh(mu) * jnp.exp(0.5 * v)
    var = 0.5 * jnp.expm1(v) * (jnp.cosh(2.0 * mu) * jnp.exp(v) - 1.0)
    return mean, var


def _excess_moments(mu, v, n: int):
    """d_k = E[X^k] - mu^k for k = 0..n, by d_k = mu d_(k-1) + (k-1) v m_(k-2).

    The recurrence never forms binomial coefficients (they overflow float32 for the specular
    exponents 25 and 50, whose variances need moments of degree 100)."""
    zero = jnp.zeros_like(mu + v)
    if n <= 24:
        ds, ms = [zero, zero], [jnp.ones_like(zero), mu + zero]
        for k in range(2, n + 1):
            ds.append(mu * ds[-1] + (k - 1) * v * ms[-2])
            ms.append(mu * ms[-1] + (k - 1) * v * ms[-2])
        return ds
    # Long recurrences run in a loop to keep the traced program small.
    def body(k, state):
        d_prev, m_prev, m_prev2, d_store = state
        kf = k.astype(zero.dtype)
        d = mu * d_prev + (kf - 1) * v * m_prev2
        m = mu * m_prev + (kf - 1) * v * m_prev2
        d_store = d_store.at[k].set(d)
        return d, m, m_prev, d_store

    store = jnp.zeros((n + 1,) + jnp.shape(zero), zero.dtype)
    state = (zero, mu + zero, jnp.ones_like(zero), store)
    _, _, _, store = lax.fori_loop(2, n + 1, body, state)
    return store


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
    alpha = m / s
    cdf, sf, pdf = normal_cdf(alpha), normal_sf(alpha), normal_pdf(alpha)
    mean = m * cdf + s * pdf
    var = jnp.square(m) * cdf * sf + v * cdf - m * s * pdf * (1.0 - 2.0 * sf) - v * jnp.square(pdf)
    return mean, var


def maximum(mu_a, v_a, mu_b, v_b, cov):
    """Clark (1961): max(A, B) = B + relu(A - B) for jointly Gaussian A, B (covariance cov), with
    Var = v_b + Var[relu(D)] + 2 (cov - v_b) Phi(alpha) (Stein's lemma for Cov(B, relu(D)))."""
    t2 = v_a + v_b - 2.0 * cov
    ok = t2 > 0
    t2s = jnp.where(ok, t2, 1.0)
    m = mu_a - mu_b
    r_mean, r_var = relu(m, t2s)
    cdf = normal_cdf(m / jnp.sqrt(t2s))
    mean = jnp.where(ok, mu_b + r_mean, jnp.maximum(mu_a, mu_b))
    var = jnp.where(ok, v_b + r_var + 2.0 * (cov - v_b) * cdf, jnp.where(m > 0, v_a, v_b))
    return mean, var


def clip(mu, v, lo, hi):
    """X clipped to [lo, hi], from moments of clip(X) - mu (no mu^2 to cancel):
    e1 = (lo - mu) Phi(a) + (hi - mu) Q(b) + s (phi(a) - phi(b)),
    e2 = (lo - mu)^2 Phi(a) + (hi - mu)^2 Q(b) + v (P(a<Z<b) + a phi(a) - b phi(b))."""
    s = jnp.sqrt(v)
    a, b = (lo - mu) / s, (hi - mu) / s
    pa, qb = normal_cdf(a), normal_sf(b)
    fa, fb = normal_pdf(a), normal_pdf(b)
    inside = normal_interval(a, b)
    # a phi(a) -> 0 as a -> -inf; guard the inf * 0 of an infinite bound.
    afa = jnp.where(jnp.isfinite(a), a * fa, 0.0)
    bfb = jnp.where(jnp.isfinite(b), b * fb, 0.0)
    lo_term = jnp.where(jnp.isfinite(lo), (lo - mu) * pa, 0.0)
    hi_term = jnp.where(jnp.isfinite(hi), (hi - mu) * qb, 0.0)
    lo_sq = jnp.where(jnp.isfinite(lo), jnp.square(lo - mu) * pa, 0.0)
    hi_sq = jnp.where(jnp.isfinite(hi), jnp.square(hi - mu) * qb, 0.0)
    e1 = lo_term + hi_term + s * (fa - fb)
    e2 = lo_sq + hi_sq + v * (inside + afa - bfb)
    return mu + e1, e2 - jnp.square(e1)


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


# ---------------------------------------------------------------------------------------------
# floor / fract / round / rem: piecewise-linear functions on the integer grid.
# Everything is computed in local coordinates: mu = n0 + r with n0 = floor(mu), r in [0, 1), so
# huge means (1e30 in float32) and means on an integer are handled exactly.

_WINDOW = 3  # intervals n0 - 3 .. n0 + 3 (the outermost ones extend to infinity)
_SWITCH_SIGMA = 0.25  # below: exact sums over intervals; above: Fourier series
_FOURIER_TERMS = 6


def _interval_sums(r, s, window: int = _WINDOW):
    """P_k, E[Z 1_k] over the intervals [k, k + 1) of X - n0 (k = -window .. window)."""
    ks = jnp.arange(-window, window + 1, dtype=r.dtype)
    shape = (-1,) + (1,) * jnp.ndim(r)
    ks = ks.reshape(shape)
    a = (ks - r) / s
    b = (ks + 1.0 - r) / s
    a = a.at[0].set(-jnp.inf)
    b = b.at[-1].set(jnp.inf)
    prob = normal_interval(a, b)
    pdf_a = jnp.where(jnp.isfinite(a), normal_pdf(a), 0.0)
    pdf_b = jnp.where(jnp.isfinite(b), normal_pdf(b), 0.0)
    first = pdf_a - pdf_b  # E[Z 1{a <= Z < b}]
    return ks, prob, first


def floor_fract(mu, v):
    """Moments of floor(X) and fract(X) = X - floor(X) for X ~ N(mu, v).

    Returns `(floor_mean, floor_var, fract_mean, fract_var)`.

    Small sigma: exact sums over the nearby intervals; with K = floor(X) - n0 and Z the
    standardised X, Var[fract] = v - 2 s E[Z K] + Var[K].
    Large sigma: the Fourier series of fract, and Var[floor] = Var[fract] + v (2 S - 1) with
    S = sum_n pdf_X(n) = 1 + 2 sum_k cos(2 pi k r) e^(-2 pi^2 k^2 v) (Stein's lemma gives
    Cov(X, fract X) = v (1 - S))."""
    n0 = jnp.floor(mu)
    r = mu - n0
    s = jnp.sqrt(v)
    # Small-sigma branch (evaluated at a clamped sigma so that both branches stay finite).
    s_small = jnp.minimum(s, _SWITCH_SIGMA)
    ks, prob, first = _interval_sums(r, s_small)
    k_mean = jnp.sum(ks * prob, axis=0)
    k_var = jnp.maximum(jnp.sum(jnp.square(ks) * prob, axis=0) - jnp.square(k_mean), 0.0)
    zk = jnp.sum(ks * first, axis=0)
    fract_mean_a = r - k_mean
    fract_var_a = jnp.square(s_small) - 2.0 * s_small * zk + k_var
    # Large-sigma branch.
    v_large = jnp.maximum(v, _SWITCH_SIGMA**2)
    ks_f = jnp.arange(1, _FOURIER_TERMS + 1, dtype=r.dtype).reshape((-1,) + (1,) * jnp.ndim(r))
    angle = 2.0 * np.pi * ks_f * r
    damp = jnp.exp(-2.0 * np.pi**2 * jnp.square(ks_f) * v_large)
    sin_terms = jnp.sin(angle) * damp / (np.pi * ks_f)
    cos_terms = jnp.cos(angle) * damp
    fract_mean_b = 0.5 - jnp.sum(sin_terms, axis=0)
    second = 1.0 / 3.0 + jnp.sum(cos_terms / (np.pi**2 * jnp.square(ks_f)) - sin_terms, axis=0)
    fract_var_b = second - jnp.square(fract_mean_b)
    density_sum = 1.0 + 2.0 * jnp.sum(cos_terms, axis=0)
    large = s >= _SWITCH_SIGMA
    fract_mean = jnp.where(large, fract_mean_b, fract_mean_a)
    fract_var = jnp.maximum(jnp.where(large, fract_var_b, fract_var_a), 0.0)
    floor_mean = n0 + jnp.where(large, r - fract_mean_b, k_mean)
    floor_var_b = fract_var_b + v_large * (2.0 * density_sum - 1.0)
    floor_var = jnp.maximum(jnp.where(large, floor_var_b, k_var), 0.0)
    return floor_mean, floor_var, fract_mean, fract_var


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
    """C's fmod, rem(x, c) = |c| (fract(x / |c|) - 1{x < 0}) almost everywhere.

    Mean exact. Variance exact for sigma / |c| < 1 (sums over the nearby intervals, which know the
    sign of each); for wider kernels the covariance of fract and the sign is neglected."""
    c = jnp.abs(c)
    mu_y, v_y = mu / c, v / jnp.square(c)
    s_y = jnp.sqrt(v_y)
    f_mean, f_var = fract(mu_y, v_y)
    p_neg = normal_cdf(-mu_y / s_y)
    # Windowed E[fract(Y) 1{Y < 0}].
    window = 8
    n0 = jnp.floor(mu_y)
    r = mu_y - n0
    s_w = jnp.minimum(s_y, 1.0)
    ks, prob, first = _interval_sums(r, s_w, window)
    negative = (n0 + ks) < 0
    # On [k, k + 1): fract = r + s Z - k.
    part = (r - ks) * prob + s_w * first
    e_fract_neg = jnp.sum(jnp.where(negative, part, 0.0), axis=0)
    cov = jnp.where(s_y < 1.0, e_fract_neg - f_mean * p_neg, 0.0)
    mean = c * (f_mean - p_neg)
    var = jnp.square(c) * (f_var + p_neg * normal_sf(-mu_y / s_y) - 2.0 * cov)
    return mean, var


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
    var = (1.0 - p) * v0 + p * v1 + p * (1.0 - p) * jnp.square(diff)
    return mean, var


def bernoulli_var(p):
    return p * (1.0 - p)


