"""Small-width expansions of E[f(mu + w T)] and Var[f(mu + w T)] for a symmetric unit kernel T.

Closed forms of smoothed functions often subtract nearly equal numbers when the kernel is narrow
(an antiderivative difference over a tiny interval, or E[f^2] - E[f]^2). Below a threshold the rules
switch to these Taylor expansions, whose derivatives come from nested `jax.jvp` of the plain
function, so any elementwise function gets them for free.

With m2 = E[T^2] and m4 = E[T^4]:
    E   = f + f'' m2 w^2 / 2 + f'''' m4 w^4 / 24
    Var = f'^2 m2 w^2 + w^4 (f''^2 (m4 - m2^2) / 4 + f' f''' m4 / 3)
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

# (m2, m4) of the unit kernels whose scale w gives variance m2 w^2.
GAUSSIAN = (1.0, 3.0)  # w = sigma
BOX = (1.0 / 3.0, 1.0 / 5.0)  # w = half-width r
TENT = (1.0 / 6.0, 1.0 / 15.0)  # w = half-width


def derivatives(f: Callable[[Any], Any], x: Any, order: int) -> list[Any]:
    """[f(x), f'(x), ..., f^(order)(x)] for an elementwise f, by nested forward mode."""
    out = [f]
    for _ in range(order):
        prev = out[-1]
        out.append(lambda y, prev=prev: jax.jvp(prev, (y,), (jnp.ones_like(y),))[1])
    return [g(x) for g in out]


def series_moments(
    f: Callable[[Any], Any], mu: Any, w: Any, kernel: tuple[float, float]
) -> tuple[Any, Any]:
    m2, m4 = kernel
    f0, f1, f2, f3, f4 = derivatives(f, mu, 4)
    w2 = jnp.square(w)
    # Derivatives times powers of w before squaring: f'^2 w^2 as (f' w)^2, so that a steep
    # function at a narrow kernel (f' = 2.6e23 for exp(50 x) at x = 1, w = 1e-12, in float32)
    # gives its representable variance instead of inf * w^2 or inf * 0.
    a1, a2, a3 = f1 * w, f2 * w2, (f3 * w2) * w
    mean = f0 + a2 * (m2 / 2) + (f4 * w2) * w2 * (m4 / 24)
    var = jnp.square(a1) * m2 + jnp.square(a2) * ((m4 - m2 * m2) / 4) + a1 * a3 * (m4 / 3)
    return mean, jnp.maximum(var, 0.0)
