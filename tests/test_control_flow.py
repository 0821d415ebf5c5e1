"""Control flow and calls under smoothing: random predicates become mixtures, exact ones stay
real branches; loops with exact trip counts run their smoothed bodies (carries whose exact or
random type changes on the way included); jit, custom_jvp and remat are inlined."""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax
from scipy.special import ndtr

import smoothjax

X = jnp.array([-0.4, 0.1, 0.3, 0.35, 0.9], jnp.float32)
SX, SY = 0.3, 0.2
Y = jnp.array([0.5, -1.0, 0.2, 1.3, 2.0], jnp.float32)
_GH_Z, _GH_W = np.polynomial.hermite_e.hermegauss(60)
_GH_W = _GH_W / _GH_W.sum()


def _gauss(g, mu, sigma):
    """E and Var of g(Y), Y ~ N(mu, sigma^2), by 60-point Gauss-Hermite in float64 (g smooth)."""
    vals = g(np.asarray(mu, float)[..., None] + sigma * _GH_Z)
    mean = vals @ _GH_W
    return mean, np.square(vals - mean[..., None]) @ _GH_W


def _branches(y):
    return 2.0 * y + 1.0, jnp.sin(y)


def _mixture_truth(x, y):
    """f = g1(Y) if X > 0.3 else g0(Y) with X, Y independent Gaussians: the predicate is
    independent of the branch values, so the mixture of the branch moments is exact."""
    p = ndtr((np.asarray(x, float) - 0.3) / SX)
    m1, v1 = _gauss(lambda t: 2.0 * t + 1.0, y, SY)
    m0, v0 = _gauss(np.sin, y, SY)
    mean = p * m1 + (1 - p) * m0
    return mean, p * v1 + (1 - p) * v0 + p * (1 - p) * (m1 - m0) ** 2


def _with_cond(x, y):
    return lax.cond(x > 0.3, lambda v: _branches(v)[0], lambda v: _branches(v)[1], y)


def _with_where(x, y):
    hi, lo = _branches(y)
    return jnp.where(x > 0.3, hi, lo)


@pytest.mark.parametrize("program", ["cond", "where"])
def test_random_predicates_are_mixtures(program):
    if program == "cond":  # scalar programs, vmapped outside: a real cond on a random predicate
        smoothed = jax.vmap(smoothjax.smooth_moments(_with_cond, (SX, SY), argnums=(0, 1)))
    else:
        smoothed = smoothjax.smooth_moments(_with_where, (SX, SY), argnums=(0, 1))
    mean, var = smoothed(X, Y)
    ref_mean, ref_var = _mixture_truth(X, Y)
    # float32 closed forms (Phi by erfc, sin(mu) e^(-v/2)): 1e-5 absolute is 100 eps.
    np.testing.assert_allclose(mean, ref_mean, atol=1e-5)
    np.testing.assert_allclose(var, ref_var, rtol=1e-4, atol=1e-6)


def _flagged(x, flag):
    return lax.cond(flag > 0, jnp.sin, lambda v: jnp.cos(v) * 2.0, x)


@pytest.mark.parametrize("flag", [1.0, -1.0])
def test_exact_predicates_stay_real_branches(flag):
    smoothed = smoothjax.smooth_moments(_flagged, 0.4)
    flag = jnp.float32(flag)
    mean, var = smoothed(X, flag)
    branch = jnp.sin if flag > 0 else (lambda v: jnp.cos(v) * 2.0)
    b_mean, b_var = smoothjax.smooth_moments(branch, 0.4)(X)
    np.testing.assert_array_equal(mean, b_mean)
    np.testing.assert_array_equal(var, b_var)
    text = jax.jit(smoothed).lower(X, flag).as_text()
    assert re.search(r'"?stablehlo\.case"?', text)
    # jnp.where with an exact condition selects the branch moments, element by element.
    where = smoothjax.smooth_moments(lambda x, c: jnp.where(c > 0, jnp.sin(x), jnp.cos(x)), 0.4)
    cond = jnp.array([1.0, -1.0, 1.0, -1.0, 1.0])
    m, v = where(X, cond)
    ms, vs = smoothjax.smooth_moments(jnp.sin, 0.4)(X)
    mc, vc = smoothjax.smooth_moments(jnp.cos, 0.4)(X)
    np.testing.assert_array_equal(m, jnp.where(cond > 0, ms, mc))
    np.testing.assert_array_equal(v, jnp.where(cond > 0, vs, vc))


