"""Search checkpoints: one npz file (arrays plus a JSON header), written atomically after every
generation, so a killed search resumes where it stopped and ends with the same frontier. Never
pickle: the file loads with `allow_pickle=False`."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any

import numpy as np


def save(path: str | os.PathLike, meta: dict[str, Any], **arrays: np.ndarray) -> None:
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
