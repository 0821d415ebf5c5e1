"""Renderers (pixel convention, tiling, jitter statistics, MSAA convergence, ground-truth cache
and its crash safety, the smoothed renderer), the timing harness and the image writers."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from smoothjax.render import (
    Panel,
    comparison_panels,
    ground_truth_path,
    image_grid,
    l2_error,
    read_exr,
    render,
    render_ground_truth,
    render_msaa,
    render_planar,
    render_plain,
    render_points,
    render_smoothed,
    save_png,
    time_render,
    to_uint8,
    write_exr,
)
from smoothjax.render import _renderers
from smoothjax.render._jitter import gaussian_pair
from smoothjax.scenes import get_scene

REPO = Path(__file__).resolve().parents[1]


def coords(x, y, t):
    """A probe: the coordinates the renderer evaluates, and x^2 to measure the jitter."""
    return (x, y, x * x + 0.0 * t)


def test_plain_render_pixel_convention():
    img = render_plain(coords, 7, 5)
    assert img.shape == (5, 7, 3) and img.dtype == np.float32
    np.testing.assert_array_equal(img[..., 0], np.broadcast_to(np.arange(7), (5, 7)))  # x = column
    # row 0 top
    np.testing.assert_array_equal(img[..., 1], np.broadcast_to(np.arange(5)[:, None], (5, 7)))
    t_img = render_plain(lambda x, y, t: t + 0.0 * x, 7, 5, t=0.75)  # one array = grey
    np.testing.assert_array_equal(t_img, 0.75)


def test_plain_render_matches_direct_evaluation_of_a_scene():
    scene = get_scene("color_circles", width=64, height=40)
    img = render_plain(scene)
    xs = jnp.arange(64, dtype=jnp.float32)[None, :]
    ys = jnp.arange(40, dtype=jnp.float32)[:, None]
    direct = np.stack([np.asarray(c) for c in scene.fn(xs, ys, 0.0)], -1)
    np.testing.assert_allclose(img, direct, atol=1e-5)
    with pytest.raises(ValueError):
        render_plain(scene, 32, 20)  # a Scene renders at its own size


def test_tiling_does_not_change_the_image():
    scene = get_scene("zigzag_bumps", width=40, height=23)
    a = render_msaa(scene, 4, block_rows=1)
    b = render_msaa(scene, 4, block_rows=7)
    c = render_msaa(scene, 4, block_rows=23)
    np.testing.assert_allclose(a, b, atol=1e-5)
    np.testing.assert_allclose(a, c, atol=1e-5)
    # a pixel's samples do not depend on the tiling or on which other points are rendered
    xi = np.array([0, 5, 39, 17])
    yi = np.array([0, 22, 11, 3])
    pts = render_points(scene.fn, xi, yi, samples=4, sigma=0.5, seed=0, width=40)
    np.testing.assert_allclose(pts, a[yi, xi], atol=1e-5)


@pytest.mark.parametrize("stride", [2, 3, 5])
def test_block_stride_renders_every_kth_block_of_rows(stride):
    """A strided frame (for timing a sample of a slow frame) holds exactly the rows of the
    blocks it keeps, jitter included; a bad stride is refused."""
    scene = get_scene("zigzag_bumps", width=40, height=23)
    whole = [np.asarray(p) for p in render_planar(scene.fn, 40, 23, samples=4, sigma=0.5,
                                                  block_rows=3)]
    strided = [np.asarray(p) for p in render_planar(scene.fn, 40, 23, samples=4, sigma=0.5,
                                                   block_rows=3, block_stride=stride)]
    rows = [r for b in range(0, 8, stride) for r in range(3 * b, 3 * b + 3) if r < 23]
    for w, s in zip(whole, strided):
        np.testing.assert_allclose(s[: len(rows)], w[rows], atol=1e-6)
    with pytest.raises(ValueError, match="block_stride"):
        render_planar(scene.fn, 40, 23, block_stride=0)


def test_jitter_statistics():
    n = 256
    img = render(coords, 32, 24, t=0.5, samples=n, sigma=0.5, seed=3)
    x = np.arange(32)[None, :]
    mean_dx = img[..., 0] - x
    mean_dy = img[..., 1] - np.arange(24)[:, None]
    var_x = img[..., 2] - img[..., 0].astype(np.float64) ** 2  # per-pixel sample variance
    assert abs(mean_dx.mean()) < 3 * 0.5 / np.sqrt(n * 768)
    assert abs(mean_dy.mean()) < 3 * 0.5 / np.sqrt(n * 768)
    assert var_x.mean() == pytest.approx(0.25 * (n - 1) / n, rel=0.02)
    # the time is not jittered
    np.testing.assert_array_equal(
        render(lambda x, y, t: t + 0.0 * x, 8, 4, t=0.5, samples=16, sigma=0.5), 0.5)
    # the normals: independent, standard
    z1, z2 = gaussian_pair(7, 11, jnp.arange(200_000, dtype=jnp.uint32))
    z1, z2 = np.asarray(z1, np.float64), np.asarray(z2, np.float64)
    for z in (z1, z2):
        assert abs(z.mean()) < 0.01 and z.std() == pytest.approx(1.0, abs=0.01)
        assert np.mean(z**4) == pytest.approx(3.0, abs=0.1)
    assert abs(np.corrcoef(z1, z2)[0, 1]) < 0.01
    other = np.asarray(gaussian_pair(7, 12, jnp.arange(200_000, dtype=jnp.uint32))[0])
    assert abs(np.corrcoef(z1, other)[0, 1]) < 0.01  # another sample index: independent


def test_msaa_error_falls_as_n_grows():
    scene = get_scene("checkerboard", width=96, height=64)
    gt = render_ground_truth(scene, samples=1024, cache=False)
    errors = [l2_error(render_plain(scene), gt)]
    errors += [l2_error(render_msaa(scene, n), gt) for n in (2, 4, 8, 16, 32)]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.5 * errors[1]
    with pytest.raises(ValueError):
        render_msaa(scene, 0)


def test_ground_truth_cache(tmp_path, monkeypatch):
    scene = get_scene("circles", width=24, height=16)
    first = render_ground_truth(scene, samples=16, cache_dir=tmp_path)
    path = ground_truth_path(scene, samples=16, cache_dir=tmp_path)
    assert path.exists() and path.name.startswith("gt_circles_24x16_t0_n16_")
    np.testing.assert_array_equal(read_exr(path), first)
    # a second call reads the file
    monkeypatch.setattr(_renderers, "render", lambda *a, **k: pytest.fail("not cached"))
    np.testing.assert_array_equal(render_ground_truth(scene, samples=16, cache_dir=tmp_path), first)
    monkeypatch.undo()
    # the key covers samples, time, seed, size and the scene's code
    keys = {
        ground_truth_path(scene, samples=32, cache_dir=tmp_path),
        ground_truth_path(scene, t=0.5, samples=16, cache_dir=tmp_path),
        ground_truth_path(scene, samples=16, seed=5, cache_dir=tmp_path),
        ground_truth_path(get_scene("circles", width=32, height=16), samples=16,
                          cache_dir=tmp_path),
        ground_truth_path(get_scene("circles_bumps", width=24, height=16), samples=16,
                          cache_dir=tmp_path),
        ground_truth_path(lambda x, y, t: scene.fn(x, y, t)[0] * 0.5, 24, 16, samples=16,
                          cache_dir=tmp_path, name="circles"),
    }
    assert path not in keys and len(keys) == 6
    # a broken cache file is re-rendered and replaced
    path.write_bytes(path.read_bytes()[:200])
    np.testing.assert_array_equal(render_ground_truth(scene, samples=16, cache_dir=tmp_path), first)
    np.testing.assert_array_equal(read_exr(path), first)


_KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import OpenEXR
    from smoothjax.render import render_ground_truth
    from smoothjax.scenes import get_scene

    mode, folder = sys.argv[1], sys.argv[2]
    real_write = OpenEXR.File.write

    def killed_mid_write(self, path):
        real_write(self, path)
        with open(path, "r+b") as f:      # as if the process died half-way through the pixels
            f.truncate(os.path.getsize(path) // 2)
        os.kill(os.getpid(), signal.SIGKILL)

    def killed_before_rename(src, dst):
        os.kill(os.getpid(), signal.SIGKILL)

    if mode == "mid-write":
        OpenEXR.File.write = killed_mid_write
    else:
        os.replace = killed_before_rename
    render_ground_truth(get_scene("circles", width=24, height=16), samples=8, cache_dir=folder)
    print("not killed")
    """
)


