"""Run time of a static smoothed program: measured for real (cached), and predicted by a cost
model calibrated on those measurements.

Compiling every individual of a search is too slow (seconds each), so each individual's time is
predicted from `smoothjax.node_costs` (priced operations per node and family) by a least-squares
line fitted to real timings of a few calibration programs; its rank correlation with real
timings is what `validate` reports. Every point of a final frontier is timed for real.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import functools
import hashlib
import json
import math
import os
import pathlib
import statistics
import time
from typing import Any, Callable, Sequence

import jax
import numpy as np
import scipy.optimize

from .. import _api
from .._cost import NodeCosts
from .._policy import FAMILIES, Policy, write_json_atomic


#: Smoothed programs a `StaticTimer` keeps (with their compilations) for reuse.
KEPT_PROGRAMS = 64

#: A quick program is timed for more than the 5 runs, until its runs add up to this (at most
#: 40 runs): its ratio to no AA spreads less (`benchmarks/probe_timing_noise.py`).
MIN_TIMED_SECONDS = 0.1

#: Programs compiled at once by `StaticTimer.seconds_many` (XLA compiles outside the GIL, but
#: tracing holds it). A small gain on this 2-core CPU: 4 of bricks_ripples' random mixed
#: programs made their first calls in 39.9 s one at a time and 36.6 s two at a time
#: (`python -m benchmarks.probe_compile_threads bricks_ripples 12 4`); the search's own
#: individuals, whose tracing is most of their first call, gain about nothing.
COMPILE_THREADS = min(4, os.cpu_count() or 1)


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties).

    !!! Example
        ```python
        spearman([1, 2, 3], [10, 30, 20])  # 0.5
        ```
    """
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


def spearman_interval(rho: float, count: int, level: float = 0.9) -> tuple[float, float]:
    """A confidence interval for a Spearman rank correlation of `count` pairs: Fisher's z with
    Bonett and Wright's (2000) variance for Spearman, (1 + rho^2 / 2) / (count - 3).

    With the cost model's 30 validation programs a measured 0.88 gives (0.76, 0.94) at 90%:
    which side of 0.9 one scene's model lies is often not settled by its validation.

    **Arguments:**

    - `rho`: the measured rank correlation, in [-1, 1].
    - `count`: the number of pairs it was measured on (at least 4).
    - `level`: the interval's two-sided coverage, in (0, 1).

    **Returns:** the lower and upper ends.

    !!! Example
        ```python
        spearman_interval(0.88, 30)  # (0.763..., 0.941...)
        ```
    """
    if count < 4 or not -1 <= rho <= 1 or not 0 < level < 1:
        raise ValueError(f"spearman_interval needs count >= 4, rho in [-1, 1] and level in "
                         f"(0, 1); got count={count}, rho={rho}, level={level}")
    if abs(rho) == 1:
        return float(rho), float(rho)
    half = (statistics.NormalDist().inv_cdf(0.5 + level / 2)
            * math.sqrt((1 + rho * rho / 2) / (count - 3)))
    z = math.atanh(rho)
    return math.tanh(z - half), math.tanh(z + half)


def source_fingerprint(files: dict[str, bytes]) -> str:
    """The fingerprint of smoothjax source files (path relative to the package -> contents)
    that cached timings are keyed by."""
    digest = hashlib.sha256()
    for path in sorted(files, key=pathlib.PurePosixPath):
        digest.update(path.encode() + files[path])
    return digest.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _source_fingerprint() -> str:
    """This smoothjax's fingerprint: a cached timing is only valid for the code that was timed
    (a change to any rule changes the compiled programs)."""
    root = pathlib.Path(__file__).resolve().parent.parent
    return source_fingerprint({p.relative_to(root).as_posix(): p.read_bytes()
                               for p in root.rglob("*.py")})


def _code_flags() -> str:
    """The XLA_FLAGS that can change a program's compiled code (and so its time): all of them
    but the count of simulated host devices, which only splits the host into more devices."""
    flags = os.environ.get("XLA_FLAGS", "").split()
    return " ".join(f for f in flags if not f.startswith("--xla_force_host_platform_device_count"))


