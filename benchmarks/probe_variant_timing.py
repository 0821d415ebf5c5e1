"""Probe: time a benchmark record's variants again, each compiled afresh from its policy.

    python -m benchmarks.probe_variant_timing bricks r2g19 r2g19+va

For each variant of the scene record's `ours_all` list with one of the labels (a label is the
restart and generation that found the program, so two variants may share one) it prints the
time the run recorded and the time now (relative to no AA, timed alternately with it, the
median of 5 runs after a compiling call) on every `--stride`-th block of rows and on the whole
frame, with XLA:CPU's fusion emitters and, where this XLA has them, its loop emitters
(`smoothjax.LOOP_EMITTERS`). The run rendered a frontier point with the search's own program
object; here each policy is smoothed and compiled again. Multi-output fusion is on where the
benchmark turns it on.
"""
import json
from pathlib import Path

from . import _probe


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("labels", nargs="+", metavar="LABEL", help="variants of the record")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/emitters"),
                        help="the run's folder (its scenes/SCENE.json)")
    parser.add_argument("--stride", type=int, default=10, metavar="K",
                        help="also time every K-th block of rows (default 10)")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax

    import smoothjax
    from smoothjax.render import SIGMA_PX, render_planar, time_render
    from smoothjax.scenes import get_scene

    record = json.loads((args.out / "scenes" / f"{args.scene}.json").read_text())
    variants = [v for v in record["ours_all"] if v["label"] in args.labels]
    missing = sorted(set(args.labels) - {v["label"] for v in variants})
    if missing:
        raise SystemExit(f"no variants {missing} in {args.scene}'s record; it has "
                         f"{sorted({v['label'] for v in record['ours_all']})}")
    scene = get_scene(args.scene, width=480, height=320)
    settings = [("fusion", None)]
    if smoothjax.compiler_options_supported(smoothjax.LOOP_EMITTERS):
        settings.append(("loop", smoothjax.LOOP_EMITTERS))

    def ratio(fn, stride, options):
        call = lambda: render_planar(fn, 480, 320, block_stride=stride,  # noqa: E731
                                     compiler_options=options)
        plain = lambda: render_planar(scene.fn, 480, 320, block_stride=stride)  # noqa: E731
        return time_render(call, baseline=plain).ratio

    for v in variants:
        fn = smoothjax.smooth(scene.fn, SIGMA_PX, argnums=(0, 1),
                              policy=smoothjax.Policy.from_json(v["policy"]),
                              key=jax.random.PRNGKey(0))
        cells = [f"{name} emitters: stride {args.stride} {ratio(fn, args.stride, options):.2f}x"
                 + (f", whole frame {ratio(fn, 1, options):.2f}x" if options is None else "")
                 for name, options in settings]
        print(f"{v['label']} (L2 {v['error']:.5f}): recorded {v['relative_time']:.2f}x no AA; now "
              + "; ".join(cells), flush=True)


if __name__ == "__main__":
    main()
