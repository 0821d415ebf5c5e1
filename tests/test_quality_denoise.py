"""The Laplacian-pyramid NLM denoiser (D11): OpenCV's pyramid and NLM semantics (against direct
numpy re-derivations, scikit-image, and OpenCV itself where it is installed), noise reduction,
edges, jit behaviour and the denoised-variant helper."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from smoothjax.quality import (
    DENOISE_HS,
    contains_monte_carlo,
    denoise,
    denoised_variant,
    denoised_variants,
    nl_means,
    pyr_down,
    pyr_up,
)

K5 = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


def reflect101(i: int, n: int) -> int:
    """OpenCV's borderInterpolate(i, n, BORDER_REFLECT_101)."""
    if n == 1:
        return 0
    period = 2 * n - 2
    i = abs(i) % period
    return period - i if i >= n else i


def np_pyr_down(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    out = np.zeros(((h + 1) // 2, (w + 1) // 2) + img.shape[2:])
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            for a in range(5):
                for b in range(5):
                    out[i, j] += K5[a] * K5[b] * img[reflect101(2 * i + a - 2, h),
                                                     reflect101(2 * j + b - 2, w)]
    return out


def np_pyr_up(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    h, w = img.shape[:2]
    up = np.zeros((2 * h, 2 * w) + img.shape[2:])
    up[::2, ::2] = img
    out = np.zeros_like(up)
    for i in range(2 * h):
        for j in range(2 * w):
            for a in range(5):
                for b in range(5):
                    out[i, j] += 4 * K5[a] * K5[b] * up[reflect101(i + a - 2, 2 * h),
                                                        reflect101(j + b - 2, 2 * w)]
    return out[: shape[0], : shape[1]]


def np_nl_means(img: np.ndarray, h: float, r: int, patch: int = 5) -> np.ndarray:
    """OpenCV's fastNlMeansDenoising weights, pixel by pixel, in float64."""
    hh, ww, c = img.shape
    half = patch // 2
    pad = r + half
    ext = np.pad(img.astype(np.float64), ((pad, pad), (pad, pad), (0, 0)), mode="reflect")
    out = np.zeros(img.shape)
    for i in range(hh):
        for j in range(ww):
            pi, pj = i + pad, j + pad
            ref = ext[pi - half: pi + half + 1, pj - half: pj + half + 1]
            num, den = np.zeros(c), 0.0
            for di in range(-r, r + 1):
                for dj in range(-r, r + 1):
                    qi, qj = pi + di, pj + dj
                    cand = ext[qi - half: qi + half + 1, qj - half: qj + half + 1]
                    d = np.sum((ref - cand) ** 2) / patch**2
                    w = np.exp(-d / (h * h * c))
                    w = 0.0 if w < 1e-3 else w
                    num += w * ext[qi, qj]
                    den += w
            out[i, j] = num / den
    return out


@pytest.fixture(scope="module")
def test_image():
    """A 64 x 96 RGB image: a 16-px checker, a half-height sine and a ramp, with Gaussian noise
    of standard deviation 0.1 (not clipped)."""
    h, w = 64, 96
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.where(((xx // 16) + (yy // 16)) % 2 == 0, 0.25, 0.75)
    clean = np.stack([base, 0.5 + 0.3 * np.sin(xx / 9.0) * (yy > 32), base * (xx / w)], -1)
    clean = clean.astype(np.float32)
    noisy = (clean + np.random.default_rng(0).normal(0, 0.1, clean.shape)).astype(np.float32)
    return clean, noisy


@pytest.fixture(scope="module")
def step_image():
    """A 96 x 128 step edge of contrast 0.6 in x (with a ramp in y in the other channels), noise
    0.1, clipped to [0, 1]."""
    h, w = 96, 128
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    step = 0.5 + 0.6 * np.where(xx < w / 2, -0.5, 0.5)
    ramp = 0.3 + 0.4 * (yy / h)
    clean = np.stack([step, ramp, 0.5 * step + 0.25 * ramp], -1).astype(np.float32)
    noise = np.random.default_rng(0).normal(0, 0.1, clean.shape)
    noisy = np.clip(clean + noise, 0, 1).astype(np.float32)
    dist = np.abs(xx - w / 2 + 0.5)
    return clean, noisy, dist < 3, dist > 16


def rise_width(img: np.ndarray) -> float:
    """10 %-90 % rise of the column-mean profile of channel 0 across the step, in pixels."""
    prof = img[:, :, 0].mean(axis=0)
    w = prof.size
    lo, hi = prof[w // 2 - 16], prof[w // 2 + 16]

    def cross(level):
        v = lo + level * (hi - lo)
        for i in range(w // 2 - 16, w // 2 + 16):
            if (prof[i] - v) * (prof[i + 1] - v) <= 0:
                return i + (v - prof[i]) / (prof[i + 1] - prof[i])
        raise AssertionError("no crossing")

    return cross(0.9) - cross(0.1)


# -- pyramid ---------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(9, 12, 3), (10, 7, 3), (5, 5, 1), (3, 1, 2)])
def test_pyramid_matches_opencv_formulas(shape):
    img = np.random.default_rng(1).random(shape).astype(np.float32)
    down = np.asarray(pyr_down(img))
    np.testing.assert_allclose(down, np_pyr_down(img), atol=1e-6)
    up = np.asarray(pyr_up(down, shape[:2]))
    np.testing.assert_allclose(up, np_pyr_up(down, shape[:2]), atol=1e-6)
    assert np.asarray(pyr_down(img[..., 0])).shape == down.shape[:2]


def test_pyr_up_rejects_impossible_sizes():
    with pytest.raises(ValueError, match="pyr_up"):
        pyr_up(jnp.zeros((4, 4, 3)), (10, 8))


@pytest.mark.parametrize("levels", [0, 3])
def test_tiny_h_reconstructs_exactly(step_image, levels):
    # Odd sizes on every level: 96 x 128 -> 48 x 64 -> 24 x 32 -> 12 x 16 is even, so crop.
    img = step_image[1][:95, :127]
    out = np.asarray(denoise(img, 1e-6, coarse_h=1e-6, levels=levels, search_radius=2))
    np.testing.assert_allclose(out, img, atol=2e-7)


# -- NLM -------------------------------------------------------------------------------------


def test_nl_means_matches_a_direct_implementation():
    rng = np.random.default_rng(3)
    img = (np.repeat(np.linspace(0, 1, 11)[None, :, None], 9, 0) * [1.0, 0.5, 0.2]
           + rng.normal(0, 0.05, (9, 11, 3))).astype(np.float32)
    for h in (0.05, 0.2):
        ours = np.asarray(nl_means(img, h, search_radius=3))
        np.testing.assert_allclose(ours, np_nl_means(img, h, 3), atol=2e-6)
    grey = np.asarray(nl_means(img[..., 0], 0.1, search_radius=2))
    np.testing.assert_allclose(grey, np_nl_means(img[..., :1], 0.1, 2)[..., 0], atol=2e-6)


def test_nl_means_against_scikit_image(test_image):
    # scikit-image's fast NLM (same patch 5 and search distance 5) differs in conventions: its
    # integral-image distance sums a 4 x 4 window but divides by 5 x 5, counts the pixel itself
    # twice and cuts weights below exp(-5). With h' = 1.25 h for ours (the 16/25 area ratio) the
    # two filters agree to about a third of their own residual error.
    from skimage.restoration import denoise_nl_means

    clean, noisy = test_image
    noisy_err = rmse(noisy, clean)  # 0.100
    h = 0.1
    sk = denoise_nl_means(noisy, patch_size=5, patch_distance=5, h=h, fast_mode=True,
                          channel_axis=-1)
    ours = np.asarray(nl_means(noisy, 1.25 * h, search_radius=5))
    ours_err, sk_err = rmse(ours, clean), rmse(sk, clean)  # 0.036, 0.032
    assert ours_err < noisy_err / 2.5 and sk_err < noisy_err / 2.5
    assert abs(ours_err - sk_err) < 0.25 * sk_err
    assert rmse(ours, sk) < 0.15 * noisy_err  # 0.012 measured
    # Same h without the area correction: both still denoise by a similar factor.
    plain = np.asarray(nl_means(noisy, h, search_radius=5))
    assert rmse(plain, clean) < noisy_err / 2.5


def test_single_level_nlm_removes_noise_and_keeps_the_edge(step_image):
    clean, noisy, band, _ = step_image
    out = np.asarray(nl_means(noisy, 0.1, search_radius=10))
    assert rmse(out, clean) < rmse(noisy, clean) / 5  # 0.099 -> 0.009
    assert rmse(out[band], clean[band]) < 0.4 * rmse(noisy[band], clean[band])
    assert rise_width(out) < 1.5  # 0.9 px (0.8 for the clean step)


# -- the pyramid denoiser --------------------------------------------------------------------


def test_pyramid_denoiser_reduces_noise(step_image):
    clean, noisy, _, flat = step_image
    noisy_err, noisy_flat = rmse(noisy, clean), rmse(noisy[flat], clean[flat])  # 0.099, 0.099
    out = np.asarray(denoise(noisy, 10.0))
    assert out.shape == noisy.shape and out.min() >= 0 and out.max() <= 1
    assert rmse(out, clean) < noisy_err / 2  # 0.040
    assert rmse(out[flat], clean[flat]) < noisy_flat / 5  # 0.016
    # Stronger h on the finest level: smoother flat areas.
    assert rmse(denoise(noisy, 20.0)[flat], clean[flat]) < rmse(out[flat], clean[flat])


def test_pyramid_edges_with_the_original_coarse_h_and_a_milder_one(step_image):
    # With D11's h = 10 on the coarse levels the coarse Laplacians of the edge are averaged with
    # flat ones (on the original's byte scale a Laplacian is stored at half contrast), so the
    # step spreads over about 15 px, as the original's OpenCV pipeline does: a property of the
    # original's design, kept here. A coarse h of 3 keeps the edge within about 3 px while
    # removing more noise.
    clean, noisy, band, _ = step_image
    original = np.asarray(denoise(noisy, 10.0))
    assert 10.0 < rise_width(original) < 20.0  # 15.0 measured
    mild = np.asarray(denoise(noisy, 10.0, coarse_h=3.0))
    assert rise_width(mild) < 4.0  # 3.2 px
    assert rmse(mild[band], clean[band]) < 0.75 * rmse(noisy[band], clean[band])  # 0.062 / 0.097
    assert rmse(mild, clean) < rmse(noisy, clean) / 4  # 0.017


def test_denoise_compiles_once_for_every_h(step_image):
    _, noisy, _, _ = step_image
    img = jnp.asarray(noisy)
    first = np.asarray(denoise(img, DENOISE_HS[0]))  # the configuration the tests above use
    size = denoise._cache_size()
    outs = [np.asarray(denoise(img, h)) for h in DENOISE_HS[1:]]
    assert denoise._cache_size() == size
    assert all(np.all(np.isfinite(o)) for o in [first, *outs])


def test_denoise_clips_and_handles_grey_and_nan():
    img = np.random.default_rng(4).normal(0.5, 0.4, (20, 24)).astype(np.float32)
    img[3, 4] = np.nan
    out = np.asarray(denoise(img, 10.0, search_radius=3, levels=1))
    assert out.shape == img.shape and np.all(np.isfinite(out))
    assert out.min() >= 0 and out.max() <= 1
    rgb = np.asarray(denoise(np.repeat(img[..., None], 3, -1), 10.0, search_radius=3, levels=1))
    # A grey image replicated to RGB is denoised exactly as the grey one (d sums 3 equal
    # channels and the weight divides by h^2 * 3).
    np.testing.assert_allclose(rgb, np.repeat(out[..., None], 3, -1), atol=1e-6)


def test_denoise_rejects_bad_arguments():
    with pytest.raises(ValueError, match="patch"):
        denoise(jnp.zeros((8, 8, 3)), 10.0, patch=4)
    with pytest.raises(ValueError, match="image"):
        denoise(jnp.zeros((2, 8, 8, 3)), 10.0)


def test_matches_the_original_opencv_pipeline(test_image):
    # Runs only where OpenCV is installed (it is not a dependency): the original's pipeline of
    # section 9.2, 8-bit Laplacians and all, against ours in float.
    cv2 = pytest.importorskip("cv2")
    clean, noisy = test_image
    img = np.clip(noisy, 0, 1)
    down = cv2.pyrDown(img)
    np.testing.assert_allclose(np.asarray(pyr_down(img)), down, atol=1e-6)
    np.testing.assert_allclose(np.asarray(pyr_up(down, img.shape[:2])),
                               cv2.pyrUp(down, dstsize=img.shape[1::-1]), atol=1e-6)
    bytes_ = np.round(img * 255).astype(np.uint8)
    ref = cv2.fastNlMeansDenoising(bytes_, None, 10, 5, 10).astype(np.float32)
    ours = np.asarray(nl_means(bytes_.astype(np.float32), 10.0, search_radius=5))
    assert np.abs(np.round(ours) - ref).max() <= 1.0

    def original(im, h, window):
        i = np.clip(np.nan_to_num(im), 0, 1).astype(np.float32) * 256
        g = [i]
        for _ in range(3):
            g.append(cv2.pyrDown(g[-1]))
        laps = [g[k] - cv2.pyrUp(g[k + 1], dstsize=g[k].shape[1::-1]) for k in range(3)]
        enc = lambda lap: np.clip(np.round(0.5 * lap + 128), 0, 255).astype(np.uint8)
        nlm = lambda b, hh: cv2.fastNlMeansDenoising(b, None, hh, 5, window)
        top = nlm(np.clip(np.round(g[3]), 0, 255).astype(np.uint8), 10).astype(np.float32)
        for k in (2, 1, 0):
            lap = 2.0 * nlm(enc(laps[k]), h if k == 0 else 10).astype(np.float32) - 256
            top = cv2.pyrUp(top, dstsize=g[k].shape[1::-1]) + lap
        return np.clip(np.round(top), 0, 255) / 256.0

    for window, radius in ((10, 5), (21, 10)):
        theirs = original(img, 10, window)
        mine = np.asarray(denoise(img, 10.0, search_radius=radius))
        assert rmse(mine, theirs) < 0.005  # 0.003 measured: the original's 8-bit rounding
        assert abs(rmse(mine, clean) - rmse(theirs, clean)) < 0.002


# -- denoised variants -----------------------------------------------------------------------


def test_denoised_variants_time_render_plus_denoise():
    from smoothjax.render import render_planar

    def fn(x, y, t):
        v = 0.5 + 0.4 * jnp.sin(0.3 * x) * jnp.cos(0.2 * y)
        return v, v, v

    reference = np.asarray(jnp.stack(render_planar(fn, 40, 32, samples=64, sigma=0.5), -1))
    variants = denoised_variants(lambda: render_planar(fn, 40, 32, samples=2, sigma=0.5),
                                 reference=reference, search_radius=3,
                                 baseline=lambda: render_planar(fn, 40, 32))
    assert [v.h for v in variants] == list(DENOISE_HS)
    for v in variants:
        assert v.image.shape == (32, 40, 3) and v.image.dtype == np.float32
        assert len(v.timing.runs) >= 5 and v.timing.median_s > 0
        assert v.timing.baseline_median_s is not None and v.timing.ratio > 0
        assert 0 <= v.error < 0.2
    # A variant is timed only when it is more accurate than `time_below` (its input's error).
    kept, dropped = (denoised_variant(lambda: render_planar(fn, 40, 32, samples=2, sigma=0.5), 10.0,
                                      reference=reference, search_radius=3, time_below=below)
                     for below in (1.0, 0.0))
    assert kept.timing is not None and dropped.timing is None and dropped.error == kept.error
    with pytest.raises(ValueError, match="reference"):
        denoised_variant(lambda: reference, 10.0, time_below=0.1)
    assert contains_monte_carlo("msaa8") and contains_monte_carlo("mc2")
    assert not contains_monte_carlo("gaussian") and not contains_monte_carlo(None)
