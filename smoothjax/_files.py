"""Atomic file writes: a temporary file in the same folder, flushed to disk, then renamed, so a
killed process leaves either the old file or the complete new one."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from typing import IO, Any, Callable, Iterator


def _ordinary_mode(path: str) -> None:
    """Give a `mkstemp` file (mode 0600) the permissions an ordinary new file would get."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[str]:
    """Yield a temporary file name next to `path`, for writers that want a name (OpenEXR); when
    the block ends without an error the file is renamed onto `path`, otherwise removed.

    !!! Example
        ```python
        with atomic_path("out/image.exr", suffix=".exr") as tmp:
            write_exr_to(tmp)
        ```
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    _ordinary_mode(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_atomic(path: str | os.PathLike, write: Callable[[IO], None], *, binary: bool = False,
                 suffix: str = "") -> None:
    """Call `write(file)` on a temporary file next to `path`, sync it, then rename it into place."""
    with atomic_path(path, suffix) as tmp:
        with open(tmp, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically."""
    write_atomic(path, lambda f: f.write(data), binary=True)


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write JSON to `path` atomically."""
    write_atomic(path, lambda f: json.dump(data, f, indent=1, default=float), suffix=".json")
