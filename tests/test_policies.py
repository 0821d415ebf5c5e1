"""Per-node policies: presets, genomes, JSON, static against dynamic, populations."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import smoothjax
from corpus import lighting


def scene_like(x, y):
    """A small shader: lighting, a checker step, a fract ring, a select and a product."""
    base = lighting(x, y)
    ring = (jnp.sqrt(x * x + y * y) * 0.2) % 1.0
    stripes = jnp.where(jnp.sin(x * 0.7) * jnp.cos(y * 0.3) > 0.1, ring, 1.0 - ring)
    return base * stripes + jnp.floor(y * 0.1) * 0.05, jnp.maximum(x * y * 0.01, 0.2) ** 2


XS = jnp.linspace(0.0, 40.0, 64)
YS = jnp.linspace(3.0, 25.0, 64)


@pytest.fixture(scope="module")
def scene_nodes():
    return smoothjax.nodes(scene_like, XS, YS, sigma=0.5, argnums=(0, 1))


def test_presets():
    assert (smoothjax.Policy.preset("gaussian").uniform_gene[0]
            == smoothjax.FAMILIES.index("gaussian"))
    mc = smoothjax.Policy.preset("msaa16").uniform_gene
    assert smoothjax.FAMILIES[mc[0]] == "mc" and smoothjax.SAMPLE_COUNTS[mc[2]] == 16
    assert smoothjax.Policy.preset("mc4").uniform_gene == mc[:2] + (1,)
    with pytest.raises(ValueError, match="unknown preset"):
        smoothjax.Policy.preset("fancy")
    with pytest.raises(ValueError, match="sample count"):
        smoothjax.Policy.preset("mc3")


def test_nodes_are_stable(scene_nodes):
    again = smoothjax.nodes(scene_like, XS, YS, sigma=0.5, argnums=(0, 1))
    other_shape = smoothjax.nodes(scene_like, XS[:5], YS[:5], sigma=0.5, argnums=(0, 1))
    assert [n.path for n in scene_nodes] == [n.path for n in again] == [n.path for n in other_shape]
    assert all(n.families and "gaussian" in n.families for n in scene_nodes)
    assert all(n.source.split(":")[0].endswith(("test_policies.py", "corpus.py"))
               for n in scene_nodes)
    assert [n.index for n in scene_nodes] == list(range(len(scene_nodes)))


@pytest.mark.parametrize("fn, flat", [
    (jnp.floor, True), (jnp.sign, True), (jnp.round, True), (lambda x: x > 0.5, True),
    (jnp.sin, False), (jnp.abs, False), (lambda x: jnp.maximum(x, 0.5), False),
    (lambda x: x % 2.0, False),
])
def test_nodes_know_a_zero_derivative(fn, flat):
    """`NodeInfo.flat`: the node's derivative is identically zero, from its jvp (so that,
    linearised, it passes on no variance: what the cost model's liveness relies on)."""
    node = smoothjax.nodes(fn, XS, sigma=0.5)[-1]
    assert node.flat is flat


@pytest.mark.parametrize("join", [
    lambda a, b: jnp.where(jnp.arange(a.shape[0]) > 3, a, b),  # select_n on an exact predicate
    lambda a, b: jnp.concatenate([a, b]),
    lambda a, b: jnp.stack([a, b])[::-1],
])
def test_node_inputs_follow_every_operand_of_a_non_node_operation(join):
    """`NodeInfo.inputs` lists every node that feeds a node, also through a non-node
    operation that joins two nodes' outputs (the cost model's liveness and Monte Carlo
    boundaries, and subtree mutation, read these edges)."""
    nodes = smoothjax.nodes(lambda x: jnp.cos(join(jnp.sin(x), jnp.exp(x))), XS, sigma=0.5)
    assert [(n.primitive, n.inputs) for n in nodes] == [("sin", ()), ("exp", ()), ("cos", (0, 1))]


def test_python_float_and_float32_arguments_give_the_same_nodes():
    # A weakly typed 0.0 and a float32 0.0 trace to different jaxprs; the transform makes them
    # strongly typed so that a policy recorded with one applies to calls with the other.
    def shader(x, t):
        return jnp.sin(x * 3.0 + t) * jnp.floor(x + t)

    from_float = smoothjax.nodes(shader, XS, 0.0, sigma=0.5)
    from_array = smoothjax.nodes(shader, XS, jnp.float32(0.0), sigma=0.5)
    assert [n.path for n in from_float] == [n.path for n in from_array]
    policy = smoothjax.Policy.random(from_float, seed=1)
    out_float = smoothjax.smooth(shader, sigma=0.5, policy=policy)(XS, 0.0)
    out_array = smoothjax.smooth(shader, sigma=0.5, policy=policy)(XS, jnp.float32(0.0))
    np.testing.assert_allclose(out_float, out_array, rtol=1e-6)


