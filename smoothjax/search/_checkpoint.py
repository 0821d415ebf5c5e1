"""Search checkpoints: one npz file (arrays plus a JSON header), written atomically after every
generation, so a killed search resumes where it stopped and ends with the same frontier. Never
pickle: the file loads with `allow_pickle=False`."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from .._files import write_atomic


def save(path: str | os.PathLike, meta: dict[str, Any], **arrays: np.ndarray) -> None:
    header = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    write_atomic(path, lambda f: np.savez(f, meta=header, **arrays), binary=True, suffix=".npz")


def load(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
    """(meta, arrays), or None if there is no (readable) checkpoint."""
    path = os.fspath(path)
    if not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError):
        return None
    meta = json.loads(arrays.pop("meta").tobytes().decode())
    return meta, arrays
