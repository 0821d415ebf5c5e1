"""Probe: what keying the Monte Carlo draws by the input point costs a rendered frame, against
the default pattern keyed by the element index.

    python -m benchmarks.probe_draws checkerboard msaa2 msaa8 --repeats 3
    python -m benchmarks.probe_draws checkerboard msaa8 r8 --repeats 3

For each preset (`msaaN`, `mcN`, or any preset with Monte Carlo nodes) this compiles the frame
twice, with `smooth(..., draws="pattern")` (the default: one pattern of offsets per tile shape,
which XLA computes once for the renderer's loop over 8-row tiles, so every tile repeats it) and
with `draws="point"` (a hash of each pixel's coordinates: no repeat, the draws computed in every
tile), and prints both frame times relative to no AA (timed alternately, D13) `--repeats` times
each, alternating the two, and both images' L2 errors against the scene's cached ground truth.
`rN` times the renderer's own supersampling with N samples instead, whose jitter (Box-Muller on a
hash of the global pixel index, `smoothjax/render/_jitter.py`) is also drawn in every tile.
"""

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("presets", nargs="+", metavar="PRESET",
                        help="a smoothing preset with Monte Carlo nodes (msaa8, mc4, ...) or rN "
                             "(the renderer's supersampling)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timings of each program, alternating the two (default 3)")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    import smoothjax
    from smoothjax.render import SIGMA_PX, time_render

    scene, truth, plain = _probe.benchmark_frame(args.scene)
    print(f"{args.scene}: no AA {time_render(plain).median_ms:.2f} ms")
    for preset in args.presets:
        if preset.startswith("r") and preset[1:].isdigit():
            call = _probe.renderer_frame(scene, int(preset[1:]))
            error = _probe.error_of(call, truth)  # compiles it
            ratios = [time_render(call, baseline=plain).ratio for _ in range(args.repeats)]
            print(f"  {preset:8s} renderer " + " ".join(f"{r:.2f}x" for r in ratios)
                  + f" no AA, L2 {error:.4f}", flush=True)
            continue
        calls = {draws: _probe.frame_of(smoothjax.smooth(
            scene.fn, SIGMA_PX, argnums=(0, 1), policy=smoothjax.Policy.preset(preset),
            key=jax.random.PRNGKey(0), draws=draws)) for draws in ("pattern", "point")}
        errors = {draws: _probe.error_of(call, truth) for draws, call in calls.items()}
        times = {draws: [] for draws in calls}
        for _ in range(args.repeats):
            for draws, call in calls.items():
                times[draws].append(time_render(call, baseline=plain).ratio)
        text = "; ".join(f"{draws} " + " ".join(f"{r:.2f}x" for r in times[draws])
                         + f" no AA, L2 {errors[draws]:.4f}" for draws in calls)
        print(f"  {preset:8s} {text}", flush=True)


if __name__ == "__main__":
    main()
