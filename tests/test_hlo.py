"""What the smoothed program leaves out, checked on the lowered program (issue "Leave out what a
scene does not need"): exact sub-computations bind the original primitives, unread variances are
not computed, and `node_costs` prices every node under every family.

Operations are counted in the StableHLO text of `jax.jit(f).lower(...)`: one per line that
assigns the result of a `stablehlo.*` op (generic `"stablehlo.*"` form included), constants left
out, which is the same under jax 0.10 and 0.12."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

import smoothjax
from smoothjax import FAMILIES, SAMPLE_COUNTS, _cost

_OP = re.compile(r'=\s*"?stablehlo\.(?!constant\b)([a-z_]+)')


def ops(fun, *args) -> list[str]:
    """The non-constant StableHLO operations of `fun` lowered at `args`."""
    return _OP.findall(jax.jit(fun).lower(*args).as_text())


def _chain(t):
    for _ in range(12):
        t = jnp.cos(t) * 1.1 + 0.3
    return t


def _control(x):
    y = lax.cond(x[0] > 0, jnp.sin, lambda v: jnp.cos(v) * 2.0, x)
    y = lax.fori_loop(0, 5, lambda i, v: jnp.sin(v) + 0.1 * i, y)
    return lax.while_loop(lambda c: c[0] < 3, lambda c: (c[0] + 1, c[1] * 0.9), (0, y))[1]


def _mixed(x, t):
    return jnp.where(x > 0.2, jnp.exp(-x) * t, jnp.tanh(x)) + jnp.floor(x * t)


PROGRAMS = {
    "elementwise": (lambda x: jnp.sin(x) * jnp.exp(x) + jnp.tanh(x) ** 2, 1),
    "reductions": (lambda x: jnp.sum(jnp.maximum(x, 0.1) ** 3) / jnp.max(jnp.abs(x)), 1),
    "control_flow": (_control, 1),
    "jit_and_custom_jvp": (lambda x: jax.jit(jax.nn.relu)(x) + jax.nn.softplus(x), 1),
    "two_arguments": (_mixed, 2),
}


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_sigma_zero_lowers_to_the_original_program(name):
    fun, arity = PROGRAMS[name]
    args = [jnp.linspace(-1.0, 1.0, 8) + 0.1 * i for i in range(arity)]
    argnums = tuple(range(arity))
    original = ops(fun, *args)
    for policy in ("gaussian", "mc8", "box"):
        smoothed = smoothjax.smooth(fun, (0.0,) * arity if arity > 1 else 0.0, argnums=argnums,
                                    policy=policy)
        assert sorted(ops(smoothed, *args)) == sorted(original), policy
    assert len(original) > 3
    if name == "control_flow":
        assert {"case", "while"} <= set(original)


@pytest.mark.parametrize("policy", ["gaussian", "box", "mc8", "quadrature"])
def test_exact_sub_computations_bind_the_original_primitives(policy):
    """Smoothing only x in sin(x) * chain(t): the t chain costs what it costs unsmoothed, the
    smoothed part what sin(x) * c costs with c an exact input."""
    x, t = jnp.linspace(-1.0, 1.0, 8), jnp.full(8, 0.3)
    def chained(x, t):
        return jnp.sin(x) * _chain(t)

    def scaled(x, c):
        return jnp.sin(x) * c

    with_chain = ops(smoothjax.smooth(chained, 0.5, policy=policy), x, t)
    with_input = ops(smoothjax.smooth(scaled, 0.5, policy=policy), x, t)
    chain = ops(_chain, t)
    assert len(with_chain) == len(with_input) + len(chain)
    # The chain's cosines appear once each (no variance or sample copies of them).
    assert with_chain.count("cosine") == with_input.count("cosine") + chain.count("cosine") == (
        with_input.count("cosine") + 12
    )


@pytest.mark.parametrize("policy", ["gaussian", "dorn", "box", "quadrature", "delta"])
def test_unread_output_variances_are_not_computed(policy):
    fun = lambda x: jnp.sin(x) * jnp.exp(x) + jnp.tanh(2.0 * x)  # noqa: E731
    x = jnp.linspace(-1.0, 1.0, 8)
    mean_only = ops(smoothjax.smooth(fun, 0.5, policy=policy), x)
    moments = ops(smoothjax.smooth_moments(fun, 0.5, policy=policy), x)
    assert len(mean_only) < len(moments)


def test_node_costs_per_node_and_family():
    x = jnp.linspace(-1.0, 1.0, 16)
    fun = lambda x: jnp.sin(x) * jnp.exp(x) + jnp.floor(x)  # noqa: E731
    costs = smoothjax.node_costs(fun, x, sigma=0.5)
    nodes = smoothjax.nodes(fun, x, sigma=0.5)
    assert costs.table.shape == (len(nodes), len(FAMILIES), len(SAMPLE_COUNTS))
    assert np.all(costs.table > 0)
    mc, quad = FAMILIES.index("mc"), FAMILIES.index("quadrature")
    none, gaussian = FAMILIES.index("none"), FAMILIES.index("gaussian")
    for node in nodes:
        row = costs.table[node.index]
        assert np.all(np.diff(row[mc]) > 0), node  # more samples cost more
        assert row[mc, SAMPLE_COUNTS.index(32)] > 8 * row[mc, SAMPLE_COUNTS.index(2)] / 2
        assert row[quad, 4] > row[quad, 0]  # k = 7 against k = 3
        if node.primitive in ("sin", "exp"):  # the plain primitive costs less than the integral
            assert row[none, 0] < row[gaussian, 0], node
    summary = costs.summary()
    assert [r["primitive"] for r in summary] == [n.primitive for n in nodes]
    # Monte Carlo counts between 2 and 32 are interpolated (prices affine in n): as traced.
    sizes = [max(int(np.prod(node.shape)), 1) for node in nodes]
    for n in (4, 8, 16):
        traced = _cost._traced_costs(fun, (x,), {}, 0.5, 0, smoothjax.Policy.uniform("mc", n=n))
        np.testing.assert_allclose(costs.table[:, mc, SAMPLE_COUNTS.index(n)],
                                   [traced.get(i, 0.0) / size for i, size in enumerate(sizes)],
                                   rtol=1e-12)
    # Genome pricing: a policy's cost is the base plus its nodes' entries.
    genome = np.zeros((len(nodes), 3), np.int32)
    genome[:, 0] = mc
    genome[:, 2] = SAMPLE_COUNTS.index(32)
    cheap = genome.copy()
    cheap[:, 2] = 0
    assert costs.of(genome) > costs.of(cheap) > costs.base
