"""Probe: how much repeated timings of one program spread, in absolute seconds and relative to
no AA timed alternately with it (what `StaticTimer` records since it alternates).

Ten programs of a scene (five uniform presets and five random mixed genomes) are compiled once,
then each is timed four times in a shuffled order, each time as the median of 5 and of 40 runs,
alone and alternately with the no-AA program. Prints, per way of timing, the coefficient of
variation of the four repeats (mean and largest over the programs) and the programs' mean times
relative to the first program's.

    python -m benchmarks.probe_timing_noise sin_quadratic
"""
import os
import statistics
import time

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("--repeats", type=int, default=4)
    args = parser.parse_args(argv)
    # as the benchmark
    os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    import jax
    import jax.numpy as jnp
    import numpy as np

    import smoothjax
    from smoothjax.render import SIGMA_PX, pixel_grid, render_planar
    from smoothjax.scenes import get_scene
    from smoothjax.search._genetic import GeneticConfig, Operators, mixed_genomes, uniform_genome

    smoothjax.enable_multi_output_fusion()
    scene = get_scene(args.scene, width=480, height=320)
    gx, gy = pixel_grid(480, 320)
    nodes = smoothjax.nodes(scene.fn, gx[:4, :4], gy[:4, :4], jnp.zeros((4, 4)),
                            sigma=(SIGMA_PX, SIGMA_PX), argnums=(0, 1))
    cheap = ("gaussian", "dorn", "box", "delta", "none")
    genomes = [uniform_genome(len(nodes), f) for f in cheap] + mixed_genomes(
        Operators(nodes, GeneticConfig(families=cheap)), 5, np.random.default_rng(3))

    def once(call):
        start = time.perf_counter()
        jax.block_until_ready(call())
        return time.perf_counter() - start

    plain = lambda: render_planar(scene.fn, 480, 320)  # noqa: E731
    once(plain)
    calls = []
    for genome in genomes:
        policy = smoothjax.Policy.from_genome(nodes, genome)
        fn = smoothjax.smooth(scene.fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1), policy=policy,
                              key=jax.random.PRNGKey(0))
        calls.append(lambda fn=fn: render_planar(fn, 480, 320))
        once(calls[-1])  # compiles
    ways = {"alone, 5 runs": (5, False), "alone, 40 runs": (40, False),
            "relative, 5 runs": (5, True), "relative, 40 runs": (40, True)}
    found = {way: [[] for _ in genomes] for way in ways}
    rng = np.random.default_rng(0)
    for _ in range(args.repeats):
        for i in rng.permutation(len(genomes)):
            once(calls[i])
            for way, (runs, relative) in ways.items():
                times, base = [], []
                for _ in range(runs):
                    times.append(once(calls[i]))
                    if relative:
                        base.append(once(plain))
                found[way][i].append(statistics.median(times)
                                     / (statistics.median(base) if relative else 1.0))
    print(f"{args.scene}: {len(genomes)} programs, {args.repeats} repeats each")
    for way, values in found.items():
        v = np.asarray(values)
        spread = v.std(axis=1) / v.mean(axis=1)
        print(f"  {way:18s} coefficient of variation: mean {spread.mean():.3f}, largest "
              f"{spread.max():.3f}; mean times {np.round(v.mean(axis=1) / v.mean(axis=1)[0], 2)}")


if __name__ == "__main__":
    main()
