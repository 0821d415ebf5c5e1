"""Counter-based random numbers for Monte Carlo nodes.

Each (seed, value id, sample slot, element index) is hashed with Wellons' "lowbias32" integer mixer
into 24 uniform bits and mapped to a standard normal by the inverse error function. Counter-based
draws are reproducible, independent of array sizes (the first n slots are the same whatever the
number of slots) and an order of magnitude smaller in the compiled program than `jax.random`'s
threefry, which matters because a dynamic program draws samples for every node.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

_GOLDEN = np.uint32(0x9E3779B9)
_MIX = np.uint32(0x85EBCA6B)


def lowbias32(x: Any) -> Any:
    """Wellons' 32-bit integer mixer (xor-shift-multiply) on a uint32 array."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def seed_from_key(key: Any) -> Any:
    """A uint32 seed from a JAX PRNG key (typed or raw)."""
    data = (jax.random.key_data(key)
            if jnp.issubdtype(jnp.result_type(key), jax.dtypes.prng_key) else key)
    data = jnp.asarray(data).astype(jnp.uint32).reshape(-1)
    return lowbias32(data[0] ^ lowbias32(data[-1] + jnp.uint32(_GOLDEN)))


def normals(seed: Any, uid: int, slots: int, shape: tuple[int, ...], dtype: Any) -> Any:
    """Standard normals of shape `(slots, *shape)` for the value `uid`.

    !!! Example
        ```python
        z = normals(seed_from_key(jax.random.PRNGKey(0)), 7, 8, (100,), jnp.float32)
        ```
    """
    slot = jnp.arange(slots, dtype=jnp.uint32).reshape((slots,) + (1,) * len(shape))
    return _normals(seed, uid, slot, shape, dtype)


def normals_at(seed: Any, uid: int, slot: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    """Slot `slot` (a traced integer) of `normals(seed, uid, slots, shape, dtype)`, of shape
    `shape`: the same numbers, drawn one slot at a time.

    !!! Example
        ```python
        seed = seed_from_key(jax.random.PRNGKey(0))
        z3 = normals_at(seed, 7, jnp.int32(3), (100,), jnp.float32)  # normals(seed, 7, 8, ...)[3]
        ```
    """
    return _normals(seed, uid, jnp.asarray(slot).astype(jnp.uint32), shape, dtype)


def _normals(seed: Any, uid: int, slot: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    stream = lowbias32(seed + jnp.uint32(uid & 0xFFFFFFFF) * jnp.uint32(_GOLDEN))
    size = int(np.prod(shape, dtype=np.int64)) if shape else 1
    index = jnp.arange(size, dtype=jnp.uint32).reshape(shape)
    bits = lowbias32(lowbias32(stream + slot * jnp.uint32(_MIX)) ^ index)
    u = ((bits >> 8).astype(jnp.float32) + 0.5) * np.float32(2.0**-24)  # (0, 1)
    z = np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(2.0 * u - 1.0)
    return z.astype(dtype)
