"""Probe: is a program's time on every k-th block of rows (`render_planar(block_stride=k)`) the
whole frame's time divided by k, and its time relative to no AA the same on both?

    python -m benchmarks.probe_block_stride bricks 5 gaussian msaa8 box

For each preset it prints the whole frame's median and the strided frame's (times k), and the
time relative to no AA measured on each frame. The search of a slow scene times its programs on
the strided frame (`search_frame_ms` in `benchmarks/_budget.py`).
"""
from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("stride", type=int, metavar="K", help="time every K-th block of rows")
    parser.add_argument("presets", nargs="+", metavar="PRESET", help="uniform policy presets")
    args = parser.parse_args(argv)
    name, stride, presets = args.scene, args.stride, args.presets
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    import smoothjax
    from smoothjax.render import SIGMA_PX, render_planar, time_render
    from smoothjax.scenes import get_scene

    scene = get_scene(name, width=480, height=320)

    def frame(fn, k):
        return lambda: render_planar(fn, 480, 320, block_stride=k)

    for label in presets:
        fn = smoothjax.smooth(scene.fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1),
                              policy=smoothjax.Policy.preset(label), key=jax.random.PRNGKey(0))
        whole = time_render(frame(fn, 1), label=label, baseline=frame(scene.fn, 1))
        strided = time_render(frame(fn, stride), label=label, baseline=frame(scene.fn, stride))
        print(f"{label:10s} whole {whole.median_ms:8.1f} ms  strided x{stride} "
              f"{strided.median_ms * stride:8.1f} ms "
              f"({strided.median_ms * stride / whole.median_ms:5.3f})  "
              f"relative to no AA: whole {whole.ratio:6.2f}  strided {strided.ratio:6.2f} "
              f"({strided.ratio / whole.ratio:5.3f})", flush=True)


if __name__ == "__main__":
    main()