def _monte_carlo(fun, x, sigma, n=400_000, seed=0):
    """float64 Monte Carlo of fun(x + sigma Z): means and variances per element."""
    z = np.random.default_rng(seed).standard_normal((n, 1))
    with jax.enable_x64(True):
        samples = np.asarray(jax.vmap(fun)(jnp.asarray(np.asarray(x, float) + sigma * z)))
    return samples.mean(axis=0), samples.var(axis=0)


def _fori(x):
    return lax.fori_loop(0, 5, lambda i, v: 0.9 * jnp.sin(v) + 0.2, x)


def _fori_unrolled(x):
    for _ in range(5):
        x = 0.9 * jnp.sin(x) + 0.2
    return x


# Bodies whose nodes each have one random operand (a sum of two correlated random values would
# test the correlation mode, not the loop).
def _while(x):
    def body(c):
        i, v = c
        return i + 1, 1.2 * jnp.tanh(v) + 0.1

    return lax.while_loop(lambda c: c[0] < 4, body, (0, x))[1]


def _while_unrolled(x):
    for _ in range(4):
        x = 1.2 * jnp.tanh(x) + 0.1
    return x


def _scan(x):
    def step(c, a):
        c = jnp.tanh(0.8 * c + a)
        return c, c * c

    _, ys = lax.scan(step, x, jnp.arange(4.0, dtype=x.dtype) * 0.25)
    return ys


def _scan_unrolled(x):
    ys = []
    for k in range(4):
        x = jnp.tanh(0.8 * x + 0.25 * k)
        ys.append(x * x)
    return jnp.stack(ys)


