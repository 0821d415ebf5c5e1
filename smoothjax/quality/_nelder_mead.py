"""Nelder-Mead through optimistix, with the workaround for optimistix 0.1.0's degenerate simplex.

optimistix 0.1.0 builds the initial simplex of a 1-D array `y0` with `jnp.unravel_index` on the
(n + 1, n) array, so the simplex edges span a 2-D subspace whatever n is; the solver then
searches that subspace only and still reports success (`cpu-performance.md` section 2). With
the parameters passed as a *tuple of 0-d scalars* every leaf gets its own vertex and the simplex
is the standard one: y0 plus `step` along each coordinate axis. The parameters are also kept in
the default float dtype (float64 under `jax_enable_x64`), because a float32 `y0` with x64 on
hits a `lax.cond` dtype error inside the solver; the objective's value is cast to that dtype.
Even so the simplex can collapse away from a minimum and report success, so each fit restarts
from its best point with a fresh simplex while that pays (`_solve`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx


@dataclasses.dataclass(frozen=True)
class NelderMeadResult:
    """The outcome of `nelder_mead`.

    - `x`: the best point found, a 1-D numpy array (`x0` itself unless a point is strictly
      better, so a plateau does not return a drifted point).
    - `value`: the objective there; `initial_value`: the objective at `x0`.
    - `num_steps`: solver steps taken over every solve (one or two objective evaluations
      each, n + 1 for a shrink); `converged`: whether the last solve met the tolerances before
      `max_steps`.
    - `stats`: optimistix's counters summed over the solves (reflections, expansions,
      contractions, shrinkages), and `num_solves` (1 + the restarts taken).

    !!! Example
        ```python
        res = nelder_mead(lambda p: jnp.sum((p - 1.0) ** 2), jnp.zeros(2))
        res.x, res.value, res.converged, res.stats["num_solves"]  # about [1, 1], 0, True, 3
        ```
    """

    x: np.ndarray
    value: float
    initial_value: float
    num_steps: int
    converged: bool
    stats: dict[str, int]


def param_dtype() -> Any:
    """The dtype the solver works in: the default float (float64 under `jax_enable_x64`)."""
    return jnp.result_type(float)


# Fresh simplices after the first solve: the most a fit may restart (see `_solve`).
RESTARTS = 3


def _solve(objective: Callable[[Any], Any], x0: Any, *, step: float, rtol: float, atol: float,
           max_steps: int, restarts: int = RESTARTS) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
    """Traceable core: (best x, f(best), f(x0), converged, stats). Call it inside `jax.jit`.

    Nelder-Mead's simplex can collapse away from a minimum and still meet the tolerances
    (optimistix 0.1.0 stops at f = 0.025 on sum((p - 1)^2) from the origin with step 0.5, where
    scipy's Nelder-Mead on the same simplex reaches 1e-9). So the solve restarts from its best
    point with a fresh simplex of the same step, as long as a restart lowers the value by more
    than the tolerance, at most `restarts` times (Kelley's remedy for stagnation). One
    `lax.while_loop` holds every solve, so the solver is traced and compiled once.
    """
    dtype = param_dtype()
    x0 = jnp.asarray(x0, dtype).reshape(-1)
    n = x0.shape[0]

    def fn(params: tuple[Any, ...], _args: Any) -> Any:
        value = objective(jnp.stack(params))
        return jnp.asarray(value, dtype).reshape(())

    # adelta is the simplex step along each axis (rdelta = 0: the same step at every coordinate,
    # also where x0 is 0, which is where the log-factors start).
    solver = optx.NelderMead(rtol=rtol, atol=atol, rdelta=0.0, adelta=step)

    def value(x: Any) -> Any:
        return fn(tuple(x[i] for i in range(n)), None)

    def solve(x: Any) -> tuple[Any, Any, dict[str, Any]]:
        sol = optx.minimise(fn, solver, tuple(x[i] for i in range(n)), max_steps=max_steps,
                            throw=False)
        stats = {k: jnp.asarray(v, jnp.int32) for k, v in sol.stats.items() if k != "max_steps"}
        return jnp.stack(sol.value), sol.result == optx.RESULTS.successful, stats

    def keep_going(carry: tuple) -> Any:
        solves, _, _, improved, _, _ = carry
        return (solves <= restarts) & improved

    def one_solve(carry: tuple) -> tuple:
        solves, x, fx, _, _, stats = carry
        y, converged, new_stats = solve(x)
        fy = value(y)
        # On a plateau the simplex can drift without improving: keep x unless strictly better.
        better = fy < fx
        improved = fx - fy > atol + rtol * jnp.abs(fx)
        stats = jax.tree_util.tree_map(jnp.add, stats, new_stats)
        return (solves + 1, jnp.where(better, y, x), jnp.where(better, fy, fx), improved,
                converged, stats)

    f0 = value(x0)
    no_stats = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype),
                                      jax.eval_shape(solve, x0)[2])
    start = (jnp.int32(0), x0, f0, jnp.bool_(True), jnp.bool_(False), no_stats)
    solves, best, f_best, _, converged, stats = jax.lax.while_loop(keep_going, one_solve, start)
    return best, f_best, f0, converged, {**stats, "num_solves": solves}


def nelder_mead(objective: Callable[[Any], Any], x0: Any, *, step: float = 0.5,
                rtol: float = 1e-4, atol: float = 1e-6, max_steps: int = 1000,
                restarts: int = RESTARTS) -> NelderMeadResult:
    """Minimise `objective` with optimistix's Nelder-Mead from `x0`, in one jitted solve.

    The parameters go to the solver as a tuple of 0-d scalars, so the initial simplex is
    `x0` plus `step` times each unit vector (not optimistix 0.1.0's degenerate one for a 1-D
    array). The solve stops when both the simplex's spread and the spread of its values are
    below `atol + rtol * |best|` (optimistix's test, max norm), or after `max_steps`. It then
    restarts from its best point with a fresh simplex while that gains more than the tolerance
    (at most `restarts` times), because a collapsed simplex can meet the tolerances far from a
    minimum.

    **Arguments:**

    - `objective`: a traceable function of a 1-D array of `len(x0)` parameters (in the default
      float dtype) returning a scalar. Non-finite values are the caller's to avoid (a NaN at the
      best vertex stops the solve as diverged).
    - `x0`: the starting point (1-D).
    - `step`: the initial simplex's edge length along every axis.
    - `rtol`, `atol`: the termination tolerances.
    - `max_steps`: the step budget of each solve.
    - `restarts`: the most fresh simplices after the first solve (0: optimistix's solve alone).

    **Returns:** a `NelderMeadResult`.

    !!! Example
        ```python
        rosen = lambda p: jnp.sum(100 * (p[1:] - p[:-1] ** 2) ** 2 + (1 - p[:-1]) ** 2)
        res = nelder_mead(rosen, jnp.zeros(5), rtol=1e-8, atol=1e-8, max_steps=4000)
        res.x  # about [1, 1, 1, 1, 1]
        ```
    """
    x0 = np.asarray(x0).reshape(-1)
    if x0.size == 0:
        raise ValueError("nelder_mead needs at least one parameter")
    if not step > 0:
        raise ValueError(f"the simplex step must be positive, got {step}")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}")
    if int(restarts) < 0:
        raise ValueError(f"restarts must be at least 0, got {restarts}")
    run = jax.jit(lambda x: _solve(objective, x, step=float(step), rtol=float(rtol),
                                   atol=float(atol), max_steps=int(max_steps),
                                   restarts=int(restarts)))
    best, value, initial, converged, stats = run(jnp.asarray(x0, param_dtype()))
    stats = {k: int(v) for k, v in stats.items()}
    return NelderMeadResult(
        x=np.asarray(best),
        value=float(value),
        initial_value=float(initial),
        num_steps=int(stats.get("num_steps", -1)),
        converged=bool(converged),
        stats=stats,
    )


__all__ = ["NelderMeadResult", "nelder_mead", "param_dtype"]
