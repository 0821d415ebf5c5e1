"""The renderers of the evaluation: no antialiasing, MSAA, ground truth (cached) and smoothed.

All share the tiled, jitted estimator of `_frame.render`: the mean of n evaluations per pixel at
Gaussian-jittered positions (sigma 0.5 px in x and y, none in t, equal weights), as the
original's MSAA baseline and ground truth (`original-system.md` sections 5.1 and 10).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..scenes._registry import Scene
from ._cache import cache_key, default_cache_dir, fingerprint
from ._exr import ExrError, read_exr, write_exr
from ._frame import render

_log = logging.getLogger(__name__)

#: The jitter standard deviation of every supersampled render, in pixels.
SIGMA_PX = 0.5
#: The sample counts of the MSAA baseline.
MSAA_COUNTS: tuple[int, ...] = (2, 4, 8, 16, 32)
#: The sample count of the ground truth.
GROUND_TRUTH_SAMPLES = 1000
#: Jitter streams: MSAA and the ground truth use independent ones by default.
MSAA_SEED = 0
GROUND_TRUTH_SEED = 1_000_003

SceneLike = Scene | Callable[[Any, Any, Any], Any]


def resolve(scene: SceneLike, width: int | None,
            height: int | None) -> tuple[Callable, str, int, int]:
    """(fn, name, width, height) of a Scene or a plain pixel function.

    A Scene renders at its own size; asking for another size is an error (the camera's field of
    view is set by the width: use `get_scene(name, width=..., height=...)`).
    """
    if isinstance(scene, Scene):
        w = scene.width if width is None else int(width)
        h = scene.height if height is None else int(height)
        if (w, h) != (scene.width, scene.height):
            raise ValueError(
                f"scene {scene.name!r} is set up for {scene.width} x {scene.height}, "
                f"not {w} x {h}: "
                f"use get_scene({scene.name!r}, width={w}, height={h})"
            )
        return scene.fn, scene.name, w, h
    if not callable(scene):
        raise TypeError(f"expected a Scene or a pixel function, got {type(scene).__name__}")
    w = 480 if width is None else int(width)
    h = 320 if height is None else int(height)
    return scene, getattr(scene, "__name__", "fn"), w, h


def render_plain(scene: SceneLike, width: int | None = None, height: int | None = None,
                 t: float = 0.0, *, block_rows: int | None = None) -> np.ndarray:
    """No antialiasing: one evaluation per pixel at the integer pixel position.

    **Arguments:**

    - `scene`: a `Scene` (rendered at its size) or a pixel function `f(x, y, t)`.
    - `width`, `height`: the image size (default the scene's, else 480 x 320); `t`: the time.
    - `block_rows`: rows per tile.

    **Returns:** an (H, W, 3) float32 numpy array (unclipped).

    !!! Example
        ```python
        img = render_plain(get_scene("bricks"))
        ```
    """
    fn, _, w, h = resolve(scene, width, height)
    return render(fn, w, h, t, block_rows=block_rows)


def render_msaa(scene: SceneLike, n: int, width: int | None = None, height: int | None = None,
                t: float = 0.0, *, seed: int = MSAA_SEED,
                block_rows: int | None = None) -> np.ndarray:
    """The MSAA baseline: the mean of n Gaussian-jittered samples per pixel (sigma 0.5 px).

    **Arguments:**

    - `scene`: a `Scene` or a pixel function.
    - `n`: samples per pixel, one of 2, 4, 8, 16, 32 (the original's counts; any positive count
      is accepted).
    - `width`, `height`, `t`: as for `render_plain`; `seed`: the jitter stream.

    **Returns:** an (H, W, 3) float32 numpy array.

    !!! Example
        ```python
        img = render_msaa(get_scene("zigzag"), 8)
        ```
    """
    if int(n) != n or n < 1:
        raise ValueError(f"the MSAA sample count must be a positive integer, got {n}")
    fn, _, w, h = resolve(scene, width, height)
    return render(fn, w, h, t, samples=int(n), sigma=SIGMA_PX, seed=seed, block_rows=block_rows)


def ground_truth_path(scene: SceneLike, width: int | None = None, height: int | None = None,
                      t: float = 0.0, *, samples: int = GROUND_TRUTH_SAMPLES,
                      seed: int = GROUND_TRUTH_SEED, cache_dir: str | os.PathLike | None = None,
                      name: str | None = None) -> Path:
    """Where `render_ground_truth` caches this ground truth.

    !!! Example
        ```python
        ground_truth_path(get_scene("bricks"))
        ```
    """
    fn, default_name, w, h = resolve(scene, width, height)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "ground_truth"
    stem = cache_key(name or default_name, w, h, t, samples, seed, fingerprint(fn))
    return folder / f"{stem}.exr"


def render_ground_truth(scene: SceneLike, width: int | None = None, height: int | None = None,
                        t: float = 0.0, *, samples: int = GROUND_TRUTH_SAMPLES,
                        seed: int = GROUND_TRUTH_SEED, cache: bool = True,
                        cache_dir: str | os.PathLike | None = None, name: str | None = None,
                        block_rows: int | None = None) -> np.ndarray:
    """The ground truth: the mean of `samples` (default 1000) Gaussian-jittered samples per pixel
    (sigma 0.5 px in x and y), cached on disk as a float32 EXR.

    The cache key holds the scene name, size, time, sample count, seed and a fingerprint of the
    scene's code (its jaxpr), so an edited scene is re-rendered. The file is written atomically: a
    render killed at any point leaves either no file or a complete one; an unreadable cache file
    is re-rendered and replaced.

    **Arguments:**

    - `scene`: a `Scene` or a pixel function (then give `name` for a readable cache name).
    - `width`, `height`, `t`: as for `render_plain`.
    - `samples`, `seed`: the estimator.
    - `cache`: read and write the cache; `cache_dir`: its folder (default
      `default_cache_dir() / "ground_truth"`).

    **Returns:** an (H, W, 3) float32 numpy array.

    !!! Example
        ```python
        gt = render_ground_truth(get_scene("circles"))            # cached
        gt = render_ground_truth(get_scene("circles"), samples=64, cache=False)
        ```
    """
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples}")
    fn, default_name, w, h = resolve(scene, width, height)
    path = None
    if cache:
        path = ground_truth_path(fn, w, h, t, samples=samples, seed=seed, cache_dir=cache_dir,
                                 name=name or default_name)
        if path.exists():
            try:
                image = read_exr(path)
                if image.shape == (h, w, 3):
                    return np.asarray(image, np.float32)
                _log.info("cache file %s has shape %s, expected %s: re-rendering", path,
                          image.shape, (h, w, 3))
            except ExrError as exc:
                _log.info("unreadable cache file, re-rendering: %s", exc)
    image = render(fn, w, h, t, samples=int(samples), sigma=SIGMA_PX, seed=seed,
                   block_rows=block_rows)
    if path is not None:
        write_exr(path, image, header={
            "smoothjax_scene": name or default_name, "smoothjax_samples": int(samples),
            "smoothjax_seed": int(seed), "smoothjax_time": float(t),
            "smoothjax_sigma_px": float(SIGMA_PX),
        })
    return image


def render_smoothed(scene: SceneLike, policy: Any = None, width: int | None = None,
                    height: int | None = None, t: float = 0.0, *, sigma: float = SIGMA_PX,
                    key: Any = None, block_rows: int | None = None) -> np.ndarray:
    """Render the smoothed scene (the transform's approximation of the Gaussian-filtered image):
    one evaluation of `smoothjax.smooth(fn, sigma, argnums=(0, 1), policy=policy)` per pixel.

    **Arguments:**

    - `scene`: a `Scene` or a pixel function.
    - `policy`: a `smoothjax.Policy` or preset name (default: the transform's default,
      `"gaussian"`).
    - `sigma`: the kernel's standard deviation in pixels (x and y; t is exact).
    - `key`: PRNG key for Monte Carlo nodes.

    **Returns:** an (H, W, 3) float32 numpy array.

    !!! Example
        ```python
        img = render_smoothed(get_scene("checkerboard"), "gaussian")
        ```
    """
    import smoothjax

    fn, _, w, h = resolve(scene, width, height)
    smoothed = smoothjax.smooth(fn, sigma=sigma, argnums=(0, 1), policy=policy, key=key)
    return render(smoothed, w, h, t, block_rows=block_rows)


__all__ = ["GROUND_TRUTH_SAMPLES", "GROUND_TRUTH_SEED", "MSAA_COUNTS", "MSAA_SEED", "SIGMA_PX",
           "ground_truth_path", "render_ground_truth", "render_msaa", "render_plain",
           "render_smoothed", "resolve"]
