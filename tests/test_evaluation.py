"""The exact substitute for `rem` by a power of two (smoothjax/_evaluation.py): bitwise fmod,
used wherever a smoothed program binds the program's own `rem` (Monte Carlo samples, the
unsmoothed parts), with `rem` kept for every other divisor."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

import smoothjax
from smoothjax._evaluation import bind, exact_fmod, library_remainder

from test_hlo import ops


def _hard_inputs(dtype) -> np.ndarray:
    """Random values over a wide range, integers, their float neighbours, a few near the
    largest float, subnormals, signed zeros, infinities and NaN."""
    info = np.finfo(dtype)
    rng = np.random.default_rng(0)
    x = np.concatenate([
        rng.uniform(-1e4, 1e4, 20000), np.arange(-2000, 2000), rng.uniform(-1e30, 1e30, 500),
        [0.0, -0.0, np.inf, -np.inf, np.nan, info.max, -info.max, 0.5, -0.5],
    ]).astype(dtype)
    tiny = np.array([info.smallest_subnormal, -3 * info.smallest_subnormal], dtype)
    with np.errstate(over="ignore"):  # the neighbours of the largest floats are infinite
        up, down = np.nextafter(x, dtype(np.inf)), np.nextafter(x, dtype(-np.inf))
    x = np.concatenate([x, tiny, up, down])
    return np.concatenate([x, x / dtype(1024)])


def _same_bits(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    nan = np.isnan(got) & np.isnan(want)
    return nan | ((got == want) & (np.signbit(got) == np.signbit(want)))


@pytest.mark.parametrize("divisor", [1.0, 2.0, 1024.0, -1.0, -8.0])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_exact_fmod_is_bitwise_fmod(divisor, dtype):
    with jax.enable_x64(dtype == np.float64):
        x = _hard_inputs(dtype)
        with np.errstate(invalid="ignore"):  # fmod(inf, c) is NaN
            want = np.fmod(x, dtype(divisor))
        got = np.asarray(jax.jit(lambda v: exact_fmod(v, divisor))(x))
    assert got.dtype == dtype
    bad = ~_same_bits(got, want)
    assert not bad.any(), (x[bad][:5], got[bad][:5], want[bad][:5])


def test_exact_fmod_has_rems_derivative():
    x = jnp.array([3.0, -2.0, 0.25, -0.75])  # the first two: remainders of exactly zero
    got = jax.vmap(jax.grad(lambda v: exact_fmod(v, 1.0)))(x)
    want = jax.vmap(jax.grad(lambda v: lax.rem(v, 1.0)))(x)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    np.testing.assert_array_equal(np.asarray(got), np.ones(4, np.float32))


def _single_equation(fun, *args):
    jaxpr = jax.make_jaxpr(fun)(*args)
    (eqn,) = jaxpr.jaxpr.eqns
    return eqn


@pytest.mark.parametrize(
    "fun, divisor, substituted",
    [
        (lax.rem, 1.0, True),
        (lax.rem, 4.0, True),
        (lax.rem, 1.5, False),  # not a power of two
        (lax.rem, 0.5, False),  # below 1: x / c could overflow
        (jnp.remainder, 1.0, True),  # a jit call whose divisor is an argument
        (jnp.remainder, 20.0, False),
    ],
)
def test_bind_substitutes_rem_only_for_a_known_power_of_two(fun, divisor, substituted):
    x = jnp.linspace(-3.0, 3.0, 7)
    eqn = _single_equation(fun, x, np.float32(divisor))
    lowered = ops(lambda v: bind(eqn, [v, np.float32(divisor)])[0], x)
    assert ("remainder" not in lowered) == substituted
    got = jax.jit(lambda v: bind(eqn, [v, np.float32(divisor)])[0])(x)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(fun(x, np.float32(divisor))))


def test_bind_keeps_rem_for_a_traced_divisor():
    x = jnp.linspace(-3.0, 3.0, 7)
    eqn = _single_equation(lax.rem, x, jnp.float32(1.0))
    lowered = ops(lambda v, c: bind(eqn, [v, c])[0], x, jnp.float32(1.0))
    assert "remainder" in lowered


def test_monte_carlo_fract_matches_floor_form_on_the_same_samples():
    """Every node Monte Carlo (the `msaa8` preset): both programs evaluate their primitives on the
    same 8 draws of x, so `x % 1` through the substitute must equal x - floor(x) on them (both
    are exact for these inputs), and the compiled program has no library remainder left."""
    x = jnp.linspace(-40.0, 40.0, 801)
    policy = smoothjax.Policy.preset("msaa8")
    key = jax.random.PRNGKey(3)
    by_rem = smoothjax.smooth(lambda v: jnp.remainder(v, 1.0), 0.3, policy=policy, key=key)
    by_floor = smoothjax.smooth(lambda v: v - jnp.floor(v), 0.3, policy=policy, key=key)
    got, want = jax.jit(by_rem)(x), jax.jit(by_floor)(x)
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=0, atol=1e-6)
    assert 0.3 < float(jnp.mean(got)) < 0.7  # the mean of fract: a real estimate, not zeros
    assert "remainder" not in ops(by_rem, x)


def test_library_remainder_keeps_rem_within_the_block():
    x = jnp.linspace(-3.0, 3.0, 7)
    eqn = _single_equation(lax.rem, x, np.float32(1.0))
    with library_remainder():
        lowered = ops(lambda v: bind(eqn, [v, np.float32(1.0)])[0], x)
    assert "remainder" in lowered
    assert "remainder" not in ops(lambda v: bind(eqn, [v, np.float32(1.0)])[0], x)


def test_a_smoothed_program_traced_under_library_remainder_binds_rem():
    """What `benchmarks/probe_remainder.py` compares: the same smoothed program traced with the
    substitute and without it (a fresh wrapper each time, so that no trace is reused)."""
    x = jnp.linspace(-4.0, 4.0, 9)
    smoothed = smoothjax.smooth(lambda v: jnp.remainder(v, 1.0), 0.3,
                                policy=smoothjax.Policy.preset("msaa4"), key=jax.random.PRNGKey(0))
    assert "remainder" not in ops(lambda v: smoothed(v), x)
    with library_remainder():
        assert "remainder" in ops(lambda v: smoothed(v), x)
        slow = jax.jit(lambda v: smoothed(v))(x)
    np.testing.assert_array_equal(np.asarray(slow), np.asarray(jax.jit(smoothed)(x)))


# -- smoothjax.unsmoothed: the function itself, through the same binding ----------------------


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("fun", [
    lambda v: v % 1.0,
    lambda v: jnp.remainder(v, 2.0),  # floor-mod, a jit call with the divisor as its argument
    lambda v: lax.rem(v, 1.0) * 3.0 + jnp.remainder(v, 20.0),  # 20: rem kept
])
def test_unsmoothed_is_bitwise_the_function(fun, dtype):
    with jax.enable_x64(dtype == np.float64):
        x = _hard_inputs(dtype)
        with np.errstate(invalid="ignore"):
            want = np.asarray(jax.jit(fun)(x))
        got = np.asarray(jax.jit(smoothjax.unsmoothed(fun))(x))
    assert got.dtype == want.dtype
    # XLA:CPU flushes a subnormal x to zero before its library remainder; the substitute keeps
    # fmod's exact answer (tested above), so subnormal inputs are left out here
    subnormal = (x != 0) & (np.abs(x) < np.finfo(dtype).tiny)
    assert subnormal.sum() > 0
    bad = ~_same_bits(got, want) & ~subnormal
    assert not bad.any(), (x[bad][:5], got[bad][:5], want[bad][:5])


def test_unsmoothed_lowers_without_the_library_remainder():
    x = jnp.linspace(-3.0, 3.0, 7)
    fun = lambda v: jnp.remainder(v, 1.0) + v % 4.0  # noqa: E731
    assert "remainder" in ops(fun, x)
    assert "remainder" not in ops(smoothjax.unsmoothed(fun), x)
    # a divisor that is not a power of two keeps `rem`
    assert "remainder" in ops(smoothjax.unsmoothed(lambda v: v % 3.0), x)


def test_unsmoothed_keeps_pytrees_keywords_and_python_numbers():
    def fun(a, pair, *, scale=2.0):
        return {"sum": a % 1.0 * scale + pair[0], "second": pair[1]}

    args = (jnp.array([1.25, -0.5]), (3.0, jnp.int32(4)))
    got = smoothjax.unsmoothed(fun)(*args, scale=3.0)
    want = fun(*args, scale=3.0)
    assert jax.tree_util.tree_structure(got) == jax.tree_util.tree_structure(want)
    for g, w in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
        assert g.dtype == w.dtype
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))


def test_unsmoothed_composes_with_jit_vmap_and_grad():
    fun = lambda v: jnp.sin(v) * (v % 1.0)  # noqa: E731
    wrapped = smoothjax.unsmoothed(fun)
    x = jnp.linspace(-2.3, 2.9, 11)
    np.testing.assert_allclose(np.asarray(jax.vmap(wrapped)(x)), np.asarray(fun(x)),
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(jax.grad(wrapped)))(x)),
                               np.asarray(jax.vmap(jax.grad(fun))(x)), rtol=1e-6, atol=1e-6)


def test_unsmoothed_renders_a_scene_as_written():
    """The benchmark's no AA: the same frame as the shader as written (a fract-based scene),
    and no library remainder left in the pixel program."""
    from smoothjax.render import pixel_grid, render_planar
    from smoothjax.scenes import get_scene

    scene = get_scene("sin_quadratic_bumps", width=48, height=32)
    got = render_planar(smoothjax.unsmoothed(scene.fn), 48, 32)
    want = render_planar(scene.fn, 48, 32)
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=0, atol=2e-6)
    gx, gy = pixel_grid(48, 32)
    t = jnp.zeros_like(gx)
    assert "remainder" in ops(scene.fn, gx, gy, t)
    assert "remainder" not in ops(smoothjax.unsmoothed(scene.fn), gx, gy, t)
