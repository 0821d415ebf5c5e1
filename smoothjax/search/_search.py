"""The genetic search for the Pareto frontier of run time against error (paper section 5).

`prepare` builds everything a search needs once (nodes, reference outputs, constant
correlations, the population evaluator, the timer and the calibrated cost model); `run` runs the
genetic algorithm (restarts x generations, checkpointed after every generation) and returns the
frontier over every individual ever evaluated, with every frontier point timed for real.
`search` does both.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from typing import Any, Callable, Sequence

import numpy as np

from .. import _api
from .._cost import node_costs
from .._interpreter import NodeInfo
from .._policy import CORRELATIONS, FAMILIES, Policy, write_json_atomic
from . import _checkpoint
from ._cost_model import CostModel, StaticTimer
from ._evaluate import Loss, PopulationEvaluator, rmse, sampled_ground_truth
from ._frontier_timing import (
    RETIME_MARGIN,
    RETIME_NEIGHBOURS,
    RETIME_ROUNDS,
    time_frontier,
    with_known_times,
)
from ._genetic import (
    GeneticConfig,
    Operators,
    calibration_presets,
    genome_key,
    initial_guesses,
    initial_population,
    mixed_genomes,
    next_generation,
)
from ._pareto import frontier_indices, pareto_ranks
from ._progress import Progress

#: Seed of the random mixed programs a cost model is calibrated on (the same for every run).
MIXED_CALIBRATION_SEED = 2018


@dataclasses.dataclass
class FrontierPoint:
    """One program on a frontier: its policy, its time (seconds and relative to no
    antialiasing), its training error, whether the time was measured (not predicted), and a label
    ("msaa8", "gaussian", or the restart and generation that found it).

    !!! Example
        ```python
        point = result.frontier[0]             # result = smoothjax.search.search(...)
        point.relative_time, point.error, point.measured, point.label
        point.policy.save("fastest.json")
        ```
    """

    policy: Policy
    seconds: float
    relative_time: float
    error: float
    measured: bool
    label: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "seconds": self.seconds,
            "relative_time": self.relative_time,
            "error": self.error,
            "measured": self.measured,
            "policy": self.policy.to_json(),
        }


@dataclasses.dataclass
class Setup:
    """Everything a search on one function needs, built once by `prepare`.

    !!! Example
        ```python
        setup = prepare(f, 0.3, (xs,))
        dorn_only = setup.with_families(("none", "dorn"))  # the Dorn-only baseline's evaluator
        setup.errors([uniform_genome(len(setup.nodes), "gaussian")])
        ```
    """

    fun: Callable
    sigma: Any
    argnums: Any
    nodes: list[NodeInfo]
    rho: np.ndarray
    evaluator: PopulationEvaluator
    timer: StaticTimer
    cost_model: CostModel
    families: tuple[str, ...]
    key: Any
    train_args: tuple
    target: Any
    loss: Loss
    devices: Any
    prepare_s: float

    def policy(self, genome: np.ndarray) -> Policy:
        return Policy.from_genome(self.nodes, np.asarray(genome, np.int32), rho=self.rho)

    def with_families(self, families: Sequence[str]) -> "Setup":
        """The same setup whose evaluator only computes `families` (a restricted search, such
        as the Dorn-only baseline: a smaller compiled program)."""
        families = tuple(f for f in FAMILIES if f in families)
        evaluator = PopulationEvaluator(
            self.fun, self.sigma, self.argnums, self.train_args, self.target, self.nodes,
            rho=self.rho, families=families, loss=self.loss, key=self.key, devices=self.devices,
        )
        return dataclasses.replace(self, evaluator=evaluator, families=families)

    def errors(self, genomes: Sequence[np.ndarray]) -> np.ndarray:
        return self.evaluator(np.stack(genomes))


def prepare(
    fun: Callable,
    sigma: Any,
    train_args: Sequence[Any],
    *,
    argnums: int | Sequence[int] = 0,
    target: Any = None,
    time_args: Sequence[Any] | None = None,
    loss: Loss = rmse,
    families: Sequence[str] = FAMILIES,
    key: Any = None,
    cache_dir: str | os.PathLike | None = None,
    ground_truth_samples: int = 1000,
    calibrate_rho: bool = True,
    devices: Sequence[Any] | None = None,
    calibration: Sequence[str] | None = None,
    mixed_calibration: int = 6,
    timing_runs: int = 5,
    frame: Callable[[Callable], Callable[[], Any]] | None = None,
    measured: dict[str, float] | None = None,
    compile_early: bool = False,
) -> Setup:
    """Build a search's evaluator, timer and cost model.

    **Arguments:**

    - `fun`, `sigma`, `argnums`: the function and its smoothing, as for `smoothjax.smooth`.
    - `train_args`: the training inputs (the arguments of `fun`, arrays of training points).
    - `target`: the reference outputs there; None: `ground_truth_samples` Monte Carlo samples.
    - `time_args`: the input on which programs are timed (default `train_args`).
    - `loss`: the training error (`rmse`; `clipped_rmse` for shaders).
    - `families`: the families genes may take.
    - `key`: PRNG key for Monte Carlo nodes.
    - `cache_dir`: where measured timings are cached (JSON).
    - `calibrate_rho`: estimate the constant correlations (D4) from jittered training inputs.
    - `devices`: the devices to shard populations over (default all).
    - `calibration`: the labels of the uniform presets timed to fit the cost model (default
      every allowed family, MSAA 2 to 32 and "gaussian-affine"; `calibration_presets`).
    - `mixed_calibration`: how many random mixed programs (a random gene on every node) are
      timed with them, so that the model can price what mixing costs (`CostModel`).
    - `timing_runs`: timed runs per program (median).
    - `frame`: how programs are run for timing (see `StaticTimer`; default: jitted on
      `time_args`).
    - `measured`: seconds already measured on the timing frame, by initial-guess label
      ("plain" for the unsmoothed program, "msaa8", "gaussian", ...): those programs are not
      timed again (the benchmark has just timed no AA and MSAA on the same frame). Give them
      as the timer records times: each program's time relative to the unsmoothed program's
      (timed alternately) times the "plain" seconds.
    - `compile_early`: compile the population program in a thread while the calibration
      programs compile (none is timed until it is done), for a caller that runs the search
      next (`search` does): on bricks_ripples it took about 6% off the preparation and first
      population. Off by default, since a process that never evaluates a population would
      still wait for that compilation when it exits.

    **Returns:** a `Setup`.

    !!! Example
        ```python
        f = lambda x: jnp.where(jnp.sin(3.0 * x) > 0, 1.0, 0.0)
        setup = prepare(f, 0.3, (jnp.linspace(-2.0, 2.0, 256),), cache_dir="timings")
        len(setup.nodes), setup.cost_model.plain_seconds
        ```
    """
    start = time.perf_counter()
    train_args = tuple(train_args)
    time_args = tuple(time_args) if time_args is not None else train_args
    families = tuple(f for f in FAMILIES if f in families)
    nodes = _api.nodes(fun, *train_args, sigma=sigma, argnums=argnums)
    if target is None:
        target = sampled_ground_truth(fun, sigma, argnums, train_args, samples=ground_truth_samples)
    rho = np.zeros(len(nodes), np.float32)
    if calibrate_rho and "constant" in CORRELATIONS:
        subset = tuple(_head(a, 512) for a in train_args)
        base = Policy.from_genome(nodes, np.zeros((len(nodes), 3), np.int32))
        rho = np.asarray(_api.calibrate(fun, base, *subset, sigma=sigma, argnums=argnums,
                                        key=key).rho)
    evaluator = PopulationEvaluator(
        fun, sigma, argnums, train_args, target, nodes, rho=rho, families=families, loss=loss,
        key=key, devices=devices,
    )
    cache_path = None
    if cache_dir is not None:
        cache_path = os.path.join(os.fspath(cache_dir), f"timings-{_api.fingerprint(nodes)}.json")
    timer = StaticTimer(fun, sigma, argnums, time_args, nodes, rho=rho, key=key,
                        cache_path=cache_path, runs=timing_runs, frame=frame)
    guesses, labels, _ = initial_guesses(len(nodes), GeneticConfig(families=families))
    _record_measured(timer, dict(zip(labels, guesses)), measured or {})
    timer.plain_seconds()
    if compile_early:  # the search's first minute on a big scene, beside the calibration's
        timer.time_after(evaluator.compile_in_background(guesses[0]))
    costs = node_costs(fun, *(_head(a, 64) for a in time_args), sigma=sigma, argnums=argnums)
    presets = calibration_presets(len(nodes), families, calibration)
    mixed = mixed_genomes(Operators(nodes, GeneticConfig(families=families)), mixed_calibration,
                          np.random.default_rng(MIXED_CALIBRATION_SEED))
    model = CostModel.calibrate(costs, timer, presets + mixed)
    return Setup(
        fun, sigma, argnums, nodes, rho, evaluator, timer, model, families, key, train_args,
        target, loss, devices, time.perf_counter() - start,
    )


def _record_measured(timer: StaticTimer, guesses: dict[str, np.ndarray],
                     measured: dict[str, float]) -> None:
    unknown = sorted(set(measured) - set(guesses) - {"plain"})
    if unknown:
        raise ValueError(f"measured: no initial guess is labelled {unknown}; "
                         f"the labels are {['plain', *guesses]}")
    for label, seconds in measured.items():
        timer.record(guesses.get(label), seconds)


def _head(a: Any, n: int) -> Any:
    return a[:n] if np.ndim(a) >= 1 else a


@dataclasses.dataclass
class SearchResult:
    """The outcome of a search.

    - `frontier`: `FrontierPoint`s, fastest first, every time measured.
    - `genomes`, `errors`, `predicted_relative`, `labels`: every individual evaluated.
    - `shares`: the share of frontier nodes per family and per correlation mode (the paper's
      Table 2; correlation over the nodes with two random operands).
    - `validation`: the cost model against real timings (Spearman's rank correlation), if run.
    - `elapsed_s`, `evaluations`: wall time of `run` and number of population evaluations.
    - `cost_model`: the model that ranked the search's individuals (the setup's, refitted with
      the timed individuals of `GeneticConfig.bred_calibration`).
    - `phases_s`: wall time of the genetic search (`genetic`), the timing of its own
      individuals that the cost model is refitted with (`calibration`, see
      `GeneticConfig.bred_calibration`), the cost model's validation (`validation`) and the
      frontier's real timings (`retime`), the number of programs timed for real in `run`
      (`timed`; cached timings are not counted), and how much of those timings' wall time
      went to warm-up calls, which compile (`warmup`), and to timed runs (`runs`).
    - `retime_rounds`: the programs the frontier timing timed in each of its rounds.

    !!! Example
        ```python
        result = run(setup, GeneticConfig(population=8, generations=3, restarts=1), validate=5)
        [(p.relative_time, p.error) for p in result.frontier], result.validation["spearman"]
        result.save("frontier.json")
        ```
    """

    frontier: list[FrontierPoint]
    genomes: np.ndarray
    errors: np.ndarray
    predicted_relative: np.ndarray
    labels: list[str]
    shares: dict[str, dict[str, float]]
    validation: dict[str, Any] | None
    elapsed_s: float
    evaluations: int
    config: GeneticConfig
    plain_seconds: float
    phases_s: dict[str, float] = dataclasses.field(default_factory=dict)
    cost_model: CostModel | None = None
    retime_rounds: list[int] = dataclasses.field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        return {
            "frontier": [p.as_dict() for p in self.frontier],
            "shares": self.shares,
            "validation": self.validation,
            "elapsed_s": self.elapsed_s,
            "evaluations": self.evaluations,
            "individuals": int(len(self.errors)),
            "config": self.config.as_dict(),
            "plain_seconds": self.plain_seconds,
            "phases_s": self.phases_s,
            "retime_rounds": self.retime_rounds,
        }

    def save(self, path: str | os.PathLike) -> None:
        """The frontier (policies included) and the search statistics as JSON, atomically."""
        write_json_atomic(path, self.summary())


def _config_hash(setup: Setup, config: GeneticConfig) -> str:
    text = json.dumps({"config": config.as_dict(), "program": _api.fingerprint(setup.nodes)},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run(
    setup: Setup,
    config: GeneticConfig | None = None,
    *,
    checkpoint: str | os.PathLike | None = None,
    progress: bool = True,
    validate: int = 0,
    retime: bool = True,
    frontier_step: float = 0.03,
    retime_margin: float = RETIME_MARGIN,
    retime_neighbours: int = RETIME_NEIGHBOURS,
    stop_after: int | None = None,
) -> SearchResult:
    """Run the genetic search.

    **Arguments:**

    - `setup`: from `prepare` (or `Setup.with_families`).
    - `config`: a `GeneticConfig` (default: population 40, 20 generations, 3 restarts); its
      `families` are intersected with the setup's.
    - `checkpoint`: an npz path written after every generation; a run with the same setup and
      config resumes from it and ends with the same frontier as an uninterrupted run.
    - `progress`: print a progress bar on stderr.
    - `validate`: time this many random evaluated individuals for real (none of those the
      cost model was fitted to) and report the cost model's rank correlation.
    - `retime`: time every frontier point for real: the frontier's unmeasured members are
      timed until it has none (at most `RETIME_ROUNDS` rounds; candidates still unmeasured
      after them are left out).
    - `frontier_step`: the returned frontier is thinned to points whose errors are at least
      this fraction apart (the fastest of each band, and the most accurate point), so that
      near-duplicates are neither timed nor rendered (0: the whole frontier).
    - `retime_margin`: while the frontier is timed, an unmeasured candidate's predicted time
      counts this fraction longer (the cost model's typical error; `time_frontier`), so that
      fewer candidates the model underprices are timed only to fall off the frontier.
    - `retime_neighbours`: and it is corrected by the real-to-predicted ratio of this many
      timed programs with the nearest genomes (0: not corrected).
    - `stop_after`: stop after this many population evaluations (for tests of resumption).

    **Returns:** a `SearchResult`.

    !!! Example
        ```python
        config = GeneticConfig(population=8, generations=3, restarts=1)
        result = run(setup, config, checkpoint="search.npz", validate=5)  # rerun: resumes
        dorn = run(setup.with_families(("none", "dorn")), config)
        dominates([(p.relative_time, p.error) for p in result.frontier],
                  [(p.relative_time, p.error) for p in dorn.frontier])
        ```
    """
    config = config or GeneticConfig()
    config = dataclasses.replace(config, families=tuple(f for f in config.families
                                                        if f in setup.families))
    start = time.perf_counter()
    ops = Operators(setup.nodes, config)
    state = _resume(checkpoint, setup, config)
    model = _bred_model(setup, state["bred"])
    calibration_s, timed_before = 0.0, setup.timer.measured
    warmup_before, runs_before = setup.timer.warmup_s, setup.timer.runs_s
    total = config.restarts * config.generations
    bar = Progress(total, label="search", enabled=progress)
    evaluations = 0
    # Every error known so far: elites and repeated genomes are looked up, not re-evaluated
    # (an individual's error is a deterministic function of its genome).
    known = dict(zip(map(genome_key, state["genomes"]), state["errors"]))
    while state["restart"] < config.restarts:
        rng = state["rng"]
        if state["population"] is None:
            state["population"] = initial_population(ops, rng, state["seen"])
        population = state["population"]
        errors = _errors(setup, population, known)
        evaluations += 1
        r, g = state["restart"], state["generation"]
        state["genomes"].extend(population)
        state["errors"].extend(errors.tolist())
        state["labels"].extend(_labels(population, ops, r, g))
        if config.bred_calibration and (r, g) == (0, min(config.calibration_generation,
                                                         config.generations - 1)):
            t0 = time.perf_counter()
            state["bred"] = _time_bred(setup, state["genomes"], config)
            model = _bred_model(setup, state["bred"])
            calibration_s += time.perf_counter() - t0
        times = model.relative(np.stack(population))
        state["generation"] += 1
        if state["generation"] >= config.generations:
            state["restart"] += 1
            state["generation"] = 0
            state["population"] = None
            state["rng"] = np.random.default_rng(config.seed + state["restart"])
        else:
            ranks = pareto_ranks(times, errors, rng)
            state["population"] = next_generation(population, ranks, ops, rng, state["seen"])
        if checkpoint is not None:
            _save(checkpoint, setup, config, state)
        done = r * config.generations + g + 1
        all_errors = np.asarray(state["errors"])
        front = frontier_indices(model.relative(np.stack(state["genomes"])), all_errors)
        bar.update(done, restart=f"{r + 1}/{config.restarts}", best=f"{np.nanmin(all_errors):.4f}",
                   frontier=len(front))
        if stop_after is not None and evaluations >= stop_after:
            bar.close()
            raise SearchInterrupted(evaluations)
    bar.close()
    genetic_end = time.perf_counter()
    genomes = np.stack(state["genomes"])
    errors = np.asarray(state["errors"])
    labels = state["labels"]
    validation = None
    if validate:  # the model that guided the search, against real timings of other programs
        pool = _not_fitted(model, genomes)
        picks = np.random.default_rng(config.seed + 1000).choice(
            pool, size=min(validate, len(pool)), replace=False)
        validation = model.validate(setup.timer, [genomes[i] for i in picks])
    validation_end = time.perf_counter()
    frontier, rounds = _final_frontier(setup, model, genomes, errors, labels, retime, validation,
                                       frontier_step, retime_margin, retime_neighbours)
    end = time.perf_counter()
    phases = {"genetic": genetic_end - start - calibration_s, "calibration": calibration_s,
              "validation": validation_end - genetic_end, "retime": end - validation_end,
              "timed": setup.timer.measured - timed_before,
              "warmup": setup.timer.warmup_s - warmup_before,
              "runs": setup.timer.runs_s - runs_before}
    return SearchResult(
        frontier=frontier,
        genomes=genomes,
        errors=errors,
        predicted_relative=model.relative(genomes),
        labels=labels,
        shares=shares(setup.nodes, [p.policy for p in frontier]),
        validation=validation,
        elapsed_s=end - start,
        evaluations=evaluations,
        config=config,
        plain_seconds=model.plain_seconds,
        phases_s=phases,
        cost_model=model,
        retime_rounds=rounds,
    )


def _time_bred(setup: Setup, genomes: Sequence[np.ndarray], config: GeneticConfig
               ) -> tuple[list[np.ndarray], list[float]]:
    """Real times of `config.bred_calibration` distinct individuals drawn from `genomes`
    (those the cost model was not fitted to), for `_bred_model`."""
    distinct: dict[bytes, np.ndarray] = {}
    for i in _not_fitted(setup.cost_model, genomes):
        distinct.setdefault(genome_key(genomes[i]), np.asarray(genomes[i]))
    pool = list(distinct.values())
    count = min(config.bred_calibration, len(pool))
    picks = [pool[i] for i in
             np.random.default_rng(config.seed + 2000).choice(len(pool), count, replace=False)]
    return picks, setup.timer.seconds_many(picks)


def _not_fitted(model: CostModel, genomes: Sequence[np.ndarray]) -> list[int]:
    """Indices of the `genomes` that `model` was not fitted to."""
    fitted = {genome_key(g) for g in model.fit_genomes}
    return [i for i, g in enumerate(genomes) if genome_key(g) not in fitted]


def _bred_model(setup: Setup, bred: tuple[list[np.ndarray], list[float]]) -> CostModel:
    """The setup's cost model refitted with the search's own timed individuals (none yet:
    the setup's model)."""
    genomes, seconds = bred
    return setup.cost_model.refit(genomes, seconds) if len(genomes) else setup.cost_model


def _errors(setup: Setup, population: list[np.ndarray], known: dict) -> np.ndarray:
    """Training errors of a population, evaluating only the genomes not in `known` (updated)."""
    keys = [genome_key(g) for g in population]
    new = {k: g for k, g in zip(keys, population) if k not in known}
    if new:
        known.update(zip(new, setup.errors(list(new.values())).tolist()))
    return np.asarray([known[k] for k in keys], np.float64)


class SearchInterrupted(RuntimeError):
    """Raised by `run(..., stop_after=k)` after k evaluations (tests of resumption).

    !!! Example
        ```python
        try:
            run(setup, config, checkpoint="search.npz", stop_after=1)
        except SearchInterrupted:
            result = run(setup, config, checkpoint="search.npz")  # resumes from generation 1
        ```
    """


def _labels(population, ops: Operators, restart: int, generation: int) -> list[str]:
    guesses = {genome_key(g): label for g, label in zip(ops.guesses, ops.guess_labels)}
    return [guesses.get(genome_key(p), f"r{restart}g{generation}") for p in population]


def _final_frontier(setup: Setup, model: CostModel, genomes, errors, labels, retime: bool,
                    validation: dict | None = None, step: float = 0.0, margin: float = 0.0,
                    neighbours: int = 0) -> tuple[list[FrontierPoint], list[int]]:
    """The frontier over every distinct individual: with `retime`, only of programs timed for
    real (`time_frontier`: rounds of timing the frontier's unmeasured members, the cost model
    refitted to every real time in between); without, of the guiding model's predictions where
    the validation measured no time. Returns the frontier and the programs timed each round."""
    unique: dict[bytes, int] = {}
    for i, g in enumerate(genomes):
        unique.setdefault(genome_key(g), i)
    index = np.asarray(sorted(unique.values()))
    timed = (validation["genomes"], validation["measured_s"]) if validation else ((), ())
    rounds: list[int] = []
    if retime:
        timing = time_frontier(model, genomes[index], errors[index], setup.timer.seconds_many,
                               timed=timed, step=step, rounds=RETIME_ROUNDS, margin=margin,
                               neighbours=neighbours)
        seconds, measured, rounds = timing.seconds, timing.measured, timing.rounds
        front = timing.frontier(errors[index], step)
    else:
        seconds, measured = with_known_times(genomes[index], model.seconds(genomes[index]), timed)
        front = frontier_indices(seconds, errors[index], step)
    points = [FrontierPoint(
        policy=setup.policy(genomes[index[i]]),
        seconds=float(seconds[i]),
        relative_time=float(seconds[i] / model.plain_seconds),
        error=float(errors[index[i]]),
        measured=bool(measured[i]),
        label=labels[index[i]],
    ) for i in front]
    return points, rounds


def shares(nodes: Sequence[NodeInfo], policies: Sequence[Policy]) -> dict[str, dict[str, float]]:
    """Table 2: the share of nodes per family (after the fallback for families a node does not
    support) and of two-operand nodes per correlation mode, over `policies`.

    !!! Example
        ```python
        shares(setup.nodes, [p.policy for p in result.frontier])["families"]["gaussian"]
        ```
    """
    fam_counts = dict.fromkeys(FAMILIES, 0)
    corr_counts = dict.fromkeys(CORRELATIONS, 0)
    for policy in policies:
        genome = np.asarray(policy.genome)
        for node in nodes:
            family = FAMILIES[int(genome[node.index, 0])]
            family = family if family in node.families else "gaussian"
            fam_counts[family] += 1
            if node.random_operands == 2 and family not in ("mc", "none"):
                corr_counts[CORRELATIONS[int(genome[node.index, 1])]] += 1
    def normalise(counts):
        total = sum(counts.values())
        return {k: (v / total if total else 0.0) for k, v in counts.items()}
    return {"families": normalise(fam_counts), "correlations": normalise(corr_counts)}


def _fresh_state(config: GeneticConfig) -> dict[str, Any]:
    return {
        "restart": 0, "generation": 0, "population": None,
        "rng": np.random.default_rng(config.seed), "seen": set(),
        "genomes": [], "errors": [], "labels": [], "bred": ([], []),
    }


def _save(path, setup: Setup, config: GeneticConfig, state: dict) -> None:
    meta = {
        "config_hash": _config_hash(setup, config),
        "restart": state["restart"],
        "generation": state["generation"],
        "rng": state["rng"].bit_generator.state,
        "labels": state["labels"],
        "has_population": state["population"] is not None,
    }
    n = len(setup.nodes)
    arrays = {
        "genomes": np.asarray(state["genomes"], np.int32).reshape(-1, n, 3),
        "errors": np.asarray(state["errors"], np.float64),
        "population": np.asarray(state["population"] if state["population"] is not None
                                 else np.zeros((0, n, 3)), np.int32),
        "bred_genomes": np.asarray(state["bred"][0], np.int32).reshape(-1, n, 3),
        "bred_seconds": np.asarray(state["bred"][1], np.float64),
    }
    _checkpoint.save(path, meta, **arrays)


def _resume(path, setup: Setup, config: GeneticConfig) -> dict[str, Any]:
    state = _fresh_state(config)
    loaded = _checkpoint.load(path) if path is not None else None
    if loaded is None:
        return state
    meta, arrays = loaded
    if meta.get("config_hash") != _config_hash(setup, config):
        return state  # another search: start afresh (the file is overwritten)
    rng = np.random.default_rng()
    rng.bit_generator.state = meta["rng"]
    genomes = [g for g in arrays["genomes"]]
    population = [p for p in arrays["population"]] if meta["has_population"] else None
    seen = {genome_key(g) for g in genomes} | {genome_key(p) for p in (population or [])}
    state.update(
        restart=meta["restart"], generation=meta["generation"], population=population, rng=rng,
        seen=seen, genomes=genomes, errors=list(arrays["errors"]), labels=list(meta["labels"]),
        bred=(list(arrays["bred_genomes"]), arrays["bred_seconds"].tolist()),
    )
    return state


def search(
    fun: Callable,
    sigma: Any,
    train_args: Sequence[Any],
    *,
    config: GeneticConfig | None = None,
    checkpoint: str | os.PathLike | None = None,
    progress: bool = True,
    validate: int = 0,
    **prepare_kwargs: Any,
) -> SearchResult:
    """Search per-node approximations of `fun`'s smoothed program for the Pareto frontier of
    run time against error (`prepare` then `run`; see both for the arguments).

    !!! Example
        ```python
        result = smoothjax.search.search(f, 0.5, (xs,), config=GeneticConfig(population=8,
                                         generations=3, restarts=1))
        for point in result.frontier:
            print(point.relative_time, point.error, point.policy.describe())
        ```
    """
    setup = prepare(fun, sigma, train_args, **{"compile_early": True, **prepare_kwargs})
    return run(setup, config, checkpoint=checkpoint, progress=progress, validate=validate)



