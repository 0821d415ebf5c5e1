"""Rendering, baselines, metrics, timing and image I/O for the benchmark scenes.

- Renderers (jitted, tiled over rows, planar channels inside jit): `render_plain` (no AA),
  `render_msaa` (n Gaussian-jittered samples, sigma 0.5 px), `render_ground_truth` (1000
  samples, cached as EXR), `render_smoothed` (the transform, given a policy), and the generic
  `render` / `render_points` for any per-pixel function.
- Metrics: `l2_error` (D12), `error_heatmap`, `training_set` / `training_error` (the search's
  5000 training points with their 1000-sample ground truth, cached).
- `time_render` (D13), `read_exr` / `write_exr`, `save_png`, `image_grid`.

!!! Example
    ```python
    from smoothjax.scenes import get_scene
    from smoothjax.render import render_plain, render_ground_truth, l2_error
    scene = get_scene("bricks")
    print(l2_error(render_plain(scene), render_ground_truth(scene)))
    ```
"""

from ._cache import default_cache_dir, fingerprint
from ._exr import ExrError, read_exr, write_exr
from ._frame import default_block_rows, pixel_grid, render, render_planar, render_points
from ._images import Panel, comparison_panels, image_grid, save_png, to_uint8
from ._metrics import (
    TrainingSet,
    clip01,
    error_heatmap,
    evaluate_training_error,
    l2_error,
    training_error,
    training_points,
    training_set,
)
from ._renderers import (
    GROUND_TRUTH_SAMPLES,
    GROUND_TRUTH_SEED,
    MSAA_COUNTS,
    SIGMA_PX,
    ground_truth_path,
    render_ground_truth,
    render_msaa,
    render_plain,
    render_smoothed,
)
from ._timing import Timing, environment, time_render

__all__ = [
    "GROUND_TRUTH_SAMPLES",
    "GROUND_TRUTH_SEED",
    "MSAA_COUNTS",
    "SIGMA_PX",
    "ExrError",
    "Panel",
    "Timing",
    "TrainingSet",
    "clip01",
    "comparison_panels",
    "default_block_rows",
    "default_cache_dir",
    "environment",
    "error_heatmap",
    "evaluate_training_error",
    "fingerprint",
    "ground_truth_path",
    "image_grid",
    "l2_error",
    "pixel_grid",
    "read_exr",
    "render",
    "render_ground_truth",
    "render_msaa",
    "render_planar",
    "render_plain",
    "render_points",
    "render_smoothed",
    "save_png",
    "time_render",
    "to_uint8",
    "training_error",
    "training_points",
    "training_set",
    "write_exr",
]
