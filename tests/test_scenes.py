"""The 21 benchmark scenes: registry, the scene-function contract, and numeric checks that each
shader, the camera, the parallax mappings and the Gabor noise are what `original-system.md`
sections 2 to 4 describe."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import smoothjax
from smoothjax.scenes import (
    LIGHT,
    PARALLAX_KINDS,
    SHADER_NAMES,
    SHADERS,
    Scene,
    Surface,
    filtered_gabor,
    gabor_noise,
    gabor_plain,
    gabor_reference,
    get_scene,
    height_field,
    list_scenes,
    plane,
)
from smoothjax.scenes._gabor import poisson_counts, scale_f, scale_g

SMALL_W, SMALL_H = 48, 32

# -- registry ------------------------------------------------------------------------------------


def test_list_scenes_is_the_21_benchmark_scenes():
    names = list_scenes()
    assert len(names) == 21 == len(set(names))
    assert SHADER_NAMES == ("bricks", "checkerboard", "circles", "color_circles", "fire",
                            "sin_quadratic", "zigzag")
    for s in SHADER_NAMES:
        assert {s, f"{s}_bumps", f"{s}_ripples"} <= set(names)


def test_get_scene_by_name_and_by_parallax():
    a = get_scene("bricks_bumps")
    b = get_scene("bricks", parallax="bumps")
    assert ((a.name, a.shader, a.parallax) == (b.name, b.shader, b.parallax)
            == ("bricks_bumps", "bricks", "bumps"))
    assert get_scene("fire").parallax == "none"
    assert get_scene("checkerboard").is_grey and not get_scene("fire").is_grey
    assert get_scene("fire").animated and get_scene("zigzag_ripples").animated
    assert not get_scene("zigzag_bumps").animated
    with pytest.raises(KeyError):
        get_scene("teapot")
    with pytest.raises(ValueError):
        get_scene("bricks", parallax="wobble")
    with pytest.raises(ValueError):
        get_scene("bricks_bumps", parallax="ripples")


def test_scene_is_frozen():
    scene = get_scene("zigzag")
    assert isinstance(scene, Scene)
    with pytest.raises(AttributeError):
        scene.name = "other"  # type: ignore[misc]


# -- the scene-function contract -----------------------------------------------------------------


def _grid(w=SMALL_W, h=SMALL_H):
    return jnp.arange(w, dtype=jnp.float32)[None, :], jnp.arange(h, dtype=jnp.float32)[:, None]


@pytest.mark.parametrize("name", list_scenes())
def test_every_scene_renders_finite_rgb(name):
    scene = get_scene(name, width=SMALL_W, height=SMALL_H)
    xs, ys = _grid()
    f = jax.jit(scene.fn)
    for t in (0.0, 0.37):
        out = f(xs, ys, jnp.float32(t))
        assert isinstance(out, tuple) and len(out) == 3
        for c in out:
            assert c.shape == (SMALL_H, SMALL_W) and c.dtype == jnp.float32
            assert bool(jnp.all(jnp.isfinite(c)))
        if scene.is_grey:
            np.testing.assert_array_equal(np.asarray(out[0]), np.asarray(out[2]))
    if scene.is_grey:  # the same array three times
        eager = scene.fn(xs, ys, 0.0)
        assert eager[0] is eager[1] is eager[2]
    # scalars and other broadcasting shapes work too
    r, g, b = scene.fn(jnp.float32(100.0 * SMALL_W / 480), jnp.float32(SMALL_H - 1), 0.0)
    assert r.shape == () and bool(jnp.isfinite(r))


# Primitives the smoothing transform supports (the brief's list), plus structural ones.
_ALLOWED = {
    "add", "sub", "mul", "div", "neg", "integer_pow", "pow", "sqrt", "rsqrt", "exp", "log", "sin",
    "cos", "tan", "tanh", "logistic", "abs", "sign", "floor", "ceil", "round", "max", "min",
    "clamp", "gt", "ge", "lt", "le", "eq", "ne", "select_n", "and", "or", "not",
    "convert_element_type", "erf", "broadcast_in_dim", "reshape", "squeeze", "expand_dims",
    "copy", "copy_p",
}


def _walk(jaxpr, found):
    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name in ("jit", "pjit"):
            sub = eqn.params["name"]
            found.append(("jit", sub, eqn))
            if sub == "remainder" or sub.startswith("smoothjax_custom_"):
                continue  # one node for the transform
            _walk(eqn.params["jaxpr"].jaxpr, found)
        else:
            found.append((name, None, eqn))


@pytest.mark.parametrize("name", list_scenes())
def test_scene_traces_to_supported_float_primitives(name):
    scene = get_scene(name)
    with jax.enable_x64(True):  # float32 inputs must stay float32 even with x64 on
        closed = jax.make_jaxpr(scene.fn)(jnp.float32(1.0), jnp.float32(2.0), jnp.float32(0.0))
    found: list = []
    _walk(closed.jaxpr, found)
    customs = [sub for prim, sub, _ in found
               if prim == "jit" and sub.startswith("smoothjax_custom_")]
    assert customs == (["smoothjax_custom_" + customs[0].split("smoothjax_custom_")[1]]
                       if scene.shader == "bricks" else []), customs
    if scene.shader == "bricks":
        assert customs[0].endswith("gabor_noise")
    for prim, sub, eqn in found:
        if prim == "jit":
            continue
        assert prim in _ALLOWED, f"{name}: unsupported primitive {prim}"
        for v in eqn.outvars:
            dt = v.aval.dtype
            assert dt == jnp.float32 or dt == jnp.bool_, f"{name}: {prim} makes {dt}"
        if prim == "convert_element_type":
            src = eqn.invars[0].aval.dtype
            assert src in (jnp.float32, jnp.bool_), f"{name}: converts from {src}"
    for v in closed.jaxpr.outvars:
        assert v.aval.dtype == jnp.float32


def test_scene_works_under_vmap_and_jit():
    scene = get_scene("fire_ripples", width=SMALL_W, height=SMALL_H)  # the noise: test below
    x = jnp.linspace(0.0, SMALL_W - 1.0, 7)
    y = jnp.linspace(5.0, SMALL_H - 1.0, 7)
    direct = scene.fn(x, y, 0.2)
    mapped = jax.vmap(lambda a, b: scene.fn(a, b, 0.2))(x, y)
    jitted = jax.jit(scene.fn)(x, y, 0.2)
    for d, m, j in zip(direct, mapped, jitted):
        # float32 rounding differs between fused and eager code (XLA rewrites a / sqrt(b))
        np.testing.assert_allclose(np.asarray(m), np.asarray(d), atol=1e-4)
        np.testing.assert_allclose(np.asarray(j), np.asarray(d), atol=1e-4)


# -- camera ----------------------------------------------------------------------------------------


def test_plane_camera_geometry():
    # bottom centre pixel: about 37.5 units ahead; top row: about 12000 (section 4.2)
    g = plane(jnp.float32(240.0), jnp.float32(319.0), 0.0)
    np.testing.assert_allclose([float(g.u), float(g.v)], [0.0, -37.5], atol=1e-4)
    g0 = plane(jnp.float32(240.0), jnp.float32(0.0), 0.0)
    np.testing.assert_allclose(float(g0.v), -12000.0, rtol=1e-6)
    # a general pixel: P = o + s d' on z = 0, V the unit vector back to the camera
    x, y = jnp.float32(37.0), jnp.float32(201.0)
    g = plane(x, y, 0.0)
    np.testing.assert_allclose(float(g.P[2]), 0.0, atol=1e-3)
    np.testing.assert_allclose([float(g.u), float(g.v)], [-50 * (37 - 240) / 202, -50 * 240 / 202],
                               rtol=1e-6)
    to_cam = np.array([0.0 - float(g.u), 0.0 - float(g.v), 50.0])
    np.testing.assert_allclose([float(c) for c in g.V], to_cam / np.linalg.norm(to_cam), atol=1e-6)
    np.testing.assert_allclose(LIGHT, np.array([0.3, 0.8, 1.0]) / math.sqrt(1.73), rtol=1e-12)
    # yaw by t: the hit point turns about the camera's vertical axis
    t = 0.3
    gt = plane(x, y, jnp.float32(t))
    c, s = math.cos(t), math.sin(t)
    dx, dy, dz = 37 - 240, 202, 240
    e = np.array([-(dx * c - dz * s), -(dx * s + dz * c), -dy])
    p = np.array([0, 0, 50.0]) - 50.0 / e[2] * e
    np.testing.assert_allclose([float(gt.u), float(gt.v)], p[:2], rtol=1e-5)


# -- shaders on chosen texture coordinates -------------------------------------------------------

_N = (0.0, 0.0, 1.0)
_V_NO_SPEC = (0.0, 1.0, 0.0)  # R . V < 0: no specular term
_LN = LIGHT[2]


def _surface(u, v, t=0.0, V=_V_NO_SPEC):
    u = jnp.asarray(u, jnp.float32)
    v = jnp.asarray(v, jnp.float32)
    V = tuple(jnp.full(u.shape, c, jnp.float32) for c in V)
    return Surface(u, v, _N, V, LIGHT, (u, v, jnp.zeros_like(u)), jnp.float32(t))


def _shade(name, u, v, t=0.0, V=_V_NO_SPEC):
    fn, grey, _ = SHADERS[name]
    out = fn(_surface(u, v, t, V))
    if grey:
        out = (out, out, out)
    return np.stack([np.asarray(jnp.broadcast_to(c, jnp.shape(jnp.asarray(u)))) for c in out], -1)


def test_checkerboard_tiles():
    rng = np.random.default_rng(0)
    u = rng.uniform(-500, 500, 400).astype(np.float32)
    v = rng.uniform(-500, 0, 400).astype(np.float32)
    base = _shade("checkerboard", u, v)
    # H(fract(x / 20) - 0.5): squares of 10 x 10, the pattern repeats every 20
    np.testing.assert_allclose(_shade("checkerboard", u + 20.0, v), base, atol=1e-6)
    np.testing.assert_allclose(_shade("checkerboard", u, v - 20.0), base, atol=1e-6)
    # one square over, the colour flips between 0 and LN
    np.testing.assert_allclose(_shade("checkerboard", u + 10.0, v), _LN - base, atol=1e-6)
    np.testing.assert_allclose(np.unique(base), [0.0, _LN], atol=1e-6)
    # square (0..10, 0..10): fract < 0.5 in both -> s = t = 0 -> val = 1
    np.testing.assert_allclose(_shade("checkerboard", np.float32([5.0]), np.float32([5.0]))[0, 0],
                               _LN, atol=1e-6)
    np.testing.assert_allclose(_shade("checkerboard", np.float32([15.0]), np.float32([5.0]))[0, 0],
                               0.0, atol=1e-6)


def test_circles_radius_and_period():
    r_c = 25.0 / 3.0
    ang = np.linspace(0, 2 * np.pi, 37, dtype=np.float32)
    for cx, cy in [(10.0, 10.0), (30.0, -50.0), (-110.0, -190.0)]:  # tile centres (10 mod 20)
        inside = _shade("circles", cx + (r_c - 0.05) * np.cos(ang), cy + (r_c - 0.05) * np.sin(ang))
        outside = _shade("circles", cx + (r_c + 0.05) * np.cos(ang),
                         cy + (r_c + 0.05) * np.sin(ang))
        np.testing.assert_allclose(inside, _LN, atol=1e-5)
        np.testing.assert_allclose(outside, 0.0, atol=1e-6)
    # the corners of a tile are outside
    np.testing.assert_allclose(_shade("circles", np.float32([0.5, 19.5]), np.float32([0.5, 19.5])),
                               0.0)


def test_color_circles_colour_and_varying_radius():
    u = np.float32([10.0, 30.0, 50.0])
    v = np.float32([-10.0, -10.0, -10.0])
    out = _shade("color_circles", u, v)
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-7)  # no green without specular
    np.testing.assert_allclose(out[:, 0], (0.6 + 0.4 * np.sin(u / 10)) * _LN, rtol=1e-5)
    np.testing.assert_allclose(out[:, 2], (0.5 + 0.5 * np.cos(v / 10)) * _LN, rtol=1e-5)
    # the radius of tile (qx, qy) is (0.8 + 0.1 sin(qx + qy) + 0.1 cos(qx - qy)) 25/3
    for qx, qy in [(0, 0), (1, -1), (3, -2)]:
        r = (0.8 + 0.1 * math.sin(qx + qy) + 0.1 * math.cos(qx - qy)) * 25 / 3
        cx, cy = 20 * qx + 10, 20 * qy + 10
        assert _shade("color_circles", np.float32([cx + r - 0.05]), np.float32([cy]))[0, 0] > 0
        assert _shade("color_circles", np.float32([cx + r + 0.05]), np.float32([cy]))[0, 0] == 0


def test_bricks_mortar_rows_and_stagger():
    mortar = 0.7 * _LN
    # horizontal mortar: y mod 5 in [0, 0.5]
    u = np.linspace(-300, 300, 101).astype(np.float32)
    for v0 in (-5.0, -100.0, -12.25 - 0.0):
        vv = np.full_like(u, v0 + 0.25 if v0 != -12.25 else -9.75)  # y mod 5 = 0.25
        np.testing.assert_allclose(_shade("bricks", u, vv), mortar, atol=1e-6)
    # vertical joints: odd rows (y mod 10 > 5) at x mod 20 <= 0.5, even rows shifted by 10
    v_odd = np.float32([-3.0])   # -3 mod 10 = 7 (odd row), mod 5 = 2 (not horizontal mortar)
    v_even = np.float32([-8.0])  # -8 mod 10 = 2 (even row)
    for u0, want_odd, want_even in [(20.25, True, False), (10.25, False, True),
                                    (5.0, False, False)]:
        odd = _shade("bricks", np.float32([u0]), v_odd)[0]
        even = _shade("bricks", np.float32([u0]), v_even)[0]
        assert np.allclose(odd, mortar, atol=1e-6) == want_odd
        assert np.allclose(even, mortar, atol=1e-6) == want_even
    # brick interiors: both brick colours have green 0.02; red between the two reds
    rng = np.random.default_rng(1)
    bu = (rng.integers(-20, 20, 300) * 20 + rng.uniform(1.0, 9.0, 300)).astype(np.float32)
    # odd rows
    bv = (rng.integers(-20, 0, 300) * 10 + rng.uniform(6.0, 9.5, 300)).astype(np.float32)
    inner = _shade("bricks", bu, bv)
    np.testing.assert_allclose(inner[:, 1], 0.02 * _LN, atol=1e-6)
    assert np.all(inner[:, 0] > 0.2 * _LN) and np.all(inner[:, 0] < 1.0 * _LN)
    assert inner[:, 0].std() > 0.01  # the Gabor noise varies the colour
    # period 20 in x and 10 in y for the mortar pattern (the noise is not periodic)
    pat = _shade("bricks", u, np.full_like(u, -3.1))[:, 1] > 0.5 * _LN
    pat2 = _shade("bricks", u + 20.0, np.full_like(u, -13.1))[:, 1] > 0.5 * _LN
    np.testing.assert_array_equal(pat, pat2)


def test_zigzag_ambient_and_stripes():
    rng = np.random.default_rng(2)
    u = rng.uniform(-100, 100, 500).astype(np.float32)
    v = rng.uniform(-100, 0, 500).astype(np.float32)
    out = _shade("zigzag", u, v)
    np.testing.assert_allclose(out.min(), 0.1, atol=1e-6)  # the ambient term
    theta = u + 0.8 * np.sin(v)
    dark = np.sin(theta) < -0.01
    np.testing.assert_allclose(out[dark], 0.1, atol=1e-6)
    lit = np.sin(theta) > 0.01
    blend = 0.5 + 0.5 * np.cos(theta[lit] / 2)
    np.testing.assert_allclose(out[lit][:, 2], 0.8 * _LN * 1.0 + 0.1, rtol=1e-5)
    np.testing.assert_allclose(out[lit][:, 0], 0.8 * _LN * (1 - 0.7 * blend) + 0.1, rtol=1e-4)


def test_sin_quadratic_formula():
    rng = np.random.default_rng(3)
    u = rng.uniform(-50, 50, 300).astype(np.float32)
    v = rng.uniform(-100, -40, 300).astype(np.float32)
    t = 0.4
    out = _shade("sin_quadratic", u, v, t)
    X, Y = u.astype(np.float64), v.astype(np.float64) + 55
    a, b, c = 3 * np.cos(t) + 0.01, 3 * np.sin(t) + 0.01, 3 * np.sin(t) * np.cos(t) + 0.01
    w = np.mod(0.2 * np.sin(X + Y) + 0.003 * (a * X**2 + b * Y**2 + c * X * Y), 1.0)
    ok = (w > 1e-3) & (w < 1 - 1e-3)
    np.testing.assert_allclose(out[ok, 0], w[ok] * _LN, atol=2e-4)
    np.testing.assert_allclose(out[:, 2], _LN, atol=1e-5)


def test_fire_palette_bands():
    # where sin(X + 0.8 sin Y) > 0, the colour follows s1 = 2 sin(0.005 X^2 + t) + Y + 5t
    X = np.float32([0.0, 0.0, 0.0])
    Y = np.float32([1.0, 2.0, 3.5]) - 55.0 + 0.0  # so that s1 = Y + 55 at X = 0, t = 0
    out = _shade("fire", X + 1.0, Y, 0.0)  # X = 1: sin(1 + 0.8 sin(Y + 55)) > 0 for these Y
    s1 = 2 * np.sin(0.005 * 1.0) + (Y + 55.0)
    pal = np.array([(0, 0, 0), (1, 0, 0), (1, 0.27, 0), (1, 0.65, 0), (1, 1, 0), (1, 1, 1)])
    for k in range(3):
        assert math.sin(1 + 0.8 * math.sin(Y[k] + 55)) > 0
        i, f = int(np.floor(s1[k])) % 6, s1[k] - np.floor(s1[k])
        want = pal[i] * (1 - f) + pal[(i + 1) % 6] * f
        np.testing.assert_allclose(out[k], want * _LN, atol=1e-4)


@pytest.mark.parametrize("name,animated", [("fire", True), ("sin_quadratic", True),
                                           ("checkerboard", False), ("zigzag", False)])
def test_shader_animation(name, animated):
    rng = np.random.default_rng(4)
    u = rng.uniform(-100, 100, 200).astype(np.float32)
    v = rng.uniform(-200, -40, 200).astype(np.float32)
    a = _shade(name, u, v, 0.0)
    b = _shade(name, u, v, 0.5)
    assert (np.abs(a - b).max() > 0.05) == animated


def test_animation_changes_the_rendered_image():
    xs, ys = _grid()
    for name in ("fire", "sin_quadratic", "zigzag_ripples"):
        scene = get_scene(name, width=SMALL_W, height=SMALL_H)
        a = np.stack(scene.fn(xs, ys, 0.0), -1)
        b = np.stack(scene.fn(xs, ys, 0.2), -1)
        assert np.abs(a - b).mean() > 0.01, name


# -- parallax --------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["bumps", "ripples"])
def test_height_field_gradient_is_the_true_derivative(kind):
    """D2: the bumps use the analytic gradient -a/h of their height field (not h^-1/2)."""
    rng = np.random.default_rng(5)
    with jax.enable_x64(True):
        u = jnp.asarray(rng.uniform(-30, 30, 400))
        v = jnp.asarray(rng.uniform(-60, -5, 400))
        t = jnp.float64(0.3)
        h, hu, hv = height_field(kind, u, v, t)
        eps = 1e-6
        num_u = (height_field(kind, u + eps, v, t)[0]
                 - height_field(kind, u - eps, v, t)[0]) / (2 * eps)
        num_v = (height_field(kind, u, v + eps, t)[0]
                 - height_field(kind, u, v - eps, t)[0]) / (2 * eps)
        if kind == "bumps":
            a = 2 * np.mod(np.asarray(u) / 2, 1) - 1
            b = 2 * np.mod(np.asarray(v) / 2, 1) - 1
            ok = (1 - a**2 - b**2) > 1e-3  # away from the edge of a bump (and the flat floor)
            np.testing.assert_allclose(np.asarray(hu)[ok], -a[ok] / np.asarray(h)[ok], rtol=1e-9)
            np.testing.assert_allclose(np.asarray(hu)[~ok & ((1 - a**2 - b**2) < 0)], 0.0)
        else:
            ok = np.ones(u.shape, bool)
        np.testing.assert_allclose(np.asarray(hu)[ok], np.asarray(num_u)[ok], rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(np.asarray(hv)[ok], np.asarray(num_v)[ok], rtol=1e-4, atol=1e-6)


def test_parallax_normal_and_offset():
    xs, ys = _grid()
    for kind in PARALLAX_KINDS[1:]:
        g = plane(xs + 0.0 * ys, ys + 0.0 * xs, 0.1, SMALL_W)
        from smoothjax.scenes import apply_parallax

        s = apply_parallax(g, kind, jnp.float32(0.1))
        n2 = s.N[0] ** 2 + s.N[1] ** 2 + s.N[2] ** 2
        np.testing.assert_allclose(np.asarray(n2), 1.0, atol=1e-5)
        h, hu, hv = height_field(kind, g.u, g.v, 0.1)
        np.testing.assert_allclose(np.asarray(s.u), np.asarray(g.u + h * g.V[0]), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(s.N[0] / s.N[2]), np.asarray(hu), rtol=1e-4,
                                   atol=1e-5)
    # ripples move with time, bumps do not
    assert float(jnp.abs(height_field("ripples", 3.0, 4.0, 0.0)[0]
                         - height_field("ripples", 3.0, 4.0, 0.2)[0])) > 0.01
    assert (float(height_field("bumps", 0.5, 0.5, 0.0)[0])
            == float(height_field("bumps", 0.5, 0.5, 0.7)[0]))


# -- Gabor noise -----------------------------------------------------------------------------------


def test_gabor_constants():
    assert scale_f(1.0, 0.05, 0.05, 64) == pytest.approx(4.00658, abs=1e-5)
    assert scale_g(1.0, 0.05, 0.05, 64) == pytest.approx(4.00285, abs=1e-5)
    counts = poisson_counts()
    assert counts.mean() == pytest.approx(64 / math.pi, rel=0.01)
    assert counts.var() == pytest.approx(64 / math.pi, rel=0.05)


def test_gabor_matches_a_literal_scalar_implementation():
    """The vectorised noise (LCG jump-ahead, masked loops, polynomial trig) against a scalar
    transcription of section 2.1 (LCG fix-up at every step, Knuth's loop, libm cos)."""
    rng = np.random.default_rng(6)
    near = rng.uniform(-60, 60, (60, 2))  # cells around the origin, seed 0 and negative indices
    far = np.stack([rng.uniform(-13000, 13000, 40), rng.uniform(-13000, 0, 40)], -1)
    pts = np.concatenate([near, far, [[0.0, 0.0], [1e-3, 19.53], [5120.0, -5120.0]]]).astype(
        np.float32)
    ours = np.asarray(jax.jit(gabor_plain)(pts[:, 0], pts[:, 1]))
    ref = np.array([gabor_reference(float(a), float(b)) for a, b in pts])
    small = np.abs(pts).max(1) < 100
    np.testing.assert_allclose(ours[small], ref[small], atol=2e-5)
    # far from the origin one float32 ulp of the coordinate (1e-3 units) moves the noise ~1e-4
    np.testing.assert_allclose(ours[~small], ref[~small], atol=1e-3)
    assert np.abs(ref).max() > 0.3  # not trivially zero


def test_gabor_is_one_node_that_works_under_jit_and_vmap():
    x = jnp.linspace(-500.0, 500.0, 33)
    y = jnp.linspace(-900.0, -40.0, 33)
    plain = gabor_noise(x, y)
    np.testing.assert_allclose(np.asarray(jax.jit(gabor_noise)(x, y)), np.asarray(plain), atol=1e-7)
    np.testing.assert_allclose(np.asarray(jax.vmap(gabor_noise)(x, y)), np.asarray(plain),
                               atol=1e-6)
    jaxpr = jax.make_jaxpr(gabor_noise)(x, y).jaxpr
    assert len(jaxpr.eqns) == 1 and jaxpr.eqns[0].params["name"].endswith("gabor_noise")
    # the noise is reproducible and has roughly unit-ish scale
    np.testing.assert_array_equal(np.asarray(gabor_noise(x, y)), np.asarray(plain))


def test_filtered_gabor_rule():
    x = jnp.linspace(-300.0, 300.0, 41)
    y = jnp.linspace(-700.0, -40.0, 41)
    rule = jax.jit(filtered_gabor)
    m0, v0 = rule(x, 0.0, y, 0.0)
    # no variance: the plain sum over the other normalisation (the original's 0.09% mismatch)
    np.testing.assert_allclose(np.asarray(m0),
                               np.asarray(gabor_plain(x, y)) * scale_f(1, .05, .05, 64)
                               / scale_g(1, .05, .05, 64), atol=1e-6)
    assert float(v0[0]) == pytest.approx(1.0 / 9.0, rel=0.01)  # var' / scale_g^2 = 1/9 at t = 0
    # more input variance -> a lower-frequency, weaker kernel -> less output variance and mean
    prev_v, prev_amp = float(v0[0]), float(jnp.mean(jnp.abs(m0)))
    for var in (10.0, 100.0, 1000.0):
        m, v = rule(x, var, y, var)
        assert float(v[0]) < prev_v
        amp = float(jnp.mean(jnp.abs(m)))
        assert amp < prev_amp
        prev_v, prev_amp = float(v[0]), amp


def test_gabor_rule_through_the_transform():
    x = jnp.linspace(-200.0, 200.0, 9)
    y = jnp.linspace(-400.0, -40.0, 9)
    mean, var = smoothjax.smooth_moments(gabor_noise, sigma=3.0, argnums=(0, 1))(x, y)
    want_m, want_v = filtered_gabor(x, 9.0, y, 9.0)
    np.testing.assert_allclose(np.asarray(mean), np.asarray(want_m), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(var), np.asarray(want_v), rtol=1e-5, atol=1e-7)
