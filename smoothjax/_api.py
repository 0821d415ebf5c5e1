"""The public transforms: `smooth`, `smooth_moments`, `nodes` and `calibrate`."""

from __future__ import annotations

import functools
import zlib
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import _compat
from . import _rules  # noqa: F401  (registers every rule)
from ._evaluation import eval_jaxpr
from ._errors import PolicyMismatchError
from ._interpreter import Interpreter, NodeInfo
from ._policy import CORRELATION_INDEX, FAMILIES, Policy, program_fingerprint
from ._random import input_sites
from ._values import Random, is_random

PolicyLike = Policy | str | None
#: How Monte Carlo nodes key their draws (`smooth`'s `draws`).
DRAWS = ("pattern", "point")


def _as_policy(policy: PolicyLike) -> Policy:
    if policy is None:
        return Policy.uniform("gaussian")
    if isinstance(policy, str):
        return Policy.preset(policy)
    if isinstance(policy, Policy):
        return policy
    raise TypeError(f"policy must be a Policy, a preset name or None, got {type(policy).__name__}")


def _normalise_argnums(argnums: int | Sequence[int], nargs: int) -> tuple[int, ...]:
    nums = (argnums,) if isinstance(argnums, int) else tuple(argnums)
    if not nums:
        raise ValueError("argnums must name at least one argument")
    out = []
    for n in nums:
        if not isinstance(n, (int, np.integer)):
            raise TypeError(f"argnums must be integers, got {n!r}")
        if not -nargs <= n < nargs:
            raise ValueError(
                f"argnums {n} is out of range for a function called with {nargs} arguments")
        out.append(int(n) % nargs)
    if len(set(out)) != len(out):
        raise ValueError(f"argnums {argnums} repeats an argument")
    return tuple(out)


def _sigma_trees(sigma: Any, smoothed_args: Sequence[Any], argnums: tuple[int, ...]) -> list:
    """One sigma pytree per smoothed argument, matching its structure."""
    if sigma is None:
        raise TypeError(
            "smooth needs `sigma` (a scalar, or a pytree matching the smoothed arguments)")
    leaves = jax.tree_util.tree_leaves(sigma)
    if len(leaves) == 1 and jnp.ndim(leaves[0]) == 0 and not isinstance(sigma, (tuple, list, dict)):
        return [jax.tree_util.tree_map(lambda _: sigma, a) for a in smoothed_args]
    trees = ([sigma] if len(argnums) == 1
             else list(sigma) if isinstance(sigma, (tuple, list)) else None)
    if trees is None or len(trees) != len(argnums):
        raise ValueError(
            f"sigma must be a scalar or have one entry per smoothed argument ({len(argnums)}), "
            f"got {type(sigma).__name__}"
        )
    out = []
    for arg, tree, num in zip(smoothed_args, trees, argnums):
        if (jax.tree_util.tree_structure(tree) == jax.tree_util.tree_structure(0.0)
                and not isinstance(arg, (int, float))
                and jax.tree_util.tree_structure(arg) != jax.tree_util.tree_structure(0.0)):
            tree = jax.tree_util.tree_map(lambda _: tree, arg)
        if (jax.tree_util.tree_structure(tree, is_leaf=lambda x: x is None)
                != jax.tree_util.tree_structure(arg)):
            raise ValueError(
                f"the sigma for argument {num} has structure "
                f"{jax.tree_util.tree_structure(tree, is_leaf=lambda x: x is None)}, but the "
                f"argument has {jax.tree_util.tree_structure(arg)}"
            )
        out.append(tree)
    return out


def _check_sigma(value: Any, where: str) -> tuple[Any, bool]:
    """Validate one sigma leaf. Returns (sigma, is_exactly_zero)."""
    if value is None:
        return 0.0, True
    if isinstance(value, jax.core.Tracer):
        return value, False
    arr = np.asarray(value)
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"sigma for {where} must be real, got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"sigma for {where} must be finite, got {value!r}")
    if np.any(arr < 0):
        raise ValueError(f"sigma for {where} must be non-negative, got {value!r}")
    return value, bool(np.all(arr == 0))


