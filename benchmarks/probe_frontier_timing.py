"""Probe: how the search's frontier timing spends its programs, replayed from a finished
`probe_search_time` run's caches.

    python -m benchmarks.probe_search_time bricks_ripples /tmp/search-time
    python -m benchmarks.probe_frontier_timing bricks_ripples /tmp/search-time 14 --layers 1 2

STRIDE is the block stride that run printed. The search resumes from its checkpoint (finished:
no evaluation) and its validation and frontier timing take their times from the timing cache,
so the replay times nothing and prints the rounds of the real frontier timing (programs timed
in each). Then for each LAYERS it replays the frontier timing with that many Pareto layers
timed a round (1: as the search does): real times where the run measured a program, else the
cost model refitted on every real time stands in (so, with more layers, the counts are
estimates). It prints the programs each strategy times and its frontier.
"""
from pathlib import Path

from . import _probe
from .run import _use_host_devices, _wants_multi_output_fusion


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("out", type=Path, metavar="OUT", help="the probe_search_time run's folder")
    parser.add_argument("stride", type=int, metavar="STRIDE", help="the block stride it printed")
    parser.add_argument("--layers", type=int, nargs="+", default=[1, 2], metavar="LAYERS")
    args = parser.parse_args(argv)
    _use_host_devices("auto")  # as the run replayed: the timing cache is keyed by the programs
    if _wants_multi_output_fusion("auto"):
        from smoothjax import enable_multi_output_fusion

        enable_multi_output_fusion()
    from smoothjax.render import training_set
    from smoothjax.search import run

    from . import _scene
    from ._budget import BUDGETS

    budget = BUDGETS["paper"]
    bench = _scene.SceneBench(args.scene, 480, 320, budget, args.out, print)
    ts = training_set(bench.scene, n_points=budget.training_points)
    setup = _scene._search_setup(bench, ts, args.out / "cache", [], args.stride,
                                 compile_early=False)  # a finished search: nothing to evaluate
    timer, before = setup.timer, setup.timer.measured
    batches = []
    timed = timer.seconds_many
    timer.seconds_many = lambda genomes, *a, **k: batches.append(len(genomes)) or timed(genomes, *a, **k)
    result = run(setup, budget.search, checkpoint=args.out / "cache" / f"{args.scene}-ours.npz",
                 validate=budget.validate, progress=False)
    if timer.measured != before:
        raise SystemExit(f"{timer.measured - before} programs were not in the cache: is STRIDE "
                         f"the run's, and OUT a finished run of this code?")
    print(f"the run: validation {batches[0]} programs, frontier timing {sum(batches[1:])} in "
          f"{len(batches) - 1} rounds {batches[1:]}; frontier {len(result.frontier)} points")
    for layers in args.layers:
        rounds, front = _replay(setup, result, layers)
        print(f"{layers} layer(s) a round: {sum(rounds)} programs in {len(rounds)} rounds {rounds}; "
              f"frontier {len(front)} points (relative time, error): "
              + ", ".join(f"({t:.2f}, {e:.4f})" for t, e in front), flush=True)


def _replay(setup, result, layers: int, step: float = 0.03):
    """The search's frontier timing (`_final_frontier`) with `layers` Pareto layers a round."""
    import numpy as np

    from smoothjax.search._genetic import genome_key
    from smoothjax.search._pareto import frontier_indices
    from smoothjax.search._search import RETIME_ROUNDS

    model, genomes, errors = result.cost_model, result.genomes, result.errors
    first = {}
    for i, g in enumerate(genomes):
        first.setdefault(genome_key(g), i)
    index = np.asarray(sorted(first.values()))
    err = errors[index]
    real = [setup.timer.cached_seconds(genomes[i]) for i in index]
    timed_g = [np.asarray(g) for g in result.validation["genomes"]]
    timed_s = list(result.validation["measured_s"])
    stand_in = model.refit(timed_g + [genomes[i] for i, r in zip(index, real) if r is not None],
                           timed_s + [r for r in real if r is not None]).seconds(genomes[index])
    truth = np.array([s if r is None else r for r, s in zip(real, stand_in)])
    seconds, measured = model.seconds(genomes[index]), np.zeros(len(index), bool)
    position = {genome_key(genomes[j]): i for i, j in enumerate(index)}
    for g, sec in zip(list(model.fit_genomes) + timed_g, list(model.fit_seconds) + timed_s):
        i = position.get(genome_key(g))
        if i is not None:
            seconds[i], measured[i] = sec, True
    rounds = []
    for _ in range(RETIME_ROUNDS):
        todo, rest = set(), np.arange(len(index))
        for _ in range(layers):
            layer = rest[frontier_indices(seconds[rest], err[rest], step)]
            todo |= {int(i) for i in layer if not measured[i]}
            rest = np.setdiff1d(rest, layer)
        if not todo:
            break
        todo = sorted(todo)
        seconds[todo], measured[todo] = truth[todo], True
        timed_g += [genomes[index[i]] for i in todo]
        timed_s += truth[todo].tolist()
        rounds.append(len(todo))
        model = model.refit(timed_g, timed_s)
        seconds[~measured] = model.seconds(genomes[index[~measured]])
    kept = np.flatnonzero(measured)
    front = kept[frontier_indices(seconds[kept], err[kept], step)]
    return rounds, [(seconds[i] / model.plain_seconds, err[i]) for i in front]


if __name__ == "__main__":
    main()
