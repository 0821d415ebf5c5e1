"""Probe: the wall time of one population evaluation (the genetic search's inner step) on a
scene, and the errors it gives, so that two versions of the evaluator can be compared.

    python -m benchmarks.probe_population bricks --out /tmp/errors-new.npy
    git worktree add /tmp/old <commit> && (cd /tmp/old && python -m benchmarks.probe_population bricks --out /tmp/errors-old.npy)

The population is a search's first: the uniform guesses and crossovers of them (seed 0), at the
paper's 40 individuals and 5000 training points (random pixel positions, seed 0, scored against
a constant target: the errors are deterministic functions of the genomes, which is what a
comparison needs). It prints the first call (compilation included) and the median of three.
"""
import json
import statistics
import time

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("--points", type=int, default=5000)
    parser.add_argument("--out", help="save the errors (.npy) here")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax
    import jax.numpy as jnp
    import numpy as np

    import smoothjax
    from smoothjax.render import SIGMA_PX
    from smoothjax.scenes import get_scene
    from smoothjax.search import GeneticConfig, clipped_rmse
    from smoothjax.search._evaluate import PopulationEvaluator
    from smoothjax.search._genetic import Operators, initial_population

    scene = get_scene(args.scene, width=480, height=320)
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.uniform(0, 480, args.points), jnp.float32)
    y = jnp.asarray(rng.uniform(0, 320, args.points), jnp.float32)
    t = jnp.zeros_like(x)
    target = tuple(jnp.full((args.points,), 0.5, jnp.float32) for _ in range(3))
    nodes = smoothjax.nodes(scene.fn, x, y, t, sigma=(SIGMA_PX, SIGMA_PX), argnums=(0, 1))
    population = np.stack(initial_population(Operators(nodes, GeneticConfig()), rng, set()))
    evaluator = PopulationEvaluator(scene.fn, (SIGMA_PX, SIGMA_PX), (0, 1), (x, y, t), target,
                                    nodes, families=smoothjax.FAMILIES, loss=clipped_rmse,
                                    key=jax.random.PRNGKey(0))
    start = time.perf_counter()
    errors = evaluator(population)
    first = time.perf_counter() - start
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        again = evaluator(population)
        runs.append(time.perf_counter() - start)
    if args.out:
        np.save(args.out, errors)
    print(json.dumps({"scene": args.scene, "nodes": len(nodes), "individuals": len(population),
                      "first_call_s": round(first, 2),
                      "median_s": round(statistics.median(runs), 3),
                      "runs_s": [round(r, 3) for r in runs],
                      "deterministic": bool(np.array_equal(errors, again))}))


if __name__ == "__main__":
    main()
