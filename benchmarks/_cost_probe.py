"""The cost-model probe's work (see `benchmarks/probe_cost_model.py`, which sets the XLA flags
before this module is imported)."""
import io
import json
import subprocess
import tarfile

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from jax._src.interpreters import partial_eval as pe  # dce_jaxpr: no public equivalent

import smoothjax
from smoothjax import FAMILIES, _cost
from smoothjax.render import pixel_grid
from smoothjax.scenes import get_scene
from smoothjax.search import CostModel, GeneticConfig, StaticTimer, spearman
from smoothjax.search._cost_model import (AVERAGED, BOUNDARY_CAP, PRICE_LATITUDE,
                                          RESIDUAL_WEIGHTINGS, _calibration_design, _fit_in,
                                          _regressors, priced_bounds, source_fingerprint,
                                          weighted_system)
from smoothjax.search._cost_model import _nonnegative_fit as fit_in_weighting
from smoothjax.search._genetic import Operators, calibration_presets, mixed_genomes
from smoothjax.search._search import MIXED_CALIBRATION_SEED

from ._scene import KEY, SIGMA_PX, search_cache_folder

EXTRA = 6  # timed mixed individuals added to the presets in the split fits
SPLITS = 20


def held_out_predictions(design: np.ndarray, seconds: np.ndarray) -> dict[str, np.ndarray]:
    """For each `RESIDUAL_WEIGHTINGS` entry, every calibration program's time predicted by the
    fit in that weighting to all the other programs (leave one out)."""
    return {name: np.array([design[i] @ fit_in_weighting(np.delete(design, i, 0),
                                                         np.delete(seconds, i), power)
                            for i in range(len(seconds))])
            for name, power in RESIDUAL_WEIGHTINGS.items()}


def _mean_log_error(predicted: np.ndarray, seconds: np.ndarray) -> float:
    """The mean absolute log ratio of predicted to measured times."""
    return float(np.mean(np.abs(np.log(np.maximum(predicted, 1e-12) / seconds))))


#: Scores of a weighting's leave-one-out predictions of the calibration (lower is better): the
#: log error, by which the cost model of commits 32b5e84 to 5796ebc chose its weighting, and a
#: rank correlation.
LEAVE_ONE_OUT_SCORES = {
    "log error": _mean_log_error,
    "rank": lambda held, seconds: -spearman(held, seconds),
}


