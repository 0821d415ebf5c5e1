"""The L2 error of D12, the heatmap, and the training-point set (points, offsets, ground truth,
cache)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from smoothjax.render import (
    clip01,
    error_heatmap,
    evaluate_training_error,
    l2_error,
    training_error,
    training_points,
    training_set,
)
from smoothjax.render import _metrics
from smoothjax.render._metrics import training_offsets


def test_l2_error_on_known_images():
    a = np.zeros((4, 5, 3), np.float32)
    assert l2_error(a, a) == 0.0
    assert l2_error(a, a + 0.5) == pytest.approx(0.5)
    b = a.copy()
    b[0, 0, 0] = 1.0  # one value of 60 differs by 1
    assert l2_error(a, b) == pytest.approx(np.sqrt(1 / 60))
    # clipped to [0, 1] first
    assert l2_error(a - 3.0, a) == 0.0
    assert l2_error(a + 7.0, a + 1.0) == 0.0
    assert l2_error(a + 2.0, a) == pytest.approx(1.0)
    # NaN counts as 0
    n = a.copy()
    n[...] = np.nan
    assert l2_error(n, a) == 0.0
    assert l2_error(n, a + 1.0) == pytest.approx(1.0)
    # grey is replicated to RGB
    grey = np.full((4, 5), 0.25, np.float32)
    assert l2_error(grey, a) == pytest.approx(0.25)
    assert l2_error(grey, np.repeat(grey[..., None], 3, -1)) == 0.0
    # a mask selects pixels
    m = np.zeros((4, 5), bool)
    m[1:] = True
    assert l2_error(b, a, m) == 0.0
    with pytest.raises(ValueError):
        l2_error(a, np.zeros((3, 5, 3)))


def test_clip_and_heatmap():
    np.testing.assert_array_equal(clip01(np.array([-1.0, 0.25, 2.0, np.nan, np.inf])),
                                  [0, 0.25, 1, 0, 1])
    a = np.zeros((2, 2, 3), np.float32)
    b = a.copy()
    b[0, 1] = [0.3, 0.4, 0.0]
    b[1, 0] = [5.0, 5.0, 5.0]
    h = error_heatmap(b, a)
    assert h.shape == (2, 2) and h.dtype == np.float32
    np.testing.assert_allclose(h, [[0.0, 0.5], [np.sqrt(3.0), 0.0]], rtol=1e-6)


def test_training_points_and_offsets():
    p = training_points()
    assert p.shape == (5000, 3) and p.dtype == np.float32
    assert (p[:, 0].min() >= 0 and p[:, 0].max() <= 480 and p[:, 1].max() <= 320
            and p[:, 2].max() <= 1)
    assert (p[:, 0].mean() == pytest.approx(240, rel=0.03)
            and p[:, 2].mean() == pytest.approx(0.5, rel=0.03))
    np.testing.assert_array_equal(p, training_points())  # seeded
    assert not np.array_equal(p, training_points(seed=2))
    off = training_offsets()
    assert off.shape == (1000, 2)
    assert off.std() == pytest.approx(0.5, rel=0.05) and abs(off.mean()) < 0.05


def _coords(x, y, t):
    return (x, y, t + 0.0 * x)


def test_training_set_ground_truth_and_cache(tmp_path, monkeypatch):
    ts = training_set(_coords, 48, 32, n_points=300, samples=64, cache_dir=tmp_path, name="coords")
    assert ts.points.shape == (300, 3) and ts.ground_truth.shape == (300, 3)
    # the ground truth is the mean over the shared offsets, each sample clipped to the box
    xs = np.clip(ts.x[:, None] + ts.offsets[None, :, 0], 0, 48).mean(1)
    ys = np.clip(ts.y[:, None] + ts.offsets[None, :, 1], 0, 32).mean(1)
    np.testing.assert_allclose(ts.ground_truth[:, 0], xs, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(ts.ground_truth[:, 1], ys, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(ts.ground_truth[:, 2], ts.t, atol=1e-6)  # no jitter in t
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1 and "coords" in files[0].name
    # the second call reads the cache (the estimator must not run)
    monkeypatch.setattr(_metrics, "_points_gt", lambda *a, **k: pytest.fail("not cached"))
    again = training_set(_coords, 48, 32, n_points=300, samples=64, cache_dir=tmp_path,
                         name="coords")
    np.testing.assert_array_equal(again.ground_truth, ts.ground_truth)
    # a damaged cache file is recomputed
    monkeypatch.undo()
    files[0].write_bytes(b"broken")
    fixed = training_set(_coords, 48, 32, n_points=300, samples=64, cache_dir=tmp_path,
                         name="coords")
    np.testing.assert_allclose(fixed.ground_truth, ts.ground_truth, rtol=1e-6)
    # the files hold no pickles
    with np.load(files[0], allow_pickle=False) as z:
        assert set(z.files) == {"points", "ground_truth", "offsets"}


def test_training_error():
    def half(x, y, t):
        return (0.5 + 0.0 * x, 0.5 + 0.0 * x, 0.5 + 0.0 * x)

    ts = training_set(half, 48, 32, n_points=50, samples=8, cache=False)
    assert evaluate_training_error(half, ts) == pytest.approx(0.0, abs=1e-7)
    assert training_error(ts.ground_truth + 0.25, ts.ground_truth) == pytest.approx(0.25, rel=1e-5)

    def grey(x, y, t):
        return jnp.sin(6.0 * x) * 0.5 + 0.5

    ts = training_set(grey, 48, 32, n_points=2000, samples=256, cache=False)
    # the no-AA estimate of a pixel-frequency sine is far from its blurred value
    assert evaluate_training_error(grey, ts) > 0.2