def _strongly_typed(leaf: Any) -> Any:
    """A Python float or weakly typed float array as a strongly typed array of its dtype: the
    traced program (and so every node's path, which policies are keyed by) is then the same
    whether the caller passes `t=0.0` or `t=jnp.float32(0.0)`."""
    try:
        weak = jax.typeof(leaf).weak_type
    except TypeError:  # not an array-like leaf: left for JAX to reject
        return leaf
    if weak and jnp.issubdtype(jnp.result_type(leaf), jnp.floating):
        return jnp.asarray(leaf, jnp.result_type(leaf))
    return leaf


class _Prepared:
    """The flattened call: which leaves are smoothed, with which sigma."""

    def __init__(self, fun, sigma, argnums, args, kwargs):
        self.argnums = _normalise_argnums(argnums, len(args))
        sig_trees = _sigma_trees(sigma, [args[i] for i in self.argnums], self.argnums)
        flat, self.in_tree = jax.tree_util.tree_flatten(args)
        self.flat = [_strongly_typed(leaf) for leaf in flat]
        self.sigmas: list[Any] = [None] * len(self.flat)
        # Map every leaf to its argument.
        offsets, start = [], 0
        for a in args:
            n = len(jax.tree_util.tree_leaves(a))
            offsets.append((start, n))
            start += n
        for num, tree in zip(self.argnums, sig_trees):
            first, count = offsets[num]
            sig_leaves = jax.tree_util.tree_leaves(tree, is_leaf=lambda x: x is None)
            for j, s in enumerate(sig_leaves):
                leaf = self.flat[first + j]
                where = f"argument {num}, leaf {j}"
                s, zero = _check_sigma(s, where)
                dtype = jnp.result_type(leaf)
                if not zero and not jnp.issubdtype(dtype, jnp.floating):
                    raise TypeError(
                        f"{where} has dtype {dtype}: only real floating inputs can be smoothed "
                        "(give it sigma 0 or None to keep it exact)"
                    )
                if not zero:
                    shape = jnp.shape(leaf)
                    if jnp.ndim(s) > len(shape) or not _broadcastable(jnp.shape(s), shape):
                        raise ValueError(
                            f"sigma of shape {jnp.shape(s)} for {where} does not broadcast to "
                            f"its shape {shape}"
                        )
                    self.sigmas[first + j] = s
        self.kwargs = kwargs
        self.fun = fun

    def flat_fun(self, *leaves):
        args = jax.tree_util.tree_unflatten(self.in_tree, leaves)
        return self.fun(*args, **self.kwargs)

    @property
    def smoothed_leaves(self) -> list[int]:
        return [i for i, s in enumerate(self.sigmas) if s is not None]


def _broadcastable(small, big) -> bool:
    for a, b in zip(reversed(small), reversed(big)):
        if a not in (1, b):
            return False
    return True


def _static_genes(policy: Policy) -> np.ndarray:
    """A static policy's genes, one (family, correlation, count) row per node (one row if
    uniform)."""
    return np.asarray(policy.uniform_gene if policy.is_uniform else policy.genome).reshape(-1, 3)


def _needs_lin(policy: Policy) -> bool:
    """Whether values must carry the linearisation (affine correlations, delta nodes)."""
    if not policy.is_static:
        return True
    genes = _static_genes(policy)
    return bool(np.any(genes[:, 1] == CORRELATION_INDEX["affine"])
                or np.any(genes[:, 0] == FAMILIES.index("delta")))


def _may_sample(policy: Policy) -> bool:
    """Whether a node may draw Monte Carlo samples: a static gene's family is `mc`, or a
    dynamic genome may select it."""
    if not policy.is_static:
        return "mc" in policy.families
    return bool(np.any(_static_genes(policy)[:, 0] == FAMILIES.index("mc")))


