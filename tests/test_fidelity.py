"""Our scenes are the paper's scenes: the 7 base shaders (plane, no parallax, 480 x 320, t = 0)
against the renders of the paper's own system in `../shared/reference/original-renders/`.

No-AA (`_f`): every figure is the RMSE of [0, 1]-clipped values. Two sets of pixels are left out
of the asserted figure, both found from our own scene, never from the reference (see
`smoothjax/render/_fidelity.py`):

1. Pixels whose sample point lies *exactly* on a discontinuity. At t = 0 the camera maps integer
   pixels to rational texture coordinates (v = -12000 / (y + 1), u = -50 (x - 240) / (y + 1)),
   so whole rows and many columns land exactly on tile, mortar and circle edges (bricks and
   checkerboard: about 10% of the pixels, in rows spread over the whole image, not a band). The
   value there is decided by the last bit of rounding: the original's C++ doubles versus XLA,
   which rewrites x / c as x * (1 / c) and a / sqrt(b) as a * rsqrt(b) even in float64. Found
   as the pixels whose float64 value jumps under a move of 1e-7 or 1e-6 px.
2. For the float32 render, pixels where our own float32 and float64 renders differ (> 1e-3):
   mostly the far-horizon band (rows 0 to about 6 for fire and sin_quadratic, whose phases reach
   1e6 radians there) and, for bricks and checkerboard, the edge rows above.

The figures with and without the exclusion are printed (run `pytest -s`) and listed in
`python -m smoothjax.render.report fidelity`. Our float64 render is also checked with only the
discontinuity pixels left out: it matches the paper's render to about 1e-4 everywhere else,
including the horizon.

Ground truth (`_ground`): both are 1000-sample Monte Carlo estimates, so they differ by sampling
noise. The test compares at 3000 seeded random pixels (each estimated exactly as our full-frame
ground truth estimates it) with our full 1000 samples, and also measures the noise floor (our
ground truth against our own with an independent jitter stream): the difference from the paper's
must be no larger than pure sampling noise allows.
"""

from __future__ import annotations

import pytest

from smoothjax.render._fidelity import ground_truth_fidelity, no_aa_fidelity, reference_dir
from smoothjax.scenes import SHADER_NAMES

pytestmark = pytest.mark.skipif(not (reference_dir() / "bricks_f.npy").exists(),
                                reason="the paper's reference renders are not available")


@pytest.mark.parametrize("shader", SHADER_NAMES)
def test_no_aa_matches_the_papers_render(shader):
    r = no_aa_fidelity(shader)
    print(f"\n{shader}: no-AA RMSE float32 all pixels {r['rmse_all']:.5f}, without the "
          f"{100 * r['excluded_fraction']:.2f}% excluded {r['rmse_excluded']:.5f}; float64 all "
          f"{r['rmse64_all']:.5f}, without discontinuities {r['rmse64_excluded']:.5f}")
    assert r["rmse_excluded"] <= 0.01
    assert r["rmse64_excluded"] <= 0.01
    assert r["excluded_fraction"] < 0.12
    # With every pixel counted, color_circles, fire and zigzag are within 0.001 (circles 0.008 and
    # sin_quadratic 0.0097 pass narrowly; bricks 0.075 and checkerboard 0.14 do not).
    if shader in ("color_circles", "fire", "zigzag"):
        assert r["rmse_all"] <= 0.002


@pytest.mark.parametrize("shader", SHADER_NAMES)
def test_ground_truth_matches_the_papers_render(shader):
    r = ground_truth_fidelity(shader, n_pixels=3000, samples=1000)
    print(f"\n{shader}: ground-truth RMSE {r['rmse']:.5f} (noise floor {r['floor']:.5f})")
    assert r["rmse"] <= 0.01
    assert r["rmse"] <= 1.25 * r["floor"] + 1e-3
