"""On-disk caches for ground truths: keys, scene-code fingerprints and atomic writes.

A cached ground truth is named by the scene, the image size, the time, the sample count, the
jitter seed and a fingerprint of the scene's code: a hash of the text of its jaxpr (traced on
float32 scalars) and of the values of any constants it closes over, together with the version of
the estimator. Changing a shader changes its jaxpr, hence its key, so a stale cache is never
read. Files are written to a temporary file in the cache folder and renamed into place.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from .._files import write_bytes_atomic

#: Bumped whenever the estimators change in a way that changes their output.
ESTIMATOR_VERSION = "gt-v1"

_CUSTOM_NAME = re.compile(r"smoothjax_custom_\d+_")


def default_cache_dir() -> Path:
    """The cache folder: `$SMOOTHJAX_CACHE_DIR`, else `$XDG_CACHE_HOME/smoothjax`, else
    `~/.cache/smoothjax`.

    !!! Example
        ```python
        default_cache_dir()  # PosixPath('/root/.cache/smoothjax')
        ```
    """
    env = os.environ.get("SMOOTHJAX_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "smoothjax"


def fingerprint(fn: Callable, n_args: int = 3) -> str:
    """A short hash of a pixel function's code: its jaxpr text on float32 scalars, the values of
    the constants it closes over, and `ESTIMATOR_VERSION`.

    The per-process counter in the names of `custom_smooth` functions is removed first, so the
    fingerprint does not depend on import order.

    **Arguments:** `fn`: the function `f(x, y, t)`; `n_args`: how many scalar arguments it takes.

    **Returns:** 16 hex digits.

    !!! Example
        ```python
        fingerprint(get_scene("bricks").fn)
        ```
    """
    args = [jnp.float32(0.0)] * n_args
    closed = jax.make_jaxpr(fn)(*args)
    h = hashlib.sha256()
    h.update(ESTIMATOR_VERSION.encode())
    h.update(_CUSTOM_NAME.sub("smoothjax_custom_", str(closed.jaxpr)).encode())
    for c in closed.consts:
        arr = np.asarray(c)
        h.update(str(arr.dtype).encode() + str(arr.shape).encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()[:16]


def _safe(token: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "-", token)


def cache_key(name: str, width: int, height: int, t: float, samples: int, seed: int,
              code: str, kind: str = "gt") -> str:
    """The file stem of a cached result.

    !!! Example
        ```python
        cache_key("bricks", 480, 320, 0.0, 1000, 1, "0123abcd")
        # 'gt_bricks_480x320_t0_n1000_s1_0123abcd'
        ```
    """
    return _safe(f"{kind}_{name}_{width}x{height}_t{float(t)!r}_n{samples}_s{seed}_{code}").replace(
        "t0.0_", "t0_"
    )


def save_npz_atomic(path: str | os.PathLike, **arrays: Any) -> None:
    """`np.savez` to `path`, atomically (no pickles: object arrays are refused).

    !!! Example
        ```python
        save_npz_atomic("cache/points.npz", points=pts, gt=gt)
        ```
    """
    clean = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        if a.dtype == object:
            raise TypeError(f"array {k!r} has dtype object; only numeric arrays are cached")
        clean[k] = a
    buf = io.BytesIO()
    np.savez(buf, **clean)
    write_bytes_atomic(path, buf.getvalue())


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray] | None:
    """Load an npz written by `save_npz_atomic` (pickles disabled); None if missing or unreadable.

    !!! Example
        ```python
        data = load_npz("cache/points.npz")
        ```
    """
    try:
        with np.load(os.fspath(path), allow_pickle=False) as z:
            return {k: np.array(z[k]) for k in z.files}
    except (OSError, ValueError, EOFError, KeyError):
        return None
    except Exception:  # a damaged zip raises zipfile.BadZipFile and others
        return None


__all__ = ["ESTIMATOR_VERSION", "cache_key", "default_cache_dir",
           "fingerprint", "load_npz", "save_npz_atomic"]