def test_json_round_trip_and_mismatch(scene_nodes, tmp_path):
    policy = smoothjax.Policy.random(scene_nodes, seed=3)
    policy = policy.with_rho(np.linspace(-0.5, 0.5, len(scene_nodes)).astype(np.float32))
    path = tmp_path / "policy.json"
    policy.save(path)
    data = json.loads(path.read_text())
    assert data["jax_version"] == jax.__version__ and data["fingerprint"] == policy.fingerprint
    loaded = smoothjax.Policy.load(path, scene_nodes)
    np.testing.assert_array_equal(loaded.genome, policy.genome)
    np.testing.assert_allclose(loaded.rho, policy.rho)
    other = smoothjax.nodes(lambda x, y: jnp.sin(x) + y, XS, YS, sigma=0.5, argnums=(0, 1))
    with pytest.raises(smoothjax.PolicyMismatchError):
        smoothjax.Policy.load(path, other)
    with pytest.raises(smoothjax.PolicyMismatchError):
        smoothjax.smooth(lambda x, y: jnp.sin(x) + y, 0.5, argnums=(0, 1), policy=loaded)(XS, YS)


def _moments(policy, key, x, y):
    return smoothjax.smooth_moments(scene_like, 0.5, argnums=(0, 1), policy=policy, key=key)(x, y)


# One compilation of the dynamic program serves every seed (the genome and key are arguments).
_dynamic_moments = jax.jit(_moments)


@pytest.mark.parametrize("seed", range(4))
def test_static_and_dynamic_agree(scene_nodes, seed):
    """The same random policy (random families, correlation modes, counts, constant
    correlations and variance factors) gives the same image through the static path (only the
    chosen rules traced) and the dynamic path (the genome a runtime argument): 1e-6 relative."""
    rng = np.random.default_rng(seed)
    policy = smoothjax.Policy.random(scene_nodes, seed=seed)
    policy = policy.with_rho(rng.uniform(-0.9, 0.9, len(scene_nodes)).astype(np.float32))
    policy = policy.with_std_scale(rng.uniform(0.5, 1.5, len(scene_nodes)).astype(np.float32))
    key = jax.random.PRNGKey(seed)
    static = jax.jit(lambda k, x, y: _moments(policy, k, x, y))(key, XS, YS)
    # Both dynamic programs: Monte Carlo masked to n of the largest count's slots, and looping
    # over n slots (`count_loops`, the population evaluator's; sums in another order: 1e-5).
    for count_loops, tol in ((False, 1e-6), (True, 1e-5)):
        dynamic = _dynamic_moments(policy.replace(count_loops=count_loops), key, XS, YS)
        for s, d in zip(jax.tree_util.tree_leaves(static), jax.tree_util.tree_leaves(dynamic)):
            np.testing.assert_allclose(np.asarray(d), np.asarray(s), rtol=tol, atol=tol)


def test_counter_based_draws_one_slot_at_a_time():
    """`normals_at` (a dynamic Monte Carlo node's draws, slot by slot) gives the very numbers of
    `normals`' slots."""
    from smoothjax._random import normals, normals_at, seed_from_key

    seed = seed_from_key(jax.random.PRNGKey(3))
    every = normals(seed, 11, 32, (5, 7), jnp.float32)
    one_by_one = jax.jit(jax.vmap(lambda k: normals_at(seed, 11, k, (5, 7), jnp.float32)))(
        jnp.arange(32))
    np.testing.assert_array_equal(np.asarray(one_by_one), np.asarray(every))


def test_dynamic_policy_differentiates():
    """Reverse mode through a dynamic program with Monte Carlo nodes (the default, masked slots):
    the gradient is the static program's."""
    f = lambda x: jnp.sin(3.0 * x) * jnp.floor(x)  # noqa: E731
    xs = jnp.linspace(-2.0, 2.0, 16)
    node_list = smoothjax.nodes(f, xs, sigma=0.3)
    genome = np.tile(np.asarray(smoothjax.Policy.preset("mc8").uniform_gene, np.int32),
                     (len(node_list), 1))

    def total(x, g):
        policy = smoothjax.Policy.from_genome(node_list, g)
        return jnp.sum(smoothjax.smooth(f, 0.3, policy=policy)(x))

    dynamic = jax.jit(jax.grad(total))(xs, jnp.asarray(genome))  # genome traced: dynamic
    static = jax.grad(total)(xs, genome)
    np.testing.assert_allclose(np.asarray(dynamic), np.asarray(static), rtol=1e-5, atol=1e-6)


