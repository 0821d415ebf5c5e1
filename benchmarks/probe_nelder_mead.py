"""Probe: how often Nelder-Mead stalls (ends above 1e-3 of its starting value) on random convex
quadratics, with and without the restarts of `smoothjax.quality`, and the steps it takes.

    python -m benchmarks.probe_nelder_mead            # 3-D, 100 problems, seed 0 (as the test)
    python -m benchmarks.probe_nelder_mead 5 200 1    # dimension, problems, seed

It also runs scipy's Nelder-Mead (scipy comes with jax) from the same simplex, for reference.
Each problem is solved by one jitted call (not vmapped: jax 0.10.2's XLA aborts compiling a
vmapped optimistix Nelder-Mead with multi-output fusion, which this probe, like the tests,
turns on).
"""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

import smoothjax
from smoothjax.quality._nelder_mead import _solve

from . import _probe

STEP, RTOL, ATOL = 0.5, 1e-4, 1e-6


def problems(dim: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((count, dim, dim))
    hessians = np.asarray(a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(dim), np.float32)
    return hessians, np.asarray(rng.standard_normal((count, dim)), np.float32)


def ours(hessians, centres, restarts: int):
    @jax.jit
    def one(h, c):
        f = lambda p: 0.5 * (p - c) @ h @ (p - c)
        _, value, initial, converged, stats = _solve(f, jnp.zeros(len(c)), step=STEP, rtol=RTOL,
                                                     atol=ATOL, max_steps=1000, restarts=restarts)
        return value > 1e-3 * initial, converged, stats["num_steps"]
    rows = [one(h, c) for h, c in zip(hessians, centres)]
    stalled = [bool(r[0]) for r in rows]
    reported = sum(bool(r[1]) for r, s in zip(rows, stalled) if s)
    return sum(stalled), reported, float(np.median([int(r[2]) for r in rows]))


def scipy_reference(hessians, centres):
    stalled, steps = 0, []
    for h, c in zip(hessians.astype(np.float64), centres.astype(np.float64)):
        f = lambda p: 0.5 * (p - c) @ h @ (p - c)
        x0 = np.zeros(len(c))
        simplex = np.vstack([x0, x0 + STEP * np.eye(len(c))])
        res = scipy.optimize.minimize(f, x0, method="Nelder-Mead", options=dict(
            initial_simplex=simplex, xatol=ATOL + RTOL, fatol=ATOL, maxiter=1000))
        stalled += res.fun > 1e-3 * f(x0)
        steps.append(res.nit)
    return stalled, float(np.median(steps))


def main(argv: list[str] | None = None) -> None:
    parser = _probe.parser(__spec__.name, __doc__)
    parser.add_argument("dim", type=int, nargs="?", default=3, help="dimension (default 3)")
    parser.add_argument("count", type=int, nargs="?", default=100, help="problems (default 100)")
    parser.add_argument("seed", type=int, nargs="?", default=0, help="seed (default 0)")
    args = parser.parse_args(argv)
    dim, count, seed = args.dim, args.count, args.seed
    smoothjax.enable_multi_output_fusion()  # as the tests; before the first compilation
    hessians, centres = problems(dim, count, seed)
    conds = [np.linalg.cond(h) for h in hessians]
    print(f"{count} random {dim}-D quadratics (seed {seed}), condition numbers "
          f"{min(conds):.1f}..{max(conds):.1f}; simplex step {STEP}, rtol {RTOL}, atol {ATOL}")
    for restarts in (0, 1, 3):
        stalled, reported, steps = ours(hessians, centres, restarts)
        print(f"optimistix, restarts={restarts}: stalled {stalled}/{count} "
              f"(of them reported converged: {reported}), median steps {steps:.0f}")
    stalled, steps = scipy_reference(hessians, centres)
    print(f"scipy Nelder-Mead: stalled {stalled}/{count}, median iterations {steps:.0f}")


if __name__ == "__main__":
    main()
