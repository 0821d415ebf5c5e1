"""The probes in `benchmarks/` are developer tools run by hand: each explains its command line,
and a wrong scene name is a usage error before any work starts (not a traceback minutes later)."""

import importlib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import benchmarks
import smoothjax

PROBES = sorted(p.stem for p in Path(benchmarks.__file__).parent.glob("probe_*.py"))
SCENE_PROBES = ["probe_affine_fusion", "probe_block_stride", "probe_compile", "probe_emitters",
                "probe_compile_threads", "probe_dce", "probe_frontier_timing", "probe_msaa_cost",
                "probe_draws", "probe_node_errors", "probe_remainder",
                "probe_population", "probe_search_time", "probe_timing_noise",
                "probe_timing_repeat", "probe_variant_timing", "probe_validation_retime"]


def test_the_probes_are_found():
    assert set(SCENE_PROBES) < set(PROBES)


@pytest.mark.parametrize("probe", PROBES)
def test_every_probe_explains_its_command_line(probe, capsys):
    module = importlib.import_module(f"benchmarks.{probe}")
    with pytest.raises(SystemExit) as stopped:
        module.main(["--help"])
    assert stopped.value.code == 0
    shown = capsys.readouterr().out
    assert shown.startswith(f"usage: python -m benchmarks.{probe}")
    assert module.__doc__.strip().splitlines()[0] in shown  # the docstring's summary line


@pytest.mark.parametrize("probe", SCENE_PROBES)
def test_a_probe_refuses_an_unknown_scene_by_name(probe, capsys):
    module = importlib.import_module(f"benchmarks.{probe}")
    with pytest.raises(SystemExit) as stopped:
        module.main(["no_such_scene", "1", "2"])
    assert stopped.value.code == 2
    error = capsys.readouterr().err
    assert "invalid choice: 'no_such_scene'" in error and "bricks_ripples" in error


@pytest.mark.parametrize("colour", [False, True])
def test_the_fixed_pattern_averages_the_shader_over_the_same_offsets_everywhere(colour):
    """The MSAA cost probe's lower bound: every pixel averages the shader at its own position
    plus the same n offsets, drawn once from the seeded generator."""
    from benchmarks.probe_msaa_cost import fixed_pattern

    def shader(x, y, t):
        return (x, y, x + y + t) if colour else x * 10 + y

    averaged = fixed_pattern(shader, 4, 0.5, seed=3)
    offsets = np.random.default_rng(3).normal(0.0, 0.5, (4, 2)).astype(np.float32)
    x, y = np.float32([0.0, 2.0]), np.float32([1.0, 5.0])
    out = averaged(x, y, 1.0)
    dx, dy = offsets.mean(axis=0)
    if colour:
        np.testing.assert_allclose(out, (x + dx, y + dy, x + y + dx + dy + 1), rtol=1e-6)
    else:
        np.testing.assert_allclose(out, (x + dx) * 10 + (y + dy), rtol=1e-6)


def _bumped(x):
    return jnp.sin(x) * x


def _shaded(x):
    return jnp.maximum(_bumped(x), 0.0) + jnp.floor(x)


@pytest.mark.parametrize("family", ["box", "none"])
def test_node_groups_are_each_node_or_each_function_with_a_rule(family):
    """The node-error probe's groups: only nodes with a rule of the family switched to (box has
    none for mul and add), one per node or the nodes of each source function together."""
    from benchmarks.probe_node_errors import node_groups

    nodes = smoothjax.nodes(_shaded, jnp.ones(3), sigma=0.5)
    with_rule = [n.index for n in nodes if family in n.families]
    assert len(with_rule) == (3 if family == "box" else 5)
    by_node = node_groups(nodes, "node", family)
    assert sorted(i for members in by_node.values() for i in members) == with_rule
    assert all(len(members) == 1 for members in by_node.values())
    by_function = node_groups(nodes, "function", family)
    (bumped,) = [k for k in by_function if k.endswith("(_bumped)")]
    (shaded,) = [k for k in by_function if k.endswith("(_shaded)")]
    assert bumped.startswith("tests/test_probes.py ") and ":" not in bumped
    primitives = {k: sorted(nodes[i].primitive for i in v) for k, v in by_function.items()}
    assert primitives[bumped] == (["sin"] if family == "box" else ["mul", "sin"])
    assert primitives[shaded] == (["floor", "max"] if family == "box" else ["add", "floor", "max"])


def test_noise_ceiling_falls_with_the_noise():
    """The regressor study's noise ceiling: 1 without noise, lower the noisier the timings,
    and lower for times close together than for times far apart."""
    from benchmarks._cost_probe import noise_ceiling

    spread_out, close = np.geomspace(1, 30, 30), np.linspace(1, 1.3, 30)
    assert noise_ceiling(spread_out, 0.0) == 1.0
    assert 1.0 > noise_ceiling(spread_out, 0.05) > noise_ceiling(spread_out, 0.2)
    assert noise_ceiling(close, 0.05) < noise_ceiling(spread_out, 0.05) - 0.05


