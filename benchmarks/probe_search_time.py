"""Probe: where one scene's search spends its time, without the rest of the benchmark.

    python -m benchmarks.probe_search_time bricks_ripples /tmp/search-time

Sets the search up as the benchmark does (paper budget, the scene's block stride; the no-AA
frame is timed here, MSAA is not, so a scene timed whole calibrates on its own MSAA timings),
runs ours' search with the cost model's validation, and prints the preparation's and the
search's phases (`SearchResult.phases_s`) and how much of the real timings' wall time went to
warm-up calls (compilation) and to timed runs. OUT holds the timing cache and the checkpoint:
use a fresh folder for a search from scratch. It prints the share of CPU time the host
stole from this virtual machine meanwhile (`CpuSteal`): wall times of runs with different
steal do not compare.

    python -m benchmarks.probe_search_time bricks_ripples /tmp/prepare --prepare-only

stops after the preparation and the first population's evaluation (the genetic search's first
step, which compiles the population program unless the preparation did).
"""
import os
import time
from pathlib import Path

import numpy as np

from . import _probe
from ._provenance import CpuSteal
from .run import _use_host_devices


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("out", type=Path, metavar="OUT",
                        help="folder for the timing cache and the checkpoint")
    parser.add_argument("--prepare-only", action="store_true",
                        help="stop after the preparation and the first population's evaluation")
    args = parser.parse_args(argv)
    name, out, prepare_only = args.scene, args.out, args.prepare_only
    steal = CpuSteal()
    _use_host_devices("auto")  # as the benchmark: one XLA device per core
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    from smoothjax.render import default_block_rows, render_ground_truth, training_set
    from smoothjax.search import run

    from . import _scene
    from ._budget import BUDGETS

    budget = BUDGETS["paper"]
    start = time.perf_counter()
    bench = _scene.SceneBench(name, 480, 320, budget, out, print)
    gt = render_ground_truth(bench.scene)
    ts = training_set(bench.scene, n_points=budget.training_points)
    noaa = bench.variant("no AA", "no AA", bench.plain_call, gt)
    stride = _scene.search_stride(noaa.ms, budget, -(-320 // default_block_rows(480, 320)))
    print(f"{len(jax.devices())} devices; no AA {noaa.ms:.1f} ms; block stride {stride}; "
          f"XLA_FLAGS {os.environ.get('XLA_FLAGS', '')}", flush=True)
    checkpoint = out / "cache" / f"{name}-ours.npz"
    setup = _scene._search_setup(bench, ts, out / "cache", [noaa], stride,
                                 compile_early=not checkpoint.exists())
    timer = setup.timer
    print(f"prepare {setup.prepare_s:.0f} s: {timer.measured} programs timed, warm-up calls "
          f"{timer.warmup_s:.0f} s, timed runs {timer.runs_s:.0f} s", flush=True)
    if prepare_only:
        from smoothjax.search._genetic import Operators, initial_population

        t0 = time.perf_counter()
        population = initial_population(Operators(setup.nodes, budget.search),
                                        np.random.default_rng(0), set())
        setup.errors(population)
        first = time.perf_counter() - t0
        print(f"first population ({len(population)}) evaluated in {first:.0f} s; prepare + that "
              f"{setup.prepare_s + first:.0f} s; {_steal(steal)}")
        return
    result = run(setup, budget.search, checkpoint=checkpoint,
                 validate=budget.validate, progress=False)
    p = result.phases_s
    print(f"search {result.elapsed_s:.0f} s: genetic {p['genetic']:.0f} s, validation "
          f"{p['validation']:.0f} s, frontier timing {p['retime']:.0f} s; {p['timed']} programs "
          f"timed, warm-up calls {p['warmup']:.0f} s, timed runs {p['runs']:.0f} s; Spearman "
          f"{result.validation['spearman']:.3f}; frontier {len(result.frontier)} points; frontier "
          f"timing {sum(result.retime_rounds)} programs in rounds {result.retime_rounds}")
    print(f"prepare + search {setup.prepare_s + result.elapsed_s:.0f} s "
          f"({setup.prepare_s + result.elapsed_s - p['validation']:.0f} s without the validation); "
          f"total with the no-AA timing {time.perf_counter() - start:.0f} s; {_steal(steal)}")


def _steal(steal: CpuSteal) -> str:
    share = steal.share()
    return "CPU steal unknown" if share is None else f"CPU steal {share:.0%}"


if __name__ == "__main__":
    main()
