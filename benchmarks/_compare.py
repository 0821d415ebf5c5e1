"""Comparisons between frontiers of (time relative to no AA, L2 error).

MSAA's error at a given time and its time for a given error are read off its curve (no AA at 1x,
then n = 2 ... 32) by interpolation in log time and log error. Beyond the largest sample count
the curve is extrapolated with the Monte Carlo rate (error proportional to 1 / sqrt(time)); such
figures are flagged as extrapolated in the report.
"""

from __future__ import annotations

import math
from typing import Sequence

Point = tuple[float, float]  # (relative time, error)


def pareto(points: Sequence[Point]) -> list[int]:
    """Indices of the frontier (faster first, each strictly lower in error than the last)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    kept, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            kept.append(i)
            best = points[i][1]
    return kept


def _curve(msaa: Sequence[Point]) -> list[Point]:
    return [msaa[i] for i in pareto(msaa)]


def _loglog(x: float, x0: float, x1: float, y0: float, y1: float) -> float:
    """y at x on the straight line through (x0, y0) and (x1, y1) in log-log coordinates."""
    w = math.log(x / x0) / math.log(x1 / x0) if x1 != x0 else 0.0
    return math.exp((1 - w) * math.log(y0) + w * math.log(y1))


def msaa_error_at(msaa: Sequence[Point], time: float) -> tuple[float, bool]:
    """MSAA's error at `time` (interpolated in log-log; below its fastest point, that point's
    error) and whether it was extrapolated past the largest sample count."""
    curve = _curve(msaa)
    if time <= curve[0][0]:
        return curve[0][1], False
    for (t0, e0), (t1, e1) in zip(curve, curve[1:]):
        if t0 <= time <= t1:
            return _loglog(time, t0, t1, e0, e1), False
    t_last, e_last = curve[-1]
    return e_last * math.sqrt(t_last / time), True


def msaa_time_for(msaa: Sequence[Point], error: float) -> tuple[float, bool]:
    """The time MSAA needs to reach `error` (interpolated in log-log on its curve, extrapolated
    with error ~ 1 / sqrt(time) below its smallest error) and whether it was extrapolated."""
    curve = _curve(msaa)
    if error >= curve[0][1]:
        return curve[0][0], False
    for (t0, e0), (t1, e1) in zip(curve, curve[1:]):
        if e1 <= error <= e0:
            return _loglog(error, e0, e1, t0, t1), False
    t_last, e_last = curve[-1]
    return t_last * (e_last / error) ** 2, True


def dominates(ours: Sequence[Point], theirs: Sequence[Point], time_slack: float = 1.0,
              error_slack: float = 0.0) -> bool:
    """True when every point of `theirs` has a point of `ours` at most `time_slack` times its
    time and at most `1 + error_slack` times its error (slacks above their defaults count
    differences within measurement noise as ties)."""
    return all(any(t <= time_slack * tb and e <= (1 + error_slack) * eb for t, e in ours)
               for tb, eb in theirs)


def choose_within(points: Sequence[Point], time_budget: float, error_tolerance: float = 0.0) -> int:
    """The fastest point within the time budget whose error is at most `1 + error_tolerance`
    times the lowest error there (tolerance 0: the lowest-error point; the fastest point when
    none fits)."""
    fits = [i for i, (t, _) in enumerate(points) if t <= time_budget]
    if not fits:
        return min(range(len(points)), key=lambda i: points[i][0])
    lowest = min(points[i][1] for i in fits)
    return min((i for i in fits if points[i][1] <= (1 + error_tolerance) * lowest),
               key=lambda i: points[i])


def closest_in_time(points: Sequence[Point], time: float) -> int:
    """The point closest to `time` in log time (the paper's choice of its MSAA comparison)."""
    return min(range(len(points)), key=lambda i: abs(math.log(points[i][0] / time)))


def lowest_error(points: Sequence[Point]) -> int:
    """The lowest-error point (the paper's choice of its Dorn et al. comparison)."""
    return min(range(len(points)), key=lambda i: points[i][1])
