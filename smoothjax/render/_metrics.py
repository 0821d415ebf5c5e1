"""Error metrics (decision D12) and the training-point set the policy search scores against.

- `l2_error`: the RMSE over the RGB values of images clipped to [0, 1], NaN counted as 0, in
  float (no 8-bit quantisation); grey images count as replicated RGB.
- `error_heatmap`: per pixel sqrt(sum over channels of the squared difference) of the clipped
  values (the original's heatmap, drawn with the "hot" colormap on [0, 1]).
- `training_set`: 5000 points (x, y, t) uniform over [0, W] x [0, H] x [0, 1] from a seeded numpy
  RNG, each with a 1000-sample ground truth: as in the original (section 5.2) the same Gaussian
  offsets (sigma 0.5 px in x and y, none in t; numpy RNG, same seed) are used at every point and
  each jittered sample is clipped to the domain box. Cached as an npz (atomic, no pickles).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._cache import cache_key, default_cache_dir, fingerprint, load_npz, save_npz_atomic
from ._frame import as_rgb, render_points
from ._renderers import SIGMA_PX, SceneLike, resolve

#: The original's training set: 5000 points, 1000 samples each, seed 1.
TRAINING_POINTS = 5000
TRAINING_SAMPLES = 1000
TRAINING_SEED = 1


def clip01(image: Any) -> np.ndarray:
    """Values clipped to [0, 1] with NaN mapped to 0, as float32 (D12).

    !!! Example
        ```python
        clip01(np.array([-1.0, 0.5, 2.0, np.nan]))  # [0, 0.5, 1, 0]
        ```
    """
    a = np.clip(np.asarray(image, np.float32), 0.0, 1.0)
    return np.where(np.isnan(a), np.float32(0.0), a)


def _rgb_pair(image: Any, reference: Any) -> tuple[np.ndarray, np.ndarray]:
    a, b = clip01(image), clip01(reference)
    if a.ndim == b.ndim + 1 and a.shape[-1] == 3:
        b = np.repeat(b[..., None], 3, axis=-1)
    elif b.ndim == a.ndim + 1 and b.shape[-1] == 3:
        a = np.repeat(a[..., None], 3, axis=-1)
    if a.shape != b.shape:
        raise ValueError(f"images have different shapes: {a.shape} and {b.shape}")
    return a, b


def l2_error(image: Any, reference: Any, mask: Any = None) -> float:
    """The L2 error of D12: RMSE over the RGB values of the [0, 1]-clipped images (NaN as 0).

    **Arguments:**

    - `image`, `reference`: (H, W, 3) or (H, W) arrays (grey is replicated to RGB), or (n, 3)
      point values.
    - `mask`: optional boolean array over the pixels (shape `image.shape[:-1]`): only pixels where
      it is True count.

    **Returns:** the RMSE as a Python float.

    !!! Example
        ```python
        l2_error(render_plain(scene), render_ground_truth(scene))  # bricks: about 0.117
        ```
    """
    a, b = _rgb_pair(image, reference)
    d2 = (a.astype(np.float64) - b.astype(np.float64)) ** 2
    if mask is not None:
        m = np.asarray(mask, bool)
        if m.shape != d2.shape[: m.ndim]:
            raise ValueError(f"mask shape {m.shape} does not match images {d2.shape}")
        d2 = d2[m]
        if d2.size == 0:
            raise ValueError("the mask selects no pixels")
    return float(np.sqrt(np.mean(d2)))


def error_heatmap(image: Any, reference: Any) -> np.ndarray:
    """Per-pixel error: sqrt of the sum over channels of the squared difference of the clipped
    values, an (H, W) float32 array (0 to sqrt(3)).

    !!! Example
        ```python
        heat = error_heatmap(img, gt)
        ```
    """
    a, b = _rgb_pair(image, reference)
    if a.ndim < 3:
        a, b = a[..., None], b[..., None]
    return np.sqrt(np.sum((a - b) ** 2, axis=-1)).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class TrainingSet:
    """Training points with their ground truth.

    - `points`: (n, 3) float32 (x, y, t).
    - `ground_truth`: (n, 3) float32 mean colour over the jittered samples (unclipped).
    - `offsets`: (samples, 2) float32 pixel offsets shared by every point.
    - `scene`, `width`, `height`, `seed`: what it was made for.

    !!! Example
        ```python
        ts = training_set(get_scene("checkerboard"))
        ts.x.shape, ts.ground_truth.shape  # (5000,), (5000, 3)
        ```
    """

    points: np.ndarray
    ground_truth: np.ndarray
    offsets: np.ndarray
    scene: str
    width: int
    height: int
    seed: int

    @property
    def x(self) -> np.ndarray:
        return self.points[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.points[:, 1]

    @property
    def t(self) -> np.ndarray:
        return self.points[:, 2]


def training_points(n: int = TRAINING_POINTS, width: int = 480, height: int = 320,
                    seed: int = TRAINING_SEED) -> np.ndarray:
    """n points (x, y, t) uniform over [0, W] x [0, H] x [0, 1] (numpy `default_rng(seed)`).

    !!! Example
        ```python
        pts = training_points()   # (5000, 3) float32
        ```
    """
    rng = np.random.default_rng(seed)
    u = rng.random((n, 3))
    return (u * np.array([width, height, 1.0])).astype(np.float32)


def training_offsets(samples: int = TRAINING_SAMPLES, seed: int = TRAINING_SEED,
                     sigma: float = SIGMA_PX) -> np.ndarray:
    """The (samples, 2) Gaussian pixel offsets shared by every training point (an RNG stream
    independent of the points').

    !!! Example
        ```python
        off = training_offsets()   # (1000, 2), std 0.5
        ```
    """
    rng = np.random.default_rng([seed, 1])
    return (rng.standard_normal((samples, 2)) * sigma).astype(np.float32)


@functools.partial(jax.jit, static_argnums=(0, 5, 6, 7))
def _points_gt(fn: Callable, x: Any, y: Any, t: Any, offsets: Any, width: int, height: int,
               block: int) -> tuple[Any, Any, Any]:
    n = x.shape[0]
    n_blocks = -(-n // block)
    pad = n_blocks * block - n

    def padded(a):
        return jnp.pad(a, (0, pad)).reshape(n_blocks, block)

    samples = offsets.shape[0]

    def one(args):
        xb, yb, tb = args

        def body(k, acc):
            xs = jnp.clip(xb + offsets[k, 0], 0.0, float(width))
            ys = jnp.clip(yb + offsets[k, 1], 0.0, float(height))
            out = as_rgb(fn(xs, ys, tb))
            return tuple(a + jnp.asarray(c, jnp.float32) for a, c in zip(acc, out))

        zero = jnp.zeros((block,), jnp.float32)
        acc = lax.fori_loop(0, samples, body, (zero, zero, zero))
        return tuple(a * (1.0 / samples) for a in acc)

    planes = lax.map(one, (padded(x), padded(y), padded(t)))
    return tuple(p.reshape(-1)[:n] for p in planes)  # type: ignore[return-value]


def training_set(scene: SceneLike, width: int | None = None, height: int | None = None, *,
                 n_points: int = TRAINING_POINTS, samples: int = TRAINING_SAMPLES,
                 seed: int = TRAINING_SEED, cache: bool = True,
                 cache_dir: str | os.PathLike | None = None, name: str | None = None,
                 block: int = 2048) -> TrainingSet:
    """The training points of a scene with their ground truth, cached.

    **Arguments:**

    - `scene`: a `Scene` or a pixel function (then give `name`).
    - `width`, `height`: the domain (default the scene's).
    - `n_points`, `samples`, `seed`: the original's 5000, 1000 and 1.
    - `cache`, `cache_dir`: the npz cache (default folder `default_cache_dir() / "training"`),
      keyed by scene, size, counts, seed and the scene code's fingerprint.

    **Returns:** a `TrainingSet`.

    !!! Example
        ```python
        ts = training_set(get_scene("bricks"))
        err = training_error(render_points(scene.fn, ts.x, ts.y, ts.t), ts.ground_truth)
        ```
    """
    fn, default_name, w, h = resolve(scene, width, height)
    name = name or default_name
    path = None
    if cache:
        folder = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "training"
        stem = cache_key(name, w, h, 0.0, samples, seed, fingerprint(fn), kind=f"train{n_points}")
        path = folder / f"{stem}.npz"
        data = load_npz(path) if path.exists() else None
        if data is not None and {"points", "ground_truth", "offsets"} <= set(data) and \
                data["points"].shape == (n_points, 3):
            return TrainingSet(data["points"], data["ground_truth"], data["offsets"], name, w, h,
                               seed)
    points = training_points(n_points, w, h, seed)
    offsets = training_offsets(samples, seed)
    planes = _points_gt(fn, jnp.asarray(points[:, 0]), jnp.asarray(points[:, 1]),
                        jnp.asarray(points[:, 2]), jnp.asarray(offsets), int(w), int(h),
                        int(max(1, min(block, n_points))))
    gt = np.stack([np.asarray(p, np.float32) for p in planes], axis=-1)
    if path is not None:
        save_npz_atomic(path, points=points, ground_truth=gt, offsets=offsets)
    return TrainingSet(points, gt, offsets, name, w, h, seed)


def training_error(estimate: Any, ground_truth: Any) -> float:
    """The sample-based error the search minimises: RMSE over the (n, 3) channel values, both
    clipped to [0, 1] with NaN as 0 (the original's section 5.2; grey scenes give the same value
    with C = 1 or 3).

    !!! Example
        ```python
        training_error(est, ts.ground_truth)
        ```
    """
    return l2_error(estimate, ground_truth)


def evaluate_training_error(pixel_fn: Callable, tset: TrainingSet) -> float:
    """Evaluate `pixel_fn` (for example a smoothed scene) once at every training point and
    return its `training_error`.

    !!! Example
        ```python
        evaluate_training_error(scene.fn, ts)   # the no-AA error
        ```
    """
    est = render_points(pixel_fn, tset.x, tset.y, tset.t)
    return training_error(est, tset.ground_truth)


__all__ = ["TRAINING_POINTS", "TRAINING_SAMPLES", "TRAINING_SEED", "TrainingSet", "clip01",
           "error_heatmap", "evaluate_training_error", "l2_error", "training_error",
           "training_offsets", "training_points", "training_set"]
