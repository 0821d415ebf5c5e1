"""Probe: XLA compile time and run time of a scene's whole-frame program under uniform presets.

    python -m benchmarks.probe_compile checkerboard_ripples gaussian msaa8
    XLA_FLAGS=--xla_backend_optimization_level=1 python -m benchmarks.probe_compile checkerboard_ripples gaussian
"""
import sys
import time

import jax
import jax.numpy as jnp

import smoothjax
from smoothjax.scenes import get_scene
from smoothjax.render import _frame
name = sys.argv[1]
sc = get_scene(name, width=480, height=320)
rows = _frame.default_block_rows(480, 320)
blocks, gx, gy = _frame._grids(480, 320, rows)
for label in sys.argv[2:]:
    pol = smoothjax.Policy.preset(label)
    f = smoothjax.smooth(sc.fn, (0.5, 0.5), argnums=(0, 1), policy=pol, key=jax.random.PRNGKey(0))
    args = (f, 480, 320, blocks, gx, gy, 0.0, jnp.int32(1), 0.0, jnp.uint32(0), rows)
    t0 = time.perf_counter()
    lowered = _frame._impl.lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    dyn = (blocks, gx, gy, 0.0, jnp.int32(1), jnp.uint32(0))
    jax.block_until_ready(compiled(*dyn))
    t3 = time.perf_counter()
    for _ in range(3): jax.block_until_ready(compiled(*dyn))
    t4 = time.perf_counter()
    optimised = compiled.as_text()
    print(f"{label:10s} lower {t1-t0:5.2f} compile {t2-t1:6.2f} run {(t4-t3)/3*1e3:7.1f} ms  "
          f"HLO lines {lowered.as_text(dialect='hlo').count(chr(10))} -> {optimised.count(chr(10))}, "
          f"fusions {optimised.count(' fusion(')}", flush=True)
