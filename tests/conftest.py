import os

# Tests run on the CPU with the default (float32) precision; float64 tests switch it on locally
# with `jax.enable_x64()`.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