def _inputs(prep: _Prepared, leaves, track_lin: bool) -> list:
    smoothed = prep.smoothed_leaves
    invals = []
    for i, leaf in enumerate(leaves):
        s = prep.sigmas[i]
        if s is None:
            invals.append(leaf)
            continue
        mean = jnp.asarray(leaf)
        std = jnp.broadcast_to(jnp.asarray(s, mean.dtype), mean.shape)
        lin = None
        if track_lin:
            tangents = jnp.stack(
                [std if j == i else jnp.zeros_like(mean) for j in smoothed]
            )
            lin = (mean, tangents)
        invals.append(
            Random(mean, jnp.square(std), dtype=mean.dtype,
                   uid=zlib.crc32(f"input/{i}".encode()) & 0x7FFFFFFF, lin=lin)
        )
    return invals


def _run(prep: _Prepared, leaves, policy: Policy, key, record: bool = False, scope_nodes=False,
         draws: str = "pattern"):
    closed = jax.make_jaxpr(prep.flat_fun)(*leaves)
    track = _needs_lin(policy)
    interp = Interpreter(
        policy,
        key if key is not None else jax.random.PRNGKey(0),
        num_directions=len(prep.smoothed_leaves),
        track_lin=track,
        record=record,
        scope_nodes=scope_nodes,
        site=input_sites(leaves) if draws == "point" and _may_sample(policy) else None,
    )
    outs = interp.eval_jaxpr(closed, _inputs(prep, leaves, track), ())
    if not policy.is_uniform and not record:
        missing = interp.visited - set(policy.node_paths)
        if missing or (len(interp.visited) != len(policy.node_paths)):
            raise PolicyMismatchError(
                f"the policy (program {policy.fingerprint}, {len(policy.node_paths)} nodes) does "
                f"not match this program ({len(interp.visited)} nodes): it was made for another "
                "function, other input shapes, or another JAX version"
            )
    out_tree = jax.tree_util.tree_structure(jax.eval_shape(prep.flat_fun, *leaves))
    return outs, out_tree, interp


def _moments_of(value):
    if is_random(value):
        return value.mean, value.var
    value = jnp.asarray(value)
    fdt = value.dtype if jnp.issubdtype(value.dtype, jnp.inexact) else jnp.result_type(float)
    return value, jnp.zeros(value.shape, fdt)


def smooth(
    fun: Callable | None = None,
    sigma: Any = None,
    *,
    argnums: int | Sequence[int] = 0,
    policy: PolicyLike = None,
    key: Any = None,
    draws: str = "pattern",
) -> Callable:
    """Approximate the convolution of `fun` with a Gaussian: x -> E[fun(x + sigma Z)].

    The function is traced to a jaxpr and re-interpreted with every primitive replaced by a rule
    that propagates the mean and the variance of its inputs (Yang & Barnes 2018). The result is a
    plain JAX function: it composes with `jax.jit`, `jax.vmap` and `jax.grad`.

    **Arguments:**

    - `fun`: the function to smooth. Omit it to use `smooth` as a decorator:
      `@smoothjax.smooth(sigma=0.5)`.
    - `sigma`: the standard deviation of the kernel: a scalar for every smoothed input, or a pytree
      matching the smoothed arguments (one entry per argument when `argnums` is a tuple). 0 or
      `None` keeps a leaf exact.
    - `argnums`: which positional arguments are smoothed.
    - `policy`: which approximation each node uses: a preset name (`"gaussian"` (default),
      `"dorn"`, `"mc8"`, `"box"`, ...) or a `smoothjax.Policy`. A policy with a traced genome is
      dynamic (see `Policy`).
    - `key`: PRNG key for Monte Carlo nodes (default `jax.random.PRNGKey(0)`).
    - `draws`: how Monte Carlo nodes key their draws. `"pattern"` (default): by the element's
      index in the array, one pattern of offsets for every call of a shape, which XLA computes
      once for a loop over tiles (a renderer's tiles then share their offsets, as hardware MSAA's
      pixels share a sample pattern). `"point"`: by a hash of the input point's bits, so the
      values do not depend on how the points are split into calls, tiles or `vmap` batches, and
      no two points share offsets; the draws are then computed for every call.

    **Returns:**

    A function with `fun`'s signature returning the smoothed means (probabilities for boolean
    outputs).

    !!! Example
        ```python
        f = smoothjax.smooth(lambda x: jnp.floor(x), sigma=0.5)
        f(0.0)  # about -0.5
        g = smoothjax.smooth(jnp.floor, 0.5, policy="mc8", draws="point")
        g(jnp.linspace(0.0, 1.0, 5))  # the same values however the points are batched
        ```
    """
    if fun is None or not callable(fun):
        if fun is not None and sigma is None:
            sigma, fun = fun, None
        return functools.partial(smooth, sigma=sigma, argnums=argnums, policy=policy, key=key,
                                 draws=draws)
    moments = smooth_moments(fun, sigma, argnums=argnums, policy=policy, key=key, draws=draws)

    @functools.wraps(fun)
    def smoothed(*args, **kwargs):
        means, _ = moments(*args, **kwargs)
        return means

    return smoothed


