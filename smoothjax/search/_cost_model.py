"""Run time of a static smoothed program: measured for real (cached), and predicted by a cost
model calibrated on those measurements.

Compiling every individual of a search is too slow (seconds each), so each individual's time is
predicted from `smoothjax.node_costs` (priced operations per node and family) by a least-squares
line fitted to real timings of a few calibration programs; its rank correlation with real
timings is what `validate` reports. Every point of a final frontier is timed for real.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from typing import Any, Callable, Sequence

import jax
import numpy as np

from .. import _api
from .._cost import NodeCosts
from .._policy import Policy, write_json_atomic


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties)."""
    def ranks(x):
        x = np.asarray(x, np.float64)
        order = np.argsort(x, kind="mergesort")
        r = np.empty(len(x))
        r[order] = np.arange(len(x))
        for value in np.unique(x):  # ties share their mean rank
            tied = x == value
            r[tied] = r[tied].mean()
        return r

    ra, rb = ranks(a), ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = np.sqrt((ra * ra).sum() * (rb * rb).sum())
    return float((ra * rb).sum() / den) if den > 0 else 0.0


class StaticTimer:
    """Times static smoothed programs on the timing input, with a JSON cache.

    **Arguments:**

    - `fun`, `sigma`, `argnums`, `key`: as for `smoothjax.smooth`.
    - `time_args`: the input to time on (for a scene, the whole frame's pixel grid).
    - `nodes`, `rho`: the program's nodes and constant correlations.
    - `cache_path`: a JSON file of measured seconds keyed by program fingerprint, genome, device
      and JAX version (None: no cache).
    - `runs`: timed runs per program (median; at least 5, after a warm-up that compiles).
    - `frame`: how a program is run for timing: `frame(program)` returns a zero-argument call
      (for a shader, `lambda f: lambda: render_planar(f, 480, 320)`: the whole tiled frame, as
      the benchmark's other renders are timed). Default: `jax.jit(program)(*time_args)`.
    """

    def __init__(self, fun, sigma, argnums, time_args, nodes, *, rho=None, key=None,
                 cache_path: str | os.PathLike | None = None, runs: int = 5,
                 frame: Callable[[Callable], Callable[[], Any]] | None = None):
        self.fun, self.sigma, self.argnums, self.key = fun, sigma, argnums, key
        self.time_args = tuple(time_args)
        self.nodes = list(nodes)
        self.rho = rho
        self.runs = runs
        self.frame = frame or self._jitted
        self.cache_path = os.fspath(cache_path) if cache_path is not None else None
        self.cache: dict[str, float] = {}
        if self.cache_path and os.path.exists(self.cache_path):
            with open(self.cache_path) as f:
                self.cache = json.load(f)
        dev = jax.devices()[0]
        self.context = f"{_api.fingerprint(self.nodes)}|{dev.platform}:{dev.device_kind}|{jax.__version__}"
        self.measured = 0

    def _jitted(self, program: Callable) -> Callable[[], Any]:
        compiled = jax.jit(program)
        return lambda: compiled(*self.time_args)

    def _key(self, genome: np.ndarray | None) -> str:
        body = b"plain" if genome is None else np.ascontiguousarray(genome, np.int32).tobytes()
        return hashlib.sha256(self.context.encode() + body).hexdigest()[:24]

    def plain_seconds(self) -> float:
        """The unsmoothed program (no antialiasing) on the timing input."""
        return self._timed(None, self.fun)

    def seconds(self, genome: np.ndarray) -> float:
        policy = Policy.from_genome(self.nodes, np.asarray(genome, np.int32), rho=self.rho)
        smoothed = _api.smooth(self.fun, self.sigma, argnums=self.argnums, policy=policy, key=self.key)
        return self._timed(genome, smoothed)

    def _timed(self, genome, program: Callable) -> float:
        from ..render._timing import time_render

        key = self._key(genome)
        if key in self.cache:
            return self.cache[key]
        timing = time_render(self.frame(program), runs=self.runs)
        self.cache[key] = timing.median_s
        self.measured += 1
        if self.cache_path:
            write_json_atomic(self.cache_path, self.cache)
        return timing.median_s


@dataclasses.dataclass
class CostModel:
    """seconds(genome) = intercept + slope * priced_operations(genome), fitted to real timings.

    - `costs`: the per-node, per-family operation table.
    - `plain_seconds`: the no-antialiasing program's measured time (times are reported relative
      to it).
    - `fit_genomes`, `fit_seconds`: the calibration measurements.
    """

    costs: NodeCosts
    intercept: float
    slope: float
    plain_seconds: float
    fit_genomes: list = dataclasses.field(default_factory=list)
    fit_seconds: list = dataclasses.field(default_factory=list)

    def seconds(self, genomes: Any) -> np.ndarray:
        ops = self.costs.of(genomes)
        return np.maximum(self.intercept + self.slope * ops, 1e-6)

    def relative(self, genomes: Any) -> np.ndarray:
        return self.seconds(genomes) / self.plain_seconds

    @classmethod
    def calibrate(cls, costs: NodeCosts, timer: StaticTimer, genomes: Sequence[np.ndarray]) -> "CostModel":
        """Time `genomes` for real and fit the line (least squares, slope kept positive)."""
        plain = timer.plain_seconds()
        seconds = [timer.seconds(g) for g in genomes]
        ops = costs.of(np.stack(genomes))
        slope, intercept = np.polyfit(ops, seconds, 1) if len(genomes) > 1 else (seconds[0] / ops[0], 0.0)
        if slope <= 0:  # degenerate calibration: a proportional model through the mean
            slope, intercept = float(np.mean(seconds) / np.mean(ops)), 0.0
        return cls(costs, float(intercept), float(slope), plain, list(genomes), seconds)

    def validate(self, timer: StaticTimer, genomes: Sequence[np.ndarray]) -> dict[str, Any]:
        """Real timings of `genomes` against the predictions: Spearman's rank correlation and
        the median relative error."""
        measured = np.asarray([timer.seconds(g) for g in genomes])
        predicted = self.seconds(np.stack(genomes))
        return {
            "count": len(genomes),
            "spearman": spearman(predicted, measured),
            "median_relative_error": float(np.median(np.abs(predicted - measured) / measured)),
            "measured_s": measured.tolist(),
            "predicted_s": predicted.tolist(),
        }
