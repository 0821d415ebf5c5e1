"""Nelder-Mead through optimistix, with the workaround for optimistix 0.1.0's degenerate simplex.

optimistix 0.1.0 builds the initial simplex of a 1-D array `y0` with `jnp.unravel_index` on the
(n + 1, n) array, so the simplex edges span a 2-D subspace whatever n is; the solver then
searches that subspace only and still reports success (`cpu-performance.md` section 2). With
the parameters passed as a *tuple of 0-d scalars* every leaf gets its own vertex and the simplex
is the standard one: y0 plus `step` along each coordinate axis. The parameters are also kept in
the default float dtype (float64 under `jax_enable_x64`), because a float32 `y0` with x64 on
hits a `lax.cond` dtype error inside the solver; the objective's value is cast to that dtype.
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
    - `num_steps`: solver steps taken (one or two objective evaluations each, n + 1 for a
      shrink); `converged`: whether the tolerances were met before `max_steps`.
    - `stats`: optimistix's counters (reflections, expansions, contractions, shrinkages).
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


def _solve(objective: Callable[[Any], Any], x0: Any, *, step: float, rtol: float, atol: float,
           max_steps: int) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
    """Traceable core: (best x, f(best), f(x0), steps, stats). Call it inside `jax.jit`."""
    dtype = param_dtype()
    x0 = jnp.asarray(x0, dtype).reshape(-1)
    n = x0.shape[0]

    def fn(params: tuple[Any, ...], _args: Any) -> Any:
        value = objective(jnp.stack(params))
        return jnp.asarray(value, dtype).reshape(())

    # adelta is the simplex step along each axis (rdelta = 0: the same step at every coordinate,
    # also where x0 is 0, which is where the log-factors start).
    solver = optx.NelderMead(rtol=rtol, atol=atol, rdelta=0.0, adelta=step)
    y0 = tuple(x0[i] for i in range(n))
    sol = optx.minimise(fn, solver, y0, max_steps=max_steps, throw=False)
    best = jnp.stack(sol.value)
    values = jax.vmap(lambda p: fn(tuple(p[i] for i in range(n)), None))(jnp.stack([x0, best]))
    # On a plateau the simplex can drift without improving: keep x0 unless strictly better.
    better = values[1] < values[0]
    best = jnp.where(better, best, x0)
    values = values.at[1].set(jnp.where(better, values[1], values[0]))
    stats = {k: v for k, v in sol.stats.items() if k != "max_steps"}
    converged = sol.result == optx.RESULTS.successful
    return best, values[1], values[0], converged, stats


def nelder_mead(objective: Callable[[Any], Any], x0: Any, *, step: float = 0.5,
                rtol: float = 1e-4, atol: float = 1e-6, max_steps: int = 1000) -> NelderMeadResult:
    """Minimise `objective` with optimistix's Nelder-Mead from `x0`, in one jitted solve.

    The parameters go to the solver as a tuple of 0-d scalars, so the initial simplex is
    `x0` plus `step` times each unit vector (not optimistix 0.1.0's degenerate one for a 1-D
    array). The solve stops when both the simplex's spread and the spread of its values are
    below `atol + rtol * |best|` (optimistix's test, max norm), or after `max_steps`.

    **Arguments:**

    - `objective`: a traceable function of a 1-D array of `len(x0)` parameters (in the default
      float dtype) returning a scalar. Non-finite values are the caller's to avoid (a NaN at the
      best vertex stops the solve as diverged).
    - `x0`: the starting point (1-D).
    - `step`: the initial simplex's edge length along every axis.
    - `rtol`, `atol`: the termination tolerances.
    - `max_steps`: the step budget.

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
    run = jax.jit(lambda x: _solve(objective, x, step=float(step), rtol=float(rtol),
                                   atol=float(atol), max_steps=int(max_steps)))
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
