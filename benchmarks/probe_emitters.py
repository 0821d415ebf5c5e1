"""Probe: a scene's programs compiled with XLA:CPU's fusion emitters and with its loop emitters.

    python -m benchmarks.probe_emitters checkerboard_bumps
    python -m benchmarks.probe_emitters fire gaussian gaussian-affine msaa8 --stride 5

For each program (a calibration preset of the search: "gaussian", "gaussian-affine", "dorn",
"msaa8" (every node Monte Carlo with 8 samples), ...; "supersampling8": the renderer's own
8-sample loop over the unsmoothed shader) it prints its time relative to no AA (the median of
5 runs each, alternating with no AA, on every `--stride`-th block of rows) and its compile
seconds, with the fusion emitters (XLA's default) and with the loop emitters
(`smoothjax.LOOP_EMITTERS`). Multi-output fusion is on where the benchmark turns it on.
"""
import time

from . import _probe

DEFAULT_PROGRAMS = ("gaussian", "gaussian-affine", "dorn", "msaa8", "supersampling8")


def _frame(scene_fn, program: str, nodes, stride: int, options):
    import jax

    import smoothjax
    from smoothjax.render import SIGMA_PX, render_planar
    from smoothjax.search._genetic import calibration_presets

    if program == "supersampling8":
        return lambda: render_planar(scene_fn, 480, 320, samples=8, sigma=SIGMA_PX,
                                     block_stride=stride, compiler_options=options)
    genome = calibration_presets(len(nodes), smoothjax.FAMILIES, labels=(program,))
    if not genome:
        raise SystemExit(f"no calibration preset named {program!r}")
    policy = smoothjax.Policy.from_genome(nodes, genome[0])
    fn = smoothjax.smooth(scene_fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1), policy=policy,
                          key=jax.random.PRNGKey(0))
    return lambda: render_planar(fn, 480, 320, block_stride=stride, compiler_options=options)


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("programs", nargs="*", metavar="PROGRAM",
                        help=f"programs to time (default: {' '.join(DEFAULT_PROGRAMS)})")
    parser.add_argument("--stride", type=int, default=1, metavar="K",
                        help="time every K-th block of rows (default 1: the whole frame)")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax
    import numpy as np

    import smoothjax
    from smoothjax.render import SIGMA_PX, pixel_grid, render_planar, time_render
    from smoothjax.scenes import get_scene

    scene = get_scene(args.scene, width=480, height=320)
    gx, gy = pixel_grid(480, 320)
    nodes = smoothjax.nodes(scene.fn, gx[:64], gy[:64], np.zeros_like(gx)[:64],
                            sigma=(SIGMA_PX, SIGMA_PX), argnums=(0, 1))
    plain = lambda: render_planar(scene.fn, 480, 320, block_stride=args.stride)  # noqa: E731
    settings = [("fusion emitters", None)]
    if smoothjax.compiler_options_supported(smoothjax.LOOP_EMITTERS):
        settings.append(("loop emitters", smoothjax.LOOP_EMITTERS))
    print(f"{args.scene} ({len(nodes)} nodes), stride {args.stride}, jax {jax.__version__}",
          flush=True)
    for program in args.programs or DEFAULT_PROGRAMS:
        cells = []
        for label, options in settings:
            start = time.perf_counter()
            timing = time_render(_frame(scene.fn, program, nodes, args.stride, options),
                                 label=program, baseline=plain)
            compile_s = timing.first_call_s
            cells.append(f"{label} {timing.ratio:.2f}x no AA (first call {compile_s:.1f} s, "
                         f"{time.perf_counter() - start:.0f} s in all)")
        print(f"  {program:16s} " + "; ".join(cells), flush=True)


if __name__ == "__main__":
    main()