class StaticTimer:
    """Times static smoothed programs on the timing input, with a JSON cache.

    A program is timed alternately with the unsmoothed one, and its time recorded as the
    median of the ratios of their times, multiplied by the unsmoothed program's own time
    (`plain_seconds`, timed once): on a shared machine the speed drifts between measurements
    minutes apart, and the ratio cancels that drift where absolute times would reorder the
    programs. A quick program
    gets more runs (`MIN_TIMED_SECONDS`). On sin_quadratic, repeated timings of one program
    spread by 13% in absolute seconds (5 or 40 runs), 5% as ratios of 5 runs and 2% of 40
    (coefficients of variation, `python -m benchmarks.probe_timing_noise sin_quadratic`).

    **Arguments:**

    - `fun`, `sigma`, `argnums`, `key`: as for `smoothjax.smooth`.
    - `time_args`: the input to time on (for a scene, the whole frame's pixel grid).
    - `nodes`, `rho`: the program's nodes and constant correlations.
    - `cache_path`: a JSON file of measured seconds keyed by program fingerprint, genome, device,
      JAX version and XLA flags (None: no cache).
    - `runs`: timed runs per program (median; at least 5, after a warm-up that compiles).
    - `source`: the `source_fingerprint` of the smoothjax that made the cached timings to use
      (default this one's; another only to read the timings of earlier code).
    - `frame`: how a program is run for timing: `frame(program)` returns a zero-argument call
      (for a shader, `lambda f: lambda: render_planar(f, 480, 320)`: the whole tiled frame, as
      the benchmark's other renders are timed). Default: `jax.jit(program)(*time_args)`.

    !!! Example
        ```python
        nodes = smoothjax.nodes(f, xs, sigma=0.3)
        timer = StaticTimer(f, 0.3, 0, (xs,), nodes, cache_path="timings.json")
        timer.plain_seconds(), timer.seconds(uniform_genome(len(nodes), "gaussian"))
        ```
    """

    def __init__(self, fun, sigma, argnums, time_args, nodes, *, rho=None, key=None,
                 cache_path: str | os.PathLike | None = None, runs: int = 5,
                 frame: Callable[[Callable], Callable[[], Any]] | None = None,
                 source: str | None = None):
        self.fun, self.sigma, self.argnums, self.key = fun, sigma, argnums, key
        self._plain = _api.unsmoothed(fun)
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
        self.context = (f"{_api.fingerprint(self.nodes)}|{dev.platform}:{dev.device_kind}|"
                        f"{jax.__version__}|{source or _source_fingerprint()}|{_code_flags()}")
        self.measured = 0
        # Wall seconds spent measuring: the warm-up calls (each compiles its program) and the
        # timed runs (the program's and the baseline's), for a search's account of its time.
        self.warmup_s = 0.0
        self.runs_s = 0.0
        self._programs: collections.OrderedDict[str, Callable] = collections.OrderedDict()
        self._plain_call: Callable[[], Any] | None = None
        self._warmed: dict[str, Callable[[], Any]] = {}  # compiled by `seconds_many`, not yet timed
        self._background: list[concurrent.futures.Future] = []  # work that no timing may overlap

    def _jitted(self, program: Callable) -> Callable[[], Any]:
        compiled = jax.jit(program)
        return lambda: compiled(*self.time_args)

    def _key(self, genome: np.ndarray | None) -> str:
        body = b"plain" if genome is None else np.ascontiguousarray(genome, np.int32).tobytes()
        return hashlib.sha256(self.context.encode() + body).hexdigest()[:24]

    def cached_seconds(self, genome: np.ndarray | None) -> float | None:
        """The time cached for `genome` (None: the unsmoothed program), or None; times nothing."""
        return self.cache.get(self._key(genome))

    def plain_seconds(self) -> float:
        """The unsmoothed program (no antialiasing) on the timing input, as
        `smoothjax.unsmoothed` evaluates it (with the exact substitutes every smoothed program
        has, so that a library call they avoid does not inflate the baseline)."""
        return self._timed(None, self._plain)

    def seconds(self, genome: np.ndarray) -> float:
        """The static program of `genome` on the timing input (cached; timed if not)."""
        return self._timed(genome, self.program(genome))

    def seconds_many(self, genomes: Sequence[np.ndarray],
                     threads: int = COMPILE_THREADS) -> list[float]:
        """`seconds` of every genome. The programs not timed yet are compiled `threads` at a
        time (each one's warm-up call, in a thread pool) and then timed one after another, so
        that no timing overlaps a compilation.

        !!! Example
            ```python
            timer.seconds_many([uniform_genome(len(nodes), f) for f in ("gaussian", "box")])
            ```
        """
        todo: dict[str, np.ndarray] = {}
        for g in genomes:
            key = self._key(g)
            if key not in self.cache:
                todo.setdefault(key, np.asarray(g, np.int32))
        # Well under KEPT_PROGRAMS, so that none is evicted before it is timed. While work runs
        # in the background (`time_after`), as many as that are compiled beside it first.
        batch = KEPT_PROGRAMS // 2 if self._background else max(1, threads) * 2
        pending = list(todo.values())
        for start in range(0, len(pending), batch):
            chunk = pending[start:start + batch]
            if threads > 1 and len(chunk) > 1:
                self._warm(chunk, threads)
            for g in chunk:
                self.seconds(g)
        return [self.cache[self._key(g)] for g in genomes]

    def time_after(self, work: concurrent.futures.Future) -> None:
        """Time nothing until `work` (a compilation in the background, say) is done: until
        then, `seconds_many` compiles its programs beside it and only then times them.

        !!! Example
            ```python
            timer.plain_seconds()  # timed on a quiet machine first
            timer.time_after(evaluator.compile_in_background(genome))
            timer.seconds_many(calibration_genomes)  # compiles, waits for the evaluator, times
            ```
        """
        self._background.append(work)

    def _wait_for_background(self) -> None:
        concurrent.futures.wait(self._background)  # its errors are its owner's to raise
        self._background.clear()

    def _warm(self, genomes: Sequence[np.ndarray], threads: int) -> None:
        """Compile `genomes`' programs in threads: their first calls, kept for `_timed`."""
        self.plain_seconds()  # timed before any compilation runs beside it
        calls = {self._key(g): self.frame(self.program(g)) for g in genomes}
        start = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda call: jax.block_until_ready(call()), calls.values()))
        self.warmup_s += time.perf_counter() - start
        self._warmed.update(calls)

    def program(self, genome: np.ndarray) -> Callable:
        """The static smoothed program of `genome`. The last `KEPT_PROGRAMS` are kept, so that
        a caller rendering a timed program again (the benchmark, its frontier) reuses its
        compilation instead of compiling it a second time."""
        key = self._key(genome)
        if key in self._programs:
            self._programs.move_to_end(key)
            return self._programs[key]
        policy = Policy.from_genome(self.nodes, np.asarray(genome, np.int32), rho=self.rho)
        smoothed = _api.smooth(self.fun, self.sigma, argnums=self.argnums, policy=policy,
                               key=self.key)
        self._programs[key] = smoothed
        if len(self._programs) > KEPT_PROGRAMS:
            self._programs.popitem(last=False)
        return smoothed

    def record(self, genome: np.ndarray | None, seconds: float) -> None:
        """Take a time measured elsewhere for `genome` (None: the unsmoothed program) on this
        timer's frame, so that the program is not timed again."""
        self.cache[self._key(genome)] = float(seconds)
        if self.cache_path:
            write_json_atomic(self.cache_path, self.cache)

    def _timed(self, genome, program: Callable) -> float:
        from ..render._timing import time_render

        key = self._key(genome)
        if key in self.cache:
            return self.cache[key]
        warmed = self._warmed.pop(key, None)
        self._wait_for_background()
        if genome is None:
            seconds = time_render(self.frame(program), runs=self.runs).median_s
        else:  # relative to the unsmoothed program timed alternately with it (D13)
            plain = self.plain_seconds()
            if self._plain_call is None:
                self._plain_call = self.frame(self._plain)
            timing = time_render(self.frame(program) if warmed is None else warmed, runs=self.runs,
                                 warmup=1 if warmed is None else 0, baseline=self._plain_call,
                                 min_seconds=MIN_TIMED_SECONDS)
            seconds = timing.ratio * plain
            self.warmup_s += timing.first_call_s
            self.runs_s += sum(timing.runs) + sum(timing.baseline_runs or ())
        self.cache[key] = seconds
        self.measured += 1
        if self.cache_path:
            write_json_atomic(self.cache_path, self.cache)
        return seconds


