"""The pixel grid and the tiled, jitted estimator every renderer shares.

A frame is rendered in blocks of rows (`lax.map` over row blocks, so the memory held at once is a
block, not the frame); within a block, supersampling is a `fori_loop` that accumulates planar
(r, g, b) sums (faster on XLA:CPU than vmap or an enlarged sample grid). The jitted function
returns the three planes separately: stacking channels inside jit makes XLA:CPU compute the whole
shader once per channel (`cpu-performance.md`), so the (H, W, 3) array is assembled in numpy.
The pixel coordinates enter the jitted function as runtime arrays, and the sample count as a
traced integer (a new count does not recompile).
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._jitter import gaussian_pair

PixelFn = Callable[[Any, Any, Any], Any]

#: Pixels per block aimed at by the default tiling (a block's working set stays in cache).
BLOCK_PIXELS = 4096


def default_block_rows(width: int, height: int) -> int:
    """Rows per block for a frame `width` wide: about `BLOCK_PIXELS` pixels, at least 1.

    !!! Example
        ```python
        default_block_rows(480, 320)  # 8
        ```
    """
    return int(max(1, min(height, BLOCK_PIXELS // max(1, width))))


def pixel_grid(width: int, height: int, dtype: Any = jnp.float32) -> tuple[Any, Any]:
    """Integer pixel coordinates as floats: x = 0..W-1 (shape (1, W)) and y = 0..H-1 (shape
    (H, 1)); no half-pixel offset, row 0 at the top.

    !!! Example
        ```python
        xs, ys = pixel_grid(480, 320)
        ```
    """
    return jnp.arange(width, dtype=dtype)[None, :], jnp.arange(height, dtype=dtype)[:, None]


def as_rgb(out: Any) -> tuple[Any, Any, Any]:
    """A pixel function's output as three planes: a tuple of 3 is kept, one array is grey."""
    if isinstance(out, (tuple, list)):
        if len(out) != 3:
            raise ValueError("a pixel function must return (r, g, b) or one array; "
                             f"got {len(out)} outputs")
        return tuple(out)  # type: ignore[return-value]
    return (out, out, out)


def _check_size(width: int, height: int) -> None:
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise ValueError(f"the image size must be positive integers, got {width} x {height}")


def _accumulate(fn: PixelFn, xs: Any, ys: Any, t: Any, index: Any, samples: int, sigma: float,
                seed: Any) -> tuple[Any, Any, Any]:
    """The per-tile estimator: fn at (xs, ys) (sigma == 0), or the mean of `samples` evaluations
    at (xs + sigma z_x, ys + sigma z_y), with z from the counter-based hash of (seed, k, index)."""
    shape = jnp.shape(xs)
    if sigma == 0.0:
        out = as_rgb(fn(xs, ys, t))
        return tuple(  # type: ignore[return-value]
            jnp.broadcast_to(jnp.asarray(c, jnp.float32), shape) for c in out)

    def body(k, acc):
        zx, zy = gaussian_pair(seed, k, index)
        out = as_rgb(fn(xs + sigma * zx, ys + sigma * zy, t))
        return tuple(a + jnp.asarray(c, jnp.float32) for a, c in zip(acc, out))

    zero = jnp.zeros(shape, jnp.float32)
    acc = lax.fori_loop(0, samples, body, (zero, zero, zero))
    inv = 1.0 / jnp.asarray(samples, jnp.float32)
    return tuple(a * inv for a in acc)  # type: ignore[return-value]


_IMPL_STATIC = (0, 1, 2, 8, 10)


def _frame_impl(fn: PixelFn, width: int, height: int, blocks: Any, grid_x: Any, grid_y: Any,
                t: Any, samples: Any, sigma: float, seed: Any,
                block_rows: int) -> tuple[Any, Any, Any]:
    n_blocks = grid_x.shape[0]
    rows = jnp.arange(block_rows, dtype=jnp.int32)[:, None]
    cols = jnp.arange(width, dtype=jnp.int32)[None, :]
    t = jnp.asarray(t, jnp.float32)

    def block(args):
        b, xs, ys = args
        index = ((b * block_rows + rows) * width + cols).astype(jnp.uint32)
        return _accumulate(fn, xs, ys, t, index, samples, sigma, seed)

    planes = lax.map(block, (blocks, grid_x, grid_y))
    return tuple(  # type: ignore[return-value]
        p.reshape(n_blocks * block_rows, width)[:height] for p in planes)


