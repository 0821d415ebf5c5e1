"""Real timing of a search's final frontier: time the frontier's unmeasured members, refit the
cost model to every real time, recompute the frontier, and repeat until every member is timed.

The candidates on a frontier drawn with predicted times are those the cost model priced lowest,
so their predictions err low more often than not (the winner's curse): each round's timed
members mostly turn out slower than predicted and fall off, and the next underpriced candidates
come on. An unmeasured candidate therefore enters the frontier only with its prediction raised
by `margin` (the cost model's typical relative error): it is timed when it would beat the
measured programs even if it were that much slower than predicted. And the model's errors are
not independent: on bricks_ripples a linear model in priced operations underpriced the
mostly-Gaussian programs by about 2x and the Monte Carlo programs with 32 samples by about 2x,
round after round. So an unmeasured candidate's prediction is also multiplied by the geometric
mean ratio of real to predicted time of the `neighbours` timed programs whose genomes differ from
its own on the fewest nodes (`python -m benchmarks.probe_frontier_timing` replays a run's frontier
timing with other margins and neighbour counts).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np

from .._policy import FAMILIES
from ._cost_model import CostModel
from ._genetic import genome_key
from ._pareto import frontier_indices

#: Most rounds of frontier timing (each times the frontier's unmeasured members).
RETIME_ROUNDS = 10

#: The margin and neighbour count `run` gives `time_frontier` by default. Replayed on a
#: bricks_ripples run (`probe_frontier_timing ... --margins 0 0.1 0.2 --neighbours 0 1 3 5`):
#: 73 programs timed with neither, 28 with margin 0.1 and 5 neighbours (3 of them answered by
#: the stand-in timer). Replays of two benchmark runs at margin 0.1 and 0.2 (5 neighbours):
#: 29 and 24 programs on bricks_ripples, 16 and 11 on bricks_bumps, the same frontiers but
#: for programs of equal error timed within 2% of each other (README, "Where it still falls short").
RETIME_MARGIN = 0.2
RETIME_NEIGHBOURS = 5


@dataclasses.dataclass
class FrontierTiming:
    """The outcome of `time_frontier`, per candidate: `seconds` (real where `measured`, else
    the final model's prediction, neighbour-corrected); the programs timed in each round
    (`rounds`), their indices and predicted seconds before they were timed (`timed`,
    `predicted`: one array per round); and the cost model refitted on every real time (`model`)."""

    seconds: np.ndarray
    measured: np.ndarray
    model: CostModel
    timed: list[np.ndarray] = dataclasses.field(default_factory=list)
    predicted: list[np.ndarray] = dataclasses.field(default_factory=list)

    @property
    def rounds(self) -> list[int]:
        """The number of programs timed in each round."""
        return [len(todo) for todo in self.timed]

    def frontier(self, errors: np.ndarray, step: float) -> np.ndarray:
        """Indices of the frontier of the measured candidates (no predicted time on it)."""
        timed = np.flatnonzero(self.measured)
        return timed[frontier_indices(self.seconds[timed], errors[timed], step)]


def time_frontier(
    model: CostModel,
    genomes: np.ndarray,
    errors: np.ndarray,
    time_many: Callable[[list[np.ndarray]], Sequence[float]],
    *,
    timed: tuple[Sequence[np.ndarray], Sequence[float]] = ((), ()),
    step: float = 0.0,
    rounds: int = RETIME_ROUNDS,
    margin: float = 0.0,
    neighbours: int = 0,
) -> FrontierTiming:
    """Time the frontier of `genomes` (distinct candidates with training `errors`) for real.

    **Arguments:**

    - `model`: the cost model that predicts the unmeasured candidates' seconds; its calibration
      programs count as measured.
    - `time_many`: real seconds of a list of genomes (`StaticTimer.seconds_many`).
    - `timed`: (genomes, seconds) measured besides the model's calibration (the validation's):
      the model is refitted with them before the first round.
    - `step`: the frontier's thinning (`frontier_indices`).
    - `rounds`: most rounds; candidates still unmeasured after them stay off the frontier.
    - `margin`: an unmeasured candidate's prediction counts `1 + margin` times as long when
      the frontier to time is drawn (see the module docstring).
    - `neighbours`: correct each unmeasured candidate's prediction by the real-to-predicted
      ratio of this many nearest timed programs (0: no correction).

    **Returns:** a `FrontierTiming`; its `frontier(errors, step)` is the measured frontier.

    !!! Example
        ```python
        timing = time_frontier(model, genomes, errors, timer.seconds_many, step=0.03, margin=0.1,
                               neighbours=5)
        front = timing.frontier(errors, 0.03)   # indices into genomes, every time real
        ```
    """
    extra = [np.asarray(g) for g in timed[0]], [float(s) for s in timed[1]]
    if extra[0]:
        model = model.refit(*extra)
    seconds, measured = with_known_times(genomes, np.zeros(len(genomes)),
                                         (model.fit_genomes, model.fit_seconds))
    _predict_untimed(model, genomes, seconds, measured, neighbours)
    timed_rounds: list[np.ndarray] = []
    predicted: list[np.ndarray] = []
    for _ in range(rounds):
        ranked = np.where(measured, seconds, seconds * (1.0 + margin))
        todo = [i for i in frontier_indices(ranked, errors, step) if not measured[i]]
        if not todo:
            break
        batch = [genomes[i] for i in todo]
        timed_rounds.append(np.asarray(todo))
        predicted.append(seconds[todo].copy())
        times = [float(t) for t in time_many(batch)]
        seconds[todo], measured[todo] = times, True
        model = model.refit(batch, times)
        _predict_untimed(model, genomes, seconds, measured, neighbours)
    return FrontierTiming(seconds, measured, model, timed_rounds, predicted)


def _predict_untimed(model, genomes, seconds, measured, neighbours: int) -> None:
    """Fill in the untimed candidates' `seconds`: the model's prediction, times the ratio of
    their `neighbours` nearest timed programs where there are any."""
    untimed = ~measured
    seconds[untimed] = model.seconds(genomes[untimed])
    if neighbours and measured.any():
        seconds[untimed] *= _neighbour_ratio(model, genomes[untimed], genomes[measured],
                                             seconds[measured], neighbours)


def with_known_times(genomes: np.ndarray, seconds: np.ndarray,
                     known: tuple[Sequence[np.ndarray], Sequence[float]],
                     ) -> tuple[np.ndarray, np.ndarray]:
    """`seconds` with the candidates among `known` genomes given their known times, and which
    candidates those are."""
    seconds, measured = np.array(seconds, np.float64), np.zeros(len(genomes), bool)
    position = {genome_key(g): i for i, g in enumerate(genomes)}
    for g, sec in zip(*known):
        i = position.get(genome_key(g))
        if i is not None:
            seconds[i], measured[i] = sec, True
    return seconds, measured


def _genes(genomes: np.ndarray) -> np.ndarray:
    """Genes as they change a program: the count only where the family reads it."""
    genomes = np.array(genomes, copy=True)
    counted = np.isin(genomes[..., 0], [FAMILIES.index("mc"), FAMILIES.index("quadrature")])
    genomes[..., 2] = np.where(counted, genomes[..., 2], 0)
    return genomes


def _neighbour_ratio(model, candidates, timed, seconds, k: int) -> np.ndarray:
    """Per candidate, the geometric mean of real over predicted time of the `k` timed programs
    whose genomes differ from it on the fewest nodes."""
    log_ratio = np.log(seconds) - np.log(model.seconds(timed))
    a, b = _genes(candidates), _genes(timed)
    distance = np.zeros((len(a), len(b)), np.int32)
    for node in range(a.shape[1]):
        distance += np.any(a[:, None, node] != b[None, :, node], axis=-1)
    nearest = np.argsort(distance, axis=1, kind="stable")[:, :k]
    return np.exp(log_ratio[nearest].mean(axis=1))
