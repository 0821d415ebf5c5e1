"""Probe: do a search's real timings gain from compiling their programs in threads?

    python -m benchmarks.probe_compile_threads bricks_ripples 12 4

Builds 2 x COUNT random mixed programs of the scene (a random gene on every node, as the cost
model's calibration draws them) and makes the first call of each (trace, compile, one run on
every STRIDE-th block of rows, as the search's timer does): COUNT one after another, then COUNT
more in a pool of `COMPILE_THREADS` threads (`StaticTimer.seconds_many`). Prints the wall time
of each batch and each program's first-call and second-call seconds.
"""
import time
from concurrent.futures import ThreadPoolExecutor

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("stride", type=int, metavar="STRIDE",
                        help="run every STRIDE-th block of rows")
    parser.add_argument("count", type=int, metavar="COUNT", help="programs per batch")
    args = parser.parse_args(argv)
    name, stride, count = args.scene, args.stride, args.count
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax
    import jax.numpy as jnp
    import numpy as np

    import smoothjax
    from smoothjax.render import SIGMA_PX, render_planar
    from smoothjax.scenes import get_scene
    from smoothjax.search._cost_model import COMPILE_THREADS
    from smoothjax.search._genetic import GeneticConfig, Operators, mixed_genomes

    scene = get_scene(name, width=480, height=320)
    probe = jnp.zeros(64)
    nodes = smoothjax.nodes(scene.fn, probe, probe, probe, sigma=(SIGMA_PX, SIGMA_PX),
                            argnums=(0, 1))
    ops = Operators(nodes, GeneticConfig())

    def programs(seed):
        return [smoothjax.smooth(scene.fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1),
                                 policy=smoothjax.Policy.from_genome(nodes, g),
                                 key=jax.random.PRNGKey(0))
                for g in mixed_genomes(ops, count, np.random.default_rng(seed))]

    def first_calls(fn):
        t0 = time.perf_counter()
        jax.block_until_ready(render_planar(fn, 480, 320, block_stride=stride))
        t1 = time.perf_counter()
        jax.block_until_ready(render_planar(fn, 480, 320, block_stride=stride))
        return t1 - t0, time.perf_counter() - t1

    for threads, seed in ((1, 1), (COMPILE_THREADS, 2)):
        batch = programs(seed)
        t0 = time.perf_counter()
        with ThreadPoolExecutor(threads) as pool:
            spent = list(pool.map(first_calls, batch))
        print(f"{count} programs, {threads} thread(s): {time.perf_counter() - t0:6.1f} s  "
              f"(first / second call: {', '.join(f'{a:.1f} / {b:.2f}' for a, b in spent)})",
              flush=True)


if __name__ == "__main__":
    main()
