"""OpenEXR image files: float32 or half (H, W, 3) RGB or (H, W) grey, written atomically.

Arrays are made C-contiguous before writing (OpenEXR writes strided views wrong, silently), and
a file is written to a temporary file in the same folder and renamed over the target with
`os.replace`, so a crash or a kill never leaves a truncated file under the final name. Reading a
missing, truncated or malformed file raises `ExrError` naming the file.
"""

from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np
import OpenEXR

from .._files import atomic_path


class ExrError(OSError):
    """An EXR file could not be read or written (the message names the file).

    !!! Example
        ```python
        try:
            read_exr("missing.exr")
        except ExrError as e:
            print(e)  # EXR file 'missing.exr' does not exist
        ```
    """


_TYPES = {"float32": np.float32, "float": np.float32, "half": np.float16, "float16": np.float16}


def write_exr(path: str | os.PathLike, image: Any, *, dtype: str = "float32",
              header: Mapping[str, Any] | None = None, compression: Any = None) -> str:
    """Write an image as an OpenEXR file, atomically.

    **Arguments:**

    - `path`: the target file.
    - `image`: an (H, W, 3) RGB or (H, W) grey array (numpy or jax; converted to `dtype`).
    - `dtype`: `"float32"` or `"half"`.
    - `header`: extra header attributes (str, int or float values) stored in the file.
    - `compression`: an `OpenEXR` compression constant (default ZIP, lossless).

    **Returns:** the path written.

    !!! Example
        ```python
        write_exr("out/frame.exr", img, dtype="half", header={"scene": "bricks"})
        ```
    """
    path = os.fspath(path)
    if dtype not in _TYPES:
        raise ValueError(f"dtype must be one of {sorted(_TYPES)}, got {dtype!r}")
    arr = np.ascontiguousarray(np.asarray(image), dtype=_TYPES[dtype])
    if arr.ndim == 3 and arr.shape[2] == 3:
        channels = {"RGB": arr}
    elif arr.ndim == 2:
        channels = {"Y": arr}
    else:
        raise ValueError(f"an EXR image must be (H, W, 3) or (H, W), got shape {arr.shape}")
    hdr: dict[str, Any] = {
        "compression": OpenEXR.ZIP_COMPRESSION if compression is None else compression,
        "type": OpenEXR.scanlineimage,
    }
    for key, value in (header or {}).items():
        if isinstance(value, (bool, np.bool_)):
            value = int(value)
        elif isinstance(value, (np.integer,)):
            value = int(value)
        elif isinstance(value, (np.floating,)):
            value = float(value)
        if not isinstance(value, (str, int, float)):
            raise TypeError(f"EXR header value for {key!r} must be str, int or float, "
                            f"got {type(value).__name__}")
        hdr[key] = value
    try:
        with atomic_path(path, suffix=".exr") as tmp, OpenEXR.File(hdr, channels) as f:
            f.write(tmp)
    except (ValueError, TypeError):
        raise
    except Exception as exc:
        raise ExrError(f"could not write EXR file {path!r}: {exc}") from exc
    return path


def read_exr(path: str | os.PathLike, *, with_header: bool = False) -> Any:
    """Read an EXR file written by `write_exr` (or any RGB / Y scanline EXR).

    **Arguments:**

    - `path`: the file.
    - `with_header`: also return the header dict.

    **Returns:** the image as an (H, W, 3) or (H, W) numpy array in the file's pixel type
    (float32 or float16); `(image, header)` with `with_header`.

    **Raises:** `ExrError` (naming the file) if it is missing, truncated or not a readable EXR
    image with R, G, B or Y channels.

    !!! Example
        ```python
        img = read_exr("out/frame.exr")
        ```
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ExrError(f"EXR file {path!r} does not exist")
    try:
        with OpenEXR.File(path) as f:
            channels = f.channels()
            header = dict(f.header())
            if "RGB" in channels:
                image = np.array(channels["RGB"].pixels, copy=True)
            elif "Y" in channels:
                image = np.array(channels["Y"].pixels, copy=True)
            elif "RGBA" in channels:
                image = np.array(channels["RGBA"].pixels[..., :3], copy=True)
            else:
                raise ExrError(f"EXR file {path!r} has no RGB or Y channels "
                               f"(it has {sorted(channels)})")
    except ExrError:
        raise
    except Exception as exc:
        raise ExrError(
            f"could not read EXR file {path!r} (truncated or malformed?): {exc}") from exc
    if image.ndim not in (2, 3):
        raise ExrError(f"EXR file {path!r} holds an array of unexpected shape {image.shape}")
    return (image, header) if with_header else image


__all__ = ["ExrError", "read_exr", "write_exr"]