def unsmoothed(fun: Callable) -> Callable:
    """`fun` unchanged, evaluated as a smoothed program evaluates its exact parts: its jaxpr
    equation by equation, with the exact substitutes for XLA:CPU's library calls (a remainder
    by a power of two, `smoothjax/_evaluation.py`). The values are bitwise `fun`'s, but that
    a subnormal dividend, which XLA:CPU flushes to zero before its library call, keeps fmod's
    exact remainder.

    This is the baseline to time smoothed programs against. Written plainly, `x % 1.0` can
    compile to a scalar `fmodf` call per element (with multi-output fusion, XLA makes the
    divisor a parameter of the fusion), which no smoothed program pays: on sin_quadratic_bumps
    the plain frame took 3.98x the time of this one (`python -m benchmarks.probe_remainder
    sin_quadratic_bumps plain`).

    **Arguments:** `fun`: any JAX function (pytrees in and out).

    **Returns:** a function with `fun`'s signature and values; compose it with `jax.jit`,
    `jax.vmap` and `jax.grad` as `fun`.

    !!! Example
        ```python
        f = jax.jit(smoothjax.unsmoothed(lambda x: jnp.remainder(x, 1.0)))
        f(jnp.array([-0.25, 1.5]))  # [0.75, 0.5], without a call to fmodf
        ```
    """

    @functools.wraps(fun)
    def evaluated(*args, **kwargs):
        leaves, in_tree = jax.tree_util.tree_flatten((args, kwargs))
        leaves = [leaf if isinstance(leaf, (jax.Array, np.ndarray, jax.core.Tracer))
                  else jnp.asarray(leaf) for leaf in leaves]

        def flat_fun(*flat):
            a, k = jax.tree_util.tree_unflatten(in_tree, flat)
            return fun(*a, **k)

        closed, shapes = jax.make_jaxpr(flat_fun, return_shape=True)(*leaves)
        jaxpr, consts = _compat.open_jaxpr(closed)
        outs = eval_jaxpr(jaxpr, consts, leaves)
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(shapes), outs)

    return evaluated


def smooth_moments(
    fun: Callable | None = None,
    sigma: Any = None,
    *,
    argnums: int | Sequence[int] = 0,
    policy: PolicyLike = None,
    key: Any = None,
    draws: str = "pattern",
) -> Callable:
    """Like `smooth`, returning `(means, variances)`: two pytrees shaped like `fun`'s output.

    !!! Example
        ```python
        mean, var = smoothjax.smooth_moments(jnp.sin, 0.1)(1.0)
        ```
    """
    if fun is None or not callable(fun):
        if fun is not None and sigma is None:
            sigma, fun = fun, None
        return functools.partial(smooth_moments, sigma=sigma, argnums=argnums, policy=policy,
                                 key=key, draws=draws)
    resolved = _as_policy(policy)
    if draws not in DRAWS:
        raise ValueError(f"draws must be one of {DRAWS}, got {draws!r}")

    @functools.wraps(fun)
    def run(*args, **kwargs):
        prep = _Prepared(fun, sigma, argnums, args, kwargs)
        outs, out_tree, _ = _run(prep, prep.flat, resolved, key, draws=draws)
        pairs = [_moments_of(o) for o in outs]
        means = jax.tree_util.tree_unflatten(out_tree, [m for m, _ in pairs])
        variances = jax.tree_util.tree_unflatten(out_tree, [v for _, v in pairs])
        return means, variances

    return run