def _regressors(costs: NodeCosts, genomes: Any) -> np.ndarray:
    """A genome's regressors: priced operations per family, then its Monte Carlo group
    boundaries (`NodeCosts.mc_boundaries`), its linearisation's priced operations
    (`NodeCosts.linearisation`) and its priced operations inside while loops
    (`NodeCosts.looped_ops`)."""
    genomes = np.asarray(genomes)
    by_family, looped = costs.family_sums(genomes)
    return np.concatenate([by_family, costs.mc_boundaries(genomes),
                           costs.linearisation(genomes)[..., None], looped[..., None]], axis=-1)


#: Weightings of the cost model's least squares: the power of its measured time that each
#: calibration program's residual is divided by. Relative residuals weigh the quick programs'
#: order as much as the slow ones'; on bricks, whose uniform presets but Monte Carlo's all run
#: within 1.1x no AA, they fitted a model that ranked the search's mixed programs at Spearman
#: 0.04, the square-root weighting at 0.91, absolute residuals at 0.91 (checkerboard_bumps:
#: 0.975, 0.976, 0.947). No weighting is best on every scene, and choosing one per calibration
#: by leave-one-out did no better than relative residuals for all (README), so the model
#: averages the three fits (`AVERAGED`).
RESIDUAL_WEIGHTINGS = {"relative": 1.0, "square root": 0.5, "absolute": 0.0}

