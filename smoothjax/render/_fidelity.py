"""Checks of our scenes against the paper's own renders (`original-renders/`).

The paper's system rendered the 7 base shaders (plane, no parallax, 480 x 320, t = 0) in C++
double precision. Two kinds of pixel cannot be expected to agree with it, and these helpers find
them from our own scene alone (never from the reference):

- **on a discontinuity** (`discontinuity_mask`): at t = 0 the camera maps integer pixels to
  rational texture coordinates (v = -12000 / (y + 1), u = -50 (x - 240) / (y + 1)), so whole
  rows and many columns land *exactly* on tile, mortar or circle edges. There the value is
  decided by the last bit of rounding: the original's double arithmetic, versus XLA, which
  rewrites x / c as x * (1 / c) and a / sqrt(b) as a * rsqrt(b) even in float64. A pixel is
  flagged when our float64 render changes by more than 0.01 under a move of 1e-7 or 1e-6 px
  in any of 8 directions.
- **float32 precision** (`precision_mask`): near the horizon the texture coordinates reach
  +-12000 and the shaders' phases 1e6 radians, beyond float32's resolution; a pixel is flagged
  when our float32 and float64 renders differ by more than 1e-3.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..scenes._registry import Scene, get_scene
from ._metrics import clip01, l2_error

_DIRECTIONS = tuple((a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b)


def reference_dir() -> Path:
    """The folder of the paper's renders: `$SMOOTHJAX_REFERENCE_RENDERS`, else
    `<repository>/../shared/reference/original-renders`.

    !!! Example
        ```python
        reference_dir() / "bricks_f.npy"
        ```
    """
    env = os.environ.get("SMOOTHJAX_REFERENCE_RENDERS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "reference" / "original-renders"


def load_reference(shader: str, kind: str = "f") -> np.ndarray:
    """The paper's render of a base shader: `kind` "f" (no AA) or "ground" (1000 samples), as an
    (320, 480, 3) float32 array (stored as float16).

    !!! Example
        ```python
        ref = load_reference("bricks", "ground")
        ```
    """
    if kind not in ("f", "ground"):
        raise ValueError(f"kind must be 'f' or 'ground', got {kind!r}")
    path = reference_dir() / f"{shader}_{kind}.npy"
    return np.load(path, allow_pickle=False).astype(np.float32)


def _grid_fn(scene: Scene, dtype: Any):
    @jax.jit
    def f(dx, dy, t):
        xs = jnp.arange(scene.width, dtype=dtype)[None, :] + dx
        ys = jnp.arange(scene.height, dtype=dtype)[:, None] + dy
        return scene.fn(xs, ys, t)

    return f


def _image(planes) -> np.ndarray:
    return clip01(np.stack([np.asarray(p, np.float64) for p in planes], axis=-1))


def render_float64(scene: Scene, t: float = 0.0, dx: float = 0.0, dy: float = 0.0) -> np.ndarray:
    """Our no-AA render computed in float64 (`jax_enable_x64` inside), clipped to [0, 1].

    !!! Example
        ```python
        img64 = render_float64(get_scene("fire"))
        ```
    """
    with jax.enable_x64(True):
        f = _grid_fn(scene, jnp.float64)
        return _image(f(jnp.float64(dx), jnp.float64(dy), jnp.float64(t)))


def discontinuity_mask(scene: Scene, t: float = 0.0, eps: tuple[float, ...] = (1e-7, 1e-6),
                       tol: float = 0.01) -> np.ndarray:
    """Pixels whose float64 value changes by more than `tol` under a move of `eps` pixels (each
    size in `eps`) in any of 8 directions: sample points lying on a discontinuity (see the module
    docstring). Two sizes, because a pixel on two edges at once (a checkerboard corner) can flip
    twice and look unchanged under one move.

    **Returns:** an (H, W) boolean array.

    !!! Example
        ```python
        m = discontinuity_mask(get_scene("checkerboard"))   # about 10% of the pixels at t = 0
        ```
    """
    with jax.enable_x64(True):
        f = _grid_fn(scene, jnp.float64)
        tt = jnp.float64(t)
        base = _image(f(jnp.float64(0.0), jnp.float64(0.0), tt))
        mask = np.zeros(base.shape[:2], bool)
        for e in eps:
            for a, b in _DIRECTIONS:
                moved = _image(f(jnp.float64(a * e), jnp.float64(b * e), tt))
                mask |= np.abs(moved - base).max(-1) > tol
    return mask


def precision_mask(scene: Scene, t: float = 0.0, tol: float = 1e-3) -> np.ndarray:
    """Pixels where our float32 and float64 no-AA renders differ by more than `tol`.

    !!! Example
        ```python
        m = precision_mask(get_scene("sin_quadratic"))   # the top rows
        ```
    """
    f32 = _grid_fn(scene, jnp.float32)
    img32 = _image(f32(jnp.float32(0.0), jnp.float32(0.0), jnp.float32(t)))
    return np.abs(img32 - render_float64(scene, t)).max(-1) > tol


@functools.lru_cache(maxsize=None)
def _base_scene(shader: str) -> Scene:
    return get_scene(shader)


def no_aa_fidelity(shader: str, image32: np.ndarray | None = None) -> dict[str, float]:
    """Our no-AA render of a base shader against the paper's `_f` render.

    **Arguments:** `shader`: a base shader name; `image32`: our float32 no-AA render (computed if
    not given).

    **Returns:** a dict: `rmse_all` (float32, every pixel), `rmse_excluded` (float32, without the
    discontinuity and precision pixels), `excluded_fraction`, `discontinuity_fraction`,
    `precision_fraction`, `rmse64_all` and `rmse64_excluded` (our float64 render, without the
    discontinuity pixels only).

    !!! Example
        ```python
        no_aa_fidelity("fire")["rmse_excluded"]
        ```
    """
    from ._renderers import render_plain

    scene = _base_scene(shader)
    ref = load_reference(shader, "f")
    img32 = render_plain(scene) if image32 is None else image32
    img64 = render_float64(scene)
    jump = discontinuity_mask(scene)
    prec = np.abs(clip01(img32).astype(np.float64) - img64).max(-1) > 1e-3
    keep = ~(jump | prec)
    return {
        "rmse_all": l2_error(img32, ref),
        "rmse_excluded": l2_error(img32, ref, keep),
        "excluded_fraction": float(1.0 - keep.mean()),
        "discontinuity_fraction": float(jump.mean()),
        "precision_fraction": float(prec.mean()),
        "rmse64_all": l2_error(img64, ref),
        "rmse64_excluded": l2_error(img64, ref, ~jump),
    }


def ground_truth_fidelity(shader: str, n_pixels: int | None = 4000, samples: int = 1000,
                          pixel_seed: int = 7) -> dict[str, float]:
    """Our ground truth of a base shader against the paper's `_ground` render.

    Both are Monte Carlo estimates (1000 samples each by default), so they differ by sampling
    noise; `floor` is the RMSE between two of our own ground truths with independent jitter
    streams, which is what pure sampling noise of two 1000-sample estimates gives.

    **Arguments:**

    - `shader`: a base shader.
    - `n_pixels`: compare at this many pixels drawn uniformly (numpy `default_rng(pixel_seed)`),
      each estimated exactly as the full-frame ground truth estimates it (same jitter stream);
      `None` for the whole frame.
    - `samples`: our samples per pixel.

    **Returns:** `{"rmse": ..., "floor": ..., "pixels": ...}`.

    !!! Example
        ```python
        ground_truth_fidelity("circles")["rmse"]
        ```
    """
    from ._frame import render_points
    from ._renderers import GROUND_TRUTH_SEED, SIGMA_PX, render_ground_truth

    scene = _base_scene(shader)
    ref = load_reference(shader, "ground")
    W, H = scene.width, scene.height
    if n_pixels is None:
        ours = render_ground_truth(scene, samples=samples)
        other = render_ground_truth(scene, samples=samples, seed=GROUND_TRUTH_SEED + 1)
        refv = ref
    else:
        rng = np.random.default_rng(pixel_seed)
        flat = rng.choice(W * H, size=n_pixels, replace=False)
        yi, xi = np.divmod(flat, W)
        pts = dict(x=xi.astype(np.float32), y=yi.astype(np.float32))
        ours = render_points(scene.fn, **pts, samples=samples, sigma=SIGMA_PX,
                             seed=GROUND_TRUTH_SEED, width=W)
        other = render_points(scene.fn, **pts, samples=samples, sigma=SIGMA_PX,
                              seed=GROUND_TRUTH_SEED + 1, width=W)
        refv = ref[yi, xi]
    return {"rmse": l2_error(ours, refv), "floor": l2_error(ours, other),
            "pixels": float(W * H if n_pixels is None else n_pixels)}


__all__ = ["discontinuity_mask", "ground_truth_fidelity", "load_reference", "no_aa_fidelity",
           "precision_mask", "reference_dir", "render_float64"]
