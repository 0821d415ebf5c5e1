"""Variance adjustment (D10): the Nelder-Mead core really converges (the workaround for
optimistix 0.1.0's degenerate simplex), known factors are recovered, and the error falls on
smoothed programs whose standard deviations are deliberately off."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import smoothjax
from smoothjax.quality import (
    adjust_std_scale,
    adjust_variance,
    adjustable_nodes,
    clipped_rmse,
    nelder_mead,
    per_node_policy,
    variance_groups,
)
from smoothjax.quality._nelder_mead import RESTARTS, _solve


def rosenbrock(p):
    return jnp.sum(100.0 * (p[1:] - p[:-1] ** 2) ** 2 + (1.0 - p[:-1]) ** 2)


# -- the solver ------------------------------------------------------------------------------


def test_nelder_mead_reaches_the_5d_rosenbrock_minimum():
    res = nelder_mead(rosenbrock, jnp.zeros(5), step=0.5, rtol=1e-7, atol=1e-7, max_steps=3000)
    assert res.converged
    assert res.initial_value == pytest.approx(4.0)
    assert res.value < 1e-8
    np.testing.assert_allclose(res.x, np.ones(5), atol=1e-3)
    assert 200 < res.num_steps < 3000


@pytest.mark.skipif(optx.__version__ != "0.1.0", reason="documents optimistix 0.1.0's simplex bug")
def test_the_default_simplex_of_a_1d_array_does_not():
    # What the workaround avoids: the same solver handed a 1-D array searches a 2-D subspace
    # and stops far from the minimum (cpu-performance.md section 2).
    solver = optx.NelderMead(rtol=1e-7, atol=1e-7, rdelta=0.0, adelta=0.5)
    sol = optx.minimise(lambda p, _: rosenbrock(p), solver, jnp.zeros(5), max_steps=3000,
                        throw=False)
    assert float(rosenbrock(sol.value)) > 1.0


def test_nelder_mead_quadratic_every_coordinate_moves():
    target = jnp.arange(1.0, 6.0)
    res = nelder_mead(lambda p: jnp.sum((p - target) ** 2), jnp.zeros(5), rtol=1e-8,
                      atol=1e-8, max_steps=3000)
    np.testing.assert_allclose(res.x, np.arange(1.0, 6.0), atol=1e-3)


def test_nelder_mead_restarts_a_collapsed_simplex():
    # optimistix 0.1.0 stops at f = 0.025 here and reports success; a fresh simplex from its
    # best point finishes the job (scipy's Nelder-Mead on the same simplex reaches 1e-9).
    quadratic = lambda p: jnp.sum((p - 1.0) ** 2)
    res = nelder_mead(quadratic, jnp.zeros(2))
    assert res.converged and res.value < 1e-8
    np.testing.assert_allclose(res.x, np.ones(2), atol=1e-3)
    assert 2 <= res.stats["num_solves"] <= 4
    if optx.__version__ == "0.1.0":
        alone = nelder_mead(quadratic, jnp.zeros(2), restarts=0)
        assert alone.converged and alone.value > 1e-2 and alone.stats["num_solves"] == 1


def test_nelder_mead_restarts_cut_stagnation_on_random_quadratics():
    # 100 random 3-D quadratics, condition numbers up to about 140, minimum at a random point:
    # a stagnated solve ends above 1e-3 of the starting value. One jitted solve per restart
    # setting, called per problem: jax 0.10.2's XLA:CPU aborts compiling a vmapped optimistix
    # Nelder-Mead when multi-output fusion is on (which conftest turns on).
    rng = np.random.default_rng(0)
    a = rng.standard_normal((100, 3, 3))
    hessians = np.asarray(a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(3), np.float32)
    centres = np.asarray(rng.standard_normal((100, 3)), np.float32)

    def stagnated(restarts):
        @jax.jit
        def one(h, c):
            f = lambda p: 0.5 * (p - c) @ h @ (p - c)
            _, value, initial, _, _ = _solve(f, jnp.zeros(3), step=0.5, rtol=1e-4, atol=1e-6,
                                             max_steps=1000, restarts=restarts)
            return value > 1e-3 * initial
        return sum(bool(one(h, c)) for h, c in zip(hessians, centres))

    assert stagnated(RESTARTS) <= 2
    if optx.__version__ == "0.1.0":
        assert stagnated(0) >= 10  # what the restarts repair (28 of 100 with this seed)


def test_nelder_mead_with_x64_and_a_float32_start():
    with jax.enable_x64(True):
        res = nelder_mead(rosenbrock, np.zeros(5, np.float32), rtol=1e-10, atol=1e-10,
                          max_steps=4000)
        assert res.x.dtype == np.float64
        assert res.value < 1e-14
        np.testing.assert_allclose(res.x, np.ones(5), atol=1e-6)


def test_nelder_mead_keeps_the_start_on_a_plateau():
    res = nelder_mead(lambda p: jnp.float32(1.0) + 0.0 * jnp.sum(p), jnp.zeros(3), max_steps=50)
    np.testing.assert_array_equal(res.x, np.zeros(3))
    assert res.value == res.initial_value == 1.0


def test_nelder_mead_rejects_bad_arguments():
    with pytest.raises(ValueError, match="at least one"):
        nelder_mead(rosenbrock, np.zeros(0))
    with pytest.raises(ValueError, match="step"):
        nelder_mead(rosenbrock, np.zeros(2), step=0.0)
    with pytest.raises(ValueError, match="restarts"):
        nelder_mead(rosenbrock, np.zeros(2), restarts=-1)


# -- node selection and groups ---------------------------------------------------------------

K = 1.3


def two_steps(x):
    return (jnp.sin(K * x) > 0.3).astype(jnp.float32) + (jnp.cos(0.7 * K * x) > -0.2).astype(
        jnp.float32)


def wave(x, y):
    return (jnp.sin(K * x) + jnp.sin(K * y) > 0.3).astype(jnp.float32)


def test_adjustable_nodes_skip_terminal_sums_and_none():
    xs = jnp.linspace(0.0, 20.0, 16)
    nodes = smoothjax.nodes(two_steps, xs, sigma=0.5)
    assert [n.primitive for n in nodes] == ["sin", "gt", "cos", "gt", "add"]
    # The comparisons only feed the final sum: their variance never reaches a mean.
    assert adjustable_nodes(nodes, "gaussian") == [0, 2]
    genome = np.asarray(per_node_policy("gaussian", nodes).genome).copy()
    genome[0, 0] = smoothjax.FAMILIES.index("none")
    assert adjustable_nodes(nodes, smoothjax.Policy.from_genome(nodes, genome)) == [2]


def test_groups_auto_node_primitive_blocks():
    xs = jnp.zeros(4)
    from smoothjax.scenes import get_scene

    scene = get_scene("checkerboard")
    nodes = smoothjax.nodes(scene.fn, xs, xs, xs, sigma=0.5, argnums=(0, 1))
    adjustable = adjustable_nodes(nodes, "gaussian")
    assert len(adjustable) > 8
    groups, how = variance_groups(nodes, "gaussian", max_groups=8)
    prims = {nodes[i].primitive for i in adjustable}
    assert how == ("primitive" if len(prims) <= 8 else "blocks")
    assert sorted(i for g in groups for i in g) == adjustable
    groups, how = variance_groups(nodes, "gaussian", max_groups=3)
    assert how == "blocks" and len(groups) == 3
    assert [i for g in groups for i in g] == adjustable  # contiguous, in genome order
    groups, how = variance_groups(nodes, "gaussian", max_groups=len(adjustable))
    assert how == "node" and groups == tuple((i,) for i in adjustable)
    with pytest.raises(ValueError, match="grouping"):
        variance_groups(nodes, "gaussian", mode="by_colour")


def test_explicit_groups_are_checked():
    xs = jnp.linspace(0.0, 20.0, 16)
    with pytest.raises(ValueError, match="two variance groups"):
        adjust_std_scale(two_steps, "gaussian", (xs,), two_steps(xs), sigma=0.5,
                         groups=[[0], [0, 2]])
    with pytest.raises(ValueError, match="out of range"):
        adjust_std_scale(two_steps, "gaussian", (xs,), two_steps(xs), sigma=0.5, groups=[[9]])


def test_per_node_policy_equals_the_uniform_one():
    xs = jnp.linspace(0.0, 20.0, 32)
    nodes = smoothjax.nodes(two_steps, xs, sigma=0.5)
    a = smoothjax.smooth(two_steps, 0.5, policy="dorn")(xs)
    b = smoothjax.smooth(two_steps, 0.5, policy=per_node_policy("dorn", nodes))(xs)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


# -- the fit ---------------------------------------------------------------------------------


def test_recovers_known_factors():
    # The target is the smoothed program itself with factors 2 (sin) and 0.5 (cos): the loss is
    # exactly 0 there, and the fit, starting at 1, must find it.
    xs = jnp.linspace(0.0, 20.0, 300)
    nodes = smoothjax.nodes(two_steps, xs, sigma=0.5)
    base = per_node_policy("gaussian", nodes)
    true = np.array([2.0, 1.0, 0.5, 1.0, 1.0], np.float32)
    target = smoothjax.smooth(two_steps, 0.5, policy=base.with_std_scale(true))(xs)
    policy, info = adjust_std_scale(two_steps, base, (xs,), target, sigma=0.5, nodes=nodes,
                                    rtol=1e-5, atol=1e-6)
    assert info.groups == ((0,), (2,)) and info.grouping == "node"
    assert info.converged
    np.testing.assert_allclose(info.factors, [2.0, 0.5], rtol=1e-2)
    np.testing.assert_allclose(np.asarray(policy.std_scale), true, rtol=1e-2)
    assert info.error_before > 0.1 and info.error_after < 1e-4


@pytest.fixture(scope="module")
def wave_problem():
    rng = np.random.default_rng(0)
    n = 300
    x = rng.uniform(0, 20, n).astype(np.float32)
    y = rng.uniform(0, 20, n).astype(np.float32)
    z = rng.standard_normal((4000, 2)) * 0.5
    # Ground truth: the Gaussian-filtered function, 4000 samples per point.
    gt = np.mean(np.sin(K * (x[None] + z[:, :1])) + np.sin(K * (y[None] + z[:, 1:])) > 0.3,
                 axis=0).astype(np.float32)
    nodes = smoothjax.nodes(wave, x, y, sigma=0.5, argnums=(0, 1))
    base = per_node_policy("gaussian", nodes)
    out = smoothjax.smooth(wave, 0.5, argnums=(0, 1), policy=base)(x, y)
    unscaled = float(np.sqrt(np.mean((np.asarray(out) - gt) ** 2)))
    return x, y, gt, nodes, base, unscaled


@pytest.mark.parametrize("start", [3.0, 0.3])
def test_error_falls_when_the_sigmas_are_off(wave_problem, start):
    x, y, gt, nodes, base, unscaled = wave_problem
    assert [n.primitive for n in nodes] == ["sin", "sin", "add", "gt"]
    off = base.with_std_scale(np.full(len(nodes), start, np.float32))
    # One factor for the three nodes whose spread reaches the comparison.
    policy, info = adjust_std_scale(wave, off, (x, y), gt, sigma=0.5, argnums=(0, 1),
                                    nodes=nodes, groups=[[0, 1, 2]])
    assert info.error_before > 5 * unscaled  # about 0.29 (x3) and 0.20 (x0.3) against 0.027
    assert info.error_after < 0.2 * info.error_before
    assert info.error_after < 1.05 * unscaled
    # With one shared factor f the comparison sees (start f)^2 times the right spread: the fit
    # must bring start * f back to about 1 (0.98 measured).
    final = np.asarray(policy.std_scale)
    np.testing.assert_allclose(final[:3], 1.0, rtol=0.1)
    assert final[3] == pytest.approx(start)  # not adjustable: left as it was
    # Per-node factors reach the same error; the spread the comparison sees is their product.
    policy, info = adjust_std_scale(wave, off, (x, y), gt, sigma=0.5, argnums=(0, 1),
                                    nodes=nodes)
    assert info.grouping == "node" and len(info.factors) == 3
    assert info.error_after < 1.05 * unscaled
    s = np.asarray(policy.std_scale)
    assert 0.7 < 0.5 * (s[0] + s[1]) * s[2] < 1.4


def pixel_wave(x, y, t):
    """A small scene-like pixel function: three channels, one of them leaving [0, 1]."""
    r = (jnp.sin(K * x) + jnp.sin(K * y + t) > 0.3).astype(jnp.float32)
    g = 0.5 + 0.7 * jnp.sin(0.5 * x) * jnp.cos(0.4 * y)
    return r, g, 0.5 * r


def test_scene_client_matches_the_training_error():
    # The scene client on a pixel function (real scenes compile for long: the report command
    # `python -m smoothjax.quality.report variance` runs them). Its errors are the D12
    # training errors of the renderer's own evaluation.
    from smoothjax.render import render_points, training_error, training_set

    ts = training_set(pixel_wave, 40, 30, n_points=300, samples=256, cache=False, name="wave")
    off = per_node_policy("gaussian", smoothjax.nodes(
        pixel_wave, ts.x, ts.y, ts.t, sigma=0.5, argnums=(0, 1)))
    off = off.with_std_scale(np.full(len(off.node_paths), 2.0, np.float32))
    policy, info = adjust_variance(pixel_wave, off, ts.x, ts.y, ts.t, ts.ground_truth)
    before = training_error(render_points(
        smoothjax.smooth(pixel_wave, 0.5, argnums=(0, 1), policy=off), ts.x, ts.y, ts.t),
        ts.ground_truth)
    after = training_error(render_points(
        smoothjax.smooth(pixel_wave, 0.5, argnums=(0, 1), policy=policy), ts.x, ts.y, ts.t),
        ts.ground_truth)
    assert info.error_before == pytest.approx(before, rel=1e-4)
    assert info.error_after == pytest.approx(after, rel=1e-4)
    assert info.error_after < 0.5 * info.error_before
    assert policy.std_scale.shape == (len(policy.node_paths),)
    # The adjusted policy survives a JSON round trip.
    again = smoothjax.Policy.from_json(policy.to_json())
    np.testing.assert_allclose(np.asarray(again.std_scale), np.asarray(policy.std_scale))


def test_clipped_rmse_is_the_d12_error():
    from smoothjax.render import training_error

    rng = np.random.default_rng(1)
    est = rng.normal(0.5, 0.6, (50, 3)).astype(np.float32)
    est[3, 1] = np.nan
    ref = rng.random((50, 3)).astype(np.float32)
    planes = tuple(est[:, c] for c in range(3))
    assert float(clipped_rmse(planes, ref)) == pytest.approx(training_error(est, ref), rel=1e-6)
    grey = est[:, 0]
    assert float(clipped_rmse(grey, ref)) == pytest.approx(
        training_error(np.repeat(grey[:, None], 3, 1), ref), rel=1e-6)