#: The cost model's default fit: the mean of the coefficients of the `RESIDUAL_WEIGHTINGS`
#: fits (a linear model, whose predictions are the mean of theirs). Replayed on the 21 scenes'
#: timings of one benchmark run it ranked the search's programs at a mean Spearman of 0.932
#: (16 scenes at 0.9 or more, the lowest 0.858), against 0.916 (16, lowest 0.599) for relative
#: residuals, 0.927 (14, 0.858) for the square root, 0.918 (16, 0.776) for absolute ones and
#: 0.914 (16, 0.599) for the choice by leave-one-out (README).
AVERAGED = "averaged"


#: The factor by which the cost model lets the fitted price of a family's priced operation, or
#: of a linearisation's, differ from the calibration's line through seconds against priced
#: operations: the operation table (`smoothjax.node_costs`) is taken to be right to within it.
#: Unbounded, a family whose nodes the calibration's slow mixed programs hold a few of gets a
#: slope its time there does not pin down: on fire_ripples (`python -m
#: benchmarks.probe_cost_model fire_ripples --programs`) delta's price per operation came out
#: 4.2x the line's (none's 0.40x), the linearisation's 5.6x, and programs of 84 and 85 delta
#: nodes that ran at 1.5x and 1.6x no AA were predicted at 4.3x and 4.6x (bounded: 3.3x, 3.5x).
#: Replayed on two benchmark runs' timings (`python -m benchmarks.probe_cost_model ...
#: --regressors`, README), the bound raised the mean validation
#: Spearman from 0.932 to 0.940 (21 scenes; the lowest 0.858 -> 0.885) and from 0.929 to 0.939
#: (19 scenes; 0.812 -> 0.865); a bound of 2x did about as well (0.936, 0.944), 8x less
#: (0.933, 0.936).
PRICE_LATITUDE = 4.0

#: The most the cost model lets a sample drawn afresh or reduced at a Monte Carlo group's
#: boundary (`NodeCosts.mc_boundaries`) cost, in priced operations at the calibration line's
#: price: a draw is a few operations per sample (random bits, their conversion, a scale and a
#: shift), a reduction to (mean, variance) two or three. Only non-negative, the boundary slopes
#: took up what the family slopes, held within `PRICE_LATITUDE`, could not: on bricks (`python
#: -m benchmarks.probe_cost_model bricks --programs --out benchmarks/results/bounded --commit
#: cc03421`, its "uncapped" model) a reduced sample came out at 66 operations' price, and
#: programs with two Monte Carlo nodes that ran at 1.3x and 1.4x no AA were predicted at 3.7x
#: and 3.6x (capped: 1.9x, 1.9x). Replayed on three runs' timings (README), capped at 8 the
#: validation Spearman reached 0.9 on 7/7, 19/19 and 19/21 scenes (uncapped 6/7, 17/19, 18/21;
#: means 0.954, 0.945, 0.931 against 0.944, 0.939, 0.940).
BOUNDARY_CAP = 8.0


