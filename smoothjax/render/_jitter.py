"""Counter-based Gaussian jitter for the supersampling renderers.

Each (seed, sample index, pixel index) gets two independent standard normals from an integer
hash (Chris Wellons' "lowbias32" mixer) and the Box-Muller transform. Counter-based, so every
sample of every pixel is reproducible, independent of tiling and of the order of evaluation, and
about 10x cheaper on XLA:CPU than `jax.random.normal` (threefry) per sample.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from ..scenes._fastmath import fast_sincos_turns

_GOLDEN = 0x9E3779B9


def lowbias32(x: Any) -> Any:
    """A 32-bit integer mixing function (xor-shift-multiply, Wellons' lowbias32).

    **Arguments:** `x`: a uint32 array.

    **Returns:** the mixed uint32 array.

    !!! Example
        ```python
        lowbias32(jnp.arange(4, dtype=jnp.uint32))
        ```
    """
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def gaussian_pair(seed: Any, sample: Any, index: Any) -> tuple[Any, Any]:
    """Two independent standard normals for each element of `index`.

    **Arguments:**

    - `seed`: an integer (any stream; distinct seeds give independent streams).
    - `sample`: the sample number (an integer scalar, traced or not).
    - `index`: a uint32 array of pixel (or point) indices.

    **Returns:** `(z1, z2)`, float32 arrays shaped like `index` (|z| <= 5.9).

    !!! Example
        ```python
        zx, zy = gaussian_pair(0, 3, jnp.arange(10, dtype=jnp.uint32))
        ```
    """
    seed_h = lowbias32(jnp.asarray(seed).astype(jnp.uint32) * jnp.uint32(_GOLDEN) + jnp.uint32(1))
    key = lowbias32(seed_h + jnp.asarray(sample).astype(jnp.uint32) * jnp.uint32(0x85EBCA6B))
    h1 = lowbias32(jnp.asarray(index).astype(jnp.uint32) ^ key)
    h2 = lowbias32(h1 + jnp.uint32(_GOLDEN))
    u1 = ((h1 >> 8).astype(jnp.float32) + 0.5) * (2.0**-24)  # (0, 1)
    u2 = (h2 >> 8).astype(jnp.float32) * (2.0**-24)  # [0, 1)
    radius = jnp.sqrt(-2.0 * jnp.log(u1))
    s, c = fast_sincos_turns(u2)
    return radius * c, radius * s


__all__ = ["gaussian_pair", "lowbias32"]
