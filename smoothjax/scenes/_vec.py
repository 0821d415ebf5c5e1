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


def select(cond: Any, a: Vec3, b: Vec3) -> Vec3:
    """`jnp.where(cond, a_i, b_i)` per component (`cond` a boolean array)."""
    return (jnp.where(cond, a[0], b[0]), jnp.where(cond, a[1], b[1]), jnp.where(cond, a[2], b[2]))