@pytest.mark.parametrize("shrink", [0.0, 0.1, 1e6])
def test_averaged_fit_shrinks_toward_its_prior(shrink):
    """The regressor study's shrunk fit: unshrunk it is the cost model's averaged fit; shrunk
    hard its slopes are the prior's (the intercept fits the rest); a column no fitted row has
    gets its prior."""
    from benchmarks._cost_probe import _averaged_fit
    from smoothjax.search._cost_model import AVERAGED, _fit_in

    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, (20, 3)) * [10, 100, 1000]
    x[:15, 2] = 0  # the fitted rows lack the third column
    seconds = (1.0 + x @ [2.0, 0.5, 0.01]) * np.exp(rng.normal(0, 0.2, 20))
    fit = np.arange(20) < 15
    prior = np.array([1.0, 1.0, 0.03])
    predicted = _averaged_fit(x, seconds, fit, shrink, prior)
    if shrink == 0:
        design = np.column_stack([np.ones(15), x[:15, :2]])
        coef = _fit_in(design, seconds[:15], AVERAGED)
        np.testing.assert_allclose(predicted[:15], design @ coef, rtol=1e-12)
    else:
        slopes = np.linalg.lstsq(np.column_stack([np.ones(20), x]), predicted, rcond=None)[0][1:]
        np.testing.assert_allclose(slopes[2], prior[2], rtol=1e-9)
        if shrink > 1e3:
            np.testing.assert_allclose(slopes[:2], prior[:2], rtol=1e-3)
        else:  # pulled part of the way: between the data's slopes and the prior
            assert 0.5 < slopes[1] < 1.0


@pytest.mark.parametrize("latitude", [2.0, 4.0, np.inf])
def test_regressor_study_bounded_fit_is_the_cost_models(latitude):
    """The regressor study's fit with bounded priced slopes predicts what `CostModel.fit` with
    that latitude predicts (the study's row at `PRICE_LATITUDE` is the search's model)."""
    import jax.numpy as jnp

    import smoothjax
    from benchmarks._cost_probe import _averaged_fit
    from smoothjax.search import CostModel
    from smoothjax.search._cost_model import _regressors

    costs = smoothjax.node_costs(lambda x: jnp.sin(x) * x + jnp.exp(x), np.ones(8, np.float32),
                                 sigma=0.5)
    rng = np.random.default_rng(5)
    n = len(costs.nodes)
    genomes = np.stack([np.column_stack([rng.integers(0, len(smoothjax.FAMILIES), n),
                                         rng.integers(0, 3, n), rng.integers(0, 5, n)])
                        for _ in range(24)]).astype(np.int32)
    x = _regressors(costs, genomes)
    families = len(smoothjax.FAMILIES)
    seconds = (1e-3 + x[:, :families] @ rng.uniform(1e-6, 1e-4, families)
               + 3e-5 * x[:, -2]) * np.exp(rng.normal(0, 0.1, 24))
    fit = np.arange(24) < 18
    model = CostModel.fit(costs, 1e-3, list(genomes[fit]), list(seconds[fit]), latitude=latitude)
    priced = np.zeros(x.shape[1])
    priced[:families] = priced[families + 2] = model.slope
    predicted = _averaged_fit(x, seconds, fit, prior=priced, latitude=latitude, line=model.slope)
    np.testing.assert_allclose(predicted, model.seconds(genomes), rtol=1e-6)
    if np.isfinite(latitude):  # the bound binds on these slopes (a 100x spread)
        free = CostModel.fit(costs, 1e-3, list(genomes[fit]), list(seconds[fit]), latitude=np.inf)
        assert not np.allclose(predicted, free.seconds(genomes), rtol=1e-3)


@pytest.mark.parametrize("cap", [1.0, 4.0, np.inf])
def test_regressor_study_caps_the_boundary_slopes(cap):
    """The regressor study's fit with capped Monte Carlo boundary slopes: timings whose reduced
    samples cost 50x the line's price per operation get a slope of at most `cap` times the line
    for them (exactly the cap where it binds) and the fit recovers them uncapped."""
    import smoothjax
    from benchmarks._cost_probe import _averaged_fit

    families = len(smoothjax.FAMILIES)
    rng = np.random.default_rng(7)
    x = np.zeros((24, families + 4))
    x[:, 0] = rng.uniform(100, 1000, 24)  # gaussian's priced operations
    x[:, families + 1] = rng.uniform(0, 20, 24)  # samples reduced
    line = 1.0
    seconds = 5.0 + line * x[:, 0] + 50.0 * line * x[:, families + 1]
    predicted = _averaged_fit(x, seconds, np.ones(24, bool), latitude=4.0, line=line,
                              boundary_cap=cap)
    slopes = np.linalg.lstsq(np.column_stack([np.ones(24), x[:, [0, families + 1]]]), predicted,
                             rcond=None)[0]
    np.testing.assert_allclose(slopes[2], min(cap, 50.0) * line, rtol=1e-6)
    if np.isinf(cap):
        np.testing.assert_allclose(predicted, seconds, rtol=1e-9)


def test_held_out_predictions_refit_without_each_program():
    """The cost probe's leave-one-out: each weighting's prediction of a program is the fit to
    the others, exact on timings a non-negative model explains, and on noisy ones the refit
    without that row."""
    from benchmarks._cost_probe import held_out_predictions
    from smoothjax.search._cost_model import RESIDUAL_WEIGHTINGS, _nonnegative_fit

    rng = np.random.default_rng(3)
    design = np.column_stack([np.ones(12), rng.uniform(0, 1, (12, 3)) * [10, 100, 1000]])
    exact = design @ np.array([1.0, 2.0, 0.5, 0.01])
    held = held_out_predictions(design, exact)
    assert list(held) == list(RESIDUAL_WEIGHTINGS)
    for predicted in held.values():
        np.testing.assert_allclose(predicted, exact, rtol=1e-8)
    noisy = exact * np.exp(rng.normal(0, 0.3, 12))
    for name, predicted in held_out_predictions(design, noisy).items():
        others = np.arange(12) != 5
        refit = _nonnegative_fit(design[others], noisy[others], RESIDUAL_WEIGHTINGS[name])
        assert predicted[5] == pytest.approx(design[5] @ refit, rel=1e-12)
        assert not np.allclose(predicted, noisy, rtol=1e-3)  # the noise is not fitted away
