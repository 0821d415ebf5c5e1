"""Variance adjustment (decision D10): multiplicative factors on node standard deviations, fitted
with Nelder-Mead against ground truth.

The paper (section 4.7) follows Dorn et al. in learning factors on the standard deviations by
comparison with ground truth; the released code has no such step (`original-system.md` 9.1), so
the design here is our own:

- **Parameters.** One factor per *group* of nodes, on each node's output standard deviation
  (`Policy.with_std_scale`). The solver works on log-factors `p` (factor = exp(p)), starting at
  `p = 0` (every factor 1), so factors stay positive and a step up or down is symmetric (0.3 and
  3 are as far from 1); a smooth bound keeps them within (1e-3, 1e3) (`max_factor`), since a
  factor running off to 0 or infinity is never what a variant needs. The factors multiply
  whatever `std_scale` the policy already has.
- **Which nodes.** Only nodes whose factor can change the result: a node must produce a variance
  (its family is not `none`) and reach, directly or through sums, a node whose mean depends on
  its inputs' variances (a node whose output goes only to the program's outputs, or only
  through `add`/`sub` nodes to them, changes their variances, never their means).
- **Groups.** `"auto"` (default): one group per adjustable node when there are at most
  `max_groups`; else one group per primitive (all `sin` nodes share a factor, all `mul` nodes
  another, ...) when the adjustable nodes have at most `max_groups` distinct primitives; else
  `max_groups` contiguous blocks of near-equal size in genome order (children before parents, so
  a block is roughly a region of the program). `"node"`, `"primitive"` and `"blocks"` force a
  mode; an explicit list of index lists is used as given.
- **Objective.** A loss of the smoothed outputs at training inputs against their ground truth;
  for scenes (`adjust_variance`) the D12 training error (RMSE of [0, 1]-clipped values, NaN as
  0). A non-finite loss counts as 1e30. Monte Carlo nodes use one fixed key, so the objective is
  deterministic (common random numbers across evaluations).
- **Solver.** optimistix's Nelder-Mead with the tuple-of-scalars workaround and restarts
  (`_nelder_mead.py`), initial simplex step 0.5 in log-factor (a factor of 1.65), everything in
  one `jax.jit`: the policy's genome is closed over (static rules), the factors are a traced
  `std_scale`, so one compile serves every iteration. The best vertex is returned, so the error
  after is never above the error before (the start is a vertex).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import smoothjax
from smoothjax import Policy

from ._nelder_mead import _solve, param_dtype
from .._interpreter import node_consumers
from .._losses import clipped_rmse, rmse

#: The loss a non-finite objective value is replaced by.
NONFINITE_LOSS = 1e30
GROUP_MODES: tuple[str, ...] = ("auto", "node", "primitive", "blocks")

Groups = Sequence[Sequence[int]]


@dataclasses.dataclass(frozen=True)
class VarianceAdjustment:
    """What `adjust_std_scale` / `adjust_variance` did.

    - `factors`: the fitted factor of every group (numpy, `len(groups)`).
    - `std_scale`: the resulting per-node factors stored in the policy (numpy, one per node).
    - `groups`: the node indices of every group; `grouping`: the mode that made them.
    - `error_before`, `error_after`: the objective at factors 1 and at the fitted factors.
    - `num_steps`: Nelder-Mead steps over every solve (restarts included); `converged`: the last
      solve met its tolerances before `max_steps`.
    - `seconds`: wall time of the whole fit (compile included).

    !!! Example
        ```python
        policy, info = adjust_variance(scene.fn, "dorn", ts.x, ts.y, ts.t, ts.ground_truth)
        info.error_before, info.error_after, info.improvement, info.factors
        ```
    """

    factors: np.ndarray
    std_scale: np.ndarray
    groups: tuple[tuple[int, ...], ...]
    grouping: str
    error_before: float
    error_after: float
    num_steps: int
    converged: bool
    seconds: float

    @property
    def improvement(self) -> float:
        """error_before / error_after (1 when nothing improved)."""
        return self.error_before / self.error_after if self.error_after > 0 else float("inf")


def per_node_policy(policy: Policy | str, node_list: Sequence[Any]) -> Policy:
    """A per-node (genome) copy of `policy`: a uniform policy or preset name gets its gene on
    every node (what the interpreter does with a uniform policy, fallbacks included).

    **Arguments:**

    - `policy`: a `Policy` with a concrete genome, a uniform `Policy`, or a preset name.
    - `node_list`: the program's nodes (`smoothjax.nodes`).

    **Returns:** a `Policy` with one gene row per node.

    !!! Example
        ```python
        nodes = smoothjax.nodes(fn, x, y, t, sigma=0.5, argnums=(0, 1))
        policy = per_node_policy("dorn", nodes).with_std_scale(np.ones(len(nodes)))
        ```
    """
    if isinstance(policy, str):
        policy = Policy.preset(policy)
    if not policy.is_static:
        raise ValueError("variance adjustment needs a static policy (a concrete genome)")
    if policy.is_uniform:
        genome = np.tile(np.asarray(policy.uniform_gene, np.int32), (len(node_list), 1))
        return Policy.from_genome(node_list, genome)
    policy.check(node_list)
    return policy


def _effective_family(policy: Policy, node: Any) -> str:
    family = smoothjax.FAMILIES[int(np.asarray(policy.genome)[node.index, 0])]
    return family if family in node.families else "gaussian"


#: Primitives whose smoothed mean never depends on their inputs' variances (sums).
VARIANCE_TRANSPARENT: frozenset[str] = frozenset({"add", "sub", "add_any", "neg"})


def adjustable_nodes(node_list: Sequence[Any], policy: Policy | str) -> list[int]:
    """The nodes whose standard-deviation factor can change a smoothed program's means.

    A node qualifies when its family produces a variance (not `none`) and its output reaches,
    directly or through sums (`add`, `sub`: their means never depend on variances), a node of
    another primitive. A node that only feeds the outputs, or only sums that feed the outputs,
    changes their variances and never their means.

    **Arguments:**

    - `node_list`: the program's nodes (`smoothjax.nodes`); `policy`: its policy.

    **Returns:** their indices, in genome order.

    !!! Example
        ```python
        adjustable_nodes(nodes, "gaussian")  # e.g. [0, 1, 2, 4, ...]
        ```
    """
    policy = per_node_policy(policy, node_list)
    consumers = node_consumers(node_list)
    matters = [False] * len(node_list)
    # Consumers come after their inputs in genome order: one backward pass settles it.
    for node in sorted(node_list, key=lambda nd: nd.index, reverse=True):
        matters[node.index] = any(
            node_list[j].primitive not in VARIANCE_TRANSPARENT or matters[j]
            for j in consumers.get(node.index, ())
        )
    return [
        node.index for node in node_list
        if matters[node.index] and _effective_family(policy, node) != "none"
    ]


def variance_groups(node_list: Sequence[Any], policy: Policy | str, *, mode: str = "auto",
                    max_groups: int = 8) -> tuple[tuple[tuple[int, ...], ...], str]:
    """Group the adjustable nodes of a program for the variance adjustment.

    **Arguments:**

    - `node_list`: the program's nodes; `policy`: its policy.
    - `mode`: `"auto"`, `"node"`, `"primitive"` or `"blocks"` (see the module docstring:
      auto is per node up to `max_groups` nodes, then per primitive up to `max_groups`
      primitives, then contiguous blocks).
    - `max_groups`: the most groups `"auto"` and `"blocks"` make.

    **Returns:** `(groups, mode_used)`: a tuple of tuples of node indices, and the mode that
    made them (`"node"`, `"primitive"` or `"blocks"`).

    !!! Example
        ```python
        groups, how = variance_groups(nodes, policy, max_groups=6)
        ```
    """
    if mode not in GROUP_MODES:
        raise ValueError(f"unknown grouping {mode!r}; use one of {GROUP_MODES} or explicit groups")
    if int(max_groups) < 1:
        raise ValueError(f"max_groups must be at least 1, got {max_groups}")
    idx = adjustable_nodes(node_list, policy)
    by_prim: dict[str, list[int]] = {}
    for i in idx:
        by_prim.setdefault(node_list[i].primitive, []).append(i)
    if mode == "auto":
        mode = ("node" if len(idx) <= max_groups
                else "primitive" if len(by_prim) <= max_groups else "blocks")
    if mode == "node":
        return tuple((i,) for i in idx), mode
    if mode == "primitive":
        return tuple(tuple(v) for v in by_prim.values()), mode
    k = min(int(max_groups), len(idx))
    blocks = np.array_split(np.asarray(idx, int), k) if k else []
    return tuple(tuple(int(i) for i in b) for b in blocks if len(b)), mode


def _check_groups(groups: Groups, n: int) -> tuple[tuple[int, ...], ...]:
    out, seen = [], set()
    for g in groups:
        g = tuple(int(i) for i in g)
        if not g:
            raise ValueError("a variance group is empty")
        for i in g:
            if not 0 <= i < n:
                raise ValueError(f"node index {i} is out of range for a program of {n} nodes")
            if i in seen:
                raise ValueError(f"node {i} is in two variance groups")
            seen.add(i)
        out.append(g)
    if not out:
        raise ValueError("no variance groups")
    return tuple(out)


def _float_dtype(tree: Any) -> Any:
    dts = [jnp.result_type(x) for x in jax.tree_util.tree_leaves(tree)]
    dts = [d for d in dts if jnp.issubdtype(d, jnp.floating)]
    return jnp.result_type(*dts) if dts else jnp.float32


def adjust_std_scale(
    fn: Callable,
    policy: Policy | str,
    args: Sequence[Any],
    target: Any,
    *,
    sigma: Any,
    argnums: int | Sequence[int] = 0,
    loss: Callable[[Any, Any], Any] = rmse,
    groups: str | Groups | None = None,
    max_groups: int = 8,
    max_steps: int = 300,
    step: float = 0.5,
    rtol: float = 1e-3,
    atol: float = 1e-4,
    max_factor: float = 1e3,
    key: Any = None,
    nodes: Sequence[Any] | None = None,
) -> tuple[Policy, VarianceAdjustment]:
    """Fit multiplicative factors on node standard deviations of any smoothed function (D10).

    Minimises `loss(smooth(fn, sigma, argnums=argnums, policy=adjusted)(*args), target)` over
    one log-factor per group with Nelder-Mead, starting at factor 1, in a single jitted solve.

    **Arguments:**

    - `fn`: the function that is smoothed (any JAX function `smoothjax.smooth` accepts).
    - `policy`: its policy (a genome `Policy`, a uniform one or a preset name); an existing
      `std_scale` is the starting point the factors multiply.
    - `args`: the arguments to evaluate it at (typically batched training inputs).
    - `target`: the ground truth, a pytree `loss` compares the outputs with.
    - `sigma`, `argnums`, `key`: as for `smoothjax.smooth` (the key is fixed for every
      evaluation, so Monte Carlo nodes give a deterministic objective).
    - `loss`: `loss(outputs, target) -> scalar` (default `rmse`; scenes use `clipped_rmse`).
    - `groups`: a mode (`"auto"` when None, `"node"`, `"primitive"`, `"blocks"`) or explicit
      groups (a list of lists of node indices); `max_groups`: the cap for the automatic modes.
    - `max_steps`, `step`, `rtol`, `atol`: Nelder-Mead's budget per solve (a fit restarts at
      most 3 times, so it takes at most 4 x `max_steps` steps), initial simplex step (in
      log-factor) and tolerances (see `nelder_mead`).
    - `max_factor`: factors stay within (1 / max_factor, max_factor): the factor of a
      log-parameter p is exp(L tanh(p / L)) with L = ln(max_factor), which is exp(p) near 1.
    - `nodes`: the program's node list, if already computed.

    **Returns:** `(adjusted_policy, info)`: the per-node policy with `std_scale` set, and a
    `VarianceAdjustment`.

    !!! Example
        ```python
        policy, info = adjust_std_scale(f, "gaussian", (xs,), f_true(xs), sigma=0.5)
        info.error_before, info.error_after, info.factors
        ```
    """
    start = time.perf_counter()
    args = tuple(args)
    node_list = list(nodes) if nodes is not None else smoothjax.nodes(
        fn, *args, sigma=sigma, argnums=argnums)
    base_policy = per_node_policy(policy, node_list)
    n = len(node_list)
    if groups is None or isinstance(groups, str):
        group_list, grouping = variance_groups(node_list, base_policy, mode=groups or "auto",
                                               max_groups=max_groups)
    else:
        group_list, grouping = _check_groups(groups, n), "explicit"
    if not max_factor > 1:
        raise ValueError(f"max_factor must be above 1, got {max_factor}")
    if not group_list:
        raise ValueError("this program has no node whose standard deviation affects its result")
    dtype = _float_dtype(args)
    base = (np.ones(n, np.float64) if base_policy.std_scale is None
            else np.asarray(base_policy.std_scale, np.float64))
    if base.shape != (n,):
        raise ValueError(f"the policy's std_scale has shape {base.shape}, expected ({n},)")
    node_idx = np.array([i for g in group_list for i in g], np.int32)
    group_of = np.array([k for k, g in enumerate(group_list) for _ in g], np.int32)

    bound = float(np.log(max_factor))

    def factors_of(logf: Any) -> Any:
        # A smooth bound: exp(L tanh(p / L)) is exp(p) near p = 0 and stays in (1/max, max).
        return jnp.exp(bound * jnp.tanh(jnp.asarray(logf) / bound))

    def scales(logf: Any) -> Any:
        factor = factors_of(logf)[group_of]
        return jnp.asarray(base, factor.dtype).at[node_idx].multiply(factor).astype(dtype)

    def objective(logf: Any, call_args: Any, call_target: Any) -> Any:
        adjusted = base_policy.with_std_scale(scales(logf))
        out = smoothjax.smooth(fn, sigma, argnums=argnums, policy=adjusted, key=key)(*call_args)
        value = jnp.asarray(loss(out, call_target), param_dtype())
        return jnp.where(jnp.isfinite(value), value, NONFINITE_LOSS)

    @jax.jit
    def fit(x0, call_args, call_target):
        return _solve(lambda p: objective(p, call_args, call_target), x0, step=float(step),
                      rtol=float(rtol), atol=float(atol), max_steps=int(max_steps))

    x0 = jnp.zeros(len(group_list), param_dtype())
    best, after, before, converged, stats = fit(x0, args, target)
    best = np.asarray(best, np.float64)
    std_scale = np.asarray(scales(best), np.float32 if dtype == jnp.float32 else dtype)
    info = VarianceAdjustment(
        factors=np.asarray(factors_of(best), np.float64),
        std_scale=std_scale,
        groups=tuple(group_list),
        grouping=grouping,
        error_before=float(before),
        error_after=float(after),
        num_steps=int(stats["num_steps"]),
        converged=bool(converged),
        seconds=time.perf_counter() - start,
    )
    return base_policy.with_std_scale(std_scale), info


def adjust_variance(
    fn: Callable,
    policy: Policy | str,
    train_x: Any,
    train_y: Any,
    train_t: Any,
    ground_truth: Any,
    *,
    sigma: Any = 0.5,
    argnums: int | Sequence[int] = (0, 1),
    groups: str | Groups | None = None,
    max_groups: int = 8,
    max_steps: int = 300,
    step: float = 0.5,
    rtol: float = 1e-3,
    atol: float = 1e-4,
    max_factor: float = 1e3,
    key: Any = None,
    nodes: Sequence[Any] | None = None,
) -> tuple[Policy, VarianceAdjustment]:
    """The variance adjustment of a scene variant: `adjust_std_scale` on a pixel function
    `fn(x, y, t) -> (r, g, b)` at the training points, scored by the D12 training error
    (`clipped_rmse`, equal to `smoothjax.render.training_error`).

    **Arguments:**

    - `fn`: the scene's pixel function (`scene.fn`); `policy`: the variant's policy.
    - `train_x`, `train_y`, `train_t`: the training points (`TrainingSet.x`, `.y`, `.t`).
    - `ground_truth`: their (n, 3) ground truth (`TrainingSet.ground_truth`).
    - `sigma`, `argnums`: the pixel footprint (0.5 px in x and y; t exact).
    - the rest: as for `adjust_std_scale`.

    **Returns:** `(adjusted_policy, info)` (see `adjust_std_scale`); `info.error_before` and
    `info.error_after` are training errors.

    !!! Example
        ```python
        scene = get_scene("checkerboard")
        ts = training_set(scene)
        policy, info = adjust_variance(scene.fn, "dorn", ts.x, ts.y, ts.t, ts.ground_truth)
        print(info.error_before, "->", info.error_after)
        ```
    """
    args = tuple(jnp.asarray(a, jnp.float32) for a in (train_x, train_y, train_t))
    return adjust_std_scale(
        fn, policy, args, jnp.asarray(ground_truth, jnp.float32), sigma=sigma, argnums=argnums,
        loss=clipped_rmse, groups=groups, max_groups=max_groups, max_steps=max_steps, step=step,
        rtol=rtol, atol=atol, max_factor=max_factor, key=key, nodes=nodes)


__all__ = ["GROUP_MODES", "VARIANCE_TRANSPARENT", "VarianceAdjustment", "adjust_std_scale",
           "adjust_variance", "adjustable_nodes", "clipped_rmse", "per_node_policy", "rmse",
           "variance_groups"]
