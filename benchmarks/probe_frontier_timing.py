"""Probe: how many programs the search's frontier timing spends for each margin, replayed from a
finished `probe_search_time` run's caches, or a benchmark run's (OUT its `--out` folder).

    python -m benchmarks.probe_search_time bricks_ripples /tmp/search-time
    python -m benchmarks.probe_frontier_timing bricks_ripples /tmp/search-time 14 --margins 0 0.1 0.2
    python -m benchmarks.probe_frontier_timing bricks_ripples benchmarks/results/gabor-check 12

STRIDE is the block stride that run printed (a benchmark record's `search.block_stride`).
The search resumes from its checkpoint (finished: no evaluation) and its validation takes its
times from the timing cache, so the replay times nothing. Then for each MARGIN it runs the frontier
timing (`time_frontier`) with a stand-in timer: a program's real time where the run measured it,
else the cost model refitted on every real time of the run (so the counts are estimates where the
stand-in answers). It prints the programs each margin times (and how many of them the stand-in
timed), its rounds and its frontier. `--timings-from DIR` reads a cache made by other code: DIR is
that code's `smoothjax` folder (a git worktree of the commit that ran, say). `--detail` prints every
program timed: its round, predicted and real time relative to no AA (`*`: the stand-in's), its
training error and how many of its nodes each family has.
"""
from pathlib import Path

from . import _probe
from .run import _use_host_devices


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("out", type=Path, metavar="OUT", help="the probe_search_time run's folder")
    parser.add_argument("stride", type=int, metavar="STRIDE", help="the block stride it printed")
    parser.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.1], metavar="MARGIN")
    parser.add_argument("--neighbours", type=int, nargs="+", default=[0], metavar="K")
    parser.add_argument("--detail", action="store_true", help="print every program timed")
    parser.add_argument("--timings-from", type=Path, metavar="DIR",
                        help="the smoothjax folder of the code that made the run's timings")
    args = parser.parse_args(argv)
    _use_host_devices("auto")  # as the run replayed: the timing cache is keyed by the programs
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import numpy as np

    from smoothjax.render import training_set
    from smoothjax.search import _cost_model, run
    from smoothjax.search._frontier_timing import time_frontier
    from smoothjax.search._genetic import genome_key

    from . import _scene
    from ._budget import BUDGETS

    if args.timings_from is not None:  # the cache's keys name the code that timed
        root = args.timings_from
        fingerprint = _cost_model.source_fingerprint(
            {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*.py")})
        _cost_model._source_fingerprint = lambda: fingerprint
    budget = BUDGETS["paper"]
    bench = _scene.SceneBench(args.scene, 480, 320, budget, args.out, print)
    ts = training_set(bench.scene, n_points=budget.training_points)
    setup = _scene._search_setup(bench, ts, args.out / "cache", [], args.stride,
                                 compile_early=False)  # a finished search: nothing to evaluate
    timer, before = setup.timer, setup.timer.measured
    result = run(setup, budget.search, checkpoint=_checkpoint(args.out, args.scene),
                 validate=budget.validate, progress=False, retime=False)
    if timer.measured != before:
        raise SystemExit(f"{timer.measured - before} programs were not in the cache: is STRIDE "
                         f"the run's, OUT a finished run, and --timings-from its code?")
    first = {}
    for i, g in enumerate(result.genomes):
        first.setdefault(genome_key(g), i)
    index = np.asarray(sorted(first.values()))
    genomes, errors = result.genomes[index], result.errors[index]
    real = {genome_key(g): s for g in genomes if (s := timer.cached_seconds(g)) is not None}
    model = result.cost_model
    validation = (result.validation["genomes"], result.validation["measured_s"])
    real_genomes = [g for g in genomes if genome_key(g) in real]
    stand_in = model.refit(list(validation[0]) + real_genomes,
                           list(validation[1]) + [real[genome_key(g)] for g in real_genomes])
    print(f"{len(genomes)} distinct candidates, {len(real)} of them timed by the run")
    for margin, k in [(m, k) for k in args.neighbours for m in args.margins]:
        asked = []

        def time_many(batch):
            asked.extend(batch)
            return [real.get(genome_key(g), float(stand_in.seconds(np.stack([g]))[0]))
                    for g in batch]

        timing = time_frontier(model, genomes, errors, time_many, timed=validation, step=0.03,
                               margin=margin, neighbours=k)
        front = timing.frontier(errors, 0.03)
        guessed = sum(genome_key(g) not in real for g in asked)
        if args.detail:
            _print_detail(timing, genomes, errors, real, model.plain_seconds)
        print(f"margin {margin:g}, {k} neighbours: {len(asked)} programs "
              f"({guessed} timed by the stand-in) in "
              f"{len(timing.rounds)} rounds {timing.rounds}; frontier {len(front)} points "
              "(relative time, error): "
              + ", ".join(f"({timing.seconds[i] / model.plain_seconds:.2f}, {errors[i]:.4f})"
                          for i in front), flush=True)


def _checkpoint(out: Path, scene: str) -> Path:
    """The search's checkpoint: `probe_search_time`'s name for it, else the benchmark's."""
    probe = out / "cache" / f"{scene}-ours.npz"
    return probe if probe.exists() else out / "cache" / f"{scene}-480x320-ours.npz"


def _print_detail(timing, genomes, errors, real, plain) -> None:
    from collections import Counter

    from smoothjax import FAMILIES, SAMPLE_COUNTS
    from smoothjax.search._genetic import genome_key

    for r, (todo, predicted) in enumerate(zip(timing.timed, timing.predicted), 1):
        for i, p in zip(todo, predicted):
            g = genomes[i]
            families = Counter(FAMILIES[f] for f in g[:, 0])
            counts = sorted({SAMPLE_COUNTS[c] for f, c in zip(g[:, 0], g[:, 2])
                             if FAMILIES[f] == "mc"})
            mark = "" if genome_key(g) in real else "*"
            print(f"  round {r}: predicted {p / plain:6.2f} "
                  f"real {timing.seconds[i] / plain:6.2f}{mark:1s} "
                  f"error {errors[i]:.4f}  "
                  + " ".join(f"{f}:{n}" for f, n in families.most_common())
                  + (f" (mc n {counts})" if counts else ""))


if __name__ == "__main__":
    main()
