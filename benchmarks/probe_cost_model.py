"""Probe: where the cost model's rank correlation is lost, for a scene the benchmark has searched.

Reads the timings the search measured (the timer's cache: the calibration presets, the
validation's random individuals and the frontier) and the search's checkpoint, so it times
nothing. The cache is keyed by the code, JAX and XLA flags that made the timings: give the
commit of the run (its record's `made.commit`) and use the same JAX and flags. Prints the
Spearman correlation with the measured times, on the validation individuals (and for the
fitted models the median relative error of their predictions), of
- the report's figure (the search's model);
- this code's `CostModel` calibrated as the search calibrates it (the presets, the random
  mixed programs of `prepare` and the search's own individuals it refitted with, from its
  checkpoint), what the search's validation would report with this code, the same
  calibration fitted in each residual weighting (`RESIDUAL_WEIGHTINGS`), and the weighting
  that each leave-one-out score (`_cost_probe.LEAVE_ONE_OUT_SCORES`: the log error the model
  chose by from 32b5e84 to 5796ebc, and a rank correlation; on every calibration program and
  on its mixed ones alone) would choose, and the weighting best in hindsight;
- the priced operations alone (no fit), from the per-node table and, with `--trace`, from each
  program's own jaxpr before and after dead-code elimination (about a second per program);
- least-squares fits with non-negative slopes, per family (the search's regressors) and with
  the Monte Carlo boundaries (`NodeCosts.mc_boundaries`) added: fitted to the presets alone,
  and to every other timed program (leave one out);
- fits to the presets plus 6 of the validation programs, on the other 24 (what calibrating on
  a few mixed programs, `prepare(mixed_calibration=6)`, is expected to give).
With `--regressors`, only the regressor study (`_cost_probe.regressor_study`): the averaged fit
with this code's regressors, with the operations of scalar libm calls, of vectorised
transcendental functions and of the rest counted apart (`node_costs(price_of=...)`) added or in
place of the family sums, and with each family's node count added (calibrated as the search is,
and each validation program left out of a fit to every other timed program); this code's
regressors with their slopes shrunk toward the priced-operations line; the cost model's fit
with its priced slopes kept within 2x, 4x (`PRICE_LATITUDE`, this code's model), 8x of the
line or unbounded (the model before it), and at 4x with its Monte Carlo boundary slopes
uncapped (the model before the cap) or capped at 16, 8 (`BOUNDARY_CAP`, this code's model), 4,
2 and 1 times the line's; and the ceiling that timing noise of 5% and 10% alone
would put on the validation Spearman.
With `--programs`, first every timed program: time, priced operations, its linearisation's
operations and (where the search timed mixed programs) the predictions of this code's model,
of the same fit with its Monte Carlo boundary slopes uncapped and with every slope unbounded,
relative to no AA's, and its nodes per family; then each model's prices over its line's.

    python -m benchmarks.probe_cost_model checkerboard_bumps --commit 846d70b
    python -m benchmarks.probe_cost_model all --commit 098e3d8   # every scene, then the means
    python -m benchmarks.probe_cost_model checkerboard --programs --commit 99a1be4
    python -m benchmarks.probe_cost_model all --regressors --commit 32b5e84 \
        --out benchmarks/results/latest
    python -m benchmarks.probe_cost_model bricks fire zigzag --regressors --commit 60ee72a \
        --out benchmarks/results/averaged   # several scenes, then their means
"""
from pathlib import Path

from . import _probe
from ._budget import BUDGETS
from .run import _wants_multi_output_fusion


def main(argv=None):
    parser = _probe.parser(__spec__.name, __doc__)
    parser.add_argument("scenes", nargs="+", metavar="scene",
                        help="scenes with a record in OUT/scenes, or 'all'")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/paper"))
    parser.add_argument("--budget", default="paper", choices=sorted(BUDGETS))
    parser.add_argument("--trace", action="store_true", help="also price each program's own jaxpr")
    parser.add_argument("--programs", action="store_true", help="first list every timed program "
                        "(time and priced operations relative to no AA's, nodes per family)")
    parser.add_argument("--regressors", action="store_true", help="only the regressor study: "
                        "price classes counted apart, node counts, slopes shrunk toward the "
                        "operation table")
    parser.add_argument("--commit", help="the commit whose smoothjax made the timings (default: "
                        "this checkout's code)")
    parser.add_argument("--multi-output-fusion", choices=("auto", "on", "off"), default="auto",
                        help="as the benchmark run that made the timings")
    args = parser.parse_args(argv)
    if _wants_multi_output_fusion(args.multi_output_fusion):
        from smoothjax import enable_multi_output_fusion

        enable_multi_output_fusion()
    from ._cost_probe import commit_source, report, summary

    source = commit_source(args.commit) if args.commit else None
    names = (sorted(p.stem for p in (args.out / "scenes").glob("*.json")) if args.scenes == ["all"]
             else args.scenes)
    found = {name: report(name, args.out, BUDGETS[args.budget], args.trace, source, args.programs,
                         args.regressors)
             for name in names}
    if len(found) > 1:
        summary(found)


if __name__ == "__main__":
    main()
