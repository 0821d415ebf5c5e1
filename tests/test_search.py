"""The genetic search: operators, Pareto tools, determinism, resumption after kill -9, sharding
over simulated devices, the cost model."""

import dataclasses
import inspect
import json
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import smoothjax
from smoothjax.search import (
    GeneticConfig,
    SearchInterrupted,
    dominates,
    frontier_indices,
    pareto_ranks,
    run,
    shares,
    spearman,
    spearman_interval,
)
from smoothjax.search._genetic import (
    Operators,
    genome_key,
    initial_population,
    next_generation,
    uniform_genome,
)

sys.path.insert(0, str(Path(__file__).parent))
import search_job  # noqa: E402

JOB = Path(__file__).parent / "search_job.py"
ROOT = Path(__file__).parent.parent


def test_frontier_and_ranks():
    times = [1.0, 2.0, 3.0, 2.5, 1.0, 4.0]
    errors = [0.5, 0.6, 0.1, 0.2, 0.7, np.nan]
    assert frontier_indices(times, errors) == [0, 3, 2]
    ranks = pareto_ranks(times, errors, np.random.default_rng(0))
    assert np.all(np.floor(ranks[[0, 2, 3]]) == 0) and np.floor(ranks[5]) > 0
    assert np.floor(ranks[1]) == 1 and np.floor(ranks[4]) == 1
    assert dominates([(1, 0.1)], [(1, 0.2), (3, 0.1)]) and not dominates([(2, 0.1)], [(1, 0.2)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_thinned_frontier_keeps_the_fastest_of_each_error_band(seed):
    """Thinned with step s: a subset of the frontier that starts with its fastest point and
    ends with its most accurate, whose consecutive errors fall by more than s, and in which
    every dropped frontier point is within s of the error of a faster kept point."""
    rng = np.random.default_rng(seed)
    times, errors = rng.uniform(1, 30, 400), rng.uniform(0.01, 0.2, 400)
    full = frontier_indices(times, errors)
    thin = frontier_indices(times, errors, step=0.1)
    assert set(thin) <= set(full) and thin[0] == full[0] and thin[-1] == full[-1]
    kept = errors[thin]
    assert np.all(kept[1:-1] < 0.9 * kept[:-2])
    for i in set(full) - set(thin):
        faster = [j for j in thin if times[j] <= times[i]]
        assert errors[faster[-1]] * 0.9 <= errors[i]
    assert frontier_indices(times, errors, step=0.0) == full
    with pytest.raises(ValueError, match="step"):
        frontier_indices(times, errors, step=1.0)


def test_spearman_matches_scipy():
    rng = np.random.default_rng(0)
    a = rng.normal(size=50)
    b = a + rng.normal(size=50) * 0.5
    b[:5] = b[5]  # ties
    assert spearman(a, b) == pytest.approx(stats.spearmanr(a, b).statistic, abs=1e-12)


@pytest.mark.parametrize("rank_correlation, count, level", [(0.9, 30, 0.9), (0.5, 30, 0.9),
                                                             (0.9, 100, 0.8)])
def test_spearman_interval_covers_the_population_correlation(rank_correlation, count, level):
    """Coverage against bivariate normal samples, whose population Spearman correlation is
    (6 / pi) asin(r / 2) for Pearson's r: 2000 draws, so the Monte Carlo sd of the coverage is
    under 0.01 and 0.025 is 2.5 to 4 of them."""
    pearson = 2 * np.sin(np.pi * rank_correlation / 6)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(2000):
        x = rng.standard_normal(count)
        y = pearson * x + np.sqrt(1 - pearson**2) * rng.standard_normal(count)
        low, high = spearman_interval(spearman(x, y), count, level)
        assert -1 < low < high < 1
        hits += low <= rank_correlation <= high
    assert hits / 2000 == pytest.approx(level, abs=0.025)


@pytest.mark.parametrize("rho, count, level", [(0.9, 3, 0.9), (1.2, 30, 0.9), (0.9, 30, 1.0)])
def test_spearman_interval_rejects_what_it_cannot_bound(rho, count, level):
    with pytest.raises(ValueError, match="count >= 4, rho in \\[-1, 1\\] and level"):
        spearman_interval(rho, count, level)


def test_spearman_interval_of_a_perfect_ranking_is_a_point():
    assert spearman_interval(1.0, 30) == (1.0, 1.0)
    low, high = spearman_interval(0.88, 30)
    assert (round(low, 3), round(high, 3)) == (0.763, 0.941)  # the docstring's example


@pytest.fixture(scope="module")
def shader_nodes():
    return smoothjax.nodes(search_job.shader, *search_job.TRAIN, sigma=0.3)


def test_operators_are_deterministic_and_valid(shader_nodes):
    config = GeneticConfig(population=12)
    ops = Operators(shader_nodes, config)

    def generations(seed):
        rng = np.random.default_rng(seed)
        seen: set = set()
        pops = [initial_population(ops, rng, seen)]
        for _ in range(3):
            ranks = pareto_ranks(rng.random(12), rng.random(12), rng)
            pops.append(next_generation(pops[-1], ranks, ops, rng, seen))
        return pops

    first, again, other = generations(1), generations(1), generations(2)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(np.stack(a), np.stack(b))
    assert any(not np.array_equal(np.stack(a), np.stack(b)) for a, b in zip(first[1:], other[1:]))
    limits = np.array([len(smoothjax.FAMILIES), len(smoothjax.CORRELATIONS),
                       len(smoothjax.SAMPLE_COUNTS)])
    allowed = {f for n in shader_nodes for f in n.families}
    for pop in first:
        genomes = np.stack(pop)
        assert genomes.shape == (12, len(shader_nodes), 3)
        assert np.all(genomes >= 0) and np.all(genomes < limits)
        assert {smoothjax.FAMILIES[f] for f in np.unique(genomes[..., 0])} <= allowed | {"gaussian"}
    # The initial population holds the uniform guesses (each family, MSAA 2..32).
    first_keys = {np.stack(first[0])[i].tobytes() for i in range(12)}
    assert any(len(set(map(tuple, g[:, 0:1].tolist()))) == 1 for g in first[0])
    assert len(first_keys) == 12  # no duplicates


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    return search_job.make_setup(tmp_path_factory.mktemp("timings"))


@pytest.fixture(scope="module")
def reference(setup):
    return run(setup, search_job.CONFIG, progress=False, retime=False)


def test_search_finds_a_frontier_better_than_uniform(setup, reference):
    """The (thinned) frontier beats every individual in predicted time and, up to the thinning
    step, in error; it reaches an error no larger than every uniform guess's."""
    errors, times = reference.errors, reference.predicted_relative
    assert len(errors) == (search_job.CONFIG.population * search_job.CONFIG.generations
                           * search_job.CONFIG.restarts)
    front = [(p.seconds, p.error) for p in reference.frontier]
    assert all(a[0] <= b[0] and a[1] > b[1] for a, b in zip(front, front[1:]))
    assert min(e for _, e in front) == pytest.approx(np.nanmin(errors))
    step = inspect.signature(run).parameters["frontier_step"].default
    assert dominates([(p.relative_time, p.error) for p in reference.frontier],
                     list(zip(times.tolist(), (errors / (1 - step)).tolist())))
    uniform = [e for e, label in zip(errors, reference.labels) if not label.startswith("r")]
    assert min(e for _, e in front) <= min(uniform)
    fam = reference.shares["families"]
    assert sum(fam.values()) == pytest.approx(1.0)
    assert shares(setup.nodes, [p.policy for p in reference.frontier]) == reference.shares


def test_search_is_deterministic(setup, reference):
    again = run(setup, search_job.CONFIG, progress=False, retime=False)
    np.testing.assert_array_equal(again.genomes, reference.genomes)
    np.testing.assert_array_equal(again.errors, reference.errors)


def test_each_distinct_genome_is_evaluated_once(setup, reference):
    """Elites and repeated genomes take their known errors: the evaluator sees every distinct
    genome exactly once, and the errors are those of evaluating every individual."""
    seen = []

    def counting(genomes):
        seen.extend(genome_key(g) for g in genomes)
        return setup.evaluator(genomes)

    again = run(dataclasses.replace(setup, evaluator=counting), search_job.CONFIG,
                progress=False, retime=False)
    distinct = {genome_key(g) for g in reference.genomes}
    assert len(seen) == len(set(seen)) == len(distinct) < len(reference.genomes)
    np.testing.assert_array_equal(again.errors, setup.evaluator(again.genomes))


def test_interrupted_search_resumes_to_the_same_frontier(setup, reference, tmp_path):
    checkpoint = tmp_path / "search.npz"
    with pytest.raises(SearchInterrupted):
        run(setup, search_job.CONFIG, checkpoint=checkpoint, progress=False, retime=False,
            stop_after=4)
    assert checkpoint.exists()
    resumed = run(setup, search_job.CONFIG, checkpoint=checkpoint, progress=False, retime=False)
    assert resumed.evaluations == search_job.CONFIG.generations * search_job.CONFIG.restarts - 4
    np.testing.assert_array_equal(resumed.genomes, reference.genomes)
    np.testing.assert_array_equal(resumed.errors, reference.errors)
    assert [p.label for p in resumed.frontier] == [p.label for p in reference.frontier]


def _job(args, env=None, **kw):
    full_env = dict(os.environ, PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu", **(env or {}))
    return subprocess.Popen([sys.executable, str(JOB), *map(str, args)], env=full_env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _finish(proc, timeout=600):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err.decode()[-3000:]


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """An uninterrupted search in its own process, on one device: (result JSON, timing cache).
    The other runs share its timing cache, so their cost models (fitted to cached timings) are
    the same and any difference comes from the search itself."""
    folder = tmp_path_factory.mktemp("straight")
    out = folder / "straight.json"
    _finish(_job([out, folder / "unused.npz", folder / "cache"]))
    return json.loads(out.read_text()), folder / "cache"


@pytest.mark.slow
def test_kill_9_midway_then_rerun_gives_the_same_frontier(straight, tmp_path):
    a, cache = straight
    checkpoint = tmp_path / "killed.npz"
    proc = _job([tmp_path / "never.json", checkpoint, cache, 1.0])
    deadline = time.time() + 300
    while not checkpoint.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(1.5)  # one or two generations past the first checkpoint
    assert proc.poll() is None, "the job finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert not (tmp_path / "never.json").exists()
    resumed = tmp_path / "resumed.json"
    _finish(_job([resumed, checkpoint, cache]))
    b = json.loads(resumed.read_text())
    assert a["genomes"] == b["genomes"] and a["errors"] == b["errors"]
    assert a["frontier"] == b["frontier"]


@pytest.mark.slow
def test_four_simulated_devices_give_the_same_frontier(straight, tmp_path):
    a, cache = straight
    four = tmp_path / "four.json"
    _finish(_job([four, tmp_path / "b.npz", cache],
                 env={"XLA_FLAGS": os.environ.get("XLA_FLAGS", "")
                      + " --xla_force_host_platform_device_count=4"}))
    b = json.loads(four.read_text())
    assert (a["devices"], b["devices"]) == (1, 4)
    assert a["genomes"] == b["genomes"]
    np.testing.assert_allclose(a["errors"], b["errors"], rtol=1e-6)
    assert [f[:2] for f in a["frontier"]] == [f[:2] for f in b["frontier"]]


def test_cost_model_ranks_real_timings(setup, reference):
    """The calibrated cost model against real timings of random evaluated individuals: the rank
    correlation is reported (a weak sanity bound is asserted; the benchmark reports the value)."""
    picks = np.random.default_rng(0).choice(len(reference.genomes), size=6, replace=False)
    check = setup.cost_model.validate(setup.timer, [reference.genomes[i] for i in picks])
    assert check["count"] == 6 and -1.0 <= check["spearman"] <= 1.0
    low, high = check["spearman_interval"]
    assert low <= check["spearman"] <= high
    assert all(s > 0 for s in check["measured_s"])
    # The fitted line is increasing in priced operations.
    assert setup.cost_model.slope > 0
    # Measured times are cached: asking again measures nothing and gives the same numbers.
    before = setup.timer.measured
    again = [setup.timer.seconds(reference.genomes[i]) for i in picks]
    assert setup.timer.measured == before and again == check["measured_s"]


def test_cost_model_fits_one_slope_per_family():
    """Timings that are linear in each family's operations with different slopes (as when the
    operation prices are off for one family) are fitted exactly, mixtures included; a family the
    calibration never timed gets the slope of the line through all points."""
    from smoothjax._cost import NodeCosts
    from smoothjax.search import CostModel

    fams = smoothjax.FAMILIES
    g, mc, box = fams.index("gaussian"), fams.index("mc"), fams.index("box")
    table = np.ones((3, len(fams), len(smoothjax.SAMPLE_COUNTS)))
    table[:, g, :] = [[10.0], [20.0], [30.0]]
    table[:, mc, :] = np.array([1.0, 2.0, 4.0, 8.0, 16.0]) * 5.0
    costs = NodeCosts(table, 3.0, ())
    slopes = {g: 1.5e-3, mc: 5e-4}  # within `PRICE_LATITUDE` of the line through them

    class Timer:
        def plain_seconds(self):
            return 0.01

        def seconds(self, genome):
            fam, count = genome[:, 0], genome[:, 2]
            ops = table[np.arange(3), fam, count]
            return 0.01 + sum(slopes.get(int(f), 1e-3) * o for f, o in zip(fam, ops))

        def seconds_many(self, genomes):
            return [self.seconds(g) for g in genomes]

    def genome(families, counts):
        return np.array([[f, 0, c] for f, c in zip(families, counts)], np.int32)

    calibration = [genome([g] * 3, [0] * 3), genome([mc] * 3, [1] * 3), genome([mc] * 3, [4] * 3)]
    model = CostModel.calibrate(costs, Timer(), calibration)
    mixed = genome([g, mc, mc], [0, 2, 3])
    assert model.seconds(mixed[None])[0] == pytest.approx(Timer().seconds(mixed), rel=1e-9)
    assert model.family_slopes[box] == pytest.approx(model.slope)


@pytest.mark.parametrize("latitude", [2.0, 4.0, np.inf])
def test_cost_model_keeps_priced_slopes_within_its_latitude(latitude):
    """A family whose priced operations cost far more than the line through the calibration
    says (delta on fire_ripples: 10x none's price per operation, fitted to a few delta nodes in
    slow mixed programs) gets the slope at `latitude` times the line's, the others stay within
    it, and with no bound the fit recovers the slopes; a latitude below 1 is refused."""
    from smoothjax._cost import NodeCosts
    from smoothjax.search import CostModel

    fams = smoothjax.FAMILIES
    g, none, box = fams.index("gaussian"), fams.index("none"), fams.index("box")
    table = np.ones((3, len(fams), len(smoothjax.SAMPLE_COUNTS)))
    table[:, g], table[:, none] = np.array([10.0, 20.0, 30.0])[:, None], 5.0
    costs = NodeCosts(table, 0.0, ())
    slopes = {g: 1e-3, none: 1e-3, box: 2e-2}  # box's operations cost 20x the table's price

    def seconds(genome):
        return 0.01 + sum(slopes[int(f)] * table[n, f, 0] for n, f in enumerate(genome[:, 0]))

    calibration = [np.array([[f, 0, 0] for f in fams_], np.int32)
                   for fams_ in ([g] * 3, [none] * 3, [g, g, box], [none, none, box], [box] * 3)]
    times = [seconds(x) for x in calibration]
    model = CostModel.fit(costs, 0.01, calibration, times, latitude=latitude)
    priced = model.family_slopes[[g, none, box]]
    if np.isfinite(latitude):
        assert np.all(priced <= model.slope * latitude * (1 + 1e-9))
        assert np.all(priced >= model.slope / latitude * (1 - 1e-9))
        assert model.family_slopes[box] == pytest.approx(model.slope * latitude, rel=1e-6)
    else:
        np.testing.assert_allclose(priced, [1e-3, 1e-3, 2e-2], rtol=1e-6)
    assert model.refit([], []).latitude == latitude
    with pytest.raises(ValueError, match="latitude must be at least 1"):
        CostModel.fit(costs, 0.01, calibration, times, latitude=0.5)


def _fan_costs():
    """NodeCosts of e = exp(x); sin(e) * cos(e): nodes exp (0), sin (1) and cos (2) of e, mul
    (3)."""
    import jax.numpy as jnp

    def f(x):
        e = jnp.exp(x)
        return jnp.sin(e) * jnp.cos(e)

    costs = smoothjax.node_costs(f, np.ones(4, np.float32), sigma=0.5)
    assert [(n.primitive, n.inputs) for n in costs.nodes] == [
        ("exp", ()), ("sin", (0,)), ("cos", (0,)), ("mul", (1, 2))]
    return costs


def test_node_costs_price_classes_partition_the_table():
    """`node_costs(price_of=...)` prices what it is told: counting the sines alone, the others
    alone, the tables (and linearisations, correlation surcharges, base) add up to the default
    one's, and the sine node's Gaussian rule has sines while the exp node's has none."""
    import jax.numpy as jnp

    from smoothjax import _cost

    def f(x):
        e = jnp.exp(x)
        return jnp.sin(e) * jnp.cos(e)

    def only(members, inside):
        return lambda name: _cost.table_price(name) if (name in members) == inside else 0.0

    x = np.ones(4, np.float32)
    full = smoothjax.node_costs(f, x, sigma=0.5)
    sines, rest = (smoothjax.node_costs(f, x, sigma=0.5, price_of=only({"sin"}, inside))
                   for inside in (True, False))
    for field in ("table", "lin", "correlated", "base"):
        np.testing.assert_allclose(getattr(sines, field) + getattr(rest, field),
                                   getattr(full, field), rtol=1e-12)
    gaussian = smoothjax.FAMILIES.index("gaussian")
    assert sines.table[1, gaussian, 0] > 0 and sines.table[0, gaussian, 0] == 0
    assert rest.table[0, gaussian, 0] > 0


def _genome(*genes):
    return np.array([[smoothjax.FAMILIES.index(f), 0, c] for f, c in genes], np.int32)


@pytest.mark.parametrize("genes, fresh, reduce", [
    # (family, count index: 1 is 4 samples, 3 is 16) of exp, sin, cos, mul
    ([("mc", 1)] * 4, 4, 4),  # one group (MSAA 4): draws x, reduces the product
    ([("gaussian", 0), ("mc", 1), ("mc", 1), ("mc", 1)], 8, 4),  # sin and cos draw e afresh
    # counts differ at cos
    ([("mc", 1), ("mc", 1), ("mc", 3), ("gaussian", 0)], 4 + 16, 4 + 4 + 16),
    ([("gaussian", 0), ("delta", 0), ("none", 0), ("box", 0)], 0, 0),
])
def test_mc_boundaries_count_draws_and_reductions(genes, fresh, reduce):
    costs = _fan_costs()
    genome = _genome(*genes)
    assert costs.mc_boundaries(genome).tolist() == [fresh, reduce]
    assert costs.mc_boundaries(np.stack([genome, genome])).tolist() == [[fresh, reduce]] * 2


@pytest.mark.parametrize("genes, read", [
    # exp, sin and cos of exp, mul: the program's output (mul) keeps only its mean
    (["delta"] * 4, [False] * 4),  # linearised, the variances are never read: priced as none
    # the Gaussian mean of a product without correlation is the product of the means
    (["gaussian"] * 4, [True, False, False, False]),
    (["delta", "gaussian", "delta", "delta"], [True, False, False, False]),  # sin reads exp's
    (["none", "delta", "delta", "quadrature"], [True, True, True, False]),  # through sin and cos
    (["none", "delta", "delta", "gaussian"], [False] * 4),
])
def test_variance_liveness(genes, read):
    costs = _fan_costs()
    genome = _genome(*[(g, 0) for g in genes])
    assert costs.variance_read(genome).tolist() == read
    assert costs.variance_read(np.stack([genome] * 2)).tolist() == [read] * 2
    # A delta or none node whose variance nobody reads costs what none costs there.
    none = smoothjax.FAMILIES.index("none")
    cheap = [not r and g in ("delta", "none") for g, r in zip(genes, read)]
    priced = [costs.table[i, none, 0] if c else costs.table[i, smoothjax.FAMILIES.index(g), 0]
              for i, (g, c) in enumerate(zip(genes, cheap))]
    assert costs.of(genome) == pytest.approx(costs.base + sum(priced))
    as_none = [c or g == "none" for g, c in zip(genes, cheap)]
    assert costs.by_family(genome)[none] == pytest.approx(
        sum(p for p, n in zip(priced, as_none) if n))


def test_a_flat_node_stops_the_variance():
    """sin(x) > 0 linearised: the comparison passes no variance on, so sin's is not read;
    under the Gaussian rule the comparison reads it."""
    import jax.numpy as jnp

    costs = smoothjax.node_costs(lambda x: jnp.sin(x) > 0, np.ones(4, np.float32), sigma=0.5)
    assert [n.flat for n in costs.nodes] == [False, True]
    assert costs.variance_read(_genome(("delta", 0), ("delta", 0))).tolist() == [False, False]
    assert costs.variance_read(_genome(("delta", 0), ("gaussian", 0))).tolist() == [True, False]


def _seven_nodes(x):
    """exp (0), sin (1), cos (2), mul (3) of sin and cos, floor (4, flat), mul (5) of the floor
    and exp, add (6): binary nodes, a flat one and fan-out."""
    import jax.numpy as jnp

    e = jnp.exp(x)
    p = jnp.sin(e) * jnp.cos(x)
    return jnp.floor(p) * e + p


def _live_linearisations(costs, genome):
    """The reference: the nodes whose linearisation scope keeps priced operations once dead
    code is eliminated from the static program's jaxpr (as XLA eliminates it)."""
    import jax
    from jax._src.interpreters import partial_eval as pe  # dce_jaxpr: no public equivalent

    from smoothjax import _api, _cost

    x = np.linspace(-1.0, 1.0, 8, dtype=np.float32)
    policy = smoothjax.Policy.from_genome(list(costs.nodes), genome,
                                          rho=np.full(len(costs.nodes), 0.5, np.float32))
    prep = _api._Prepared(_seven_nodes, 0.5, 0, (x,), {})

    def run(*leaves):
        outs, _, _ = _api._run(prep, leaves, policy, None, record=True, scope_nodes=True)
        return [o.mean for o in outs]

    jaxpr = jax.make_jaxpr(run)(*prep.flat).jaxpr
    live, _ = pe.dce_jaxpr(jaxpr, [True] * len(jaxpr.outvars))
    priced = {}
    _cost.attribute(live, None, priced)
    return sorted(k[1] for k, v in priced.items() if isinstance(k, tuple) and v > 0)


@pytest.mark.parametrize("seed", range(4))
def test_linearisation_liveness_matches_dead_code_elimination(seed):
    """Which nodes' unsmoothed values and tangents a program pays for (an affine correlation or
    a delta node reading them, through the variances the rules read) is what dead-code
    elimination keeps, on random genes of every family, correlation mode and count."""
    costs = smoothjax.node_costs(_seven_nodes, np.ones(8, np.float32), sigma=0.5)
    assert [(n.primitive, n.inputs) for n in costs.nodes] == [
        ("exp", ()), ("sin", (0,)), ("cos", ()), ("mul", (1, 2)), ("floor", (3,)), ("mul", (0, 4)),
        ("add", (3, 5))]
    rng = np.random.default_rng(seed)
    limits = (len(smoothjax.FAMILIES), len(smoothjax.CORRELATIONS), len(smoothjax.SAMPLE_COUNTS))
    live_counts = []
    for _ in range(12):
        genome = np.stack([rng.integers(k, size=7) for k in limits], axis=-1).astype(np.int32)
        tangents, values = costs.linearised(genome)
        assert (np.flatnonzero(tangents | values).tolist()
                == _live_linearisations(costs, genome)), genome
        live_counts.append(int((tangents | values).sum()))
    assert max(live_counts) > 0  # the draws exercise live linearisations


def test_linearisation_and_correlation_are_priced():
    """sin(x) * x: an affine correlation on the product makes the program carry sin's
    tangents; a linearised program reads none (its output keeps only its mean); a nonzero
    correlation costs the product its covariance; the cost model takes the linearisation's
    slope from timings that charge it."""
    import jax.numpy as jnp

    from smoothjax.search import CostModel

    costs = smoothjax.node_costs(lambda x: jnp.sin(x) * x, np.ones(8, np.float32), sigma=0.5)
    zero, affine = (uniform_genome(2, "gaussian"),
                    uniform_genome(2, "gaussian", correlation="affine"))
    constant = uniform_genome(2, "gaussian", correlation="constant")
    assert costs.linearisation(zero) == 0 and costs.linearisation(uniform_genome(2, "delta")) == 0
    assert costs.linearisation(affine) == pytest.approx(costs.lin[0]) and costs.lin[0] > 0
    assert costs.correlated[0].tolist() == [0, 0, 0] and costs.correlated[1, 1] > 0
    assert costs.of(zero) < costs.of(constant) < costs.of(affine)

    def seconds(genome):
        return float(1e-3 + 2e-5 * costs.by_family(genome).sum()
                     + 7e-5 * costs.linearisation(genome))

    genomes = [uniform_genome(2, f, correlation=c) for f in ("gaussian", "box", "none", "delta")
               for c in ("zero", "affine")]
    model = CostModel.fit(costs, 1e-3, genomes, [seconds(g) for g in genomes])
    assert model.lin_slope == pytest.approx(7e-5, rel=1e-6)


def test_while_loop_operations_are_priced_apart():
    """A node whose plain evaluation runs a while loop (its trip count data-dependent): the
    loop's operations, counted once in the table, are in `looped` too, for the rules that run
    the plain function (Monte Carlo, n times), not for its closed-form rule; the cost model
    fits them a slope of their own from timings that charge them, and a program without
    loops has no loop term."""
    import jax.numpy as jnp
    from jax import lax

    from smoothjax.search import CostModel

    @smoothjax.custom_smooth
    def halved(x):  # halve until below 1e-3: as many trips as the largest |x| needs
        return lax.while_loop(lambda v: jnp.any(jnp.abs(v) > 1e-3), lambda v: v * 0.5, x)

    @halved.defsmooth
    def _(x):
        return smoothjax.Moments(x.mean * 1e-3, x.var * 1e-6)

    costs = smoothjax.node_costs(lambda x: jnp.sin(halved(x)), np.ones(8, np.float32), sigma=0.5)
    fams = smoothjax.FAMILIES
    mc, gaussian = fams.index("mc"), fams.index("gaussian")
    assert [n.primitive for n in costs.nodes][1] == "sin"
    assert costs.looped[1].max() == 0 and costs.looped[0, gaussian].max() == 0
    assert 0 < costs.looped[0, mc, 0] < costs.looped[0, mc, -1] <= costs.table[0, mc, -1]
    genomes = [uniform_genome(2, f) for f in ("gaussian", "box", "none", "delta")]
    genomes += [uniform_genome(2, "mc", n) for n in (2, 8, 32)]
    genomes += [_mixed(("mc", 4), ("gaussian", 0)), _mixed(("gaussian", 0), ("mc", 4)),
                _mixed(("none", 0), ("mc", 2))]

    def seconds(genome):
        return float(1e-3 + 2e-5 * costs.by_family(genome).sum() + 9e-4 * costs.looped_ops(genome))

    model = CostModel.fit(costs, 1e-3, genomes, [seconds(g) for g in genomes])
    assert model.loop_slope == pytest.approx(9e-4, rel=1e-4)
    probe = _mixed(("mc", 3), ("none", 0))
    assert model.seconds(probe[None])[0] == pytest.approx(seconds(probe), rel=1e-4)
    plain = smoothjax.node_costs(lambda x: jnp.sin(x) * x, np.ones(8, np.float32), sigma=0.5)
    assert plain.looped is None and plain.looped_ops(uniform_genome(2, "mc", 32)) == 0


def test_calibration_presets_carry_a_linearisation():
    """The calibration's uniform presets: every family's, MSAA 2 to 32, and the Gaussian rules
    with affine correlations, the one program that carries the linearisation everywhere, so
    that the cost model can fit its slope; a list of labels keeps only those."""
    import jax.numpy as jnp

    from smoothjax.search._genetic import LINEARISATION_PRESET, calibration_presets, initial_guesses

    f = lambda x: jnp.sin(x) * jnp.cos(x) + x * x  # noqa: E731
    costs = smoothjax.node_costs(f, np.linspace(0.0, 1.0, 8, dtype=np.float32), sigma=0.5)
    n = len(costs.nodes)
    guesses, _, _ = initial_guesses(n, GeneticConfig())
    presets = calibration_presets(n, smoothjax.FAMILIES)
    assert len(presets) == len(guesses) + 1
    carried = [float(costs.linearisation(g)) for g in presets]
    assert carried[-1] > 0 and max(carried[:-1]) < carried[-1]
    assert [costs.linearisation(g)
            for g in calibration_presets(n, smoothjax.FAMILIES, ("gaussian",))] == [0]
    assert len(calibration_presets(n, smoothjax.FAMILIES, (LINEARISATION_PRESET,))) == 1
    assert len(calibration_presets(n, ("none", "dorn"))) == 2  # no Gaussian rules: none added


def _mixed(*genes) -> np.ndarray:
    """A genome of (family, count index) genes, correlation zero."""
    return np.array([(smoothjax.FAMILIES.index(f), 0, c) for f, c in genes], np.int32)


def test_a_selection_reads_its_cases_means_only():
    """The Gaussian mean of a selection by a smoothed predicate mixes the cases' means (their
    variances feed its own variance only), so under delta (whose selection falls back to the
    Gaussian rule) no case's variance is read and the cases are priced as `none`; a Gaussian
    sine of the selection reads its variance, and so the cases'."""
    import jax.numpy as jnp

    def select(x):
        return jnp.where(x > 0, jnp.sin(x), jnp.cos(x))

    none = smoothjax.FAMILIES.index("none")
    costs = smoothjax.node_costs(select, np.ones(8, np.float32), sigma=0.5)
    primitives = [n.primitive for n in costs.nodes]
    cases = [primitives.index("sin"), primitives.index("cos")]
    delta = uniform_genome(len(primitives), "delta")
    assert not costs.variance_read(delta)[cases].any()
    family, price = costs._effective(delta)
    assert family[cases].tolist() == [none, none]
    assert price[cases].tolist() == costs.table[cases, none, 0].tolist()
    outer = smoothjax.node_costs(lambda x: jnp.sin(select(x)), np.ones(8, np.float32), sigma=0.5)
    assert outer.variance_read(uniform_genome(len(outer.nodes), "gaussian"))[cases].all()


def test_cost_model_fits_mc_boundaries():
    """Timings that charge each Monte Carlo boundary on top of the family slopes are fitted
    exactly once the calibration has mixed programs (with the boundary slopes uncapped); the
    presets alone cannot tell the two apart and mispredict a mixed program; capped, a boundary
    slope above the cap stays at it."""
    from smoothjax.search import CostModel
    from smoothjax.search._cost_model import BOUNDARY_CAP

    costs = _fan_costs()
    fams = smoothjax.FAMILIES
    true_slopes = np.zeros(len(fams))
    true_slopes[[fams.index("gaussian"), fams.index("mc"), fams.index("box")]] = [2e-4, 1e-4, 3e-4]

    def seconds(genome):
        fresh, reduce = costs.mc_boundaries(genome)
        return float(1e-3 + costs.by_family(genome) @ true_slopes + 4e-3 * fresh + 1e-3 * reduce)

    g, b = ("gaussian", 0), ("box", 0)
    presets = [_genome(*[p] * 4) for p in [g, b, ("mc", 0), ("mc", 2), ("mc", 4)]]
    mixed = [_genome(g, ("mc", 1), ("mc", 1), ("mc", 1)),
             _genome(("mc", 1), ("mc", 1), ("mc", 3), g),
             _genome(b, ("mc", 3), g, ("mc", 0)), _genome(("mc", 2), b, b, g)]
    probe = _genome(("mc", 2), b, ("mc", 1), ("mc", 1))
    calibration = presets + mixed, [seconds(x) for x in presets + mixed]
    model = CostModel.fit(costs, 1e-3, *calibration, boundary_cap=np.inf)
    assert model.seconds(probe[None])[0] == pytest.approx(seconds(probe), rel=1e-6)
    assert model.boundary_slopes.tolist() == pytest.approx([4e-3, 1e-3], rel=1e-6)
    presets_only = CostModel.fit(costs, 1e-3, presets, [seconds(x) for x in presets])
    assert abs(presets_only.seconds(probe[None])[0] / seconds(probe) - 1) > 0.05
    # A sample drawn here costs about 30 of the line's operations: the default cap holds the
    # draws' slope at `BOUNDARY_CAP` operations, and no boundary slope goes past it.
    capped = CostModel.fit(costs, 1e-3, *calibration)
    assert capped.boundary_slopes[0] == pytest.approx(BOUNDARY_CAP * capped.slope, rel=1e-6)
    assert np.all(capped.boundary_slopes <= BOUNDARY_CAP * capped.slope * (1 + 1e-9))
    assert capped.refit([probe], [seconds(probe)]).boundary_cap == BOUNDARY_CAP
    with pytest.raises(ValueError, match="boundary_cap must be positive"):
        CostModel.fit(costs, 1e-3, *calibration, boundary_cap=0.0)


def test_prepare_calibrates_on_mixed_programs(setup):
    """The setup's cost model is fitted to the presets and `mixed_calibration` random mixed
    programs (the same ones every run), all timed for real."""
    from smoothjax.search._genetic import mixed_genomes

    presets = 4  # search_job's calibration
    mixed = setup.cost_model.fit_genomes[presets:]
    assert len(mixed) == search_job.MIXED_CALIBRATION
    again = mixed_genomes(Operators(setup.nodes, GeneticConfig(families=setup.families)),
                          len(mixed),
                          np.random.default_rng(smoothjax.search._search.MIXED_CALIBRATION_SEED))
    assert all(np.array_equal(a, b) for a, b in zip(mixed, again))
    assert all(len(set(g[:, 0].tolist())) > 1
               and np.all(np.asarray(smoothjax.SAMPLE_COUNTS)[g[:, 2]] <= 8)
               for g in mixed)
    assert all(setup.timer.cached_seconds(g) == s
               for g, s in zip(setup.cost_model.fit_genomes, setup.cost_model.fit_seconds))


def test_retimed_frontier_is_all_measured(setup):
    """With retiming, every point of the final frontier has a real time (the model is refitted
    to the measured times between rounds) and the validation reports its genomes."""
    config = GeneticConfig(population=8, generations=2, restarts=1, seed=11)
    cached_before = len(setup.timer.cache)
    result = run(setup, config, progress=False, retime=True, validate=3)
    assert result.frontier and all(p.measured for p in result.frontier)
    assert len(result.validation["genomes"]) == 3
    for p in result.frontier:
        assert p.seconds == setup.timer.seconds(p.policy.genome)
    # The phases add up to the run's wall time; every program timed in the run is counted.
    phases = result.phases_s
    steps = ("genetic", "calibration", "validation", "retime")
    assert sum(phases[k] for k in steps) == pytest.approx(result.elapsed_s)
    assert min(phases[k] for k in steps) >= 0
    # (the retiming can also time candidates that then fall off the frontier)
    assert phases["timed"] == len(setup.timer.cache) - cached_before
    # its rounds are reported: programs timed for the frontier, besides the validation's
    assert sum(result.retime_rounds) <= phases["timed"]
    assert result.summary()["retime_rounds"] == result.retime_rounds


def test_frontier_leaves_out_predicted_times_when_rounds_run_out(setup, monkeypatch):
    """With no retiming round left, the frontier is made of the programs already timed (the
    validation's and the cost model's calibration programs) instead of keeping predicted times."""
    monkeypatch.setattr(smoothjax.search._search, "RETIME_ROUNDS", 0)
    result = run(setup, GeneticConfig(population=8, generations=2, restarts=1, seed=12),
                 progress=False, retime=True, validate=5)
    timed = ([np.asarray(g) for g in result.validation["genomes"]]
             + list(result.cost_model.fit_genomes))
    assert result.frontier and all(p.measured for p in result.frontier)
    assert all(any(np.array_equal(p.policy.genome, g) for g in timed) for p in result.frontier)
    assert all(p.seconds == setup.timer.cached_seconds(p.policy.genome) for p in result.frontier)


def test_search_refits_the_cost_model_on_its_own_individuals(setup, reference):
    """After generation `calibration_generation` of the first restart, `bred_calibration`
    distinct evaluated individuals (not calibration programs) are timed and the model that
    ranks the rest of the search is refitted with them; the validation times other programs."""
    config = search_job.CONFIG
    result = run(setup, config, progress=False, retime=False, validate=5)
    before = len(setup.cost_model.fit_genomes)
    bred = result.cost_model.fit_genomes[before:]
    assert len(bred) == config.bred_calibration == 6
    keys = [genome_key(g) for g in bred]
    fitted = {genome_key(g) for g in setup.cost_model.fit_genomes}
    generation = min(config.calibration_generation, config.generations - 1)
    early = {genome_key(g) for g in reference.genomes[:(generation + 1) * config.population]}
    assert len(set(keys)) == len(keys) and set(keys) <= early and not set(keys) & fitted
    assert result.cost_model.fit_seconds[before:] == [setup.timer.cached_seconds(g) for g in bred]
    validated = {genome_key(np.asarray(g)) for g in result.validation["genomes"]}
    assert not validated & (fitted | set(keys))
    off = run(setup, dataclasses.replace(config, bred_calibration=0), progress=False, retime=False)
    assert off.cost_model is setup.cost_model and off.phases_s["calibration"] < 1.0


def test_a_resumed_search_takes_its_bred_timings_from_the_checkpoint(setup, reference, tmp_path):
    """The individuals timed for the cost model are saved with the checkpoint: a resumed run
    refits the same model without timing anything, even with an empty timing cache."""
    checkpoint = tmp_path / "search.npz"
    with pytest.raises(SearchInterrupted):
        run(setup, search_job.CONFIG, checkpoint=checkpoint, progress=False, retime=False,
            stop_after=4)

    class NoTiming:
        measured, warmup_s, runs_s = 0, 0.0, 0.0

        def seconds(self, genome):
            raise AssertionError("a resumed search timed a program")

        seconds_many = seconds

    resumed = run(dataclasses.replace(setup, timer=NoTiming()), search_job.CONFIG,
                  checkpoint=checkpoint, progress=False, retime=False)
    np.testing.assert_array_equal(resumed.genomes, reference.genomes)
    np.testing.assert_array_equal(resumed.predicted_relative, reference.predicted_relative)


def test_times_measured_elsewhere_are_not_timed_again(setup):
    """`prepare(measured=...)` hands the timer programs already timed on its frame (the
    benchmark's no AA and MSAA); an unknown label is an error that lists the labels."""
    from smoothjax.search._cost_model import StaticTimer
    from smoothjax.search._genetic import initial_guesses
    from smoothjax.search._search import _record_measured

    timer = StaticTimer(search_job.shader, 0.3, 0, search_job.TIME, setup.nodes)
    genomes, labels, _ = initial_guesses(len(setup.nodes),
                                         GeneticConfig(families=search_job.FAMILIES))
    guesses = dict(zip(labels, genomes))
    _record_measured(timer, guesses, {"plain": 0.5, "msaa8": 2.0})
    assert (timer.plain_seconds(), timer.seconds(guesses["msaa8"]), timer.measured) == (0.5, 2.0, 0)
    with pytest.raises(ValueError, match=r"msaa3.*'plain', 'gaussian'"):
        _record_measured(timer, guesses, {"msaa3": 1.0})


def test_timer_records_a_program_relative_to_the_plain_one(setup, monkeypatch):
    """A smoothed program is timed alternately with the unsmoothed one and recorded as the ratio
    of their medians times the unsmoothed program's own time (drift between measurements
    cancels); the unsmoothed program itself is timed alone, once."""
    import smoothjax.render._timing as timing
    from smoothjax.search._cost_model import StaticTimer

    seen = []

    def fake(call, *, runs, baseline=None, **kw):
        seen.append(baseline)
        return types.SimpleNamespace(median_s=0.25 if baseline is None else 9.0,
                                     ratio=None if baseline is None else 3.0,
                                     first_call_s=0.0, runs=(9.0,), baseline_runs=(3.0,))

    monkeypatch.setattr(timing, "time_render", fake)
    timer = StaticTimer(search_job.shader, 0.3, 0, search_job.TIME, setup.nodes)
    genomes = [uniform_genome(len(setup.nodes), f) for f in ("gaussian", "box")]
    assert [timer.seconds(g) for g in genomes] == [0.75, 0.75]
    assert timer.plain_seconds() == 0.25 and timer.measured == 3
    assert seen[0] is None and seen[1] is not None and seen[2] is seen[1]


@pytest.mark.parametrize("threads", [1, 2])
def test_seconds_many_compiles_in_threads_then_times_one_at_a_time(setup, monkeypatch, threads):
    """`seconds_many` times each distinct untimed program once: with threads, their warm-up
    calls (the compilations) run in a pool first and the timing reuses those calls (no second
    warm-up); a cached program is not timed again; the result is in the order asked."""
    import threading

    import jax

    import smoothjax.render._timing as timing
    from smoothjax.search._cost_model import StaticTimer

    made, warmups, timed = [], [], []

    def frame(program):
        compiled = jax.jit(program)

        def call():
            made.append((call, threading.get_ident()))
            return compiled(*search_job.TIME)
        return call

    def fake(call, *, runs, baseline=None, warmup=1, **kw):
        if baseline is None:
            return types.SimpleNamespace(median_s=0.5)
        timed.append(call)
        warmups.append(warmup)
        call()
        return types.SimpleNamespace(ratio=float(len(timed)), first_call_s=0.0, runs=(1.0,),
                                     baseline_runs=(1.0,))

    monkeypatch.setattr(timing, "time_render", fake)
    timer = StaticTimer(search_job.shader, 0.3, 0, search_job.TIME, setup.nodes, frame=frame)
    genomes = [uniform_genome(len(setup.nodes), f) for f in ("gaussian", "box", "tent", "none")]
    first = timer.seconds(genomes[3])
    got = timer.seconds_many([genomes[0], genomes[1], genomes[0], genomes[2], genomes[3]],
                             threads=threads)
    # the fake's ratios count the timings (1 for the first), times the plain program's 0.5 s
    assert first == 0.5 and got == [1.0, 1.5, 1.0, 2.0, 0.5] and timer.measured == 5  # and plain
    assert got[:2] == [timer.seconds(g) for g in genomes[:2]] and timer.measured == 5
    assert warmups == [1] + [0 if threads > 1 else 1] * 3
    warmed = {id(c) for c, ident in made if ident != threading.get_ident()}
    assert (threads > 1) == all(id(c) in warmed for c in timed[1:])


def test_background_compilation_serves_the_first_call(setup):
    """`compile_in_background` compiles the population program in a thread; the calls after
    it reuse that compilation (no second trace) and give the same errors as an evaluator that
    compiled on its first call."""
    from smoothjax.search import PopulationEvaluator, rmse

    traces = []

    def loss(estimate, target):
        traces.append(1)  # runs only while the program is traced
        return rmse(estimate, target)

    evaluator = PopulationEvaluator(search_job.shader, 0.3, 0, setup.train_args, setup.target,
                                    setup.nodes, rho=setup.rho, families=setup.families, loss=loss)
    genomes = np.stack([uniform_genome(len(setup.nodes), f) for f in ("gaussian", "box", "none")])
    compiling = evaluator.compile_in_background(genomes[0])
    assert evaluator.compile_in_background(genomes[1]) is compiling  # one compilation
    compiling.result(timeout=600)
    assert len(traces) == 1
    errors = evaluator(genomes)
    assert len(traces) == 1
    plain = PopulationEvaluator(search_job.shader, 0.3, 0, setup.train_args, setup.target,
                                setup.nodes, rho=setup.rho, families=setup.families)
    np.testing.assert_allclose(errors, plain(genomes), rtol=1e-6)


def test_timer_times_nothing_before_background_work_ends(setup, monkeypatch):
    """With work in the background (`time_after`), `seconds_many` makes every warm-up call
    first and times a program only once that work is done."""
    import concurrent.futures
    import threading

    import jax

    import smoothjax.render._timing as timing
    from smoothjax.search._cost_model import StaticTimer

    events, lock = [], threading.Lock()
    genomes = [uniform_genome(len(setup.nodes), f) for f in ("gaussian", "box", "tent")]
    work = concurrent.futures.Future()
    warmed_all = threading.Event()

    def frame(program):
        compiled = jax.jit(program)

        def call():
            with lock:
                events.append("call")
                if events.count("call") == len(genomes):
                    warmed_all.set()
            return compiled(*search_job.TIME)
        return call

    def fake(call, *, runs, baseline=None, warmup=1, **kw):
        if baseline is None:
            return types.SimpleNamespace(median_s=0.5)
        events.append("timed")
        return types.SimpleNamespace(ratio=2.0, first_call_s=0.0, runs=(1.0,), baseline_runs=(1.0,))

    def finish():  # the background work ends a while after the last warm-up call
        warmed_all.wait(600)
        time.sleep(0.2)
        events.append("done")
        work.set_result(None)

    monkeypatch.setattr(timing, "time_render", fake)
    timer = StaticTimer(search_job.shader, 0.3, 0, search_job.TIME, setup.nodes, frame=frame)
    timer.plain_seconds()
    timer.time_after(work)
    threading.Thread(target=finish, daemon=True).start()
    assert timer.seconds_many(genomes, threads=2) == [1.0] * 3
    assert events == ["call"] * 3 + ["done"] + ["timed"] * 3


@pytest.mark.parametrize("early", [False, True])
def test_prepare_compiles_the_population_program_early_only_when_asked(early, monkeypatch):
    """`prepare(compile_early=True)` starts the population program's compilation before the
    calibration (the timer waits for it); by default it does not, so that a process that
    never searches does not wait at exit for a compilation it never uses. `search` asks."""
    from smoothjax.search import _search
    from smoothjax.search._evaluate import PopulationEvaluator

    started = []
    real = PopulationEvaluator.compile_in_background
    monkeypatch.setattr(PopulationEvaluator, "compile_in_background",
                        lambda self, genome: started.append(1) or real(self, genome))
    kwargs = dict(time_args=search_job.TIME, families=("gaussian", "none"), ground_truth_samples=64,
                  calibration=("gaussian",), mixed_calibration=0, calibrate_rho=False)
    setup = _search.prepare(search_job.shader, 0.3, search_job.TRAIN, compile_early=early, **kwargs)
    assert len(started) == int(early)
    assert (setup.evaluator._compiling is not None) == early
    if early:
        setup.evaluator._compiling.result(timeout=600)  # not left running beside later tests
    captured = {}
    monkeypatch.setattr(_search, "prepare", lambda *a, **k: captured.update(k) or setup)
    monkeypatch.setattr(_search, "run", lambda setup, *a, **k: None)
    _search.search(search_job.shader, 0.3, search_job.TRAIN, **kwargs)
    assert captured["compile_early"] is True


@pytest.mark.parametrize("weighting", [None, "relative", "square root", "absolute", "averaged"])
def test_cost_model_fits_in_the_weighting_asked_for(weighting):
    """`CostModel.fit(..., weighting=w)` fits in `w` (exact timings: every weighting recovers
    the slopes); by default it averages the weightings' fits, whose predictions on noisy
    timings are then the mean of theirs; an unknown weighting is refused by name."""
    import jax.numpy as jnp

    from smoothjax.search import CostModel
    from smoothjax.search._cost_model import AVERAGED, RESIDUAL_WEIGHTINGS

    costs = smoothjax.node_costs(lambda x: jnp.sin(x) * x, np.ones(8, np.float32), sigma=0.5)
    genomes = [uniform_genome(2, f, correlation=c) for f in ("gaussian", "box", "none", "delta")
               for c in ("zero", "affine")]
    seconds = [float(1e-3 + 2e-5 * costs.by_family(g).sum() + 7e-5 * costs.linearisation(g))
               for g in genomes]
    fit = (lambda s: CostModel.fit(costs, 1e-3, genomes, s)) if weighting is None else (
        lambda s: CostModel.fit(costs, 1e-3, genomes, s, weighting))
    model = fit(seconds)
    assert model.weighting == (weighting or AVERAGED)
    assert model.lin_slope == pytest.approx(7e-5, rel=1e-6)
    np.testing.assert_allclose(model.seconds(np.stack(genomes)), seconds, rtol=1e-6)
    noisy = list(np.asarray(seconds)
                 * np.exp(np.random.default_rng(0).normal(0, 0.3, len(seconds))))
    each = [CostModel.fit(costs, 1e-3, genomes, noisy, w).seconds(np.stack(genomes))
            for w in RESIDUAL_WEIGHTINGS]
    if model.weighting == AVERAGED:
        np.testing.assert_allclose(fit(noisy).seconds(np.stack(genomes)), np.mean(each, axis=0),
                                   rtol=1e-9)
        assert not np.allclose(each[0], each[2], rtol=1e-3)  # the weightings do differ here
    with pytest.raises(ValueError, match="unknown residual weighting 'squared'"):
        CostModel.fit(costs, 1e-3, genomes, seconds, "squared")
