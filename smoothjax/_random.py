"""Counter-based random numbers for Monte Carlo nodes.

Each (seed, value id, sample slot, element site) is hashed with Wellons' "lowbias32" integer mixer
into 24 uniform bits and mapped to a standard normal by the inverse error function. Counter-based
draws are reproducible, independent of array sizes (the first n slots are the same whatever the
number of slots) and an order of magnitude smaller in the compiled program than `jax.random`'s
threefry, which matters because a dynamic program draws samples for every node.

An element's site is by default its index in the array: one pattern of draws per shape, the
same for every call, which XLA computes once for a loop over tiles (a renderer's 8-row tiles
then repeat it). With `smooth(..., draws="point")` it is a hash of the bits of the smoothed
function's inputs at that element (`input_sites`, for values of the inputs' shape): the draws
then do not depend on how the points are split into calls, tiles or `vmap` batches, but are
computed in every call.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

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


class Seed(NamedTuple):
    """The random stream of one smoothed trace: 32 bits from the key, and the element sites of
    the inputs' shape (`input_sites`), or None where draws are keyed by element index only."""

    bits: Any
    site: Any = None


def seed_from_key(key: Any, site: Any = None) -> Seed:
    """The `Seed` of a JAX PRNG key (typed or raw) and optional element sites."""
    data = (jax.random.key_data(key)
            if jnp.issubdtype(jnp.result_type(key), jax.dtypes.prng_key) else key)
    data = jnp.asarray(data).astype(jnp.uint32).reshape(-1)
    return Seed(lowbias32(data[0] ^ lowbias32(data[-1] + jnp.uint32(_GOLDEN))), site)


def input_sites(leaves: Sequence[Any]) -> Any:
    """uint32 sites of the points the inputs `leaves` describe: a hash of the bits of every
    floating-point leaf, broadcast to their common shape; None when there is no such leaf, the
    shape is a scalar's or the leaves do not broadcast together.

    !!! Example
        ```python
        x, y = jnp.meshgrid(jnp.arange(4.0), jnp.arange(3.0))
        input_sites([x, y, 0.5])  # (3, 4) uint32, different for every (x, y)
        ```
    """
    floats = [jnp.asarray(leaf) for leaf in leaves
              if jnp.issubdtype(jnp.result_type(leaf), jnp.floating)]
    try:
        shape = jnp.broadcast_shapes(*(leaf.shape for leaf in floats))
    except ValueError:
        return None
    if not floats or not shape:
        return None
    site = jnp.full(shape, _GOLDEN, jnp.uint32)
    for leaf in floats:
        for word in _words(jax.lax.stop_gradient(leaf)):
            site = lowbias32(site ^ jnp.broadcast_to(word, shape))
    return site


def _words(leaf: Any) -> list:
    """The bits of a float array as uint32 arrays of its shape (two for a 64-bit float)."""
    if leaf.dtype.itemsize == 8:
        words = jax.lax.bitcast_convert_type(leaf, jnp.uint32)
        return [words[..., 0], words[..., 1]]
    return [jax.lax.bitcast_convert_type(leaf.astype(jnp.float32), jnp.uint32)]


def normals(seed: Seed, uid: int, slots: int, shape: tuple[int, ...], dtype: Any) -> Any:
    """Standard normals of shape `(slots, *shape)` for the value `uid`.

    !!! Example
        ```python
        z = normals(seed_from_key(jax.random.PRNGKey(0)), 7, 8, (100,), jnp.float32)
        ```
    """
    slot = jnp.arange(slots, dtype=jnp.uint32).reshape((slots,) + (1,) * len(shape))
    return _normals(seed, uid, slot, shape, dtype)


def normals_at(seed: Seed, uid: int, slot: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    """Slot `slot` (a traced integer) of `normals(seed, uid, slots, shape, dtype)`, of shape
    `shape`: the same numbers, drawn one slot at a time.

    !!! Example
        ```python
        seed = seed_from_key(jax.random.PRNGKey(0))
        z3 = normals_at(seed, 7, jnp.int32(3), (100,), jnp.float32)  # normals(seed, 7, 8, ...)[3]
        ```
    """
    return _normals(seed, uid, jnp.asarray(slot).astype(jnp.uint32), shape, dtype)


def _normals(seed: Seed, uid: int, slot: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    stream = lowbias32(seed.bits + jnp.uint32(uid & 0xFFFFFFFF) * jnp.uint32(_GOLDEN))
    if seed.site is not None and tuple(seed.site.shape) == tuple(shape):
        index = seed.site
    else:
        size = int(np.prod(shape, dtype=np.int64)) if shape else 1
        index = jnp.arange(size, dtype=jnp.uint32).reshape(shape)
    bits = lowbias32(lowbias32(stream + slot * jnp.uint32(_MIX)) ^ index)
    u = ((bits >> 8).astype(jnp.float32) + 0.5) * np.float32(2.0**-24)  # (0, 1)
    z = np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(2.0 * u - 1.0)
    return z.astype(dtype)