LOOPS = {"fori": (_fori, _fori_unrolled), "while": (_while, _while_unrolled),
         "scan": (_scan, _scan_unrolled)}


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_loops_with_exact_trip_counts(name):
    looped, unrolled = LOOPS[name]
    sigma = 0.05
    mean, var = smoothjax.smooth_moments(looped, sigma)(X)
    # The loop runs exactly the unrolled program's rules.
    u_mean, u_var = smoothjax.smooth_moments(unrolled, sigma)(X)
    np.testing.assert_allclose(mean, u_mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(var, u_var, rtol=1e-5, atol=1e-7)
    # Against float64 Monte Carlo (400000 samples: errors of 2e-3 of the spread on the mean and
    # 0.3 % on the variance): the Gaussian family refits a Gaussian at every node, an error of
    # order sigma^2 that builds up over the iterations; at sigma 0.05 within 5e-3 of the spread
    # on the mean and 5 % on the variance (at sigma 0.15, about 1 % and 15 %).
    ref_mean, ref_var = _monte_carlo(unrolled, X, sigma)
    spread = np.sqrt(ref_var)
    assert np.all(np.abs(mean - ref_mean) <= 5e-3 * spread + 1e-5), (mean, ref_mean)
    np.testing.assert_allclose(var, ref_var, rtol=0.05)


def test_monte_carlo_loops_match_their_reference():
    """Monte Carlo nodes in a loop body: with 32 samples per node, within 6 sigma / sqrt(32)."""
    mean, var = smoothjax.smooth_moments(_fori, 0.15, policy="mc32")(X)
    ref_mean, ref_var = _monte_carlo(_fori_unrolled, X, 0.15)
    assert np.all(np.isfinite(var)) and np.all(var >= 0)
    assert np.all(np.abs(mean - ref_mean) <= 6 * np.sqrt(ref_var / 32) + 1e-4)


def _promoted(x):
    """acc starts exact and turns random after one step; b only after two (it reads acc)."""

    def body(i, c):
        acc, b, v = c
        return acc + jnp.sin(v), b + 0.5 * acc, v

    acc, b, _ = lax.fori_loop(0, 4, body, (jnp.zeros_like(x), jnp.zeros_like(x), x))
    return acc, b


def _promoted_unrolled(x):
    acc, b = 0.0, 0.0
    for _ in range(4):
        acc, b = acc + jnp.sin(x), b + 0.5 * acc
    return acc, b


@pytest.mark.parametrize("policy", ["gaussian", "dorn", "quadrature"])
def test_carries_that_become_random(policy):
    (acc, b), (v_acc, v_b) = smoothjax.smooth_moments(_promoted, 0.3, policy=policy)(X)
    u_acc, u_b = smoothjax.smooth_moments(_promoted_unrolled, 0.3, policy=policy)(X)[0]
    # Both carries come out random (acc after one step, b after two) with the unrolled means;
    # the variances differ (the unrolled program adds the same sin(x) node to itself, rho = 1,
    # where a carry crosses the loop boundary as (mean, variance) only).
    assert np.all(v_acc > 0) and np.all(v_b > 0)
    np.testing.assert_allclose(acc, u_acc, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(b, u_b, rtol=1e-5, atol=1e-6)


def test_random_trip_count_is_a_clear_error():
    def fun(x):
        return lax.while_loop(lambda v: v < 3.0, lambda v: v + 1.0, x)

    with pytest.raises(smoothjax.UnsupportedPrimitiveError, match="trip count"):
        smoothjax.smooth(fun, 0.5)(jnp.float32(1.0))


@jax.custom_jvp
def _softclip(x):
    return jnp.tanh(x) * 2.0 + jnp.maximum(x, 0.0)


@_softclip.defjvp
def _softclip_jvp(primals, tangents):
    (x,), (t,) = primals, tangents
    return _softclip(x), t * 0.0  # a deliberately wrong derivative: rules ignore it


def _plain(x):
    return jnp.tanh(jnp.exp(0.5 * x)) * 2.0 + jnp.maximum(jnp.exp(0.5 * x), 0.0) + jnp.sin(x)


def _nested(x):
    inner = jax.jit(lambda v: _softclip(jnp.exp(0.5 * v)))
    return jax.checkpoint(lambda v: jax.jit(inner)(v) + jnp.sin(v))(x)


@pytest.mark.parametrize("policy", ["gaussian", "box", "dorn"])
def test_nested_calls_are_inlined(policy):
    mean, var = smoothjax.smooth_moments(_nested, 0.3, policy=policy)(X)
    p_mean, p_var = smoothjax.smooth_moments(_plain, 0.3, policy=policy)(X)
    np.testing.assert_allclose(mean, p_mean, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(var, p_var, rtol=1e-5, atol=1e-7)
    nested_nodes = smoothjax.nodes(_nested, X, sigma=0.3)
    assert [n.primitive for n in nested_nodes] == [
        n.primitive for n in smoothjax.nodes(_plain, X, sigma=0.3)
    ]
    assert any("jit" in n.path for n in nested_nodes)
    # The custom derivative is not the smoothed program's: its gradient is the rules'.
    grad = jax.grad(lambda x: jnp.sum(smoothjax.smooth(_nested, 0.3, policy=policy)(x)))(X)
    p_grad = jax.grad(lambda x: jnp.sum(smoothjax.smooth(_plain, 0.3, policy=policy)(x)))(X)
    np.testing.assert_allclose(grad, p_grad, rtol=1e-5, atol=1e-6)
    assert math.isfinite(float(jnp.sum(grad)))
