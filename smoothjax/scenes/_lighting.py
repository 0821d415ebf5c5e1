"""The lighting terms shared by the shaders (`original-system.md` section 1.1).

LN = max(L . N, 0); R = 2 LN N - L (built from the clamped LN); spec = [LN > 0] max(R . V, 0)^p,
with or without the gate depending on the shader. Where every operand is a Python constant (the
plane without parallax has a constant normal) the terms are folded to Python floats, as the
original's expression compiler folds constants.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from ._vec import Vec3, dot, scale, sub


def _is_const(v: Any) -> bool:
    return isinstance(v, (int, float))


def max0(v: Any) -> Any:
    """max(v, 0) (`jnp.maximum`; a Python max on constants).

    !!! Example
        ```python
        max0(jnp.float32(-1.0))  # 0.0
        ```
    """
    return max(float(v), 0.0) if _is_const(v) else jnp.maximum(v, 0.0)


def diffuse(L: Vec3, N: Vec3) -> Any:
    """LN = max(L . N, 0).

    !!! Example
        ```python
        diffuse(LIGHT, (0.0, 0.0, 1.0))  # 0.7603
        ```
    """
    return max0(dot(L, N))


def reflect(ln: Any, N: Vec3, L: Vec3) -> Vec3:
    """R = 2 ln N - L.

    !!! Example
        ```python
        R = reflect(diffuse(L, N), N, L)
        ```
    """
    return sub(scale(N, 2.0 * ln), L)


def gate(ln: Any) -> Any:
    """[ln > 0] as a float (1.0 or 0.0).

    !!! Example
        ```python
        gate(0.76)  # 1.0
        ```
    """
    if _is_const(ln):
        return 1.0 if ln > 0 else 0.0
    return (ln > 0.0).astype(ln.dtype)


def specular(R: Vec3, V: Vec3, power: int, ln: Any = None) -> Any:
    """max(R . V, 0)^power, times [ln > 0] when `ln` is given.

    **Arguments:**

    - `R`: the reflected light direction; `V`: the unit viewer direction.
    - `power`: the integer specular exponent (25 or 50 in the benchmark).
    - `ln`: the clamped L . N for the gate, or None for no gate.

    **Returns:** the scalar specular intensity (added to every colour channel).

    !!! Example
        ```python
        spec = specular(R, s.V, 25, ln)
        ```
    """
    base = max0(dot(R, V)) ** power
    if ln is None:
        return base
    g = gate(ln)
    if _is_const(g):
        return base if g == 1.0 else 0.0
    return g * base


__all__ = ["diffuse", "gate", "max0", "reflect", "specular"]
