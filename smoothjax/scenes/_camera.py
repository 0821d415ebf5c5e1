"""The plane camera of the paper's benchmark (camera path 1, `original-system.md` section 4.2).

A pinhole camera at o = (0, 0, 50) above the ground plane z = 0 looks along -y, tilted down: row
y = 0 (the top of the image) sees the far horizon, about 12000 world units away at t = 0, and the
bottom row (y = 319 at 480 x 320) the ground about 37.5 units from the camera. The camera turns
(yaw) by theta = t radians over time.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ._vec import Vec3

#: The light direction of every plane scene: normalize(0.3, 0.8, 1.0).
_L_RAW = (0.3, 0.8, 1.0)
_L_NORM = (_L_RAW[0] ** 2 + _L_RAW[1] ** 2 + _L_RAW[2] ** 2) ** 0.5
LIGHT: tuple[float, float, float] = tuple(c / _L_NORM for c in _L_RAW)  # type: ignore[assignment]

#: Height of the camera above the plane.
CAMERA_HEIGHT = 50.0


class Geometry(NamedTuple):
    """What the shading sees at one ray hit (every entry elementwise over the pixels).

    - `P`: the hit position (world units).
    - `V`: the unit viewer direction (towards the camera), V = -d'.
    - `N`, `T`, `B`: the unit normal, tangent and binormal of the surface.
    - `u`, `v`: texture coordinates (on the plane, (P_x, P_y) in world units).
    - `L`: the unit light direction (a constant).

    !!! Example
        ```python
        g = plane(jnp.float32(240.0), jnp.float32(319.0), 0.0)
        g.u, g.v, g.N  # about 0, -37.5 and (0, 0, 1)
        ```
    """

    P: Vec3
    V: Vec3
    N: Vec3
    T: Vec3
    B: Vec3
    u: Any
    v: Any
    L: Vec3


def plane(x: Any, y: Any, t: Any, width: int = 480) -> Geometry:
    """Intersect the camera ray of pixel (x, y) at time t with the ground plane z = 0.

    The ray before rotation is d = (x - W/2, y + 1, W/2); the camera yaw is theta = t; the rotated
    direction is d' = normalize(-(d_x cos t - d_z sin t), -(d_x sin t + d_z cos t), -d_y). The
    hit is P = o + s d' with o = (0, 0, 50) and s = -o_z / d'_z, computed in that order (the
    original's), and V = -d' is the unit viewer direction.

    **Arguments:**

    - `x`, `y`: pixel coordinates (float arrays or scalars that broadcast; no half-pixel offset;
      row 0 is the top of the image).
    - `t`: time (radians of camera yaw).
    - `width`: the image width W the camera is set up for.

    **Returns:**

    A `Geometry` with texture coordinates (u, v) = (P_x, P_y), N = (0, 0, 1), T = (1, 0, 0),
    B = (0, 1, 0) and the light L = normalize(0.3, 0.8, 1).

    !!! Example
        ```python
        g = plane(jnp.float32(240.0), jnp.float32(319.0), 0.0)
        g.u, g.v  # about (0, -37.5)
        ```
    """
    half = 0.5 * width
    dx = x - half
    dy = y + 1.0
    dz = half
    c = jnp.cos(t)
    s = jnp.sin(t)
    ex = -(dx * c - dz * s)
    ey = -(dx * s + dz * c)
    ez = -dy
    norm = jnp.sqrt(ex * ex + ey * ey + ez * ez)
    d = (ex / norm, ey / norm, ez / norm)
    # The original's order of operations: normalise, s = -o_z / d'_z, P = o + s d'.
    hit = -CAMERA_HEIGHT / d[2]
    px = hit * d[0]
    py = hit * d[1]
    pz = CAMERA_HEIGHT + hit * d[2]
    view = (-d[0], -d[1], -d[2])
    return Geometry(
        P=(px, py, pz),
        V=view,
        N=(0.0, 0.0, 1.0),
        T=(1.0, 0.0, 0.0),
        B=(0.0, 1.0, 0.0),
        u=px,
        v=py,
        L=LIGHT,
    )


__all__ = ["Geometry", "LIGHT", "plane", "CAMERA_HEIGHT"]