def commit_source(commit: str) -> str:
    """The `source_fingerprint` of smoothjax at a git commit of this repository."""
    archive = subprocess.run(["git", "archive", commit, "smoothjax"], capture_output=True,
                             check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        return source_fingerprint({m.name[len("smoothjax/"):]: tar.extractfile(m).read()
                                   for m in tar.getmembers()
                                   if m.isfile() and m.name.endswith(".py")})


def used_loop_emitters(search: dict) -> bool:
    """Whether a scene record's search (its `search` entry) compiled its programs with the
    loop emitters (`SceneBench.choose_emitters`; older records did not choose)."""
    return search.get("emitters", {}).get("chosen") == "loop"


def _measured(name, width, height, out, budget, source):
    """The scene's node costs, no-AA time and its timed programs as (group, genome, seconds):
    the calibration presets and the validation picks as the search had them (a pick may repeat
    a preset), then every other evaluated individual with a cached time, once."""
    scene = get_scene(name, width=width, height=height)
    gx, gy = pixel_grid(width, height)
    head = (gx[:64], gy[:64], jnp.zeros_like(gx)[:64])
    costs = smoothjax.node_costs(scene.fn, *head, sigma=(SIGMA_PX, SIGMA_PX), argnums=(0, 1))
    nodes = list(costs.nodes)
    # A search that timed its programs on every k-th block of rows kept them apart.
    record = out / "scenes" / f"{name}.json"
    search = json.loads(record.read_text())["search"] if record.exists() else {}
    stride = search.get("block_stride", 1)
    folder = search_cache_folder(name, width, height, stride, used_loop_emitters(search))
    cache = out / "cache" / folder / f"timings-{smoothjax.fingerprint(nodes)}.json"
    timer = StaticTimer(scene.fn, SIGMA_PX, (0, 1), head, nodes, cache_path=cache, source=source)
    plain = timer.cached_seconds(None)
    if plain is None:
        raise SystemExit(f"no timings of this code in {cache}: give the --commit that made them "
                         "and the same JAX and XLA flags")
    checkpoint = np.load(out / "cache" / f"{name}-{width}x{height}-ours.npz")
    evaluated = np.asarray(checkpoint["genomes"], np.int32)
    guesses = calibration_presets(len(nodes), budget.search.families, budget.calibration)
    # The random mixed programs the search calibrated on with the presets (`prepare`), and the
    # individuals it refitted its model with (`bred_calibration`; older searches had none).
    ops = Operators(nodes, GeneticConfig(families=FAMILIES))
    mixed = mixed_genomes(ops, budget.mixed_calibration,
                          np.random.default_rng(MIXED_CALIBRATION_SEED))
    bred = np.asarray(checkpoint["bred_genomes"], np.int32) if "bred_genomes" in checkpoint else []
    picks = _validation_picks(evaluated, [*guesses, *mixed, *bred], budget, timer, record)
    rows = [(group, np.asarray(g, np.int32), timer.cached_seconds(g))
            for group, genomes in (("calibration", guesses), ("validation", evaluated[picks]),
                                   ("mixed", mixed), ("bred", bred))
            for g in genomes]
    seen = {g.tobytes() for _, g, _ in rows}
    rows += [("other", g, timer.cached_seconds(g)) for g in np.unique(evaluated, axis=0)
             if g.tobytes() not in seen and timer.cached_seconds(g) is not None]
    return scene, head, costs, plain, [r for r in rows if r[2] is not None]


def _validation_picks(evaluated, fitted, budget, timer, record):
    """The validation's picks, drawn as the search drew them: since commit 255e394 among the
    programs the model was not fitted to, before among all. The draw whose cached times are
    the record's measured validation times is the one the search made."""
    fitted = {np.asarray(g, np.int32).tobytes() for g in fitted}
    reported = ((json.loads(record.read_text())["search"].get("cost_model") or {}).get("measured_s")
                if record.exists() else None)
    draws = []
    for excluded in (fitted, set()):
        pool = [i for i, g in enumerate(evaluated) if g.tobytes() not in excluded]
        draws.append(np.random.default_rng(budget.search.seed + 1000).choice(
            pool, size=min(budget.validate, len(pool)), replace=False))
        times = [timer.cached_seconds(g) for g in evaluated[draws[-1]]]
        if reported and None not in times and np.allclose(times, reported, rtol=1e-6):
            return draws[-1]
    return draws[0]


def _nonnegative_fit(x, y, fit, power=0.0):
    """Least squares with an intercept and non-negative slopes on the rows `fit`, residuals
    divided by `y` to the `power` (as `CostModel` fits, `RESIDUAL_WEIGHTINGS`); predictions for
    every row."""
    design = np.hstack([np.ones((len(x), 1)), x])
    return design @ fit_in_weighting(design[fit], y[fit], power)


def _leave_one_out(x, y, rows):
    """Each row of `rows` predicted by the fit to every other measured program."""
    predicted = []
    for i in np.flatnonzero(rows):
        others = np.ones(len(y), bool)
        others[i] = False
        predicted.append(_nonnegative_fit(x, y, others)[i])
    return np.asarray(predicted)


def _splits(cal, val, rng):
    """(fit rows, held-out rows): the presets plus EXTRA random validation rows, the rest."""
    for _ in range(SPLITS):
        chosen = rng.choice(np.flatnonzero(val), size=EXTRA, replace=False)
        fit, held = cal.copy(), val.copy()
        fit[chosen], held[chosen] = True, False
        yield fit, held


def _leave_one_out_choices(costs, genomes, seconds, mixed, fitted, validation):
    """Validation predictions of the weighting (of `fitted`: weighting -> model) that each
    `LEAVE_ONE_OUT_SCORES` entry chooses on the calibration `genomes` (all, and the `mixed`
    rows alone); prints the choices."""
    design, _ = _calibration_design(costs, genomes)
    held = held_out_predictions(design, np.asarray(seconds, float))
    chosen, choices = {}, []
    for score_name, score in LEAVE_ONE_OUT_SCORES.items():
        for rows_name, rows in (("every program", np.ones(len(seconds), bool)), ("mixed", mixed)):
            if rows.sum() < 3:  # too few to rank
                continue
            scores = {w: score(h[rows], seconds[rows]) for w, h in held.items()}
            best = min(scores.values())
            weighting = next(w for w, v in scores.items() if v <= best + 1e-9)
            chosen[f"  leave-one-out {score_name} on {rows_name}'s choice"] = (
                fitted[weighting].seconds(validation))
            choices.append(f"{score_name} on {rows_name}: {weighting}")
    print(f"  leave-one-out choices ({mixed.sum()} mixed of {len(seconds)}): " + "; ".join(choices))
    return chosen


#: Classes of primitives whose operations the price-class study counts apart: the scalar libm
#: calls of XLA:CPU (`cpu-performance.md`: jnp.sin is not vectorised), its vectorised
#: transcendental functions, and the rest (arithmetic, comparisons, selections, sqrt, div).
PRICE_CLASSES = {
    "scalar libm": ("sin", "cos", "tan", "atan2"),
    "vectorised transcendental": ("exp", "exp2", "expm1", "log", "log1p", "log2", "pow", "erf",
                                  "erfc", "erf_inv", "tanh", "logistic", "sinh", "cosh", "cbrt"),
}


def _class_costs(scene, head) -> dict[str, "_cost.NodeCosts"]:
    """The scene's node costs counting each `PRICE_CLASSES` entry alone (table prices inside
    the class, nothing outside), and the rest of the primitives as "arithmetic"."""
    listed = {name for members in PRICE_CLASSES.values() for name in members}
    only = {label: (lambda name, m=members: _cost.table_price(name) if name in m else 0.0)
            for label, members in PRICE_CLASSES.items()}
    only["arithmetic"] = lambda name: 0.0 if name in listed else _cost.table_price(name)
    return {label: smoothjax.node_costs(scene.fn, *head, sigma=(SIGMA_PX, SIGMA_PX),
                                        argnums=(0, 1), price_of=price_of)
            for label, price_of in only.items()}


def _averaged_fit(x, y, fit, shrink=0.0, prior=None, latitude=np.inf, line=0.0,
                  boundary_cap=BOUNDARY_CAP):
    """`CostModel`'s averaged fit (`AVERAGED`: the mean of the `RESIDUAL_WEIGHTINGS` fits) of
    `y` on an intercept and the columns of `x` that some row of `fit` has, on the rows `fit`;
    predictions for every row. With `shrink` > 0, each slope is pulled toward its `prior`
    (default 0) by a penalty row weighing `shrink` times the column's own (weighted) data; an
    absent column gets its prior. With a finite `latitude` (`x` in the layout of
    `_regressors`), the priced slopes are kept within it of `line` instead, and the two Monte
    Carlo boundary slopes (seconds per sample drawn or reduced) at most `boundary_cap` times
    `line`, as the cost model keeps them (`priced_bounds`)."""
    prior = np.zeros(x.shape[1]) if prior is None else prior
    active = np.flatnonzero(np.any(x[fit] > 0, axis=0))
    design = np.hstack([np.ones((len(x), 1)), x[:, active]])[fit]
    if np.isfinite(latitude):
        bounds = priced_bounds(active, line, latitude, boundary_cap)
        coef = _fit_in(design, y[fit], AVERAGED, *bounds)
    else:
        coef = np.mean([_shrunk_fit(design, y[fit], power, shrink, prior[active])
                        for power in RESIDUAL_WEIGHTINGS.values()], axis=0)
    slopes = prior.copy()
    slopes[active] = coef[1:]
    return coef[0] + x @ slopes


def _shrunk_fit(design, y, power, shrink, prior):
    """`_nonnegative_fit` in a residual weighting with the slopes (not the intercept) shrunk
    toward `prior` (see `_averaged_fit`; with `shrink` 0, that fit itself)."""
    a, b, scale = weighted_system(design, y, power)
    energy = np.sqrt((a * a).sum(axis=0))[1:]
    rows = np.sqrt(shrink) * np.diag(energy)
    a = np.vstack([a, np.hstack([np.zeros((len(energy), 1)), rows])])
    b = np.concatenate([b, np.sqrt(shrink) * energy * prior * scale[1:]])
    return scipy.optimize.nnls(a, b)[0] / scale


#: Strengths of the shrinkage toward the priced-operations line that `regressor_study` tries.
SHRINKS = (0.01, 0.1, 1.0, 10.0)

#: The bounds on the priced slopes that `regressor_study` tries (`PRICE_LATITUDE`: the cost
#: model's; inf: the model before it, slopes only non-negative).
LATITUDES = (2.0, PRICE_LATITUDE, 8.0, np.inf)

#: Caps on the Monte Carlo boundary slopes (seconds per sample drawn afresh or reduced, in
#: multiples of the line's seconds per priced operation) that `regressor_study` tries with the
#: cost model's fit (`BOUNDARY_CAP`: the model's; inf: the model of 04cd6e4 to b43804a).
BOUNDARY_CAPS = (np.inf, 16.0, BOUNDARY_CAP, 4.0, 2.0, 1.0)

#: Spreads of the timing noise whose ceiling on the validation Spearman `regressor_study`
#: prints (coefficients of variation of a program's time: 2% to 5% measured for ratios of 40
#: and 5 runs on sin_quadratic, `StaticTimer`; 10% for a margin).
NOISE_SPREADS = (0.05, 0.1)


def noise_ceiling(seconds: np.ndarray, spread: float, draws: int = 200) -> float:
    """The mean Spearman correlation of `seconds` with themselves times lognormal noise of
    coefficient of variation about `spread`: what a model that predicted the true times would
    score against measurements that noisy (taking the measured times for the true ones)."""
    rng = np.random.default_rng(0)
    return float(np.mean([spearman(seconds, seconds * np.exp(rng.normal(0, spread, len(seconds))))
                          for _ in range(draws)]))


def regressor_study(scene, head, costs, genomes, seconds, searched, val) -> dict[str, float]:
    """Whether other regressors, or a fit pulled toward the operation table's prices, rank the
    validation better than the cost model's: validation Spearman of averaged fits (calibrated
    as the search is, on `searched`; and, for the regressor sets, each validation program left
    out of a fit to every other timed program) with this code's regressors, with the three
    price classes' totals added, with them in place of the family sums, with each family's
    node count added, and with this code's regressors shrunk toward the line through the
    calibration of seconds on priced operations (families and linearisation at its slope,
    boundaries and loops at 0; `SHRINKS`); and the ceiling that timing noise alone puts on the
    correlation (`noise_ceiling`); prints them. The regressor sets and the shrunk fits are
    fitted with the slopes only non-negative (the model until `PRICE_LATITUDE`); the cost
    model's own fit, with its priced slopes within each of `LATITUDES` of the line, and at
    `PRICE_LATITUDE` with its boundary slopes capped (`BOUNDARY_CAPS`), is printed after
    them."""
    by_class = _class_costs(scene, head)
    totals = np.stack([c.of(genomes) for c in by_class.values()], axis=-1)
    base = _regressors(costs, genomes)
    families = len(FAMILIES)
    node_counts = np.stack([(genomes[..., 0] == f).sum(axis=-1) for f in range(families)], -1)
    variants = {"this code's regressors, unbounded": base,
                "+ class totals": np.hstack([base, totals]),
                "class totals instead of family sums": np.hstack([totals, base[:, families:]]),
                "+ node counts per family": np.hstack([base, node_counts])}
    predictions = {}
    for label, x in variants.items():
        predictions[f"{label}, calibrated as the search is"] = (
            _averaged_fit(x, seconds, searched)[val])
        predictions[f"{label}, leave one out of every timed program"] = np.array(
            [_averaged_fit(x, seconds, np.arange(len(seconds)) != i)[i]
             for i in np.flatnonzero(val)])
    line = np.polyfit(costs.of(genomes[searched]), seconds[searched], 1)[0]
    prior = np.zeros(base.shape[1])
    prior[:families] = prior[families + 2] = max(line, 0.0)  # families, linearisation
    for shrink in SHRINKS:
        predictions[f"this code's regressors shrunk toward the table ({shrink:g})"] = (
            _averaged_fit(base, seconds, searched, shrink, prior)[val])
    # The model's line (its slope kept positive), which its priced slopes are bounded around.
    model_line = CostModel.fit(costs, 1.0, list(genomes[searched]), list(seconds[searched])).slope
    at_line = np.where(prior > 0, model_line, 0.0)
    for latitude in LATITUDES:
        predictions[f"this code's regressors, priced slopes within {latitude:g}x of the line"] = (
            _averaged_fit(base, seconds, searched, prior=at_line, latitude=latitude,
                          line=model_line)[val])
    for cap in BOUNDARY_CAPS:
        predictions[f"the cost model's fit, boundary slopes at most {cap:g}x the line"] = (
            _averaged_fit(base, seconds, searched, prior=at_line, latitude=PRICE_LATITUDE,
                          line=model_line, boundary_cap=cap)[val])
    found = {f"regressors: ceiling of timing noise of {spread:.0%}":
             noise_ceiling(seconds[val], spread) for spread in NOISE_SPREADS}
    for key, value in found.items():
        print(f"  {key:85s} Spearman {value:.3f}")
    for label, predicted in predictions.items():
        key = f"regressors: {label}"
        found[key] = spearman(predicted, seconds[val])
        print(f"  {key:85s} Spearman {found[key]:.3f}, median relative error "
              f"{np.median(np.abs(predicted / seconds[val] - 1)):.3f}")
    return found


def _traced_ops(scene, costs, genomes, head):
    out = []
    for g in genomes:
        policy = smoothjax.Policy.from_genome(list(costs.nodes), g)
        f = smoothjax.smooth(scene.fn, (SIGMA_PX, SIGMA_PX), argnums=(0, 1), policy=policy, key=KEY)
        jaxpr = jax.make_jaxpr(f)(*head).jaxpr
        live, _ = pe.dce_jaxpr(jaxpr, [True] * len(jaxpr.outvars))
        out.append([sum(_attributed(j).values()) for j in (jaxpr, live)])
    return np.asarray(out)


def _attributed(jaxpr):
    priced = {}
    _cost.attribute(jaxpr, None, priced)
    return priced


def _list_programs(costs, plain, rows, models: dict) -> None:
    """Every timed program, fastest first: its group, time, priced operations and those of its
    linearisation relative to no AA's (the table's price of the all-`none` program; the
    linearisation's are not in the priced operations), the time each of `models` (label ->
    `CostModel`; none where the search timed no mixed programs) predicts, and its nodes per
    family; then each model's price per priced operation, per family and for the
    linearisation, over the slope of its line through the calibration, and of a Monte Carlo
    boundary's sample drawn or reduced in the same unit."""
    plain_ops = costs.of(np.full_like(rows[0][1], [FAMILIES.index("none"), 0, 0]))
    print("  group        time  priced ops  lin ops" + "".join(f" {label:>10s}" for label in models)
          + "  families (nodes)")
    for group, genome, seconds in sorted(rows, key=lambda r: r[2]):
        counts = np.bincount(genome[:, 0], minlength=len(FAMILIES))
        families = " ".join(f"{f} {c}" for f, c in zip(FAMILIES, counts) if c)
        predicted = "".join(f" {model.seconds(genome[None])[0] / plain:9.2f}x"
                            for model in models.values())
        print(f"  {group:11s} {seconds / plain:6.2f}x {costs.of(genome) / plain_ops:9.2f}x "
              f"{costs.linearisation(genome) / plain_ops:7.2f}x{predicted}  {families}")
    for label, model in models.items():
        slopes = zip([*FAMILIES, "linearisation"], [*model.family_slopes, model.lin_slope])
        draw, reduce = model.boundary_slopes / model.slope
        print(f"  {label}: price per priced operation over the line's: "
              + ", ".join(f"{name} {value / model.slope:.2f}" for name, value in slopes)
              + f"; per boundary sample drawn {draw:.1f}, reduced {reduce:.1f}")


def report(name: str, out, budget, trace: bool, source: str | None,
           programs: bool = False, regressors: bool = False) -> dict[str, float]:
    """Print (and return) the Spearman correlations of the module docstring of
    `probe_cost_model` (with `programs`, first the list of timed programs; with `regressors`,
    only the `regressor_study`)."""
    scene, head, costs, plain, rows = _measured(name, 480, 320, out, budget, source)
    groups = np.array([r[0] for r in rows])
    genomes = np.stack([r[1] for r in rows])
    seconds = np.array([r[2] for r in rows])
    cal, val, mixed, bred = (groups == g for g in ("calibration", "validation", "mixed", "bred"))
    searched = cal | mixed | bred
    # This code's model calibrated as the search calibrates it (presets, mixed and bred
    # programs), where the search timed mixed programs.
    model = (CostModel.fit(costs, plain, list(genomes[searched]), list(seconds[searched]))
             if mixed.any() or bred.any() else None)
    if programs:  # this code's model; the same fit with its boundary slopes uncapped (the model
        # of 04cd6e4 to b43804a) and with every slope unbounded (the model before)
        calibration = list(genomes[searched]), list(seconds[searched])
        models = {} if model is None else {
            "predicted": model,
            "uncapped": CostModel.fit(costs, plain, *calibration, boundary_cap=np.inf),
            "unbounded": CostModel.fit(costs, plain, *calibration, latitude=np.inf)}
        _list_programs(costs, plain, rows, models)
    print(f"{name}: {cal.sum()} presets, {mixed.sum()} mixed, {bred.sum()} bred, {val.sum()} "
          f"validation and {(~cal & ~val & ~mixed & ~bred).sum()} other timed programs; "
          "validation times "
          f"{seconds[val].min() / plain:.1f}x-{seconds[val].max() / plain:.1f}x no AA")
    if regressors:
        return regressor_study(scene, head, costs, genomes, seconds, searched, val)
    found = {}
    record = out / "scenes" / f"{name}.json"
    if record.exists():
        label = "the report's figure (the search's model)"
        found[label] = json.loads(record.read_text())["search"]["cost_model"]["spearman"]
        print(f"  {label:50s} Spearman {found[label]:.3f}")
    on_validation = {"priced operations, table": costs.of(genomes[val])}
    if model is not None:  # what the search's validation measures, for this code's model
        # (one label for every scene, so that the summary's mean is over all of them)
        print(f"  this code's CostModel's residual weighting: {model.weighting}")
        on_validation["this code's CostModel, calibrated as the search is"] = (
            model.seconds(genomes[val]))
        # The same calibration in each residual weighting (the model averages their fits,
        # `AVERAGED`; from 32b5e84 to 5796ebc it chose one by leave-one-out, before that it
        # fitted relative residuals), and the weighting each leave-one-out score would choose
        # on every calibration program or on its mixed ones alone (the search's are mixed).
        fitted = {w: CostModel.fit(costs, plain, list(genomes[searched]),
                                   list(seconds[searched]), w) for w in RESIDUAL_WEIGHTINGS}
        for weighting, fit in fitted.items():
            on_validation[f"  same calibration, {weighting} residuals"] = fit.seconds(genomes[val])
        # In hindsight: what a perfect choice of the weighting would reach.
        on_validation["  same calibration, the weighting best on the validation"] = max(
            (fit.seconds(genomes[val]) for fit in fitted.values()),
            key=lambda predicted: spearman(predicted, seconds[val]))
        on_validation.update(_leave_one_out_choices(costs, genomes[searched], seconds[searched],
                                                    (mixed | bred)[searched], fitted, genomes[val]))
        # The frontier's timed programs, which the search picked for their predicted speed.
        other = ~(searched | val)
        if other.any():
            ratio = seconds[other] / model.seconds(genomes[other])
            print(f"  {other.sum()} other timed programs (frontier): measured over predicted time "
                  f"by that model, median {np.median(ratio):.2f}, quartiles "
                  f"{np.percentile(ratio, 25):.2f}-{np.percentile(ratio, 75):.2f}")
    if trace:
        traced = _traced_ops(scene, costs, genomes[val], head)
        on_validation["priced operations, own jaxpr"] = traced[:, 0]
        on_validation["priced operations, own jaxpr after DCE"] = traced[:, 1]
    regressors = {"per family": costs.by_family(genomes),
                  "per family + mc boundaries": np.hstack([costs.by_family(genomes),
                                                           costs.mc_boundaries(genomes)]),
                  "per family + mc boundaries + linearisation": _regressors(costs, genomes)}
    for label, x in regressors.items():
        on_validation[f"{label}, fitted to the presets"] = _nonnegative_fit(x, seconds, cal)[val]
        on_validation[f"{label}, relative, fitted to the presets"] = _nonnegative_fit(
            x, seconds, cal, power=1.0)[val]
        on_validation[f"{label}, leave one out"] = _leave_one_out(x, seconds, val)
    for label, predicted in on_validation.items():
        found[label] = spearman(predicted, seconds[val])
        # A fit's predictions are seconds: how far from the measured ones, too.
        error = (f", median relative error {np.median(np.abs(predicted / seconds[val] - 1)):.3f}"
                 if "priced operations" not in label else "")
        print(f"  {label:50s} Spearman {found[label]:.3f}{error}")
    print(f"  fitted to the presets and {EXTRA} validation programs, on the other "
          f"{val.sum() - EXTRA} (mean of {SPLITS} random draws):")
    draws = {"per family, presets only": [], "per family": [], "per family + mc boundaries": [],
             "per family + mc boundaries + linearisation": [],
             "per family + mc boundaries, relative": [], "this code's CostModel": []}
    for fit, held in _splits(cal, val, np.random.default_rng(0)):
        draws["per family, presets only"].append(
            spearman(_nonnegative_fit(regressors["per family"], seconds, cal)[held], seconds[held]))
        for label in ("per family", "per family + mc boundaries",
                      "per family + mc boundaries + linearisation"):
            predicted = _nonnegative_fit(regressors[label], seconds, fit)[held]
            draws[label].append(spearman(predicted, seconds[held]))
        predicted = _nonnegative_fit(regressors["per family + mc boundaries"], seconds, fit,
                                     power=1.0)
        draws["per family + mc boundaries, relative"].append(
            spearman(predicted[held], seconds[held]))
        model = CostModel.fit(costs, plain, list(genomes[fit]), list(seconds[fit]))
        draws["this code's CostModel"].append(spearman(model.seconds(genomes[held]), seconds[held]))
    for label, values in draws.items():
        found[f"{label} (presets + {EXTRA})"] = float(np.mean(values))
        print(f"  {label:50s} Spearman {np.mean(values):.3f}")
    return found


def summary(found: dict[str, dict[str, float]]) -> None:
    """Each correlation's mean over the scenes, on how many it reaches 0.9 (the aim), and its
    lowest."""
    print(f"over {len(found)} scenes: mean Spearman (scenes at 0.9 or more), lowest")
    for label in next(iter(found.values())):
        values = [f[label] for f in found.values() if label in f]
        reached = sum(v >= 0.9 for v in values)
        print(f"  {label:65s} {np.mean(values):.3f} ({reached}/{len(values)}), "
              f"{np.min(values):.3f}")
