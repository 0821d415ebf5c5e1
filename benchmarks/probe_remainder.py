"""Probe: what the float remainder's library call costs smoothed programs, and what the exact
substitute (`smoothjax/_evaluation.py`) saves.

    python -m benchmarks.probe_remainder checkerboard msaa2 msaa8 dorn gaussian

For each preset (a family name, `msaaN`, `mcN`, ...) this prints its frame time relative to no AA
(timed alternately, D13) with the transform's substitute for `rem` by a power of two (as every
smoothed program is now built) and with `rem` itself (`library_remainder()`: XLA:CPU's call to
fmodf per element, which multi-output fusion can leave to every sample), and both images' L2
errors against the scene's cached ground truth, which must be equal (the substitute is exact).
`rN` times the renderer's own supersampling with N samples, which has no substitute to make.
`plain` times the shader as written (`jax.jit` of the scene's function, the library call where
XLA makes one) against the benchmark's no AA (`smoothjax.unsmoothed` of it: the same values,
with the substitute).
"""

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("presets", nargs="+", metavar="PRESET",
                        help="a smoothing preset (gaussian, dorn, msaa8, ...), rN (renderer) "
                             "or plain (the shader as written)")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    import smoothjax
    from smoothjax._evaluation import library_remainder
    from smoothjax.render import SIGMA_PX, time_render

    scene, truth, plain = _probe.benchmark_frame(args.scene)

    def measured(call):
        return _probe.time_and_error(call, plain, truth)

    print(f"{args.scene}: no AA {time_render(plain).median_ms:.2f} ms")
    for preset in args.presets:
        if preset == "plain":
            ratio, error = measured(_probe.frame_of(scene.fn))
            print(f"  {preset:10s} as written {ratio:6.2f}x no AA, L2 {error:.4f}", flush=True)
            continue
        if preset.startswith("r") and preset[1:].isdigit():
            ratio, error = measured(_probe.renderer_frame(scene, int(preset[1:])))
            print(f"  {preset:10s} renderer {ratio:6.2f}x no AA, L2 {error:.4f}", flush=True)
            continue
        smoothed = smoothjax.smooth(scene.fn, SIGMA_PX, argnums=(0, 1),
                                    policy=smoothjax.Policy.preset(preset),
                                    key=jax.random.PRNGKey(0))
        fast = measured(_probe.frame_of(smoothed))
        with library_remainder():  # traced and compiled inside the block
            call = _probe.frame_of(smoothed, compile_now=True)
        slow = measured(call)
        print(f"  {preset:10s} substitute {fast[0]:6.2f}x no AA, L2 {fast[1]:.4f}; library rem "
              f"{slow[0]:6.2f}x, L2 {slow[1]:.4f}; saved {slow[0] / fast[0]:.2f}x", flush=True)


if __name__ == "__main__":
    main()
