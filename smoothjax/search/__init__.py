"""The genetic search for the Pareto frontier of run time against error.

- `search(fun, sigma, train_args, ...)`: the whole search on any smoothed function.
- `prepare` / `run`: the same in two steps (a `Setup` can serve several runs, e.g. a restricted
  Dorn-only baseline through `Setup.with_families`).
- `GeneticConfig`: population, generations, restarts and operator probabilities.
- `frontier_indices`, `pareto_ranks`, `shares`, `spearman`, `spearman_interval`, `clipped_rmse`,
  `rmse`.
"""

from .._losses import clipped_rmse, rmse
from ._cost_model import CostModel, StaticTimer, spearman, spearman_interval
from ._evaluate import PopulationEvaluator, sampled_ground_truth
from ._genetic import GeneticConfig, initial_guesses, uniform_genome
from ._pareto import dominates, error_at_time, frontier_indices, pareto_ranks, time_at_error
from ._search import (
    FrontierPoint,
    SearchInterrupted,
    SearchResult,
    Setup,
    prepare,
    run,
    search,
    shares,
)

__all__ = [
    "CostModel", "FrontierPoint", "GeneticConfig", "PopulationEvaluator", "SearchInterrupted",
    "SearchResult", "Setup", "StaticTimer", "clipped_rmse", "dominates", "error_at_time",
    "frontier_indices", "initial_guesses", "pareto_ranks", "prepare", "rmse", "run",
    "sampled_ground_truth", "search", "shares", "spearman", "spearman_interval", "time_at_error",
    "uniform_genome",
]
