"""One scene of the benchmark: ground truth, no AA, MSAA, and the frontiers of ours and of the
Dorn-only baseline, every frontier point rendered whole, scored against the ground truth and
timed against no AA in the same run."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

import smoothjax
from smoothjax.quality import (
    adjust_variance,
    adjustable_nodes,
    contains_monte_carlo,
    denoised_variants,
)
from smoothjax.render import (
    SIGMA_PX,
    default_block_rows,
    l2_error,
    pixel_grid,
    render_ground_truth,
    render_planar,
    time_render,
    training_set,
    write_exr,
)
from smoothjax._files import write_json_atomic
from smoothjax.scenes import get_scene
from smoothjax.search import SearchInterrupted, clipped_rmse, prepare, run

from ._budget import Budget
from ._compare import (
    closest_in_time,
    choose_within,
    dominates,
    lowest_error,
    msaa_error_at,
    msaa_time_for,
    pareto,
)

MSAA_COUNTS = (2, 4, 8, 16, 32)
KEY = jax.random.PRNGKey(0)
#: How much faster than XLA:CPU's fusion emitters its loop emitters must run a scene's uniform
#: Gaussian program for the search's programs to be compiled with them: the fusion emitters
#: win on every other scene, Monte Carlo programs included, so the loop emitters must win
#: clearly (checkerboard_bumps: 2.9x at stride 10, `python -m benchmarks.probe_emitters
#: checkerboard_bumps --stride 10`; 5.2x on the whole frame in its benchmark record).
LOOP_EMITTER_MARGIN = 2.0
#: The shown variant of ours is the fastest point within the time budget whose error is within
#: this fraction of the lowest error there: a program several times slower for a fraction of a
#: percent less error is not the one a user would take (bricks' record of 1fa43c51b4be4e3d
#: showed r2g19+va at 8.63x no AA, L2 0.02141, over a point at 2.24x, L2 0.02153).
CHOICE_ERROR_TOLERANCE = 0.01


@dataclasses.dataclass
class Variant:
    """One rendered program: its label, time relative to no AA (and milliseconds), full-image
    L2 error, training error where known, and its policy (JSON) where it has one."""

    method: str
    label: str
    relative_time: float
    ms: float
    error: float
    training_error: float | None = None
    policy: dict | None = None
    note: str = ""

    @property
    def point(self) -> tuple[float, float]:
        return (self.relative_time, self.error)


def chosen_emitters(ratios: dict[str, float]) -> str:
    """"loop" where the loop emitters ran the Gaussian program `LOOP_EMITTER_MARGIN` times
    faster than the fusion emitters (`ratios`: each one's time relative to no AA; no "loop":
    this XLA lacks the option), else "fusion".

    !!! Example
        ```python
        chosen_emitters({"fusion": 17.9, "loop": 6.2})  # 'loop'
        ```
    """
    loop = ratios.get("loop", float("inf"))
    return "loop" if ratios["fusion"] > LOOP_EMITTER_MARGIN * loop else "fusion"


def program_key(policy: smoothjax.Policy) -> str:
    """A key shared by the policies that compute the same program: a genome with one gene on
    every node (no constant correlation, no variance adjustment) is the uniform preset of that
    gene (the search's "msaa32" guess is the benchmark's MSAA 32)."""
    genome = policy.genome
    if (genome is not None and policy.std_scale is None and np.all(genome == genome[0])
            and smoothjax.CORRELATIONS[int(genome[0, 1])] != "constant"):
        policy = smoothjax.Policy(uniform=tuple(int(v) for v in genome[0]))
    return json.dumps(policy.to_json(), sort_keys=True)


def _stack(planes) -> np.ndarray:
    return np.stack([np.asarray(p, np.float32) for p in planes], axis=-1)


class SceneBench:
    """The renders and timings of one scene at one size, all relative to the no-AA render timed
    alternately with each of them (D13)."""

    def __init__(self, name: str, width: int, height: int, budget: Budget, out: Path,
                 log: Callable[[str], None]):
        self.scene = get_scene(name, width=width, height=height)
        self.name, self.width, self.height = name, width, height
        self.budget, self.out, self.log = budget, out, log
        self.fn = self.scene.fn
        # No AA as the smoothed programs evaluate the shader's exact parts (the same values):
        # the shader as written can pay a library call per remainder that none of them pays.
        self.plain_call = self.frame(smoothjax.unsmoothed(self.fn))
        self.images: dict[str, np.ndarray] = {}
        # One measurement per program: the same policy on two frontiers (the uniform "none" of
        # ours and of Dorn-only, an MSAA guess on ours) must not be told apart by timing noise.
        self._by_policy: dict[str, tuple[np.ndarray, float, float]] = {}
        self.timer = None  # the search's StaticTimer, once prepared (its programs are reused)
        # XLA options of the search's programs (ours and Dorn-only's; `choose_emitters`); no AA
        # and MSAA keep XLA's defaults
        self.search_options: dict[str, Any] = {}

    def frame(self, fn: Callable, samples: int = 1, block_stride: int = 1,
              options: dict[str, Any] | None = None) -> Callable[[], Any]:
        w, h = self.width, self.height
        sigma = SIGMA_PX if samples > 1 else 0.0
        return lambda: render_planar(fn, w, h, samples=samples, sigma=sigma,
                                     block_stride=block_stride, compiler_options=options)

    def search_frame(self, fn: Callable, block_stride: int = 1) -> Callable[[], Any]:
        """`frame` of a program of the search (compiled with `search_options`)."""
        return self.frame(fn, block_stride=block_stride, options=self.search_options)

    def choose_emitters(self, stride: int, cache: Path) -> dict[str, Any]:
        """Time the uniform Gaussian program compiled with XLA:CPU's fusion emitters (its
        default) and with its loop emitters, relative to no AA, on the search's frame; the
        search's programs use the loop emitters where they run it `LOOP_EMITTER_MARGIN` times
        faster. Cached in `cache` (a resumed run keeps its choice). Returns the record."""
        path = cache / f"{self.name}-{self.width}x{self.height}-stride{stride}-emitters.json"
        if path.exists():
            with open(path) as f:
                record = json.load(f)
        else:
            start = time.perf_counter()
            program = smoothjax.smooth(self.fn, SIGMA_PX, argnums=(0, 1), policy="gaussian",
                                       key=KEY)
            plain = self.frame(smoothjax.unsmoothed(self.fn), block_stride=stride)
            ratios = {}
            for label, options in (("fusion", None), ("loop", smoothjax.LOOP_EMITTERS)):
                if options and not smoothjax.compiler_options_supported(options):
                    continue  # a JAX whose XLA lacks the option: its default only
                call = self.frame(program, block_stride=stride, options=options)
                ratios[label] = float(time_render(call, label=label, baseline=plain,
                                                  runs=self.budget.timing_runs).ratio)
            record = {"gaussian_relative_time": ratios, "chosen": chosen_emitters(ratios),
                      "seconds": time.perf_counter() - start}
            write_json_atomic(path, record)
        self.search_options = dict(smoothjax.LOOP_EMITTERS) if record["chosen"] == "loop" else {}
        return record

    def timed(self, call: Callable[[], Any], label: str) -> tuple[np.ndarray, float, float]:
        timing = time_render(call, label=label, runs=self.budget.timing_runs,
                             baseline=self.plain_call)
        return _stack(call()), float(timing.ratio), timing.median_ms

    def smoothed(self, policy: smoothjax.Policy) -> Callable:
        timer = self.timer
        if (timer is not None and policy.genome is not None and policy.std_scale is None
                and policy.node_paths == tuple(n.path for n in timer.nodes)
                and np.array_equal(policy.rho, timer.rho)):
            return timer.program(policy.genome)  # the search timed it: reuse its compilation
        return smoothjax.smooth(self.fn, SIGMA_PX, argnums=(0, 1), policy=policy, key=KEY)

    def variant(self, method: str, label: str, call: Callable[[], Any], gt: np.ndarray,
                policy: smoothjax.Policy | None = None, training_error: float | None = None,
                note: str = "") -> Variant:
        key = None if policy is None else program_key(policy)
        measured = self._by_policy.get(key) if key is not None else None
        if measured is None:
            measured = self.timed(call, label)
            if key is not None:
                self._by_policy[key] = measured
        image, ratio, ms = measured
        self.images[f"{method}:{label}"] = image
        return Variant(method, label, ratio, ms, l2_error(image, gt), training_error,
                       policy.to_json() if policy is not None else None, note)


def search_stride(noaa_ms: float, budget: Budget, blocks: int) -> int:
    """The block stride the search times programs at: 1 for a scene whose no AA takes at most
    `budget.search_frame_ms`, else the smallest stride at which no AA takes at most
    `budget.strided_frame_ms` (estimated as the whole frame's time over the stride), at most
    `blocks` (one block of rows).

    !!! Example
        ```python
        search_stride(103.0, BUDGETS["paper"], 40)  # 9: bricks' 103 ms frame, timed on 5 blocks
        ```
    """
    if budget.search_frame_ms is None or noaa_ms <= budget.search_frame_ms:
        return 1
    return int(min(blocks, np.ceil(noaa_ms / budget.strided_frame_ms)))


def search_cache_folder(name: str, width: int, height: int, stride: int,
                        loop_emitters: bool) -> str:
    """The folder of a scene's search cache (timings, checkpoints): one per frame size, block
    stride and code generator, since their timings are of different programs."""
    return (f"{name}-{width}x{height}" + (f"-stride{stride}" if stride > 1 else "")
            + ("-loop-emitters" if loop_emitters else ""))


def _search_setup(bench: SceneBench, ts, cache: Path, measured: list[Variant], stride: int, *,
                  compile_early: bool):
    """`prepare` for the scene's search; `compile_early` where a search will evaluate a
    population next (not when it resumes from a finished checkpoint)."""
    train = (jnp.asarray(ts.x), jnp.asarray(ts.y), jnp.asarray(ts.t))
    target = tuple(jnp.asarray(ts.ground_truth[:, c]) for c in range(3))
    gx, gy = pixel_grid(bench.width, bench.height)
    return prepare(
        bench.fn, (SIGMA_PX, SIGMA_PX), train, argnums=(0, 1), target=target,
        loss=clipped_rmse, time_args=(gx, gy, jnp.zeros_like(gx)), key=KEY,
        cache_dir=cache / search_cache_folder(bench.name, bench.width, bench.height, stride,
                                              bool(bench.search_options)),
        timing_runs=bench.budget.timing_runs,
        frame=lambda fn: bench.search_frame(fn, block_stride=stride),
        calibration=bench.budget.calibration, mixed_calibration=bench.budget.mixed_calibration,
        # no AA and MSAA were just timed on this frame (when the search times whole frames):
        # the cost model's calibration reuses them, as the timer records times (relative to no
        # AA's, timed alternately with it, times no AA's); MSAA only if it was compiled as the
        # search's programs are
        measured=(_as_timer_records(measured if not bench.search_options else measured[:1])
                  if stride == 1 else None),
        compile_early=compile_early,
    )


def _as_timer_records(measured: list[Variant]) -> dict[str, float]:
    """`prepare(measured=...)` of no AA (first) and the other variants: no AA's milliseconds,
    and each other variant's time relative to it times those (as the timer records times)."""
    noaa, *others = measured
    return {"plain": noaa.ms / 1e3} | {v.label: v.relative_time * noaa.ms / 1e3 for v in others}


def _frontier_variants(bench: SceneBench, result, method: str, gt, extra=()) -> list[Variant]:
    """Every point of the search's frontier, and the uniform programs in `extra` (the cheapest
    ones, which a noisy cost model can push off the training frontier), rendered and timed."""
    points = list(result.frontier)
    labels = {p.label for p in points}
    points += [p for p in extra if p.label not in labels]
    out = []
    for point in points:
        call = bench.search_frame(bench.smoothed(point.policy))
        out.append(bench.variant(method, point.label, call, gt, point.policy, point.error,
                                 point.policy.describe()))
    return out


def _uniform_points(setup, result, families) -> list:
    """FrontierPoint-like records of the uniform initial guesses of `families` (their training
    errors from the search)."""
    from smoothjax.search import FrontierPoint

    out = []
    for family in families:
        hits = [i for i, label in enumerate(result.labels) if label == family]
        if hits:
            genome = result.genomes[hits[0]]
            out.append(FrontierPoint(setup.policy(genome), 0.0, 0.0, float(result.errors[hits[0]]),
                                     False, family))
    return out


def _improvements(bench: SceneBench, ours: list[Variant], ts, gt, stats: dict) -> list[Variant]:
    """Variance adjustment (D10) of the most accurate frontier points, and denoised variants
    (D11) of those with Monte Carlo nodes."""
    budget, extra = bench.budget, []
    by_error = sorted(ours, key=lambda v: v.error)
    adjusted = []
    # A point whose smoothed nodes all feed only variance-blind ones (a step of a no-AA
    # program, say) has nothing to adjust: the next most accurate point takes its place.
    adjustable = [v for v in by_error
                  if adjustable_nodes(bench.timer.nodes, smoothjax.Policy.from_json(v.policy))]
    for v in adjustable[: budget.adjust]:
        policy = smoothjax.Policy.from_json(v.policy)
        start = time.perf_counter()
        new_policy, info = adjust_variance(bench.fn, policy, ts.x, ts.y, ts.t, ts.ground_truth,
                                           max_steps=budget.adjust_steps, key=KEY)
        seconds = time.perf_counter() - start
        call = bench.search_frame(bench.smoothed(new_policy))
        nv = bench.variant("ours", v.label + "+va", call, gt, new_policy, info.error_after,
                           v.note + " + variance adjustment")
        adjusted.append({
            "label": v.label, "training_before": info.error_before,
            "training_after": info.error_after, "image_before": v.error, "image_after": nv.error,
            "groups": len(info.groups), "steps": info.num_steps, "seconds": seconds,
        })
        extra.append(nv)
    stats["variance_adjustment"] = adjusted
    denoised = []
    mc = [v for v in by_error if contains_monte_carlo(smoothjax.Policy.from_json(v.policy))]
    for v in mc[: budget.denoise]:
        call = bench.search_frame(bench.smoothed(smoothjax.Policy.from_json(v.policy)))
        # A denoised variant no more accurate than v is dominated by v: it is not timed.
        for d in denoised_variants(call, budget.denoise_hs, reference=gt, time_below=v.error,
                                   baseline=bench.plain_call, runs=budget.timing_runs):
            ratio = None
            if d.timing is not None:
                ratio, label = float(d.timing.ratio), f"{v.label}+nlm{d.h:g}"
                bench.images[f"ours:{label}"] = d.image  # it may be the variant shown
                extra.append(Variant("ours", label, ratio, d.timing.median_ms, float(d.error),
                                     None, v.policy, v.note + f" + denoise h={d.h:g}"))
            denoised.append({"label": v.label, "h": d.h, "relative_time": ratio,
                             "error": d.error, "before": v.error})
    stats["denoised"] = denoised
    return extra


def run_scene(name: str, width: int, height: int, budget: Budget, out: Path, *,
              time_budget: float, log: Callable[[str], None]) -> dict[str, Any]:
    """Benchmark one scene; returns the JSON-ready record (also written by the caller)."""
    start = time.perf_counter()
    bench = SceneBench(name, width, height, budget, out, log)
    cache = out / "cache"
    log("ground truth (1000 samples, cached)")
    gt = render_ground_truth(bench.scene)
    ts = training_set(bench.scene, n_points=budget.training_points)

    log("no AA and MSAA")
    noaa = bench.variant("no AA", "no AA", bench.plain_call, gt)
    # MSAA is the whole program at n jittered positions per pixel, vectorised over the samples:
    # the transform's uniform Monte Carlo policy, so that MSAA and ours run equally optimised
    # code (the renderer's sample loop is up to 4x slower on XLA:CPU).
    msaa = [bench.variant("msaa", f"msaa{n}", bench.frame(bench.smoothed(p)), gt, p)
            for n in MSAA_COUNTS for p in [smoothjax.Policy.preset(f"msaa{n}")]]

    stride = search_stride(noaa.ms, budget, -(-height // default_block_rows(width, height)))
    log("search: preparing (nodes, correlations, evaluator, cost model)"
        + (f"; programs timed on one block of rows in {stride}" if stride > 1 else ""))

    def checkpoint(method: str) -> Path:
        return cache / f"{name}-{width}x{height}-{method}.npz"

    resumed = checkpoint("ours").exists()  # then its time is not measured end to end
    emitters = bench.choose_emitters(stride, cache)
    if bench.search_options:
        log("search: programs compiled with XLA's loop emitters (uniform Gaussian "
            + ", ".join(f"{k} {v:.1f}x" for k, v in emitters["gaussian_relative_time"].items())
            + " no AA)")
    setup = _search_setup(bench, ts, cache, [noaa, *msaa], stride, compile_early=not resumed)
    bench.timer = setup.timer
    searches = {}
    for method, families, config in (("ours", setup.families, budget.search),
                                     ("dorn", ("none", "dorn"), budget.dorn_search)):
        this = setup if method == "ours" else setup.with_families(families)
        log(f"search: {method} ({config.population} x {config.generations} x {config.restarts})")
        t0 = time.perf_counter()
        result = run(this, config, checkpoint=checkpoint(method),
                     validate=budget.validate if method == "ours" else 0)
        searches[method] = (result, time.perf_counter() - t0)

    log("rendering and timing the frontiers")
    # The cheap uniform programs of both searches are in ours' space too (uniform dorn is an
    # initial guess of ours): rendered with ours' frontier, a Dorn-only point that only noise
    # kept off ours' training frontier is not lost to the comparison.
    ours = _frontier_variants(bench, searches["ours"][0], "ours", gt,
                              _uniform_points(setup, searches["ours"][0],
                                              ("none", "delta", "dorn")))
    dorn = _frontier_variants(bench, searches["dorn"][0], "dorn", gt,
                              _uniform_points(setup, searches["dorn"][0], ("none", "dorn")))
    stats: dict[str, Any] = {}
    log("variance adjustment and denoising")
    ours += _improvements(bench, ours, ts, gt, stats)

    ours_front = [ours[i] for i in pareto([v.point for v in ours])]
    dorn_front = [dorn[i] for i in pareto([v.point for v in dorn])]
    msaa_points = [noaa.point] + [v.point for v in msaa]
    chosen = ours_front[choose_within([v.point for v in ours_front], time_budget,
                                      CHOICE_ERROR_TOLERANCE)]
    msaa_pick = msaa[closest_in_time([v.point for v in msaa], chosen.relative_time)]
    dorn_pick = dorn_front[lowest_error([v.point for v in dorn_front])]
    err_at, err_extrap = msaa_error_at(msaa_points, chosen.relative_time)
    t_for, t_extrap = msaa_time_for(msaa_points, chosen.error)
    best_ratio = min(v.error / msaa_error_at(msaa_points, v.relative_time)[0] for v in ours_front)

    _write_images(bench, out, gt, noaa, chosen, dorn_pick, msaa_pick)
    result = searches["ours"][0]
    return {
        "scene": name, "width": width, "height": height, "budget": budget.name,
        "nodes": len(setup.nodes), "time_budget": time_budget,
        "choice_error_tolerance": CHOICE_ERROR_TOLERANCE,
        "no_aa": dataclasses.asdict(noaa), "msaa": [dataclasses.asdict(v) for v in msaa],
        "ours": [dataclasses.asdict(v) for v in ours_front],
        "ours_all": [dataclasses.asdict(v) for v in ours],
        "dorn": [dataclasses.asdict(v) for v in dorn_front],
        "chosen": {"ours": dataclasses.asdict(chosen), "dorn": dataclasses.asdict(dorn_pick),
                   "msaa": dataclasses.asdict(msaa_pick)},
        "comparison": {
            "msaa_error_at_our_time": err_at, "msaa_error_extrapolated": err_extrap,
            "ours_over_msaa_error": chosen.error / err_at,
            "best_ours_over_msaa_error": best_ratio,
            "msaa_time_for_our_error": t_for, "msaa_time_extrapolated": t_extrap,
            "msaa_time_over_ours": t_for / chosen.relative_time,
            "dominates_dorn": dominates([v.point for v in ours_front],
                                        [v.point for v in dorn_front]),
        },
        "search": {
            # the emitters' choice is part of the preparation
            "prepare_s": setup.prepare_s + emitters["seconds"], "ours_s": searches["ours"][1],
            "block_stride": stride, "emitters": emitters,
            # of all the searches' real timings (preparation's, ours', Dorn-only's)
            "timer_s": {"warmup": setup.timer.warmup_s, "runs": setup.timer.runs_s},
            "dorn_s": searches["dorn"][1], "resumed": resumed, "evaluations": result.evaluations,
            "individuals": int(len(result.errors)), "shares": result.shares,
            "phases_s": result.phases_s, "retime_rounds": result.retime_rounds,
            "cost_model": result.validation and {
                k: result.validation[k] for k in ("count", "weighting", "spearman",
                                                  "median_relative_error", "measured_s",
                                                  "predicted_s")},
            "training_frontier": [p.as_dict() | {"policy": None} for p in result.frontier],
        },
        **stats,
        "seconds": time.perf_counter() - start,
    }


def _write_images(bench: SceneBench, out: Path, gt, noaa, ours, dorn, msaa) -> None:
    """EXR of each chosen render (git-ignored) and the paper-style comparison row (PNG)."""
    from smoothjax.render import comparison_panels, image_grid

    folder = out / "exr" / bench.name
    write_exr(folder / "ground_truth.exr", gt)
    picks = [("no AA", noaa), ("ours", ours), ("Dorn et al.", dorn), ("MSAA", msaa)]
    renders = []
    for title, v in picks:
        image = bench.images[f"{v.method}:{v.label}"]
        write_exr(folder / f"{v.method.replace(' ', '_')}.exr", image)
        caption = title if v.method == "no AA" else f"{title} ({v.label.split('+')[0]})"
        renders.append((caption, image, v.ms))
    panels = comparison_panels(gt, renders, baseline_ms=noaa.ms)
    image_grid(out / "images" / f"{bench.name}.png", panels, title=bench.name,
               panel_width_in=2.4, dpi=90)


def load_record(path: Path, budget: Budget, width: int, height: int) -> dict | None:
    """A finished scene's record, if it was made with this budget and size."""
    if not path.exists():
        return None
    with open(path) as f:
        record = json.load(f)
    if (record.get("budget") != budget.name
            or (record.get("width"), record.get("height")) != (width, height)):
        return None
    return record


__all__ = ["SceneBench", "Variant", "load_record", "run_scene", "SearchInterrupted"]
