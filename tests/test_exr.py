"""EXR I/O: exact round trips (float32 and half), a second reader, atomic writes, clear errors."""

from __future__ import annotations

import os
import struct

import jax.numpy as jnp
import numpy as np
import OpenEXR
import pytest

from smoothjax.render import ExrError, read_exr, write_exr


@pytest.fixture
def image():
    rng = np.random.default_rng(0)
    img = rng.standard_normal((37, 53, 3)).astype(np.float32) * 3.0
    img[0, 0] = [np.inf, -np.inf, 65504.0]
    img[1, 1] = [1e-30, -0.0, 0.5]
    return img


def test_float32_round_trip_is_exact(tmp_path, image):
    path = write_exr(tmp_path / "a.exr", image,
                     header={"scene": "bricks", "samples": 1000, "t": 0.25})
    back, header = read_exr(path, with_header=True)
    assert back.dtype == np.float32 and back.shape == image.shape
    np.testing.assert_array_equal(back, image)
    assert header["scene"] == "bricks" and header["samples"] == 1000 and header["t"] == 0.25


def test_half_round_trip_is_exact(tmp_path, image):
    half = image.astype(np.float16)
    write_exr(tmp_path / "h.exr", image, dtype="half")
    back = read_exr(tmp_path / "h.exr")
    assert back.dtype == np.float16
    np.testing.assert_array_equal(back, half)


def test_grey_and_jax_and_strided_inputs(tmp_path, image):
    grey = image[..., 1]  # a non-contiguous view: must be written correctly
    write_exr(tmp_path / "g.exr", grey)
    np.testing.assert_array_equal(read_exr(tmp_path / "g.exr"), grey)
    flipped = image.transpose(1, 0, 2)
    write_exr(tmp_path / "t.exr", jnp.asarray(flipped))
    np.testing.assert_array_equal(read_exr(tmp_path / "t.exr"), flipped)


def test_a_second_reader_opens_the_file(tmp_path, image):
    path = write_exr(tmp_path / "b.exr", image)
    # the magic number and version of the OpenEXR format, read raw
    with open(path, "rb") as f:
        magic, version = struct.unpack("<ii", f.read(8))
    assert magic == 20000630 and (version & 0xFF) == 2
    # OpenEXR's per-channel reading mode sees three FLOAT channels R, G, B
    with OpenEXR.File(os.fspath(path), separate_channels=True) as f:
        ch = f.channels()
        assert sorted(ch) == ["B", "G", "R"]
        for k, name in enumerate("RGB"):
            assert ch[name].type() == OpenEXR.FLOAT
            np.testing.assert_array_equal(ch[name].pixels, image[..., k])


def test_malformed_and_truncated_files_raise_clear_errors(tmp_path, image):
    path = write_exr(tmp_path / "c.exr", image)
    with open(path, "rb") as f:
        raw = f.read()
    bad = tmp_path / "garbage.exr"
    bad.write_bytes(b"not an exr file at all" * 10)
    with pytest.raises(ExrError, match="garbage.exr"):
        read_exr(bad)
    for frac in (0.1, 0.5, 0.97):
        cut = tmp_path / f"cut{frac}.exr"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.raises(ExrError, match=f"cut{frac}.exr"):
            read_exr(cut)
    with pytest.raises(ExrError, match="missing.exr"):
        read_exr(tmp_path / "missing.exr")


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        write_exr(tmp_path / "x.exr", np.zeros((4, 4, 2), np.float32))
    with pytest.raises(ValueError):
        write_exr(tmp_path / "x.exr", np.zeros((4, 4, 3)), dtype="int8")
    with pytest.raises(TypeError):
        write_exr(tmp_path / "x.exr", np.zeros((4, 4, 3)), header={"bad": [1, 2]})
    assert not list(tmp_path.iterdir())


def test_a_failed_write_leaves_no_file(tmp_path, image, monkeypatch):
    target = tmp_path / "d.exr"
    write_exr(target, image)
    before = target.read_bytes()

    class Boom(OpenEXR.File):
        def write(self, *a, **k):  # a crash while the pixels are written
            raise KeyboardInterrupt

    monkeypatch.setattr(OpenEXR, "File", Boom)
    with pytest.raises(KeyboardInterrupt):
        write_exr(target, image * 2.0)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.exr"]  # no temporary left behind
    assert target.read_bytes() == before  # the old file is intact
    np.testing.assert_array_equal(read_exr(target), image)
