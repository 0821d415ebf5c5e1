"""Probe: what XLA:CPU's multi-output fusion does to a program that carries the linearisation
(every node's Gaussian rule with an affine correlation, the calibration's "gaussian-affine").

    python -m benchmarks.probe_affine_fusion checkerboard_bumps --stride 10

For each setting of multi-output fusion (off, on; each in a fresh process, since XLA reads its
flags once) it prints the times relative to no AA of the uniform Gaussian program with zero
and with affine correlations, rendered on every `--stride`-th block of rows, and the affine
program's time over the zero one's. On commit 44c3741's search, checkerboard_bumps' timer
measured the affine program at about 78000x no AA with the option on.
"""
import argparse
import json
import os
import subprocess
import sys

from . import _probe


def _measure(name: str, stride: int) -> dict:
    import jax
    import numpy as np

    import smoothjax
    from smoothjax.render import SIGMA_PX, pixel_grid, render_planar, time_render
    from smoothjax.scenes import get_scene
    from smoothjax.search._genetic import LINEARISATION_PRESET, calibration_presets

    scene = get_scene(name, width=480, height=320)
    gx, gy = pixel_grid(480, 320)
    nodes = smoothjax.nodes(scene.fn, gx[:64], gy[:64], np.zeros_like(gx)[:64],
                            sigma=(SIGMA_PX, SIGMA_PX), argnums=(0, 1))

    def frame(fn):
        return lambda: render_planar(fn, 480, 320, block_stride=stride)

    # the calibration's own two programs, so that the probe times what the search timed
    presets = calibration_presets(len(nodes), smoothjax.FAMILIES,
                                  labels=("gaussian", LINEARISATION_PRESET))
    ratios = {}
    for correlation, genome in zip(("zero", "affine"), presets):
        policy = smoothjax.Policy.from_genome(nodes, genome)
        fn = smoothjax.smooth(scene.fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1), policy=policy,
                              key=jax.random.PRNGKey(0))
        timing = time_render(frame(fn), label=correlation, baseline=frame(scene.fn))
        ratios[correlation] = timing.ratio
    return ratios


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("--stride", type=int, default=10, metavar="K",
                        help="time every K-th block of rows (default 10)")
    # the probe calls itself once per setting, in a fresh process
    parser.add_argument("--child", choices=("off", "on"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        if args.child == "on":
            from smoothjax import enable_multi_output_fusion

            enable_multi_output_fusion()
        print(json.dumps(_measure(args.scene, args.stride)))
        return
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    for setting in ("off", "on"):
        out = subprocess.run(
            [sys.executable, "-m", __spec__.name, args.scene, "--stride", str(args.stride),
             "--child", setting], env=env, stdout=subprocess.PIPE, text=True, check=True).stdout
        ratios = json.loads(out.strip().splitlines()[-1])
        print(f"{args.scene}, multi-output fusion {setting:3s}: "
              f"gaussian {ratios['zero']:.2f}x no AA, "
              f"gaussian-affine {ratios['affine']:.2f}x; affine / zero "
              f"{ratios['affine'] / ratios['zero']:.1f}", flush=True)


if __name__ == "__main__":
    main()
