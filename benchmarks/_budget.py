"""The benchmark's budgets: how much search, training data and timing each run spends."""

from __future__ import annotations

import dataclasses
from typing import Any

from smoothjax.scenes import list_scenes
from smoothjax.search import GeneticConfig

#: The quick demo's scenes: cheap ones whose frontiers still show every method apart.
QUICK_SCENES = ("checkerboard", "circles")


@dataclasses.dataclass(frozen=True)
class Budget:
    """What one benchmark run spends per scene.

    - `name`: "quick", "paper" or "smoke".
    - `search`: the genetic search of ours; `dorn_search`: the Dorn-only baseline's (families
      none and dorn: a small space, so a smaller search covers it).
    - `training_points`: training points (the original's 5000), each with a 1000-sample
      ground truth.
    - `validate`: random evaluated individuals timed for real to check the cost model.
    - `adjust`: frontier points given a variance adjustment (D10), with `adjust_steps`
      Nelder-Mead steps at most.
    - `denoise`: Monte Carlo frontier points given denoised variants (D11) at strengths
      `denoise_hs`.
    - `calibration`: the labels of the uniform programs timed to fit the cost model (None:
      every family, MSAA 2 to 32 and "gaussian-affine", `calibration_presets`);
      `mixed_calibration`: random mixed programs timed with them.
    - `timing_runs`: timed runs per program (median, D13).
    - `search_frame_ms`, `strided_frame_ms`: a scene whose no-AA frame takes longer than
      `search_frame_ms` has its search time programs on every k-th block of the frame's rows,
      k the smallest stride at which no AA takes at most `strided_frame_ms` (a faster scene is
      timed whole). The Gabor-noise scenes' programs take up to seconds a frame, so each of the
      search's real timings (calibration, validation, frontier) would cost more than its
      compilation; their frontiers are timed whole afterwards, as every reported variant is.
      None: always whole.
    """

    name: str
    search: GeneticConfig
    dorn_search: GeneticConfig
    training_points: int
    validate: int
    adjust: int
    adjust_steps: int
    denoise: int
    denoise_hs: tuple[float, ...]
    calibration: tuple[str, ...] | None = None
    mixed_calibration: int = 6
    timing_runs: int = 5
    search_frame_ms: float | None = 50.0
    strided_frame_ms: float = 12.0

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["search"] = self.search.as_dict()
        d["dorn_search"] = self.dorn_search.as_dict()
        return d


BUDGETS = {
    "smoke": Budget(
        "smoke", GeneticConfig(population=6, generations=2, restarts=1, bred_calibration=2),
        GeneticConfig(population=4, generations=1, restarts=1, bred_calibration=2),
        training_points=256, validate=3, adjust=1, adjust_steps=6, denoise=1,
        denoise_hs=(10.0,), calibration=("gaussian", "box", "msaa2", "msaa8"), mixed_calibration=2,
    ),
    "quick": Budget(
        "quick", GeneticConfig(population=32, generations=6, restarts=1),
        GeneticConfig(population=12, generations=3, restarts=1),
        training_points=2000, validate=10, adjust=2, adjust_steps=60, denoise=1,
        denoise_hs=(10.0,),
        calibration=("gaussian", "box", "tent", "delta", "none", "dorn", "quadrature", "msaa2",
                     "msaa8", "msaa32", "gaussian-affine"),
        mixed_calibration=4,
    ),
    "paper": Budget(
        "paper", GeneticConfig(population=40, generations=20, restarts=3),
        GeneticConfig(population=20, generations=10, restarts=1),
        training_points=5000, validate=30, adjust=4, adjust_steps=150, denoise=2,
        denoise_hs=(5.0, 10.0, 15.0, 20.0),
    ),
}


def default_scenes(budget: str) -> list[str]:
    """The scenes a budget runs when `--scenes` is not given: all 21 at the paper's budget,
    `QUICK_SCENES` otherwise."""
    return list_scenes() if budget == "paper" else list(QUICK_SCENES)
