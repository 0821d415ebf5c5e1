"""Non-local means on a Laplacian pyramid (decision D11), in JAX.

What the original did (`original-system.md` 9.2), and how it maps to [0, 1] float images here:

- The image (clipped to [0, 1], NaN as 0) was scaled by 256 and decomposed with OpenCV's
  `pyrDown` / `pyrUp` (5x5 binomial kernel [1 4 6 4 1] / 16 in each direction, reflect-101
  borders) into three Laplacian levels L0 (full size), L1, L2 and the coarse residual G3 (1/8).
- Each Laplacian was stored as the byte 0.5 L + 128, G3 as is, and filtered with OpenCV's
  `fastNlMeansDenoising` (patch 5 x 5, `searchWindowSize` 10, i.e. a search radius of 5),
  h = 10 on G3, L2 and L1 and the chosen h on L0; then decoded and collapsed.
- OpenCV's weight of a candidate pixel is exp(-d / (h^2 C)), with d the mean over the patch of
  the squared difference summed over the C channels; weights below 0.001 are set to 0; the
  image is extended with reflect-101 borders for the patches and the search.

Here the levels stay in float (no 8-bit rounding or saturation) and in [0, 1] units, so the
byte-scale h of the original becomes, with the byte = 256 v on G3 and 128 L + 128 on the
Laplacians (0.5 * 256 = 128):

    h_01 = h / 256 on the coarse residual G3,   h_01 = h / 128 on the Laplacians,

which gives exactly the original's weights. `h` and `coarse_h` are given on the original's
byte scale (the values the benchmark uses: 5, 10, 15, 20 and 10). The search radius defaults to
10, as the paper says; the released code effectively used 5 (`search_radius=5` reproduces it).

The filter is a `lax.fori_loop` over half of the (2r + 1)^2 search offsets (the weights are
symmetric, so each serves two), each handling every pixel at once on planar (C, H, W) arrays
(patch distances by separable 5-tap slice sums, exact in float32), so it is jittable, has no
Python loop over pixels, and runs on a GPU where there is one.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from jax import lax

#: The binomial kernel of pyrDown / pyrUp (per axis).
BINOMIAL_5 = (1.0 / 16, 4.0 / 16, 6.0 / 16, 4.0 / 16, 1.0 / 16)
#: OpenCV's weight threshold: smaller weights are set to 0.
WEIGHT_THRESHOLD = 1e-3
#: Byte units per [0, 1] unit of the coarse residual and of the Laplacians in the original.
RESIDUAL_SCALE = 256.0
LAPLACIAN_SCALE = 128.0


def _as_hwc(image: Any) -> tuple[Any, bool]:
    a = jnp.asarray(image)
    if not jnp.issubdtype(a.dtype, jnp.floating):
        a = a.astype(jnp.float32)
    if a.ndim == 2:
        return a[..., None], True
    if a.ndim != 3:
        raise ValueError(f"expected an (H, W) or (H, W, C) image, got shape {a.shape}")
    return a, False


def _pad101(a: Any, ry: int, rx: int) -> Any:
    """Reflect-101 extension (OpenCV's BORDER_REFLECT_101 = numpy's 'reflect'), any width (a
    single row or column reflects onto itself)."""
    return jnp.pad(a, ((ry, ry), (rx, rx), (0, 0)), mode="reflect")


def _conv_rows(a: Any, n_out: int, stride: int, weights: tuple[float, ...]) -> Any:
    """out[i] = sum_k w[k] a[stride i + k] along axis 0 (a already padded)."""
    return sum(w * a[k: k + stride * (n_out - 1) + 1: stride] for k, w in enumerate(weights))


@jax.jit
def pyr_down(image: Any) -> Any:
    """OpenCV's `pyrDown`: 5x5 binomial blur with reflect-101 borders, then every other row and
    column; an (H, W, C) image becomes ((H + 1) // 2, (W + 1) // 2, C).

    **Arguments:**

    - `image`: an (H, W, C) or (H, W) float array.

    **Returns:** the reduced image (same rank).

    !!! Example
        ```python
        pyr_down(jnp.ones((9, 8, 3))).shape  # (5, 4, 3)
        ```
    """
    a, grey = _as_hwc(image)
    h, w = a.shape[:2]
    ho, wo = (h + 1) // 2, (w + 1) // 2
    p = _pad101(a, 2, 2)
    p = _conv_rows(p, ho, 2, BINOMIAL_5)
    p = jnp.swapaxes(_conv_rows(jnp.swapaxes(p, 0, 1), wo, 2, BINOMIAL_5), 0, 1)
    return p[..., 0] if grey else p


@functools.partial(jax.jit, static_argnames=("shape",))
def pyr_up(image: Any, shape: tuple[int, int] | None = None) -> Any:
    """OpenCV's `pyrUp`: zeros inserted between the pixels, then the binomial kernel times 4,
    with reflect-101 borders on the doubled grid; output (2h, 2w) cropped to `shape`.

    **Arguments:**

    - `image`: an (h, w, C) or (h, w) float array.
    - `shape`: the output (H, W), each 2h or 2h - 1 (default (2h, 2w)).

    **Returns:** the expanded image (same rank).

    !!! Example
        ```python
        pyr_up(jnp.ones((5, 4, 3)), (9, 8)).shape  # (9, 8, 3)
        ```
    """
    a, grey = _as_hwc(image)
    h, w, c = a.shape
    out_h, out_w = (2 * h, 2 * w) if shape is None else (int(shape[0]), int(shape[1]))
    if out_h not in (2 * h, 2 * h - 1) or out_w not in (2 * w, 2 * w - 1):
        raise ValueError(f"pyr_up of a {h} x {w} image gives {2 * h} (or {2 * h - 1}) x "
                         f"{2 * w} (or {2 * w - 1}), not {out_h} x {out_w}")
    up = jnp.zeros((2 * h, 2 * w, c), a.dtype).at[::2, ::2].set(a)
    k2 = tuple(2.0 * v for v in BINOMIAL_5)
    p = _pad101(up, 2, 2)
    p = _conv_rows(p, 2 * h, 1, k2)
    p = jnp.swapaxes(_conv_rows(jnp.swapaxes(p, 0, 1), 2 * w, 1, k2), 0, 1)
    p = p[:out_h, :out_w]
    return p[..., 0] if grey else p


def _box(a: Any, n_rows: int, n_cols: int, size: int) -> Any:
    """Sum over size x size windows of the last two axes (valid), by separable slice sums."""
    rows = sum(a[..., i: i + n_rows, :] for i in range(size))
    return sum(rows[..., j: j + n_cols] for j in range(size))


@functools.partial(jax.jit, static_argnames=("search_radius", "patch"))
def nl_means(image: Any, h: Any, *, search_radius: int = 10, patch: int = 5) -> Any:
    """Non-local means with OpenCV's `fastNlMeansDenoising` weights, on one float image.

    Every pixel becomes the weighted mean of the pixels within `search_radius` (a
    (2r + 1)^2 window), weighted by exp(-d / (h^2 C)) with d the mean over the `patch` x `patch`
    patches of the squared difference summed over the C channels; weights below 0.001 are 0;
    borders are reflect-101. The units of `h` are those of the image.

    **Arguments:**

    - `image`: an (H, W, C) or (H, W) float array.
    - `h`: the filter strength (a scalar, may be traced), in the image's units.
    - `search_radius`, `patch`: the search radius and the (odd) patch size.

    **Returns:** the filtered image (same shape).

    !!! Example
        ```python
        out = nl_means(noisy, 0.1, search_radius=5)
        ```
    """
    a, grey = _as_hwc(image)
    r, size = int(search_radius), int(patch)
    if r < 0:
        raise ValueError(f"search_radius must be non-negative, got {search_radius}")
    if size < 1 or size % 2 == 0:
        raise ValueError(f"patch must be a positive odd size, got {patch}")
    height, width, channels = a.shape
    if r == 0:
        return image  # the pixel alone
    half = size // 2
    # The weight is symmetric: the patch distance of p to p + t equals that of p + t to p, so
    # w_{-t}(p) = w_t(p - t). Each offset t of one half of the window is computed once, on the
    # image grown by r on every side, and serves both p -> p + t and p -> p - t: about half the
    # work of the full (2r + 1)^2 loop, with the same weights.
    pad = 2 * r + half
    # Planar (C, H, W): every offset works on whole planes (vectorises better than C last).
    ext = jnp.moveaxis(_pad101(a, pad, pad), -1, 0)
    grid_h, grid_w = height + 2 * r, width + 2 * r
    ref = ext[:, r: r + grid_h + 2 * half, r: r + grid_w + 2 * half]
    h2c = jnp.asarray(h, a.dtype) ** 2 * channels
    scale = (1.0 / (size * size)) / jnp.maximum(h2c, jnp.finfo(a.dtype).tiny)
    offsets = jnp.asarray(
        [(dy, dx) for dy in range(r + 1) for dx in range(-r, r + 1) if dy > 0 or dx > 0],
        jnp.int32).reshape(-1, 2)

    def one_offset(k: Any, carry: tuple[Any, Any]) -> tuple[Any, Any]:
        num, den = carry
        dy, dx = offsets[k, 0], offsets[k, 1]
        cand = lax.dynamic_slice(ext, (0, r + dy, r + dx),
                                 (channels, grid_h + 2 * half, grid_w + 2 * half))
        d2 = jnp.sum(jnp.square(cand - ref), axis=0)
        weight = jnp.exp(-_box(d2, grid_h, grid_w, size) * scale)
        weight = jnp.where(weight < WEIGHT_THRESHOLD, 0.0, weight)
        w_fwd = lax.dynamic_slice(weight, (r, r), (height, width))
        w_bwd = lax.dynamic_slice(weight, (r - dy, r - dx), (height, width))
        v_fwd = lax.dynamic_slice(ext, (0, pad + dy, pad + dx), (channels, height, width))
        v_bwd = lax.dynamic_slice(ext, (0, pad - dy, pad - dx), (channels, height, width))
        return num + w_fwd * v_fwd + w_bwd * v_bwd, den + w_fwd + w_bwd

    # The pixel itself: distance 0, weight 1.
    init = (ext[:, pad: pad + height, pad: pad + width], jnp.ones((height, width), a.dtype))
    num, den = lax.fori_loop(0, offsets.shape[0], one_offset, init)
    out = jnp.moveaxis(num / den, 0, -1)
    return out[..., 0] if grey else out


def _clip01(a: Any) -> Any:
    a = jnp.clip(a, 0.0, 1.0)
    return jnp.where(jnp.isnan(a), jnp.zeros_like(a), a)


@functools.partial(jax.jit, static_argnames=("search_radius", "patch", "levels"))
def denoise(image: Any, h: Any, *, search_radius: int = 10, patch: int = 5,
            coarse_h: Any = 10.0, levels: int = 3) -> Any:
    """Denoise a rendered image with non-local means on a Laplacian pyramid (D11).

    The image is clipped to [0, 1] (NaN as 0), decomposed with `pyr_down` / `pyr_up` into
    `levels` Laplacian levels and a coarse residual, each level is filtered with `nl_means`
    (h = `coarse_h` on the residual and the coarser Laplacians, `h` on the full-resolution
    one), and the pyramid is collapsed and clipped to [0, 1]. `h` and `coarse_h` are on the
    original's byte scale and converted per level (h / 256 on the residual, h / 128 on the
    Laplacians: see the module docstring), so `denoise(img, 10)` weights patches as the
    original's `h = 10` does. With `levels=0` it is plain NLM with h / 256.

    **Arguments:**

    - `image`: an (H, W, 3) (or (H, W, C), or grey (H, W)) float image in [0, 1].
    - `h`: the strength on the finest level (byte scale; the benchmark uses 5, 10, 15, 20).
      May be traced: one compile serves every h.
    - `search_radius`: the NLM search radius (default 10, the paper; 5 is the released code).
    - `patch`: the patch size (5).
    - `coarse_h`: the strength on the coarser levels (10).
    - `levels`: the number of Laplacian levels (3).

    **Returns:** the denoised image, a jax array of the input's shape, in [0, 1].

    !!! Example
        ```python
        out = denoise(render_msaa(scene, 4), 10.0)
        l2_error(np.asarray(out), render_ground_truth(scene))
        ```
    """
    a, grey = _as_hwc(image)
    if int(levels) < 0:
        raise ValueError(f"levels must be non-negative, got {levels}")
    a = _clip01(a)
    nlm = functools.partial(nl_means, search_radius=search_radius, patch=patch)
    gauss = [a]
    for _ in range(int(levels)):
        gauss.append(pyr_down(gauss[-1]))
    top = nlm(gauss[-1], jnp.asarray(coarse_h, a.dtype) / RESIDUAL_SCALE) if levels else \
        nlm(a, jnp.asarray(h, a.dtype) / RESIDUAL_SCALE)
    for level in reversed(range(int(levels))):
        shape = gauss[level].shape[:2]
        lap = gauss[level] - pyr_up(gauss[level + 1], shape)
        strength = h if level == 0 else coarse_h
        lap = nlm(lap, jnp.asarray(strength, a.dtype) / LAPLACIAN_SCALE)
        top = pyr_up(top, shape) + lap
    out = _clip01(top)
    return out[..., 0] if grey else out


__all__ = ["BINOMIAL_5", "LAPLACIAN_SCALE", "RESIDUAL_SCALE", "WEIGHT_THRESHOLD", "denoise",
           "nl_means", "pyr_down", "pyr_up"]
