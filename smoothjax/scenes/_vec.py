"""Elementwise 3-vector helpers: a vector is a Python tuple of three arrays (or floats).

Scenes never stack traced values into one array (`jnp.stack` would make XLA:CPU recompute the
whole shader once per output element, and the smoothing transform sees every component as its own
node this way). Every helper here is plain arithmetic on the components.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

Vec3 = tuple[Any, Any, Any]


def add(a: Vec3, b: Vec3) -> Vec3:
    """Componentwise a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec3, b: Vec3) -> Vec3:
    """Componentwise a - b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec3, s: Any) -> Vec3:
    """Every component of `a` times the scalar (or array) `s`."""
    return (a[0] * s, a[1] * s, a[2] * s)


def mul(a: Vec3, b: Vec3) -> Vec3:
    """Componentwise product."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


def dot(a: Vec3, b: Vec3) -> Any:
    """sum_i a_i b_i, written as two adds (no dot_general)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def length(a: Vec3) -> Any:
    """sqrt(a . a)."""
    return jnp.sqrt(dot(a, a))


def normalize(a: Vec3) -> Vec3:
    """a / |a|, as the original's DSL builds it (a divide by the square root of the dot product)."""
    n = length(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def cross(a: Vec3, b: Vec3) -> Vec3:
    """The cross product a x b."""
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def lerp(c1: Vec3, c2: Vec3, w: Any) -> Vec3:
    """c1 w + c2 (1 - w), componentwise (the original's argument order)."""
    return (
        c1[0] * w + c2[0] * (1.0 - w),
        c1[1] * w + c2[1] * (1.0 - w),
        c1[2] * w + c2[2] * (1.0 - w),
    )


def mod(x: Any, c: float) -> Any:
    """The original's positive modulo x mod c (result in [0, c)), as `jnp.remainder` with the
    divisor given in x's dtype (so no float64 constant appears when x64 is on); the smoothing
    transform recognises it as c fract(x / c).

    !!! Example
        ```python
        mod(jnp.float32(-1.0), 20.0)  # 19.0
        ```
    """
    return jnp.remainder(x, jnp.asarray(c, jnp.result_type(x)))


def fract(x: Any) -> Any:
    """fract(x) = x - floor(x), written `x mod 1`.

    !!! Example
        ```python
        fract(jnp.float32(-0.25))  # 0.75
        ```
    """
    return mod(x, 1.0)


def where(cond: Any, a: Any, b: Any, dtype: Any) -> Any:
    """`jnp.where(cond, a, b)` with Python-number branches made `dtype` constants (no float64
    constants under x64); equal constants fold to the constant.

    !!! Example
        ```python
        where(x > 0, 1.0, 0.27, jnp.float32)
        ```
    """
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and a == b:
        return a
    if isinstance(a, (int, float)):
        a = jnp.asarray(a, dtype)
    if isinstance(b, (int, float)):
        b = jnp.asarray(b, dtype)
    return jnp.where(cond, a, b)


def select(cond: Any, a: Vec3, b: Vec3) -> Vec3:
    """`jnp.where(cond, a_i, b_i)` per component (`cond` a boolean array)."""
    return (jnp.where(cond, a[0], b[0]), jnp.where(cond, a[1], b[1]), jnp.where(cond, a[2], b[2]))
