"""Probe: the cost model's priced operations against those of each static program's jaxpr after
dead-code elimination, for N random mixed genomes of a scene.

    python -m benchmarks.probe_dce checkerboard_ripples 12

For each genome (a random share of `none` nodes, the rest drawn from the cheap families) it
prints the operations `node_costs` prices, those of the traced program, those left after
`dce_jaxpr`, and at the end the Spearman rank correlation of the priced against the live ones.
"""
from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("count", type=int, metavar="N", help="random genomes")
    args = parser.parse_args(argv)
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax._src.interpreters import partial_eval as pe
    from scipy import stats

    import smoothjax
    from smoothjax import _cost
    from smoothjax.scenes import get_scene

    scene = get_scene(args.scene, width=480, height=320)
    points = (jnp.linspace(0, 479, 64), jnp.linspace(0, 319, 64), jnp.zeros(64))
    nodes = smoothjax.nodes(scene.fn, *points, sigma=(0.5, 0.5), argnums=(0, 1))
    costs = smoothjax.node_costs(scene.fn, *points, sigma=(0.5, 0.5), argnums=(0, 1))

    def priced(jaxpr):
        found = {}
        _cost.attribute(jaxpr, None, found)
        return sum(found.values()) / len(points[0])

    rng = np.random.default_rng(0)
    rows = []
    for _ in range(args.count):
        share_none = rng.uniform(0, 0.6)
        weights = (np.array([.3, .15, .1, .15, .3, 0]) * (1 - share_none)
                   + np.array([0, 0, 0, 0, 0, share_none]))
        families = rng.choice([0, 1, 2, 3, 5, 6], len(nodes), p=weights)
        genome = np.stack([families, np.zeros(len(nodes), int), rng.integers(0, 3, len(nodes))],
                          1).astype(np.int32)
        fn = smoothjax.smooth(scene.fn, (0.5, 0.5), argnums=(0, 1),
                              policy=smoothjax.Policy.from_genome(nodes, genome),
                              key=jax.random.PRNGKey(0))
        closed = jax.make_jaxpr(fn)(*points)
        traced = priced(closed.jaxpr)
        live = priced(pe.dce_jaxpr(closed.jaxpr, [True] * len(closed.jaxpr.outvars))[0])
        model = float(costs.of(genome))
        rows.append((model, live))
        print(f"none {np.mean(families == 6):.2f} model {model:8.0f} traced {traced:8.0f} "
              f"after DCE {live:8.0f} ratio {live / model:.2f}", flush=True)
    model, live = np.array(rows).T
    print("Spearman, model against live:", stats.spearmanr(model, live).statistic)


if __name__ == "__main__":
    main()
