"""Vectorisable float32 sine and cosine for the inside of the Gabor noise.

On XLA:CPU `jnp.sin` and `jnp.cos` lower to scalar libm calls (about 5 ns an element, see
`cpu-performance.md`), and the Gabor noise takes three of them per impulse, ~180 impulses per
pixel. These polynomial versions vectorise (about 12 to 20 flops) and are accurate to about 6e-7
absolute (float32 evaluation; the polynomials themselves are within 3e-9 on [-pi, pi]), far
below anything a render can show. They are used **only** inside the Gabor noise, which the
smoothing transform sees as one node; scenes call `jnp.sin` and `jnp.cos`, so that the transform
sees (and smooths) every sine.

The coefficients are near-minimax fits (Lawson's iteration on Chebyshev nodes, made for this
module) of cos r and sin r on [-pi, pi], as polynomials in r^2.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

_COS = (1.0, -0.5, 0.0416666641831398, -0.0013888869434595108, 2.4800714527373202e-05,
        -2.753699561708345e-07, 2.0618116103321427e-09, -9.759489223715168e-12)
_SIN = (1.0, -0.166666641831398, 0.00833331048488617, -0.0001984015543712303,
        2.752945192696643e-06, -2.4676946708268588e-08, 1.3451406655207165e-10)
# 2 pi split in two float32 pieces (Cody-Waite), so x - q 2 pi stays accurate for large q.
_TWO_PI_HI = 6.28125
_TWO_PI_LO = 0.0019353071795864769
_INV_TWO_PI = 0.15915494309189535
_TWO_PI = 6.283185307179586


def _horner(z: Any, coefs: tuple[float, ...]) -> Any:
    acc = coefs[-1]
    for c in coefs[-2::-1]:
        acc = acc * z + c
    return acc


def cos_reduced(r: Any) -> Any:
    """cos r for |r| <= pi (even polynomial of degree 14).

    !!! Example
        ```python
        cos_reduced(jnp.float32(3.0))  # -0.9899925
        ```
    """
    return _horner(r * r, _COS)


def sin_reduced(r: Any) -> Any:
    """sin r for |r| <= pi (odd polynomial of degree 13).

    !!! Example
        ```python
        sin_reduced(jnp.float32(1.0))  # 0.84147096
        ```
    """
    return r * _horner(r * r, _SIN)


def fast_cos(x: Any) -> Any:
    """cos x: reduction to [-pi, pi] by the nearest multiple of 2 pi, then `cos_reduced`.

    **Arguments:** `x`: a float32 array (accurate to about 6e-7 for |x| <= 1e4).

    **Returns:** cos x.

    !!! Example
        ```python
        fast_cos(jnp.float32(10.0))  # -0.8390715
        ```
    """
    q = jnp.round(x * _INV_TWO_PI)
    r = (x - q * _TWO_PI_HI) - q * _TWO_PI_LO
    return cos_reduced(r)


def fast_sincos_turns(u: Any) -> tuple[Any, Any]:
    """(sin 2 pi u, cos 2 pi u), reduced exactly in turns (u - round(u) is exact in float32).

    **Arguments:** `u`: a float32 array (for example a uniform in [0, 1]).

    **Returns:** `(sin 2 pi u, cos 2 pi u)`.

    !!! Example
        ```python
        fast_sincos_turns(jnp.float32(0.25))  # (1, 0)
        ```
    """
    r = (u - jnp.round(u)) * _TWO_PI
    return sin_reduced(r), cos_reduced(r)
