"""Probe: what the benchmark's MSAA pays for its random sample positions.

    python -m benchmarks.probe_msaa_cost checkerboard 2 4 8

The benchmark's MSAA is the transform's uniform Monte Carlo preset (`msaa{n}`: each sample's
offset drawn from the counter-based hash of `smoothjax._random`, mapped to a normal by the
inverse error function), the same code path as the search's MSAA guesses. For each sample count
this prints, relative to no AA timed alternately with it (D13), and with the full-image L2
error against the scene's cached 1000-sample ground truth:

- `preset`: that MSAA;
- `renderer`: `render_planar(samples=n, sigma=0.5)`, the renderer's supersampling (hash and
  Box-Muller per sample, in a loop over the samples);
- `fixed`: the mean over n offsets fixed for every pixel (one seeded draw of n Gaussian
  offsets, sigma 0.5 px): no random numbers at run time, so about the least any n-sample
  supersampler costs.

The gap between `preset` and `renderer` was, on the six cheapest scenes, not the sampler but
XLA:CPU's library call for the float remainder (`fract`), which multi-output fusion left to every
sample of a Monte Carlo program: the transform now binds an exact substitute
(`smoothjax/_evaluation.py`), and the gap that remains is the loops over the sample slots.

    python -m benchmarks.probe_msaa_cost checkerboard 2 4 8 16 \
        --record benchmarks/results/capped/scenes/checkerboard.json

also prints the record's shown variant of ours over the `renderer` curve measured here (no AA,
then the counts given; interpolated at our time as the report interpolates MSAA's), beside the
record's own ours / MSAA. The two come from two processes, each relative to its own no AA.
"""

from . import _probe


def fixed_pattern(fn, count: int, sigma: float, seed: int = 0):
    """The pixel function averaging `fn` over `count` offsets shared by every pixel."""
    import numpy as np

    offsets = np.random.default_rng(seed).normal(0.0, sigma, (count, 2)).astype(np.float32)

    def averaged(x, y, t):
        total = None
        for dx, dy in offsets:
            out = fn(x + dx, y + dy, t)
            out = out if isinstance(out, tuple) else (out,)
            total = out if total is None else tuple(a + b for a, b in zip(total, out))
        averaged_planes = tuple(c / count for c in total)
        return averaged_planes if len(averaged_planes) > 1 else averaged_planes[0]

    return averaged


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("counts", nargs="+", type=int, metavar="N", help="samples per pixel")
    parser.add_argument("--record", metavar="JSON", help="a benchmark scene record of SCENE")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    import smoothjax
    from smoothjax.render import SIGMA_PX, render_planar, time_render

    scene, truth, plain = _probe.benchmark_frame(args.scene)

    def report(label, call, samples):
        timing = time_render(call, label=label, baseline=plain)
        error = _probe.error_of(call, truth)
        print(f"  {label:9s} {timing.ratio:6.2f}x no AA ({timing.ratio / samples:5.2f}x a "
              f"sample), L2 {error:.4f}", flush=True)
        return float(timing.ratio), error

    plain_error = _probe.error_of(plain, truth)
    print(f"{args.scene}: no AA {time_render(plain).median_ms:.2f} ms, L2 {plain_error:.4f}")
    renderer_curve = [(1.0, plain_error)]
    for n in args.counts:
        print(f"n = {n}")
        preset = smoothjax.smooth(scene.fn, SIGMA_PX, argnums=(0, 1),
                                  policy=smoothjax.Policy.preset(f"msaa{n}"),
                                  key=jax.random.PRNGKey(0))
        report("preset", lambda: render_planar(preset, 480, 320), n)
        renderer_curve.append(report("renderer", _probe.renderer_frame(scene, n), n))
        fixed = fixed_pattern(scene.fn, n, SIGMA_PX)
        report("fixed", lambda: render_planar(fixed, 480, 320), n)
    if args.record:
        _against_record(args.record, renderer_curve)


def _against_record(path: str, renderer_curve) -> None:
    import json
    from pathlib import Path

    from ._compare import msaa_error_at

    record = json.loads(Path(path).read_text())
    ours = record["chosen"]["ours"]
    error, extrapolated = msaa_error_at(renderer_curve, ours["relative_time"])
    print(f"the record's shown variant ({ours['relative_time']:.1f}x no AA, L2 "
          f"{ours['error']:.3f}) over the renderer's MSAA at that time: "
          f"{ours['error'] / error:.2f}{' (extrapolated)' if extrapolated else ''}; the "
          f"record's ours / MSAA: {record['comparison']['ours_over_msaa_error']:.2f}")


if __name__ == "__main__":
    main()
