"""Probe: time a finished search's cost-model validation programs again, as the search timed them.

    python -m benchmarks.probe_validation_retime bricks_bumps benchmarks/results/affine-check

Reads the scene's record in OUT/scenes (the validation's measured and predicted times, block
stride, correlations and the commit that made it) and OUT's cache (to draw the validation's
genomes as the search drew them), times the same static programs afresh on the same
frame (paper budget, a new timer with no cache: every program compiled and timed again,
relative to no AA timed alternately with it) and prints the Spearman correlation of the two
measurements with each other and of the model's predictions with each: how far timing noise
alone keeps a validation Spearman from 1 on that scene. Run it on a quiet machine, with the
code whose programs the search timed (the record's `made.commit`, for smoothjax).
"""
import tempfile
from pathlib import Path

from . import _probe
from .run import _use_host_devices


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("out", type=Path, metavar="OUT", help="the benchmark run's out folder")
    args = parser.parse_args(argv)
    _use_host_devices("auto")  # as the benchmark: one XLA device per core
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import json

    import jax.numpy as jnp
    import numpy as np

    import smoothjax
    from smoothjax.render import pixel_grid, training_set
    from smoothjax.search import StaticTimer, spearman

    from . import _scene
    from ._budget import BUDGETS
    from ._cost_probe import _measured, commit_source, used_loop_emitters

    record = json.loads((args.out / "scenes" / f"{args.scene}.json").read_text())
    model = record["search"]["cost_model"]
    stride = record["search"].get("block_stride", 1)
    rho = np.asarray(record["chosen"]["ours"]["policy"]["rho"], np.float32)
    budget = BUDGETS["paper"]
    # The validation's genomes, drawn again as the search drew them (its record keeps times).
    source = commit_source(record["made"]["commit"])
    rows = _measured(args.scene, 480, 320, args.out, budget, source)[-1]
    genomes = [g for group, g, _ in rows if group == "validation"]
    if len(genomes) != model["count"]:
        raise SystemExit(f"found {len(genomes)} of the validation's {model['count']} programs "
                         "in OUT's cache")
    with tempfile.TemporaryDirectory() as scratch:
        bench = _scene.SceneBench(args.scene, 480, 320, budget, Path(scratch), print)
        if used_loop_emitters(record["search"]):  # compiled as the search compiled them
            bench.search_options = dict(smoothjax.LOOP_EMITTERS)
        ts = training_set(bench.scene, n_points=budget.training_points)
        train = (jnp.asarray(ts.x), jnp.asarray(ts.y), jnp.asarray(ts.t))
        nodes = smoothjax.nodes(bench.fn, *train, sigma=(_scene.SIGMA_PX, _scene.SIGMA_PX),
                                argnums=(0, 1))
        gx, gy = pixel_grid(480, 320)
        timer = StaticTimer(bench.fn, (_scene.SIGMA_PX, _scene.SIGMA_PX), (0, 1),
                            (gx, gy, jnp.zeros_like(gx)),
                            nodes, rho=rho, key=_scene.KEY, runs=budget.timing_runs,
                            frame=lambda fn: bench.search_frame(fn, block_stride=stride))
        again = np.asarray(timer.seconds_many(genomes)) / timer.plain_seconds()
    first = np.asarray(model["measured_s"])
    predicted = np.asarray(model["predicted_s"])
    # Each measurement over its own median: the hosts' speeds differ, the ratios should not.
    change = np.abs((first / np.median(first)) / (again / np.median(again)) - 1)
    print(f"{args.scene}: {len(genomes)} validation programs, block stride {stride}; "
          f"now {again.min():.2f}x-{again.max():.2f}x no AA")
    print(f"  the two measurements: Spearman {spearman(first, again):.3f}; a program's time over "
          f"the median's changed by {np.median(change):.0%} (median), {change.max():.0%} at most")
    print(f"  predictions against the search's measurement {spearman(predicted, first):.3f}, "
          f"against this one {spearman(predicted, again):.3f}")


if __name__ == "__main__":
    main()
