"""Parallax / normal mapping on the plane (`original-system.md` section 4.5).

A height field h(u, v) with gradient (h_u, h_v) tilts the shading normal and shifts the texture
coordinates along the view direction. On the plane (T = (1, 0, 0), B = (0, 1, 0), N = (0, 0, 1))
the general construction (N' = T x B - h_u (n x B) - h_v (T x n), M = [T | B | N0]^-1,
k = h (M N')_z) reduces exactly to

    n' = normalize(h_u, h_v, 1),   u' = u + h V_x,   v' = v + h V_y,

(the normal tilts by +grad h, as in the original), which is what this module computes.

Height fields:

- `none`: no change.
- `bumps` (the original code's "spheres", the paper's spherical bumps): with a = 2 fract(u/2) - 1
  and b = 2 fract(v/2) - 1 (period 2), h^2 = 1 - a^2 - b^2, h = sqrt(max(h^2, 1e-5)) and
  valid = [h^2 > 0]; (h_u, h_v) = valid (-a/h, -b/h). This is the **analytically correct
  gradient** of the height field h (decision D2): the original code uses h^-1/2 where the true
  derivative has h^-1 (its slopes are wrong by a factor sqrt(h)).
- `ripples` (animated): r = sqrt(u^2 + v^2), theta = 3 r - 15 t, h = sin(theta)/3,
  (h_u, h_v) = (u, v) cos(theta) / r, centred at texture (0, 0).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ._camera import Geometry
from ._vec import Vec3, fract, normalize

#: The parallax mappings of the benchmark.
PARALLAX_KINDS: tuple[str, ...] = ("none", "bumps", "ripples")


class Surface(NamedTuple):
    """What a shader reads: texture coordinates, unit normal, viewer and light directions, the
    hit position and the time.

    !!! Example
        ```python
        s = apply_parallax(plane(jnp.float32(240.0), jnp.float32(300.0), 0.0), "bumps", 0.0)
        s.u, s.v, s.N  # the bumped normal
        ```
    """

    u: Any
    v: Any
    N: Vec3
    V: Vec3
    L: Vec3
    P: Vec3
    t: Any


def height_field(kind: str, u: Any, v: Any, t: Any) -> tuple[Any, Any, Any]:
    """The height h and its gradient (h_u, h_v) of a parallax mapping.

    **Arguments:**

    - `kind`: `"bumps"` or `"ripples"`.
    - `u`, `v`: texture coordinates; `t`: time.

    **Returns:** `(h, h_u, h_v)`.

    !!! Example
        ```python
        h, hu, hv = height_field("bumps", jnp.float32(0.5), jnp.float32(1.0), 0.0)
        ```
    """
    u = jnp.asarray(u)
    v = jnp.asarray(v)
    if kind == "bumps":
        a = 2.0 * fract(u / 2.0) - 1.0
        b = 2.0 * fract(v / 2.0) - 1.0
        h2 = 1.0 - a**2 - b**2
        h = jnp.sqrt(jnp.maximum(h2, 1e-5))
        valid = (h2 > 0.0).astype(h.dtype)
        return h, valid * (-a / h), valid * (-b / h)
    if kind == "ripples":
        r = jnp.sqrt(u**2 + v**2)
        theta = 3.0 * r - 15.0 * t
        h = (1.0 / 3.0) * jnp.sin(theta)
        c = jnp.cos(theta)
        return h, u * c / r, v * c / r
    raise ValueError(f"unknown height field {kind!r}; expected one of {PARALLAX_KINDS[1:]}")


def apply_parallax(geometry: Geometry, kind: str, t: Any) -> Surface:
    """Apply a parallax mapping to a plane hit and return what the shader sees.

    **Arguments:**

    - `geometry`: the hit (from `plane`).
    - `kind`: one of `PARALLAX_KINDS`.
    - `t`: time (the ripples move with it).

    **Returns:** a `Surface` with the shifted (u, v) and the tilted unit normal.

    !!! Example
        ```python
        s = apply_parallax(plane(x, y, 0.0), "ripples", 0.0)
        ```
    """
    g = geometry
    if kind == "none":
        return Surface(g.u, g.v, g.N, g.V, g.L, g.P, t)
    if (g.T, g.B, g.N) != ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
        raise NotImplementedError("parallax mapping is implemented for the plane's frame only")
    h, hu, hv = height_field(kind, g.u, g.v, t)
    n = normalize((hu, hv, 1.0))
    u = g.u + h * g.V[0]
    v = g.v + h * g.V[1]
    return Surface(u, v, n, g.V, g.L, g.P, t)


__all__ = ["PARALLAX_KINDS", "Surface", "apply_parallax", "height_field"]
