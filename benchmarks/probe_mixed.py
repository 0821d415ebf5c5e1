"""Frame times of mixed policies: one Monte Carlo node inside a Gaussian program, against the
uniform programs, in one process (`python -m benchmarks.probe_mixed`).

It runs on any commit of smoothjax (public API only), so a slowdown or a fix can be measured by
checking out the two commits and running it on each."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

import smoothjax
from smoothjax.render import render_planar
from smoothjax.scenes import get_scene

from . import _probe


def _ms(call, runs: int = 5) -> float:
    jax.block_until_ready(call())
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        jax.block_until_ready(call())
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def _uniform(node_list, preset: str) -> np.ndarray:
    gene = np.asarray(smoothjax.Policy.preset(preset).uniform_gene, np.int32)
    return np.tile(gene, (len(node_list), 1))


def small_program() -> None:
    def f(x):
        r = 20.0 * jnp.mod(x / 20.0, 1.0) - 2.0
        return jnp.sqrt(r**2 + 1.0)

    x = jnp.linspace(0.0, 1000.0, 153600)
    node_list = smoothjax.nodes(f, x, sigma=0.5)
    gauss, mc = _uniform(node_list, "gaussian"), _uniform(node_list, "msaa32")
    mixed = gauss.copy()
    mixed[1] = mc[1]  # the square, fed by the Gaussian remainder
    for label, genome in (("gaussian", gauss), ("gaussian + one mc32 node", mixed), ("mc32", mc)):
        policy = smoothjax.Policy.from_genome(node_list, genome)
        g = jax.jit(smoothjax.smooth(f, 0.5, policy=policy, key=jax.random.PRNGKey(0)))
        print(f"3-node program, 153600 points, {label:26s} {_ms(lambda: g(x)):8.1f} ms")


def circles() -> None:
    scene = get_scene("circles")
    z = jnp.zeros(64)
    node_list = smoothjax.nodes(scene.fn, z, z, z, sigma=(0.5, 0.5), argnums=(0, 1))
    gauss, mc = _uniform(node_list, "gaussian"), _uniform(node_list, "msaa32")
    cases = [("gaussian", gauss), ("mc32", mc)]
    for idx in (10, 15):
        mixed = gauss.copy()
        mixed[idx] = mc[idx]
        cases.append((f"gaussian + mc32 at node {idx} ({node_list[idx].primitive})", mixed))
    for label, genome in cases:
        policy = smoothjax.Policy.from_genome(node_list, genome)
        fn = smoothjax.smooth(scene.fn, (0.5, 0.5), argnums=(0, 1), policy=policy,
                              key=jax.random.PRNGKey(0))
        print(f"circles 480 x 320, {label:38s} {_ms(lambda: render_planar(fn, 480, 320)):8.1f} ms")


def main(argv: list[str] | None = None) -> None:
    _probe.parser(__spec__.name, __doc__).parse_args(argv)  # no options: --help only
    small_program()
    circles()


if __name__ == "__main__":
    main()