def small_shader(x, y):
    """Few nodes: under vmap every family of every node is traced and run (select), which for
    `scene_like` costs minutes of compilation; the search itself uses `lax.map`."""
    return jnp.sin(x * 0.7) * jnp.floor(y * 0.1)


def test_population_evaluates_with_one_compilation():
    node_list = smoothjax.nodes(small_shader, XS, YS, sigma=0.5, argnums=(0, 1))
    traces = []

    def error(p, x, y):
        traces.append(1)
        out = smoothjax.smooth(small_shader, 0.5, argnums=(0, 1), policy=p)(x, y)
        return jnp.mean(jnp.abs(out))

    def population(seed):
        genomes = np.stack([smoothjax.Policy.random(node_list, seed=seed * 100 + i).genome
                            for i in range(40)])
        return smoothjax.Policy.from_genome(node_list, genomes)

    by_vmap = jax.jit(jax.vmap(error, in_axes=(0, None, None)))
    by_map = jax.jit(lambda ps, x, y: jax.lax.map(lambda p: error(p, x, y), ps))
    first, second = population(1), population(2)
    out_v = [by_vmap(first, XS, YS), by_vmap(second, XS, YS)]
    assert len(traces) == 1
    out_m = [by_map(first, XS, YS), by_map(second, XS, YS)]
    assert len(traces) == 2
    np.testing.assert_allclose(out_m[0], out_v[0], rtol=1e-5)
    assert np.ptp(np.asarray(out_m[1])) > 0  # the individuals really differ
    # Each individual matches its own static program.
    single = smoothjax.Policy.from_genome(node_list, second.genome[7])
    np.testing.assert_allclose(float(jax.jit(lambda x, y: error(single, x, y))(XS, YS)),
                               float(out_m[1][7]), rtol=1e-5)


def test_restricted_dynamic_policy():
    node_list = smoothjax.nodes(small_shader, XS, YS, sigma=0.5, argnums=(0, 1))
    genome = smoothjax.Policy.random(node_list, seed=5, families=("none", "dorn")).genome
    policy = smoothjax.Policy.from_genome(node_list, genome)
    run = lambda p: smoothjax.smooth(  # noqa: E731
        small_shader, 0.5, argnums=(0, 1), policy=p)(XS, YS)
    full = jax.jit(run)(policy)
    restricted = jax.jit(run)(policy.restricted(("none", "dorn")))
    assert smoothjax.FAMILIES.index("dorn") in np.asarray(genome)[:, 0]
    np.testing.assert_allclose(full, restricted, rtol=1e-6, atol=1e-6)


def test_calibrated_constant_correlation():
    """D4: the per-node Pearson correlation of the operands from jittered samples. For
    a = sin(x), b = sin(x) + 0.1 cos(x) it is close to 1, and the constant mode then gets the
    variance of a - b right where the zero mode does not."""
    f = lambda x: jnp.sin(x) - (jnp.sin(x) + 0.1 * jnp.cos(x))  # noqa: E731
    xs = jnp.linspace(0.0, 3.0, 200)
    node_list = smoothjax.nodes(f, xs, sigma=0.2)
    base = smoothjax.Policy.from_genes(node_list, {}, default="gaussian")
    calibrated = smoothjax.calibrate(f, base, xs, sigma=0.2)
    sub = [n.index for n in node_list if n.primitive == "sub"][0]
    assert calibrated.rho[sub] > 0.9
    constant = calibrated.replace(genome=np.asarray(calibrated.genome).copy())
    constant.genome[:, 1] = smoothjax.CORRELATIONS.index("constant")
    truth = 0.01 * 0.04 * np.sin(1.3) ** 2  # Var[-0.1 cos X] ~ 0.01 sin^2(mu) sigma^2
    _, var_zero = smoothjax.smooth_moments(f, 0.2, policy=base)(1.3)
    _, var_const = smoothjax.smooth_moments(f, 0.2, policy=constant)(1.3)
    assert abs(float(var_const) - truth) < 0.1 * abs(float(var_zero) - truth)
    with pytest.raises(ValueError, match="per-node policy"):
        smoothjax.calibrate(f, smoothjax.Policy.uniform("gaussian"), xs, sigma=0.2)
