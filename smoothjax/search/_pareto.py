"""Pareto frontiers of (time, error) and Pareto ranks (the original's section 8)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

NAN_ERROR = 1e100


def _clean(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    return np.where(np.isfinite(arr), arr, NAN_ERROR)


def frontier_indices(times: Sequence[float], errors: Sequence[float],
                     step: float = 0.0) -> list[int]:
    """Indices of the Pareto frontier: sort by (time, error) and keep each point whose error is
    strictly lower than that of the last point kept (NaN and inf count as 1e100).

    With `step` > 0, the frontier is thinned: a point is kept only if its error is below
    `(1 - step)` times the last kept point's (the fastest point of each error band survives),
    and the most accurate point is always kept.

    !!! Example
        ```python
        frontier_indices([1, 2, 3], [0.5, 0.6, 0.1])  # [0, 2]
        frontier_indices([1, 2, 3], [0.5, 0.49, 0.1], step=0.05)  # [0, 2]
        ```
    """
    if not 0.0 <= step < 1.0:
        raise ValueError(f"step must be in [0, 1), got {step}")
    t, e = _clean(times), _clean(errors)
    order = np.lexsort((e, t))
    kept, kept_error, best, last = [], np.inf, np.inf, None
    for i in order:
        if e[i] < best:  # on the frontier
            best, last = e[i], int(i)
            if e[i] < (1.0 - step) * kept_error:
                kept.append(last)
                kept_error = e[i]
    if last is not None and kept[-1] != last:
        kept.append(last)
    return kept


def pareto_ranks(times: Sequence[float], errors: Sequence[float],
                 rng: np.random.Generator) -> np.ndarray:
    """Rank 0 for the frontier, 1 for the frontier of the rest, and so on (fronts peeled in
    turn), plus a random fraction in [0, 1) that breaks ties at random.

    !!! Example
        ```python
        np.floor(pareto_ranks([1, 2, 3], [0.5, 0.6, 0.1], np.random.default_rng(0)))  # [0, 1, 0]
        ```
    """
    t, e = _clean(times), _clean(errors)
    ranks = np.full(len(t), -1, dtype=np.int64)
    remaining = np.arange(len(t))
    level = 0
    while remaining.size:
        front = remaining[frontier_indices(t[remaining], e[remaining])]
        ranks[front] = level
        remaining = np.setdiff1d(remaining, front)
        level += 1
    return ranks + rng.random(len(t))


def dominates(front_a: Sequence[tuple[float, float]],
              front_b: Sequence[tuple[float, float]]) -> bool:
    """True if every point of `front_b` is weakly dominated by some point of `front_a` (at most
    its time and at most its error).

    !!! Example
        ```python
        dominates([(1.0, 0.1)], [(2.0, 0.2), (1.0, 0.1)])  # True
        dominates([(2.0, 0.1)], [(1.0, 0.2)])              # False: (1.0, 0.2) is faster
        ```
    """
    return all(any(ta <= tb and ea <= eb for ta, ea in front_a) for tb, eb in front_b)


def error_at_time(front: Sequence[tuple[float, float]], time: float) -> float:
    """The frontier's best error within the time budget (inf when nothing fits).

    !!! Example
        ```python
        error_at_time([(1.0, 0.3), (4.0, 0.1)], 2.0)  # 0.3
        ```
    """
    errs = [e for t, e in front if t <= time]
    return min(errs) if errs else float("inf")


def time_at_error(front: Sequence[tuple[float, float]], error: float) -> float:
    """The frontier's least time that reaches the error (inf when nothing does).

    !!! Example
        ```python
        time_at_error([(1.0, 0.3), (4.0, 0.1)], 0.2)  # 4.0
        ```
    """
    times = [t for t, e in front if e <= error]
    return min(times) if times else float("inf")
