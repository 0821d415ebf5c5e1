"""Numerically careful special functions shared by the rules.

Everything is written for float32 first (D14): tails through `erfc` rather than `1 - erf`,
intervals of the normal distribution without cancellation, and `where`s that keep gradients finite.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import erf, erfc

SQRT2 = float(np.sqrt(2.0))
SQRT3 = float(np.sqrt(3.0))
SQRT6 = float(np.sqrt(6.0))
INV_SQRT_2PI = float(1.0 / np.sqrt(2.0 * np.pi))
SQRT_2_OVER_PI = float(np.sqrt(2.0 / np.pi))


def normal_cdf(z: Any) -> Any:
    """Phi(z), accurate in both tails."""
    return 0.5 * erfc(-z / SQRT2)


def normal_sf(z: Any) -> Any:
    """1 - Phi(z), accurate in the upper tail."""
    return 0.5 * erfc(z / SQRT2)


def normal_pdf(z: Any) -> Any:
    return INV_SQRT_2PI * jnp.exp(-0.5 * jnp.square(z))


def normal_interval(a: Any, b: Any) -> Any:
    """P(a <= Z < b) for a standard normal Z and a <= b, without cancellation in the tails."""
    upper = normal_sf(a) - normal_sf(b)  # good when both are positive
    lower = normal_cdf(b) - normal_cdf(a)  # good when both are negative
    middle = 1.0 - normal_cdf(a) - normal_sf(b)  # good when a < 0 < b
    return jnp.maximum(jnp.where(a >= 0, upper, jnp.where(b <= 0, lower, middle)), 0.0)


def safe_div(num: Any, den: Any, fallback: Any = 0.0) -> Any:
    """num / den, with `fallback` where den is 0 (and finite gradients there)."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)


def safe_sqrt(x: Any) -> Any:
    """sqrt(max(x, 0)) with a finite gradient at 0."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def tiny(dtype: Any) -> float:
    return float(jnp.finfo(dtype).tiny)


def eps(dtype: Any) -> float:
    return float(jnp.finfo(dtype).eps)


@lru_cache(maxsize=None)
def hermite_nodes(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Hermite nodes and weights for E[g(Z)], Z ~ N(0, 1): sum_i w_i g(z_i)."""
    z, w = np.polynomial.hermite_e.hermegauss(k)
    return z, w / w.sum()


@lru_cache(maxsize=None)
def legendre_nodes(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (x + 1.0), 0.5 * w


def owen_t(h: Any, a: Any, order: int = 16) -> Any:
    """Owen's T function T(h, a) = 1/(2 pi) int_0^a exp(-h^2 (1 + x^2) / 2) / (1 + x^2) dx, for
    0 <= a <= 1, by Gauss-Legendre quadrature (the integrand is smooth and bounded there),
    unrolled so that XLA:CPU fuses it into elementwise code."""
    x, w = legendre_nodes(order)
    half_h2 = -0.5 * jnp.square(h)
    total = 0.0
    for xi, wi in zip(x.tolist(), w.tolist()):
        one_plus = 1.0 + jnp.square(a * xi)
        total = total + wi * jnp.exp(half_h2 * one_plus) / one_plus
    return a * total / (2.0 * np.pi)


def normal_tails(z: Any) -> tuple[Any, Any]:
    """(Phi(z), 1 - Phi(z)) with one erfc: the smaller of the two is the accurate tail."""
    tail = 0.5 * erfc(jnp.abs(z) / SQRT2)
    below = z < 0
    return jnp.where(below, tail, 1.0 - tail), jnp.where(below, 1.0 - tail, tail)


def interval_from_tails(cdf_a: Any, sf_a: Any, cdf_b: Any, sf_b: Any, a: Any, b: Any) -> Any:
    """P(a <= Z < b) from the tails at both ends, choosing the form without cancellation."""
    upper = sf_a - sf_b
    lower = cdf_b - cdf_a
    middle = 1.0 - cdf_a - sf_b
    return jnp.maximum(jnp.where(a >= 0, upper, jnp.where(b <= 0, lower, middle)), 0.0)


__all__ = [
    "erf",
    "erfc",
    "normal_cdf",
    "normal_sf",
    "normal_pdf",
    "normal_interval",
    "safe_div",
    "safe_sqrt",
    "hermite_nodes",
    "owen_t",
]