def nodes(
    fun: Callable, *example_args: Any, sigma: Any, argnums: int | Sequence[int] = 0, **kwargs: Any
) -> list[NodeInfo]:
    """List the nodes of `fun`'s smoothed program: the equations a policy assigns rules to.

    **Arguments:**

    - `fun`, `example_args`, `kwargs`: the function and an example call (only shapes and dtypes
      matter).
    - `sigma`, `argnums`: as for `smooth`.

    **Returns:**

    A list of `NodeInfo` (index, stable path id, primitive, applicable families, source line,
    shape, input nodes), in genome order.

    !!! Example
        ```python
        for node in smoothjax.nodes(jnp.sin, 1.0, sigma=0.5):
            print(node.index, node.primitive, node.families, node.source)
        ```
    """
    prep = _Prepared(fun, sigma, argnums, example_args, kwargs)
    holder = {}

    def probe(*leaves):
        outs, _, interp = _run(prep, leaves, Policy.uniform("gaussian"), None, record=True)
        holder["interp"] = interp
        return [o.mean if is_random(o) else o for o in outs]

    jax.eval_shape(probe, *prep.flat)
    return list(holder["interp"].recorded.values())


def fingerprint(node_list: Sequence[NodeInfo]) -> str:
    """The program fingerprint policies are stamped with (a hash of the nodes' stable ids).

    !!! Example
        ```python
        smoothjax.fingerprint(smoothjax.nodes(f, x, sigma=0.5))  # e.g. 'b1f393480eadc191'
        ```
    """
    return program_fingerprint([n.path for n in node_list])


def calibrate(
    fun: Callable,
    policy: Policy,
    *example_args: Any,
    sigma: Any,
    argnums: int | Sequence[int] = 0,
    key: Any = None,
    **kwargs: Any,
) -> Policy:
    """Estimate the constant correlations (D4) of every two-operand node and store them in
    `policy`: the pooled within-point Pearson correlation of the node's operands over 32 jittered
    samples of each example input (for a scene: the training points with their sigma jitter).

    **Returns:** `policy` with its `rho` filled in.

    !!! Example
        ```python
        policy = smoothjax.calibrate(f, policy, xs, sigma=0.5)
        ```
    """
    if policy.is_uniform:
        raise ValueError("calibrate needs a per-node policy (Policy.from_genome): a uniform "
                         "policy has no per-node correlations to fill in")
    node_list = nodes(fun, *example_args, sigma=sigma, argnums=argnums, **kwargs)
    policy.check(node_list)
    prep = _Prepared(fun, sigma, argnums, example_args, kwargs)
    closed = jax.make_jaxpr(prep.flat_fun)(*prep.flat)

    def pooled_moments(key, *leaves):
        # Compiled as one program: interpreted op by op, the sampling costs seconds per node.
        interp = Interpreter(Policy.uniform("mc", n=32), key,
                             num_directions=len(prep.smoothed_leaves))
        interp.correlations = {}
        interp.eval_jaxpr(closed, _inputs(prep, leaves, False), ())
        return interp.correlations

    correlations = jax.jit(pooled_moments)(
        key if key is not None else jax.random.PRNGKey(1), *prep.flat
    )
    rho = np.zeros(len(node_list), np.float32)
    for node in node_list:
        if node.path in correlations:
            cov, va, vb = (float(x) for x in correlations[node.path])
            if va > 0 and vb > 0:
                rho[node.index] = float(np.clip(cov / np.sqrt(va * vb), -1.0, 1.0))
    return policy.with_rho(rho)
