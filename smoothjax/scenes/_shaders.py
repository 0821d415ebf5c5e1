"""The seven base shaders of the paper's benchmark (`original-system.md` section 3).

Each shader reads a `Surface` (texture coordinates (u, v), written x, y below as in the facts,
unit normal N, viewer direction V, light L, time t) and returns an RGB tuple, or one scalar for
the grey shaders. Everything is elementwise jnp arithmetic on arrays (vectors are tuples), and
traces only to primitives the smoothing transform supports:

- continuous comparisons a >= b are `(a >= b)` booleans (a step H with H(0) = 1) used in
  `jnp.where` (the original's smoothable select c a + (1 - c) b) or cast to float;
- `mod(a, c)` (`jnp.remainder`) with a constant c is the original's positive modulo and
  `fract(x)` = `mod(x, 1)`;
- sign, max (`jnp.maximum`), sin, cos, sqrt and integer powers are the plain primitives.

Multiplications by the literals 0 and 1 in colour blends are folded away (the original's
expression compiler simplifies them too); nothing else is rearranged.
"""

from __future__ import annotations

from typing import Any, Callable

import jax.numpy as jnp

from ._gabor import gabor_noise
from ._lighting import diffuse, max0, reflect, specular
from ._parallax import Surface
from ._vec import Vec3, dot, fract, mod, where

Color = tuple[Any, Any, Any]


def _is_const(v: Any) -> bool:
    return isinstance(v, (int, float))


def _cmul(c: float, w: Any) -> Any:
    """c * w with the literals 0 and 1 folded."""
    if c == 0.0:
        return 0.0
    if c == 1.0:
        return w
    return c * w


def _add(a: Any, b: Any) -> Any:
    if _is_const(a) and a == 0.0:
        return b
    if _is_const(b) and b == 0.0:
        return a
    return a + b


def _lerp(c1: Vec3, c2: Vec3, w: Any, one_minus_w: Any) -> Color:
    """c1 w + c2 (1 - w) for constant colours c1, c2."""
    return tuple(  # type: ignore[return-value]
        _add(_cmul(a, w), _cmul(b, one_minus_w)) for a, b in zip(c1, c2))


def _select(cond: Any, a: Color, b: Color, dtype: Any) -> Color:
    return tuple(where(cond, x, y, dtype) for x, y in zip(a, b))  # type: ignore[return-value]


_fract = fract


def _shade(color: Color, ln: Any, spec: Any) -> Color:
    """color * LN + spec, per channel."""
    return tuple(c * ln + spec for c in color)  # type: ignore[return-value]


# -- bricks --------------------------------------------------------------------------------------

BRICK_LIGHT = (0.49, 0.02, 0.11)
BRICK_DARK = (0.7, 0.02, 0.05)
MORTAR = (0.7, 0.7, 0.7)


def bricks(s: Surface) -> Color:
    """Bricks 20 x 5 with 0.5 mortar, staggered by half a brick on alternate rows, coloured by
    Gabor noise between a light and a dark red; specular exponent 25 with the LN > 0 gate.

    !!! Example
        ```python
        r, g, b = bricks(apply_parallax(plane(x, y, 0.0), "none", 0.0))
        ```
    """
    x, y = s.u, s.v
    ln = diffuse(s.L, s.N)
    R = reflect(ln, s.N, s.L)
    xm = mod(x, 20.0)
    x_abs = xm * jnp.sign(xm)
    ym = mod(y, 5.0)
    y_abs = ym * jnp.sign(ym)
    row = 0.5 - 0.5 * jnp.sign(5.0 - mod(y, 10.0))
    x_stag = mod(x_abs + 10.0, 20.0)
    n = 0.5 + 0.5 * gabor_noise(x, y)
    one_minus_n = 1.0 - n
    c = tuple(a * n + b * one_minus_n for a, b in zip(BRICK_LIGHT, BRICK_DARK))
    c = _select(0.5 >= y_abs, MORTAR, c, x.dtype)
    b = jnp.where(row == 1.0, x_abs, x_stag)  # the original's hard ==
    c = _select(0.5 >= b, MORTAR, c, x.dtype)
    return _shade(c, ln, specular(R, s.V, 25, ln))


# -- checkerboard --------------------------------------------------------------------------------


def checkerboard(s: Surface) -> Any:
    """A grey checkerboard of 20 x 20 tiles; specular exponent 50 without a gate.

    !!! Example
        ```python
        grey = checkerboard(surface)
        ```
    """
    x, y = s.u, s.v
    ln = diffuse(s.L, s.N)
    R = reflect(ln, s.N, s.L)
    sx = (_fract(x / 20.0) >= 0.5).astype(x.dtype)
    ty = (_fract(y / 20.0) >= 0.5).astype(y.dtype)
    val = sx * ty + (1.0 - sx) * (1.0 - ty)
    return ln * val + specular(R, s.V, 50)


# -- circles -------------------------------------------------------------------------------------

CIRCLE_R = 25.0 / 3.0
CIRCLE_GAP = 5.0 / 3.0
CIRCLE_TILE = 2.0 * CIRCLE_R + 2.0 * CIRCLE_GAP  # 20


def _circle_rho(x: Any, y: Any) -> Any:
    xm = CIRCLE_TILE * _fract(x / CIRCLE_TILE) - CIRCLE_GAP
    ym = CIRCLE_TILE * _fract(y / CIRCLE_TILE) - CIRCLE_GAP
    return jnp.sqrt((xm - CIRCLE_R) ** 2 + (ym - CIRCLE_R) ** 2)


def circles(s: Surface) -> Any:
    """Grey discs of radius 25/3 centred in 20 x 20 tiles, lit diffusely (no specular).

    !!! Example
        ```python
        grey = circles(surface)
        ```
    """
    ln = diffuse(s.L, s.N)
    rho = _circle_rho(s.u, s.v)
    return ln * (0.5 - 0.5 * jnp.sign(rho - CIRCLE_R))