def _nonnegative_fit(design: np.ndarray, seconds: np.ndarray, power: float,
                     lower: np.ndarray | None = None,
                     upper: np.ndarray | None = None) -> np.ndarray:
    """Non-negative least squares of `seconds` on the columns of `design`, each residual divided
    by its time to the `power` (columns scaled to their largest value, so that the solver weighs
    them alike); with `lower` and `upper`, each coefficient is kept within its bounds instead."""
    a, b, scale = weighted_system(design, seconds, power)
    if lower is None:
        return scipy.optimize.nnls(a, b)[0] / scale
    bounded = scipy.optimize.lsq_linear(a, b, bounds=(lower * scale, upper * scale), method="bvls")
    return bounded.x / scale


def weighted_system(design: np.ndarray, seconds: np.ndarray, power: float,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(matrix, right-hand side, column scales) of `_nonnegative_fit`'s least squares: each row
    divided by its time to the `power`, each column by its largest value (the solution of the
    scaled system divided by the scales is the fit's)."""
    scale = np.maximum(design.max(axis=0), 1e-300)
    weight = seconds ** -power
    return design / scale * weight[:, None], seconds * weight, scale


def _fit_in(design: np.ndarray, seconds: np.ndarray, weighting: str,
            lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> np.ndarray:
    """`_nonnegative_fit`'s coefficients in a `RESIDUAL_WEIGHTINGS` entry, or for `AVERAGED`
    the mean of all of theirs."""
    powers = (RESIDUAL_WEIGHTINGS.values() if weighting == AVERAGED
              else [RESIDUAL_WEIGHTINGS[weighting]])
    return np.mean([_nonnegative_fit(design, seconds, power, lower, upper) for power in powers],
                   axis=0)


def priced_bounds(active: Sequence[int], slope: float, latitude: float,
                  boundary_cap: float = BOUNDARY_CAP,
                  ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
    """Bounds on the coefficients of a `_calibration_design` with `active` regressors: the
    family and linearisation slopes within `latitude` of `slope` (they price operations of the
    table), the boundary slopes (seconds per sample) between 0 and `boundary_cap` times
    `slope`, the intercept and the loop slope non-negative; (None, None) for an infinite
    latitude (every coefficient non-negative: `_nonnegative_fit`'s default)."""
    if not np.isfinite(latitude):
        return None, None
    families = len(FAMILIES)
    lower, upper = np.zeros(len(active) + 1), np.full(len(active) + 1, np.inf)
    for j, column in enumerate(active, start=1):
        if column < families or column == families + 2:
            lower[j], upper[j] = slope / latitude, slope * latitude
        elif column < families + 2:
            upper[j] = slope * boundary_cap
    return lower, upper


def _calibration_design(costs: NodeCosts, genomes: Any) -> tuple[np.ndarray, list[int]]:
    """The cost model's least-squares design for calibration `genomes`: a column of ones and
    the `_regressors` some genome has (returned with their indices)."""
    x = _regressors(costs, np.stack(genomes))
    active = [f for f in range(x.shape[1]) if np.any(x[:, f] > 0)]
    return np.column_stack([np.ones(len(x))] + [x[:, f] for f in active]), active


def _fit_regressors(costs: NodeCosts, genomes, seconds, fallback_slope: float,
                    weighting: str = AVERAGED, latitude: float = PRICE_LATITUDE,
                    boundary_cap: float = BOUNDARY_CAP):
    """Non-negative least squares of seconds on [1, every regressor some calibration genome
    has], in `weighting` (`_fit_in`), the family and linearisation slopes kept within
    `latitude` of `fallback_slope` and the boundary slopes below `boundary_cap` times it
    (`priced_bounds`); families and a linearisation without
    operations in any calibration genome get `fallback_slope` (priced operations like any
    others), absent boundaries and loops 0 (their operations are in the families' already,
    once). Returns (intercept, family slopes, boundary slopes, linearisation slope, loop
    slope), or (0, None, None, 0, 0) with fewer calibration points than unknowns."""
    design, active = _calibration_design(costs, genomes)
    families = len(FAMILIES)
    if len(genomes) < len(active) + 1:
        return 0.0, None, None, 0.0, 0.0
    seconds = np.asarray(seconds, float)
    coef = _fit_in(design, seconds, weighting,
                   *priced_bounds(active, fallback_slope, latitude, boundary_cap))
    slopes = np.concatenate([np.full(families, fallback_slope), np.zeros(2), [fallback_slope, 0.0]])
    slopes[active] = coef[1:]
    return (float(coef[0]), slopes[:families], slopes[families:families + 2], float(slopes[-2]),
            float(slopes[-1]))


@dataclasses.dataclass
class CostModel:
    """seconds(genome) = intercept + sum over families f of slope_f * ops_f(genome) + the
    slopes of its Monte Carlo boundaries times their counts + a slope times its linearisation's
    priced operations + a slope times its priced operations inside while loops, fitted to real
    timings; ops_f are the priced operations of the genome's nodes in family f.

    One slope per family corrects the operation prices family by family (a Monte Carlo sample
    and an erfc are not priced right relative to each other by any fixed table); a family the
    calibration did not time gets the slope of one line through all calibration points. The
    boundaries (`NodeCosts.mc_boundaries`: fresh draws and reductions where a Monte Carlo
    group meets other families) are what mixed programs cost beyond their nodes' table
    prices; uniform presets hardly have any, so a calibration that is to fit them includes a
    few mixed programs (`prepare(mixed_calibration=...)`). So does the linearisation
    (`NodeCosts.linearisation`): one affine correlation makes a program carry the unsmoothed
    value and tangents of every node upstream of it, which no uniform preset but delta's pays
    for, and delta's only where its variances are read (on zigzag, 23 gaussian nodes, most of
    them with affine correlations, and 2 none nodes ran at 4.9x no AA, all-gaussian without
    correlation at 2.0x). A while loop's body is priced once though it runs once per trip
    (`NodeCosts.looped_ops`), so its operations get a slope of their own: the uniform presets
    fit it, since each family puts a different share of the program in loops (on the Gabor
    scenes, the noise's impulse loops: priced once, they are most of the time of every
    program that samples the noise). The family and linearisation slopes stay within
    `latitude` (`PRICE_LATITUDE`) of the line's: each prices the table's operations, which
    a calibration dominated by slow programs may not pin down for a family they hold little of;
    and a boundary's sample costs at most `boundary_cap` (`BOUNDARY_CAP`) operations at the
    line's price, so that the boundaries do not take up what those bounds hold back.

    - `costs`: the per-node, per-family operation table.
    - `intercept`, `slope`: the line through all calibration points (seconds against priced
      operations); `family_slopes`, `boundary_slopes`, `lin_slope`, `loop_slope`,
      `family_intercept`: the fit per family, boundary, linearisation and loop operations (None:
      `slope` for every family and no boundary, linearisation or loop term); `weighting`: the
      `RESIDUAL_WEIGHTINGS` entry the fit was made in, or `AVERAGED`; `latitude`: the bound's
      factor (inf: slopes only kept non-negative); `boundary_cap`: the most a boundary's
      sample costs, in priced operations at the line's price (with a finite latitude).
    - `plain_seconds`: the no-antialiasing program's measured time (times are reported relative
      to it).
    - `fit_genomes`, `fit_seconds`: the calibration measurements.

    !!! Example
        ```python
        model = setup.cost_model                       # setup = prepare(...)
        model.relative(np.stack([uniform_genome(len(setup.nodes), "dorn")]))  # predicted time / no AA
        model.validate(setup.timer, genomes)["spearman"]  # against real timings
        ```
    """

    costs: NodeCosts
    intercept: float
    slope: float
    plain_seconds: float
    fit_genomes: list = dataclasses.field(default_factory=list)
    fit_seconds: list = dataclasses.field(default_factory=list)
    family_slopes: np.ndarray | None = None
    family_intercept: float = 0.0
    boundary_slopes: np.ndarray | None = None
    lin_slope: float = 0.0
    loop_slope: float = 0.0
    weighting: str = AVERAGED
    latitude: float = PRICE_LATITUDE
    boundary_cap: float = BOUNDARY_CAP

    def seconds(self, genomes: Any) -> np.ndarray:
        if self.family_slopes is None:
            return np.maximum(self.intercept + self.slope * self.costs.of(genomes), 1e-6)
        slopes = np.concatenate([self.family_slopes, self.boundary_slopes,
                                 [self.lin_slope, self.loop_slope]])
        return np.maximum(self.family_intercept + _regressors(self.costs, genomes) @ slopes, 1e-6)

    def relative(self, genomes: Any) -> np.ndarray:
        return self.seconds(genomes) / self.plain_seconds

    @classmethod
    def calibrate(cls, costs: NodeCosts, timer: StaticTimer,
                  genomes: Sequence[np.ndarray]) -> "CostModel":
        """Time `genomes` for real and `fit` the model to those times."""
        plain = timer.plain_seconds()
        return cls.fit(costs, plain, genomes, timer.seconds_many(genomes))

    @classmethod
    def fit(cls, costs: NodeCosts, plain_seconds: float, genomes: Sequence[np.ndarray],
            seconds: Sequence[float], weighting: str = AVERAGED,
            latitude: float = PRICE_LATITUDE,
            boundary_cap: float = BOUNDARY_CAP) -> "CostModel":
        """The model fitted to measured `seconds` of `genomes` (no timing): the global line
        (least squares, slope kept positive) and the per-family and boundary slopes, in the
        residual `weighting` (a `RESIDUAL_WEIGHTINGS` key, or `AVERAGED`: the mean of their
        fits), the priced slopes within `latitude` of the line's and the boundary slopes at most
        `boundary_cap` times it (`priced_bounds`; an infinite latitude bounds neither)."""
        if not latitude >= 1:
            raise ValueError(f"CostModel.fit: latitude must be at least 1 (a factor of the "
                             f"line's slope), got {latitude!r}")
        if not boundary_cap > 0:
            raise ValueError(f"CostModel.fit: boundary_cap must be positive (priced operations "
                             f"per sample), got {boundary_cap!r}")
        if weighting != AVERAGED and weighting not in RESIDUAL_WEIGHTINGS:
            raise ValueError(f"CostModel.fit: unknown residual weighting {weighting!r}; the "
                             f"weightings are {[*RESIDUAL_WEIGHTINGS, AVERAGED]}")
        seconds = [float(x) for x in seconds]
        ops = costs.of(np.stack(genomes))
        slope, intercept = (np.polyfit(ops, seconds, 1) if len(genomes) > 1
                            else (seconds[0] / ops[0], 0.0))
        if slope <= 0:  # degenerate calibration: a proportional model through the mean
            slope, intercept = float(np.mean(seconds) / np.mean(ops)), 0.0
        family_intercept, family_slopes, boundary_slopes, lin_slope, loop_slope = (
            _fit_regressors(costs, genomes, seconds, slope, weighting, latitude, boundary_cap))
        return cls(costs, float(intercept), float(slope), plain_seconds, list(genomes), seconds,
                   family_slopes, family_intercept, boundary_slopes, lin_slope, loop_slope,
                   weighting, latitude, boundary_cap)

    def refit(self, genomes: Sequence[np.ndarray], seconds: Sequence[float]) -> "CostModel":
        """The model fitted to its calibration plus more measured genomes (for example the
        frontier's, as they are timed)."""
        return self.fit(self.costs, self.plain_seconds, list(self.fit_genomes) + list(genomes),
                        list(self.fit_seconds) + list(seconds), self.weighting, self.latitude,
                        self.boundary_cap)

    def validate(self, timer: StaticTimer, genomes: Sequence[np.ndarray]) -> dict[str, Any]:
        """Real timings of `genomes` against the predictions: Spearman's rank correlation (with
        its 90% `spearman_interval`, for 4 or more genomes) and the median relative error."""
        measured = np.asarray(timer.seconds_many(genomes))
        predicted = self.seconds(np.stack(genomes))
        rho = spearman(predicted, measured)
        return {
            "count": len(genomes),
            "weighting": self.weighting,
            "spearman": rho,
            "spearman_interval": spearman_interval(rho, len(genomes)) if len(genomes) > 3 else None,
            "median_relative_error": float(np.median(np.abs(predicted - measured) / measured)),
            "measured_s": measured.tolist(),
            "predicted_s": predicted.tolist(),
            "genomes": [np.asarray(g).tolist() for g in genomes],
        }