@pytest.mark.parametrize("mode", ["mid-write", "before-rename"])
def test_a_killed_ground_truth_render_leaves_no_broken_cache_file(tmp_path, mode):
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITER, mode, str(tmp_path)], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == -9, proc.stderr[-2000:]
    scene = get_scene("circles", width=24, height=16)
    path = ground_truth_path(scene, samples=8, cache_dir=tmp_path)
    assert not path.exists()  # only the temporary file can be left, under another name
    assert all(p.name.startswith(".tmp-") for p in tmp_path.iterdir())
    image = render_ground_truth(scene, samples=8, cache_dir=tmp_path)  # the next run recovers
    np.testing.assert_array_equal(read_exr(path), image)


def test_render_smoothed_gives_a_blurred_image():
    scene = get_scene("checkerboard", width=48, height=32)
    img = render_smoothed(scene, "gaussian")
    assert img.shape == (32, 48, 3) and np.isfinite(img).all()
    gt = render_ground_truth(scene, samples=256, cache=False)
    assert l2_error(img, gt) < 0.5 * l2_error(render_plain(scene), gt)


def test_timing_harness_returns_consistent_figures():
    fn = get_scene("circles", width=48, height=32).fn
    tm = time_render(lambda: render_planar(fn, 48, 32, samples=4, sigma=0.5), label="msaa4",
                     runs=5, baseline=lambda: render_planar(fn, 48, 32))
    assert len(tm.runs) == 5 and len(tm.baseline_runs) == 5
    assert tm.min_s <= tm.median_s <= tm.max_s
    assert tm.median_s == sorted(tm.runs)[2]
    assert tm.ratio == pytest.approx(tm.median_s / tm.baseline_median_s)
    assert tm.first_call_s >= tm.min_s and tm.cpu_per_wall > 0
    assert tm.jax_version and tm.device.startswith("cpu") and isinstance(tm.xla_flags, str)
    assert tm.as_dict()["label"] == "msaa4"
    alone = time_render(lambda: render_planar(fn, 48, 32), runs=6)
    assert alone.ratio is None and len(alone.runs) == 6
    # A quick render runs on until its runs add up to min_seconds, at most max_runs times.
    longer = time_render(lambda: render_planar(fn, 48, 32), runs=5, min_seconds=60.0, max_runs=9,
                         baseline=lambda: render_planar(fn, 48, 32))
    assert len(longer.runs) == len(longer.baseline_runs) == 9
    slow = time_render(lambda: time.sleep(0.02), runs=5, min_seconds=0.05)
    assert len(slow.runs) == 5
    with pytest.raises(ValueError):
        time_render(lambda: render_planar(fn, 48, 32), runs=3)