def color_circles(s: Surface) -> Color:
    """Discs as in `circles` with a per-tile radius and a colour that varies with position;
    specular exponent 25 with the gate.

    !!! Example
        ```python
        r, g, b = color_circles(surface)
        ```
    """
    x, y = s.u, s.v
    ln = diffuse(s.L, s.N)
    R = reflect(ln, s.N, s.L)
    rho = _circle_rho(x, y)
    qx = x / CIRCLE_TILE - _fract(x / CIRCLE_TILE)
    qy = y / CIRCLE_TILE - _fract(y / CIRCLE_TILE)
    r_var = (0.8 + 0.1 * jnp.sin(qx + qy) + 0.1 * jnp.cos(qx - qy)) * CIRCLE_R
    inside = 0.5 - 0.5 * jnp.sign(rho - r_var)
    col = (0.6 + 0.4 * jnp.sin(x / 10.0), 0.0, 0.5 + 0.5 * jnp.cos(y / 10.0))
    spec = specular(R, s.V, 25, ln)
    return tuple(_add(0.0 if _is_const(c) and c == 0.0 else c * ln * inside, spec)
                 for c in col)  # type: ignore[return-value]


# -- fire ----------------------------------------------------------------------------------------

FIRE_PALETTE = (
    (0.0, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (1.0, 0.27, 0.0),
    (1.0, 0.65, 0.0),
    (1.0, 1.0, 0.0),
    (1.0, 1.0, 1.0),
)


def _fire_interp(sv: Any) -> Color:
    r = mod(sv, 6.0)
    w = 1.0 - _fract(sv)
    omw = 1.0 - w
    p = FIRE_PALETTE
    c = _lerp(p[0], p[1], w, omw)
    for k in range(1, 6):
        c = _select(r >= float(k), _lerp(p[k], p[(k + 1) % 6], w, omw), c, sv.dtype)
    return c


def fire(s: Surface) -> Color:
    """Animated fire bands: a 6-colour palette (black, red, orange-red, orange, yellow, white)
    indexed by a wavy coordinate that moves with t; specular exponent 25 with the gate.

    !!! Example
        ```python
        r, g, b = fire(surface)
        ```
    """
    X = s.u  # the original's x - 0
    Y = s.v + 55.0
    ln = diffuse(s.L, s.N)
    R = reflect(ln, s.N, s.L)
    m = 0.5 + 0.5 * jnp.sign(0.5 * jnp.sin(X + 0.8 * jnp.sin(Y)))
    s1 = 2.0 * jnp.sin(0.005 * X**2 + s.t) + Y + 5.0 * s.t
    s2 = s1 + 1.5
    color = _select(m >= 1.0, _fire_interp(s1), _fire_interp(s2), X.dtype)
    return _shade(color, ln, specular(R, s.V, 25, ln))


# -- quadratic sine ------------------------------------------------------------------------------


def sin_quadratic(s: Surface) -> Color:
    """Animated quadratic-sine stripes between white and blue; specular exponent 25 with the gate.

    !!! Example
        ```python
        r, g, b = sin_quadratic(surface)
        ```
    """
    X = s.u
    Y = s.v + 55.0
    t = s.t
    ln = diffuse(s.L, s.N)
    R = reflect(ln, s.N, s.L)
    a = 3.0 * jnp.cos(t) + 0.01
    b = 3.0 * jnp.sin(t) + 0.01
    c = 3.0 * jnp.sin(t) * jnp.cos(t) + 0.01
    w = _fract(0.2 * jnp.sin(X + Y) + 3.0 * (0.001 * (a * X**2 + b * Y**2 + c * X * Y)))
    color = _lerp((1.0, 1.0, 1.0), (0.0, 0.0, 1.0), w, 1.0 - w)
    return _shade(color, ln, specular(R, s.V, 25, ln))


# -- zigzag --------------------------------------------------------------------------------------


def zigzag(s: Surface) -> Color:
    """Zigzag stripes between white and light blue over black, with an unclamped-LN reflection,
    specular exponent 50 (through the original's never-smoothed max, plain max here) and an
    ambient 0.1.

    !!! Example
        ```python
        r, g, b = zigzag(surface)
        ```
    """
    ln_raw = dot(s.L, s.N)
    R = reflect(ln_raw, s.N, s.L)
    d_int = max0(ln_raw)
    spec = max0(dot(R, s.V)) ** 50
    theta = s.u + 0.8 * jnp.sin(s.v)
    m = 0.5 + 0.5 * jnp.sign(0.5 * jnp.sin(theta))
    c1 = (1.0, 1.0, 1.0)
    c2 = (0.3, 0.3, 1.0)
    blend = 0.5 + 0.5 * jnp.cos(theta / 2.0)
    out = []
    for a, b in zip(c1, c2):
        ds = m * (a + _cmul(b - a, blend)) if b != a else _cmul(a, m)
        out.append(0.8 * d_int * ds + spec + 0.1)
    return tuple(out)  # type: ignore[return-value]


#: name -> (shader function, is_grey, is_animated)
SHADERS: dict[str, tuple[Callable[[Surface], Any], bool, bool]] = {
    "bricks": (bricks, False, False),
    "checkerboard": (checkerboard, True, False),
    "circles": (circles, True, False),
    "color_circles": (color_circles, False, False),
    "fire": (fire, False, True),
    "sin_quadratic": (sin_quadratic, False, True),
    "zigzag": (zigzag, False, False),
}

__all__ = ["SHADERS", "bricks", "checkerboard", "circles", "color_circles", "fire",
           "sin_quadratic", "zigzag"]
