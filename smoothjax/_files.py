"""Atomic file writes: a temporary file in the same folder, flushed to disk, then renamed, so a
killed process leaves either the old file or the complete new one."""

from __future__ import annotations

import json
import os
import tempfile
from typing import IO, Any, Callable


def write_atomic(path: str | os.PathLike, write: Callable[[IO], None], *, binary: bool = False,
                 suffix: str = "") -> None:
    """Call `write(file)` on a temporary file next to `path`, then rename it into place."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=suffix)
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write JSON to `path` atomically."""
    write_atomic(path, lambda f: json.dump(data, f, indent=1, default=float), suffix=".json")