def test_png_and_grid(tmp_path):
    img = np.array([[[0.0, 0.5, 1.0], [2.0, -1.0, np.nan]]], np.float32)
    np.testing.assert_array_equal(to_uint8(img), [[[0, 127, 255], [255, 0, 0]]])
    np.testing.assert_array_equal(to_uint8(np.full((2, 2), 1.0)), np.full((2, 2, 3), 255))
    rng = np.random.default_rng(0)
    pic = rng.random((20, 30, 3)).astype(np.float32)
    save_png(tmp_path / "p.png", pic)
    back = np.asarray(Image.open(tmp_path / "p.png"))
    np.testing.assert_array_equal(back, to_uint8(pic))
    gt = pic * 0.5
    panels = comparison_panels(gt, [("no AA", pic, 10.0), ("ours", gt + 0.01, 20.0),
                                    ("MSAA 8", pic * 0.6, 80.0)],
                               baseline_ms=10.0)
    assert panels[0].title == "ground truth" and panels[1].error == pytest.approx(l2_error(pic, gt))
    assert "(2.0x)" in panels[2].caption() and "L2 0.010" in panels[2].caption()
    out = image_grid(tmp_path / "grid.png", [panels, panels[:2]], title="test",
                     row_titles=["a", "b"])
    with Image.open(out) as im:
        assert im.size[0] > 400 and im.size[1] > 200
    image_grid(tmp_path / "one.png", [Panel("x", pic)])
    assert (tmp_path / "one.png").stat().st_size > 0
    write_exr(tmp_path / "p.exr", pic)  # previews and EXR side by side
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.png", "one.png", "p.exr", "p.png"]
