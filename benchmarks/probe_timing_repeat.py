"""Probe: how well two benchmark runs' real timings of the same programs agree, from their caches.

Reads the cost model's calibration presets (the same genomes in every run of a scene) as each
run's timer cached them, relative to its no-AA time, and prints both runs' ratios, their
Spearman correlation, the same over the presets below 2x no AA, and the largest change of a
ratio. Times nothing. A validation Spearman well above these is not to be expected on that
scene where most random programs run close to no AA (on bricks_bumps 20 of the 30 within
1.05-1.27x), since there the presets' order does not repeat from run to run. Each run: its
out folder and the commit whose smoothjax made its timings (its records' `made.commit`).

    python -m benchmarks.probe_timing_repeat bricks_bumps benchmarks/results/loop-check 8593eaa benchmarks/results/affine-check b9c9c92
"""
from pathlib import Path

from . import _probe
from ._budget import BUDGETS


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    for k in (1, 2):
        parser.add_argument(f"out{k}", type=Path, metavar=f"OUT{k}", help=f"run {k}'s out folder")
        parser.add_argument(f"commit{k}", metavar=f"COMMIT{k}",
                            help=f"the commit that made run {k}'s timings")
    parser.add_argument("--budget", default="paper", choices=sorted(BUDGETS))
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # the cache key holds the XLA flags of the runs
    import numpy as np

    from smoothjax.search import spearman

    from ._cost_probe import _measured, commit_source

    ratios = []
    for out, commit in ((args.out1, args.commit1), (args.out2, args.commit2)):
        _, _, _, plain, rows = _measured(args.scene, 480, 320, out, BUDGETS[args.budget],
                                         commit_source(commit))
        ratios.append({g.tobytes(): s / plain for group, g, s in rows if group == "calibration"})
    common = [k for k in ratios[0] if k in ratios[1]]
    a, b = (np.array([r[k] for k in common]) for r in ratios)
    low = (a < 2.0) & (b < 2.0)
    print(f"{args.scene}: {len(common)} presets timed in both runs")
    print("  run 1 (x no AA):", " ".join(f"{v:.2f}" for v in a))
    print("  run 2 (x no AA):", " ".join(f"{v:.2f}" for v in b))
    print(f"  Spearman between the runs {spearman(a, b):.3f}; over the {int(low.sum())} below 2x "
          f"{spearman(a[low], b[low]):.3f}; "
          f"largest change of a ratio {np.max(np.abs(b / a - 1)):.0%}")


if __name__ == "__main__":
    main()