_impl = jax.jit(_frame_impl, static_argnums=_IMPL_STATIC)


@functools.lru_cache(maxsize=8)
def _impl_compiled_with(options: tuple[tuple[str, Any], ...]) -> Callable:
    """The frame renderer jitted with these XLA compiler options (one jit, and so one
    compilation cache, per set of options)."""
    return jax.jit(_frame_impl, static_argnums=_IMPL_STATIC, compiler_options=dict(options))


@functools.lru_cache(maxsize=16)
def _grids(width: int, height: int, block_rows: int, stride: int = 1) -> tuple[Any, Any, Any]:
    """The block numbers and pixel coordinates as runtime arrays ((n_blocks,) and (n_blocks,
    block_rows, W)), every `stride`-th block. They are passed to the jitted renderer as
    arguments, not built inside it, so that XLA cannot exploit the grid's structure (for
    instance hoisting a function of y alone out of the columns): every pixel is evaluated as a
    pixel, as MSAA and the smoothed program must be, and timings compare like with like."""
    n_blocks = -(-height // block_rows)
    ys, xs = np.meshgrid(np.arange(n_blocks * block_rows, dtype=np.float32),
                         np.arange(width, dtype=np.float32), indexing="ij")
    shape = (n_blocks, block_rows, width)
    blocks = np.arange(n_blocks, dtype=np.int32)[::stride]
    return (jnp.asarray(blocks), jnp.asarray(xs.reshape(shape)[::stride]),
            jnp.asarray(ys.reshape(shape)[::stride]))


@functools.partial(jax.jit, static_argnums=(0, 6, 8))
def _points_impl(fn: PixelFn, x: Any, y: Any, t: Any, index: Any, samples: int, sigma: float,
                 seed: Any, block: int) -> tuple[Any, Any, Any]:
    n = x.shape[0]
    n_blocks = -(-n // block)
    pad = n_blocks * block - n

    def padded(a):
        return jnp.pad(a, (0, pad)).reshape(n_blocks, block)

    def one(args):
        xb, yb, tb, ib = args
        return _accumulate(fn, xb, yb, tb, ib, samples, sigma, seed)

    planes = lax.map(one, (padded(x), padded(y), padded(t), padded(index)))
    return tuple(p.reshape(-1)[:n] for p in planes)  # type: ignore[return-value]


def render_points(pixel_fn: PixelFn, x: Any, y: Any, t: Any = 0.0, *, samples: int = 1,
                  sigma: float = 0.0, seed: int = 0, width: int | None = None,
                  index: Any = None, block: int = BLOCK_PIXELS) -> np.ndarray:
    """Evaluate the estimator of `render` at a list of points instead of a whole frame.

    With integer pixel coordinates and the frame's `width`, every point gets the jitter stream of
    its pixel (index y * W + x), so the result equals the full-frame `render` at those pixels with
    the same seed (only the tiling differs).

    **Arguments:**

    - `pixel_fn`: as for `render`.
    - `x`, `y`, `t`: 1-D arrays (or scalars for `t`) of the points.
    - `samples`, `sigma`, `seed`: as for `render`.
    - `width`: the frame width, to index pixels as y * W + x; or give `index` (uint32 per point).
      Without either, points are indexed 0..n-1.
    - `block`: points per tile.

    **Returns:** an (n, 3) float32 numpy array.

    !!! Example
        ```python
        vals = render_points(scene.fn, np.array([10., 20.]), np.array([5., 300.]), samples=64,
                             sigma=0.5, width=480)
        ```
    """
    x = jnp.asarray(x, jnp.float32).reshape(-1)
    y = jnp.asarray(y, jnp.float32).reshape(-1)
    t = jnp.broadcast_to(jnp.asarray(t, jnp.float32), x.shape)
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length, got {x.shape} and {y.shape}")
    if index is None:
        if width is not None:
            index = (jnp.round(y) * width + jnp.round(x)).astype(jnp.uint32)
        else:
            index = jnp.arange(x.shape[0], dtype=jnp.uint32)
    index = jnp.asarray(index).astype(jnp.uint32).reshape(-1)
    if x.shape[0] == 0:
        return np.zeros((0, 3), np.float32)
    block = int(max(1, min(block, x.shape[0])))
    planes = _points_impl(pixel_fn, x, y, t, index, jnp.int32(samples), float(sigma),
                          jnp.uint32(seed & 0xFFFFFFFF), block)
    return np.stack([np.asarray(p, np.float32) for p in planes], axis=-1)


def render_planar(pixel_fn: PixelFn, width: int = 480, height: int = 320, t: float = 0.0, *,
                  samples: int = 1, sigma: float = 0.0, seed: int = 0,
                  block_rows: int | None = None, block_stride: int = 1,
                  compiler_options: Mapping[str, Any] | None = None) -> tuple[Any, Any, Any]:
    """Render a frame and return its three planes as jax arrays (for timing; see `render`).

    **Arguments:** as for `render`, and
    - `block_stride`: render only every `block_stride`-th block of rows (a sample of the frame
      spread over its whole height, so that a slow program is timed in a fraction of the time;
      its time is close to the whole frame's divided by the stride, see
      `benchmarks/probe_block_stride.py`).
    - `compiler_options`: XLA options for this frame's compilation (as `jax.jit`'s), for
      instance `smoothjax.LOOP_EMITTERS`; None or empty: XLA's defaults.

    **Returns:** `(r, g, b)`, three (H, W) float32 jax arrays (not yet transferred or stacked);
    with a stride, the rows of the blocks rendered.

    !!! Example
        ```python
        r, g, b = render_planar(scene.fn, 480, 320)
        jax.block_until_ready((r, g, b))
        render_planar(scene.fn, 480, 320, block_stride=4)  # a quarter of the blocks, for timing
        render_planar(scene.fn, 480, 320, compiler_options=smoothjax.LOOP_EMITTERS)
        ```
    """
    _check_size(width, height)
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples}")
    if not sigma >= 0.0:
        raise ValueError(f"sigma must be non-negative, got {sigma}")
    rows = default_block_rows(width, height) if block_rows is None else int(block_rows)
    if rows < 1:
        raise ValueError(f"block_rows must be at least 1, got {block_rows}")
    rows = min(rows, int(height))
    if int(block_stride) != block_stride or block_stride < 1:
        raise ValueError(f"block_stride must be a positive integer, got {block_stride}")
    blocks, gx, gy = _grids(int(width), int(height), rows, int(block_stride))
    impl = (_impl_compiled_with(tuple(sorted(compiler_options.items()))) if compiler_options
            else _impl)
    return impl(pixel_fn, int(width), int(height), blocks, gx, gy, t, jnp.int32(samples),
                float(sigma), jnp.uint32(seed & 0xFFFFFFFF), rows)


def render(pixel_fn: PixelFn, width: int = 480, height: int = 320, t: float = 0.0, *,
           samples: int = 1, sigma: float = 0.0, seed: int = 0,
           block_rows: int | None = None) -> np.ndarray:
    """Render any per-pixel function: the mean of `samples` evaluations per pixel at
    Gaussian-jittered positions (x + sigma z_x, y + sigma z_y, t), equal weights.

    **Arguments:**

    - `pixel_fn`: `f(x, y, t) -> (r, g, b)` (or one grey array), elementwise over float32 arrays
      (a scene's `fn`, or a smoothed scene from the transform). It is a static argument of the
      jitted renderer: pass the same function object to reuse the compiled render.
    - `width`, `height`: the image size; `t`: the time.
    - `samples`: evaluations per pixel; `sigma`: the jitter standard deviation in pixels (0: none,
      every evaluation at the integer pixel position).
    - `seed`: the jitter stream (counter-based: a pixel's samples do not depend on the tiling).
    - `block_rows`: rows per tile (default: about 4096 pixels a tile).

    **Returns:** an (H, W, 3) float32 numpy array (unclipped).

    !!! Example
        ```python
        img = render(get_scene("zigzag").fn, 480, 320, samples=8, sigma=0.5)
        ```
    """
    planes = render_planar(pixel_fn, width, height, t, samples=samples, sigma=sigma, seed=seed,
                           block_rows=block_rows)
    return np.stack([np.asarray(p, np.float32) for p in planes], axis=-1)


__all__ = ["BLOCK_PIXELS", "as_rgb", "default_block_rows", "pixel_grid", "render", "render_planar",
           "render_points"]
