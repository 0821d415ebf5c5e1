import os

# Tests run on the CPU with the default (float32) precision; float64 tests switch it on locally
# with `jax.enable_x64()`.
os.environ.setdefault("JAX_PLATFORMS", "cpu")

# As the benchmark and the notebooks do: smoothed programs are compiled with XLA:CPU's
# multi-output fusion (smoothjax/_xla.py says why). It must precede JAX's first computation.
import smoothjax  # noqa: E402

smoothjax.enable_multi_output_fusion()
