"""Quality improvements of the paper's section 4.7: variance adjustment and denoising.

- Variance adjustment (D10): `adjust_variance` fits multiplicative factors on node standard
  deviations of a scene variant with Nelder-Mead against its training points' ground truth;
  `adjust_std_scale` is the same for any smoothed function and loss; `nelder_mead` is the
  solver (optimistix's, with the workaround for its degenerate simplex).
- Denoising (D11): `denoise` is non-local means on a 3-level Laplacian pyramid (OpenCV's
  `pyrDown` / `pyrUp` and `fastNlMeansDenoising` semantics, in JAX, jittable);
  `denoised_variants` makes the benchmark's denoised variants with their render + denoise time.

!!! Example
    ```python
    from smoothjax.quality import adjust_variance, denoise
    policy, info = adjust_variance(scene.fn, "gaussian", ts.x, ts.y, ts.t, ts.ground_truth)
    clean = denoise(render_msaa(scene, 4), 10.0)
    ```
"""

from ._denoise import denoise, nl_means, pyr_down, pyr_up
from ._nelder_mead import NelderMeadResult, nelder_mead
from ._variance import (
    VarianceAdjustment,
    adjust_std_scale,
    adjust_variance,
    adjustable_nodes,
    clipped_rmse,
    per_node_policy,
    rmse,
    variance_groups,
)
from ._variants import (
    DENOISE_HS,
    DenoisedVariant,
    contains_monte_carlo,
    denoised_variant,
    denoised_variants,
)

__all__ = [
    "DENOISE_HS",
    "DenoisedVariant",
    "NelderMeadResult",
    "VarianceAdjustment",
    "adjust_std_scale",
    "adjust_variance",
    "adjustable_nodes",
    "clipped_rmse",
    "contains_monte_carlo",
    "denoise",
    "denoised_variant",
    "denoised_variants",
    "nelder_mead",
    "nl_means",
    "per_node_policy",
    "pyr_down",
    "pyr_up",
    "rmse",
    "variance_groups",
]
