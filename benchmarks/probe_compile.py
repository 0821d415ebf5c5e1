"""Probe: XLA compile time and run time of a scene's whole-frame program under uniform presets.

    python -m benchmarks.probe_compile checkerboard_ripples gaussian msaa8
    XLA_FLAGS=--xla_backend_optimization_level=1 python -m benchmarks.probe_compile checkerboard_ripples gaussian

For each preset it prints the lowering and compile seconds, the run time (mean of 3 after a
first call), the HLO's line count before and after optimisation and its fusion count.
Multi-output fusion is on where the benchmark turns it on (`--multi-output-fusion`).
"""
import time

from . import _probe
from .run import _wants_multi_output_fusion


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("presets", nargs="+", metavar="PRESET", help="uniform policy presets")
    parser.add_argument("--multi-output-fusion", choices=("auto", "on", "off"), default="auto",
                        help="as the benchmark's option of that name")
    args = parser.parse_args(argv)
    if _wants_multi_output_fusion(args.multi_output_fusion):  # before JAX starts its backend
        from smoothjax import enable_multi_output_fusion

        enable_multi_output_fusion()
    import jax
    import jax.numpy as jnp

    import smoothjax
    from smoothjax.render import _frame
    from smoothjax.scenes import get_scene

    scene = get_scene(args.scene, width=480, height=320)
    rows = _frame.default_block_rows(480, 320)
    blocks, gx, gy = _frame._grids(480, 320, rows)
    for label in args.presets:
        fn = smoothjax.smooth(scene.fn, (0.5, 0.5), argnums=(0, 1),
                              policy=smoothjax.Policy.preset(label), key=jax.random.PRNGKey(0))
        t0 = time.perf_counter()
        lowered = _frame._impl.lower(fn, 480, 320, blocks, gx, gy, 0.0, jnp.int32(1), 0.0,
                                     jnp.uint32(0), rows)
        t1 = time.perf_counter()
        compiled = lowered.compile()
        t2 = time.perf_counter()
        dynamic = (blocks, gx, gy, 0.0, jnp.int32(1), jnp.uint32(0))
        jax.block_until_ready(compiled(*dynamic))
        t3 = time.perf_counter()
        for _ in range(3):
            jax.block_until_ready(compiled(*dynamic))
        t4 = time.perf_counter()
        optimised = compiled.as_text()
        print(f"{label:10s} lower {t1 - t0:5.2f} compile {t2 - t1:6.2f} "
              f"run {(t4 - t3) / 3 * 1e3:7.1f} ms  "
              f"HLO lines {lowered.as_text(dialect='hlo').count(chr(10))} -> "
              f"{optimised.count(chr(10))}, "
              f"fusions {optimised.count(' fusion(')}", flush=True)


if __name__ == "__main__":
    main()
