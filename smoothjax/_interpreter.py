"""The smoothing interpreter: walks a jaxpr and replaces every primitive by a (mean, variance) rule.

Each equation is handled in one of four ways:
1. every input exact -> the original primitive is bound (the symbolic-zero fast path);
2. control flow or a call -> its handler (`_rules/control.py`), which interprets the body inline;
3. structural or linear in the operand pattern -> the exact rule, not a node;
4. otherwise the equation is a *node*: the policy picks a family, and that family's rule runs
   (static policy), or the genome selects it at run time (dynamic policy: a switch over the
   node's families, and for quadrature over the count, so that an individual of a population
   evaluated under `lax.map` runs only the rules it chose).

Node ids are paths: the equation's position in the jaxpr, through every nested sub-jaxpr, plus the
primitive name (`"7/jit/3:sin"`). They do not depend on shapes or on the order of tracing, so
they are stable for a given function, input structure and JAX version.
"""

from __future__ import annotations

import dataclasses
import zlib
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import _compat
from ._evaluation import bind
from ._errors import CUSTOM_RULE_HINT, IntegerSmoothingError, UnsupportedPrimitiveError
from ._policy import (
    CORRELATIONS,
    FALLBACK_FAMILY,
    FAMILIES,
    FAMILY_INDEX,
    MAX_SAMPLES,
    QUADRATURE_ORDER_FOR_COUNT,
    SAMPLE_COUNTS,
    Gene,
    Policy,
)
from ._random import normals, normals_at, seed_from_key
from ._registry import PrimitiveRule, control_handler, families_for, lookup, supported_primitives
from ._values import Random, is_random, mean_of


@dataclasses.dataclass(frozen=True)
class NodeInfo:
    """One node of a smoothed program, as `smoothjax.nodes` lists it.

    - `index`: the node's row in a genome.
    - `path`: the stable id (position in the inlined program and primitive name).
    - `primitive`: the primitive's name.
    - `families`: the approximation families that apply to it.
    - `source`: the user's `file:line (function)` that created it.
    - `shape`, `dtype`: of its (first) output.
    - `inputs`: indices of the nodes whose outputs feed it (through non-node operations).
    - `random_operands`: how many of its operands are random (2 for the binary nodes whose
      correlation mode matters).
    - `flat`: its derivative is identically zero (a comparison, floor, sign, ...), so that
      linearised (`delta`) it passes on no variance.

    !!! Example
        ```python
        node = smoothjax.nodes(lambda x: jnp.sin(x) > 0, jnp.ones(4), sigma=0.5)[0]
        node.primitive, node.source, node.families  # 'sin', 'you.py:3 (<lambda>)', (...)
        ```
    """

    index: int
    path: str
    primitive: str
    families: tuple[str, ...]
    source: str
    shape: tuple[int, ...]
    dtype: str
    inputs: tuple[int, ...] = ()
    random_operands: int = 1
    flat: bool = False

    @property
    def id(self) -> str:
        return f"n{self.index}:{self.primitive}@{self.source.split(' ')[0].split('/')[-1]}"


def node_consumers(node_list: Sequence[NodeInfo]) -> dict[int, list[int]]:
    """The nodes each node feeds, by index (the inverse of `NodeInfo.inputs`)."""
    consumers: dict[int, list[int]] = {node.index: [] for node in node_list}
    for node in node_list:
        for i in node.inputs:
            consumers[int(i)].append(node.index)
    return consumers


def _hashable(value: Any) -> Any:
    try:
        hash(value)
        return value
    except TypeError:
        if isinstance(value, np.ndarray) and value.size <= 16:
            return (value.dtype.str, value.shape, value.tobytes())
        return ("id", id(value))


def _cse_key(eqn: Any, invals: list) -> Any:
    """A key for structurally identical equations on random values (None: do not merge)."""
    if eqn.primitive.name in ("scan", "while", "cond") or eqn.effects:
        return None
    params = tuple(sorted((k, _hashable(v)) for k, v in eqn.params.items()))
    args = []
    for v in invals:
        if is_random(v) or isinstance(v, jax.Array) or isinstance(v, jax.core.Tracer):
            args.append(("id", id(v)))
        else:
            args.append(_hashable(v))
    return (eqn.primitive.name, params, tuple(args))


def _uid(path: str, k: int = 0) -> int:
    return zlib.crc32(f"{path}#{k}".encode()) & 0x7FFFFFFF


def _out_avals(eqn: Any) -> list[Any]:
    return [v.aval for v in eqn.outvars]


def _is_flat(eqn: Any, boolean: bool) -> bool:
    """Whether the equation's derivative is identically zero: no float input or output, or a
    jvp whose tangent outputs do not depend on the input tangents (JAX's symbolic zeros, as for
    floor and sign)."""
    avals = [v.aval for v in eqn.invars]
    floats = [i for i, a in enumerate(avals) if jnp.issubdtype(a.dtype, jnp.inexact)]
    if (boolean or not floats
            or not all(jnp.issubdtype(a.dtype, jnp.inexact) for a in _out_avals(eqn))):
        return True

    def tangents(primals, dots):
        def at(*xs):
            args = list(primals)
            for i, x in zip(floats, xs):
                args[i] = x
            return bind(eqn, args)

        return jax.jvp(at, [primals[i] for i in floats], dots)[1]

    structs = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in avals]
    try:
        closed = jax.make_jaxpr(tangents)(structs, [structs[i] for i in floats])
    except NotImplementedError:  # no jvp rule: not known to be flat
        return False
    jaxpr = closed.jaxpr
    depends = set(jaxpr.invars[len(avals):])
    for e in jaxpr.eqns:
        if any(not _compat.is_literal(v) and v in depends for v in e.invars):
            depends.update(e.outvars)
    return not any(not _compat.is_literal(v) and v in depends for v in jaxpr.outvars)


def _float_dtype(values: Sequence[Any]) -> Any:
    for v in values:
        if is_random(v):
            return jnp.result_type(v.mean)
    return jnp.result_type(float)


class Interpreter:
    """Runs one smoothed trace. Holds the policy, the PRNG key and the node bookkeeping."""

    def __init__(
        self,
        policy: Policy,
        key: Any,
        *,
        num_directions: int = 0,
        track_lin: bool = False,
        record: bool = False,
        scope_nodes: bool = False,
        site: Any = None,
    ):
        self.policy = policy
        self.key = key
        # `site`: `input_sites` of the inputs where draws are keyed by the input point, or None
        self.seed = seed_from_key(key, site)
        self.dynamic = not policy.is_static
        self.num_directions = num_directions
        self.track_lin = track_lin
        self.recorded: dict[str, NodeInfo] | None = {} if record else None
        # Trace each node inside a named scope (for `node_costs`).
        self.scope_nodes = scope_nodes
        self.visited: set[str] = set()
        # Source lines of the enclosing calls: equations inside a jnp helper's jit (jnp.where,
        # jnp.clip, %) may carry no user frame of their own.
        self.source_stack: list[str] = []
        # Common subexpressions among random values, per jaxpr being walked: the same primitive
        # and parameters on the same inputs gives the same outputs, which are then structurally
        # identical (rho = 1). One table per walk, so that no value crosses into another trace.
        self.cse_stack: list[dict[Any, tuple[list, list]]] = []

    def source_of(self, eqn: Any, short: bool = False) -> str:
        text = _compat.user_source_short(eqn) if short else _compat.user_source(eqn)
        if text == "<unknown>" and self.source_stack:
            text = self.source_stack[-1]
            if short:
                path, _, rest = text.partition(":")
                text = "/".join(path.split("/")[-2:]) + ":" + rest
        return text

    # -- walking ----------------------------------------------------------------------------
    def eval_jaxpr(self, jaxpr_like: Any, args: Sequence[Any], path: tuple[str, ...]) -> list:
        jaxpr, consts = _compat.open_jaxpr(jaxpr_like)
        env: dict[Any, Any] = {}

        def read(atom):
            return atom.val if _compat.is_literal(atom) else env[atom]

        constvars = _compat.jaxpr_constvars(jaxpr)
        invars = _compat.jaxpr_invars(jaxpr)
        if len(consts) == len(constvars):
            env.update(zip(constvars, consts))
            if len(args) != len(invars):
                raise ValueError(f"jaxpr expects {len(invars)} inputs, got {len(args)}")
            env.update(zip(invars, args))
        else:  # an open jaxpr whose constvars come first among the arguments
            env.update(zip(constvars + invars, args, strict=True))
        self.cse_stack.append({})
        try:
            for index, eqn in enumerate(jaxpr.eqns):
                invals = [read(atom) for atom in eqn.invars]
                outvals = self.eval_eqn(eqn, invals, path + (str(index),))
                for var, val in zip(eqn.outvars, outvals, strict=True):
                    if not _compat.is_dropvar(var):
                        env[var] = val
        finally:
            self.cse_stack.pop()
        return [read(atom) for atom in jaxpr.outvars]

    def eval_eqn(self, eqn: Any, invals: list, path: tuple[str, ...]) -> list:
        if not any(is_random(v) for v in invals):
            return bind(eqn, invals)
        name = _compat.canonical_name(eqn.primitive)
        handler = control_handler(name)
        if handler is not None:
            self.source_stack.append(self.source_of(eqn))
            try:
                return handler(self, eqn, invals, path)
            finally:
                self.source_stack.pop()
        table = self.cse_stack[-1] if self.cse_stack else {}
        key = _cse_key(eqn, invals)
        if key is not None and key in table:
            return list(table[key][0])
        outs = self._eval_rule(name, eqn, invals, path)
        if key is not None:
            table[key] = (outs, invals)  # the inputs are kept alive with the key's ids
        return outs

    def _eval_rule(self, name: str, eqn: Any, invals: list, path: tuple[str, ...]) -> list:
        entry = lookup(name)
        if entry is None or not (entry.structural or entry.linear or entry.families):
            raise UnsupportedPrimitiveError(
                f"smoothjax has no smoothing rule for the primitive `{name}` "
                f"(at {self.source_of(eqn)}). Supported primitives: "
                f"{', '.join(supported_primitives())}. Give the enclosing function its own rule "
                "with `@smoothjax.custom_smooth`, or make its inputs exact."
            )
        if entry.structural:
            return self.apply_structural(entry, eqn, invals, path)
        if entry.linear is not None:
            try:
                moments = entry.linear(*invals, **eqn.params)
            except IntegerSmoothingError as err:
                raise IntegerSmoothingError(f"at {self.source_of(eqn)}: {err}") from None
            if moments is not None:
                return self.wrap_linear(eqn, invals, moments, path)
        if not entry.families:
            raise UnsupportedPrimitiveError(
                f"`{name}` is supported only when it is linear in its random operands "
                f"(at {self.source_of(eqn)})"
            )
        return self.apply_node(entry, eqn, invals, path)

    # -- non-node equations -----------------------------------------------------------------
    def apply_structural(
        self, entry: PrimitiveRule, eqn: Any, invals: list, path: tuple[str, ...]
    ) -> list:
        count = len(invals)
        data = set(entry.data_operands(count) if entry.data_operands else range(count))
        for i, v in enumerate(invals):
            if is_random(v) and i not in data:
                raise IntegerSmoothingError(
                    f"a smoothed value is used as an index or a shape operand of `{entry.name}` "
                    f"(at {self.source_of(eqn)}). {CUSTOM_RULE_HINT}"
                )
        means = [mean_of(v) for v in invals]
        fdt = _float_dtype(invals)
        variances = [
            (v.var if is_random(v) else jnp.zeros(jnp.shape(v), fdt)) if i in data else v
            for i, v in enumerate(invals)
        ]
        out_means = bind(eqn, means)
        out_vars = bind(eqn, variances)
        return self.wrap_linear(eqn, invals, list(zip(out_means, out_vars)), path, data=data)

    def wrap_linear(
        self,
        eqn: Any,
        invals: list,
        moments: list,
        path: tuple[str, ...],
        data: set[int] | None = None,
    ) -> list:
        """Random outputs of an exact (non-node) rule; samples and linearisation propagate."""
        avals = _out_avals(eqn)
        samples, mc_n = self.propagate_samples(eqn, invals, data)
        lins = self.propagate_lin(eqn, invals) if self.track_lin else [None] * len(avals)
        derived = _DerivedDraws(eqn, invals)
        outs = []
        for k, ((mean, var), aval) in enumerate(zip(moments, avals, strict=True)):
            outs.append(
                Random(
                    jnp.asarray(mean),
                    jnp.asarray(var),
                    dtype=aval.dtype,
                    samples=None if samples is None else samples[k],
                    mc_n=mc_n,
                    uid=_uid("/".join(path), k),
                    lin=lins[k],
                )
            )
            # Fresh draws of an exact function of random inputs are that function of their fresh
            # draws, so every consumer of x and of x + 1 sees consistent samples.
            outs[-1].cache["fresh_from"] = (derived, k)
        self._note_producers(eqn, invals, outs, None)
        return outs

    def propagate_samples(self, eqn: Any, invals: list, data: set[int] | None):
        """Apply a non-node primitive to the Monte Carlo samples of its random inputs, if they
        all carry samples of one group."""
        randoms = [v for i, v in enumerate(invals) if is_random(v) and (data is None or i in data)]
        if not randoms or any(v.samples is None for v in randoms):
            return None, None
        counts = [v.mc_n for v in randoms]
        if self.dynamic:
            mc_n = counts[0]
            for other in counts[1:]:
                mc_n = jnp.where(other == mc_n, mc_n, 0)
        else:
            if any(c != counts[0] for c in counts):
                return None, None
            mc_n = counts[0]
        args = [v.samples if is_random(v) else v for v in invals]
        axes = [0 if is_random(v) and v.samples is not None else None for v in invals]
        # A random operand outside the data operands has been rejected above.
        out = jax.vmap(lambda *a: bind(eqn, a), in_axes=axes)(*args)
        return out, mc_n

    def propagate_lin(self, eqn: Any, invals: list) -> list:
        """The unsmoothed program's value and sigma-weighted tangents, pushed through `eqn`."""
        primals = [self.primal_of(v) for v in invals]
        out_primals = bind(eqn, primals)
        diff = [
            i
            for i, v in enumerate(invals)
            if is_random(v) and v.lin is not None and v.lin[1] is not None
            and jnp.issubdtype(jnp.result_type(primals[i]), jnp.floating)
        ]
        float_out = [
            k for k, p in enumerate(out_primals) if jnp.issubdtype(jnp.result_type(p), jnp.floating)
        ]
        if not diff or not float_out:
            return [(p, None) for p in out_primals]

        def fn(*xs):
            args = list(primals)
            for i, x in zip(diff, xs):
                args[i] = x
            outs = bind(eqn, args)
            return [outs[k] for k in float_out]

        def one_direction(*tangents):
            return jax.jvp(fn, [primals[i] for i in diff], list(tangents))[1]

        tangents = jax.vmap(one_direction)(*[invals[i].lin[1] for i in diff])
        result = [(p, None) for p in out_primals]
        for k, t in zip(float_out, tangents):
            result[k] = (out_primals[k], t)
        return result

    def _node_lin(self, eqn: Any, invals: list, index: int | None) -> list:
        """A node's linearisation, scoped apart from its rule when pricing (`node_costs`):
        it is paid only where some node reads the tangents, whatever the node's family."""
        if self.scope_nodes and index is not None:
            with jax.named_scope(f"sjlin_{index}"):
                return self.propagate_lin(eqn, invals)
        return self.propagate_lin(eqn, invals)

    def primal_of(self, value: Any) -> Any:
        if not is_random(value):
            return value
        lin = value.lin
        if lin is not None:
            return lin[0]
        return value.mean.astype(value.dtype) if value.is_bool else value.mean

    # -- nodes ------------------------------------------------------------------------------
    def apply_node(self, entry: PrimitiveRule, eqn: Any, invals: list, path: tuple[str, ...]):
        rules = families_for(entry, invals)
        node = Node(self, eqn, path, entry, tuple(rules), invals)
        if self.scope_nodes and node.index is not None:
            with jax.named_scope(f"sjnode_{node.index}"):
                outs = node.evaluate(rules, invals)
        else:
            outs = node.evaluate(rules, invals)
        factor = self.policy.std_factor(node.path)
        if factor is not None:
            outs = [_scale_spread(out, factor) for out in outs]
        if entry.name == "floor":
            # Remembered so that x - floor(x) is recognised as fract(x) (its operands are fully
            # dependent; no correlation mode would get its variance right otherwise).
            outs[0].cache["floor_of"] = invals[0]
        if self.track_lin:
            for out, lin in zip(outs, self._node_lin(eqn, invals, node.index)):
                out._lin = lin
        self._note_producers(eqn, invals, outs, node.index)
        return outs

    def make_node_info(self, node: "Node", invals: list) -> None:
        if self.recorded is None or node.path in self.recorded:
            return
        aval = _out_avals(node.eqn)[0]
        inputs = sorted(set().union(*(v.cache.get("producers", ()) for v in invals
                                      if is_random(v))))
        self.recorded[node.path] = NodeInfo(
            index=len(self.recorded),
            path=node.path,
            primitive=node.name,
            families=node.families,
            source=self.source_of(node.eqn, short=True),
            shape=tuple(aval.shape),
            dtype=str(aval.dtype),
            inputs=tuple(inputs),
            random_operands=sum(1 for v in invals if is_random(v)),
            flat=_is_flat(node.eqn, node.entry.boolean),
        )

    def _note_producers(self, eqn, invals, outs, node_index) -> None:
        if self.recorded is None:
            return
        if node_index is None:  # non-node: pass every input's producers through (x + y feeds
            # its consumers from the nodes of both operands)
            producers = frozenset().union(*(v.cache.get("producers", ()) for v in invals
                                            if is_random(v)))
            if not producers:
                return
        else:
            producers = frozenset((node_index,))
        for out in outs:
            if is_random(out):
                out.cache["producers"] = producers


def _scale_spread(value: Random, factor: Any) -> Random:
    """Multiply a node output's standard deviation by `factor` (samples spread alike)."""
    samples = value.samples
    if samples is not None and jnp.issubdtype(samples.dtype, jnp.floating):
        samples = value.mean + factor * (samples - value.mean)
    return Random(
        value.mean,
        value.var * jnp.square(factor),
        dtype=value.dtype,
        samples=samples,
        mc_n=value.mc_n,
        uid=value.uid,
    )


def _select(index: Any, options: Sequence[Any]) -> Any:
    """Pick options[index] for a traced integer index (lax.select_n broadcasts a scalar index)."""
    if len(options) == 1:
        return options[0]
    options = jnp.broadcast_arrays(*options)
    return lax.select_n(jnp.clip(index, 0, len(options) - 1).astype(jnp.int32), *options)


def _count_branches(program_of_count: Sequence[int]) -> tuple[list[int], list[int]]:
    """For a family whose program depends on the count gene: one representative count per
    distinct program, and for every count the position of its program among them."""
    programs = sorted(set(program_of_count))
    return ([list(program_of_count).index(p) for p in programs],
            [programs.index(p) for p in program_of_count])


#: The families a dynamic node traces once per count, in a switch, so that only the chosen
#: count's work runs: quadrature (the Gauss-Hermite order of the count). Monte Carlo is traced
#: once, in the largest count's slots: a branch per count cost more compilation than it saved
#: (`benchmarks/probe_population.py` on fire_ripples, with another benchmark running beside it:
#: the population program's first call took 183 s instead of 75 s, for 1.1 s instead of 1.9 s
#: an evaluation). With `Policy.count_loops` its draws, evaluations and moments loop over the
#: first n slots only; otherwise all are computed and the first n used.
COUNT_BRANCHES = {
    "quadrature": _count_branches(QUADRATURE_ORDER_FOR_COUNT),
}


class Node:
    """One node being evaluated: its gene, and the services its family rules need."""

    def __init__(self, interp: Interpreter, eqn: Any, path: tuple[str, ...], entry, families,
                 invals):
        self.interp = interp
        self.eqn = eqn
        self.entry = entry
        self.name = entry.name
        self.params = eqn.params
        self.path = "/".join(path) + ":" + self.name
        self.families = families
        self.gene: Gene = interp.policy.gene(self.path)
        interp.make_node_info(self, invals)
        self.index = interp.recorded[self.path].index if interp.recorded is not None else None
        interp.visited.add(self.path)
        self.avals = _out_avals(eqn)
        self._count: int | None = None  # the count branch being traced (`_with_count`)

    @property
    def dynamic(self) -> bool:
        return not self.gene.is_static

    # -- plain evaluation -------------------------------------------------------------------
    def bind(self, *args: Any) -> list[Any]:
        return bind(self.eqn, args)

    def source(self) -> str:
        return self.interp.source_of(self.eqn)

    # -- family dispatch --------------------------------------------------------------------
    def evaluate(self, rules: dict[str, Callable], invals: list) -> list:
        if not self.dynamic:
            family = FAMILIES[self.gene.family]
            if family not in rules:
                family = FALLBACK_FAMILY
            self.family = family
            return rules[family](self, *invals, **self.params)
        self.family = None
        allowed = set(self.interp.policy.families) | {FALLBACK_FAMILY}
        names = [name for name in rules if name in allowed]
        # Global family index -> position among this node's families (unsupported -> fallback).
        table = np.array(
            [names.index(f) if f in names else names.index(FALLBACK_FAMILY) for f in FAMILIES],
            np.int32,
        )
        local = jnp.asarray(table)[self.gene.family]
        # What the branches read from their inputs' caches is computed out here, so that no
        # branch's trace leaves a value behind for another; fresh Monte Carlo draws are not: they
        # are made inside the Monte Carlo branch, uncached, so that an individual pays for them
        # only where it chose Monte Carlo.
        for v in invals:
            if is_random(v):
                _ = v.std
                if "mc" in names:
                    ready_for_draws(v)

        def branch(name):
            def run():
                return self._packed(rules[name], invals)

            if name not in COUNT_BRANCHES:
                return run
            # A switch over the count too: only the chosen order's quadrature points are
            # computed (the rule itself only ever sees a static order).
            representatives, positions = COUNT_BRANCHES[name]
            position = jnp.asarray(positions, jnp.int32)[self.gene.count]
            counts = [self._with_count(c, run) for c in representatives]
            return lambda: lax.switch(position, counts)

        if len(names) == 1:
            packed = branch(names[0])()
        else:
            # A real conditional: under lax.map only the selected family runs; under vmap JAX
            # turns it into a select over all of them.
            packed = lax.switch(local, [branch(name) for name in names])
        is_mc = self.gene.family == FAMILY_INDEX["mc"]
        mc_n = jnp.where(is_mc, self.n, 0) if "mc" in names else None
        return [
            self.output(mean, var, k, samples=samples if "mc" in names else None, mc_n=mc_n)
            for k, (mean, var, samples) in enumerate(packed)
        ]

    def _packed(self, rule: Callable, invals: list) -> list:
        """A dynamic branch's outputs as (mean, variance, samples): samples in `MAX_SAMPLES`
        slots (zeros for a family without samples), so every branch of the switch returns the
        same shapes."""
        packed = []
        for k, out in enumerate(rule(self, *invals, **self.params)):
            shape = tuple(self.avals[k].shape)
            samples = out.samples
            if samples is None:
                samples = jnp.zeros((MAX_SAMPLES,) + shape, self.avals[k].dtype)
            packed.append((out.mean, out.var, samples))
        return packed

    def _with_count(self, count: int, run: Callable[[], Any]) -> Callable[[], Any]:
        """`run` traced with the count gene fixed to `count` (the rule takes its static path),
        as one branch of the switch over a dynamic gene's counts (`COUNT_BRANCHES`)."""
        def traced():
            self._count = count
            try:
                return run()
            finally:
                self._count = None

        return traced

    def output(self, mean: Any, var: Any, k: int = 0, *, samples=None, mc_n=None) -> Random:
        """A Random for output `k`, cast and broadcast to the output's shape."""
        aval = self.avals[k]
        fdt = aval.dtype if jnp.issubdtype(aval.dtype, jnp.inexact) else self.float_dtype
        mean = jnp.broadcast_to(jnp.asarray(mean, fdt), aval.shape)
        var = jnp.broadcast_to(jnp.maximum(jnp.asarray(var, fdt), 0), aval.shape)
        return Random(
            mean, var, dtype=aval.dtype, samples=samples, mc_n=mc_n, uid=_uid(self.path, k)
        )

    @property
    def float_dtype(self) -> Any:
        for v in self.eqn.invars:
            dt = v.aval.dtype
            if jnp.issubdtype(dt, jnp.floating):
                return dt
        return jnp.result_type(float)

    # -- correlation ------------------------------------------------------------------------
    def rho(self, a: Any, b: Any) -> Any:
        """Correlation coefficient of two random operands under this node's correlation mode.

        Structurally identical operands always get 1.
        """
        if a is b:
            return 1.0
        if not self.dynamic:
            mode = CORRELATIONS[self.gene.correlation]
            if mode == "zero":
                return 0.0
            if mode == "constant":
                return self.interp.policy.rho_constant(self.path)
            return self.affine_rho(a, b)
        options = [
            jnp.zeros(()),
            jnp.asarray(self.interp.policy.rho_constant(self.path)),
            self.affine_rho(a, b),
        ]
        return _select(self.gene.correlation, options)

    def affine_rho(self, a: Random, b: Random) -> Any:
        """D5: rho = sum_i a_i b_i s_i^2 / sqrt(sum a_i^2 s_i^2 * sum b_i^2 s_i^2), tangents
        already carrying the sigmas; 0 (never NaN) where a denominator vanishes."""
        ta = a.lin[1] if a.lin is not None else None
        tb = b.lin[1] if b.lin is not None else None
        if ta is None or tb is None:
            return jnp.zeros(())
        num = jnp.sum(ta * tb, axis=0)
        den2 = jnp.sum(ta * ta, axis=0) * jnp.sum(tb * tb, axis=0)
        ok = den2 > 0
        rho = num / jnp.sqrt(jnp.where(ok, den2, 1.0))
        return jnp.clip(jnp.where(ok, rho, 0.0), -1.0, 1.0)

    # -- Monte Carlo ------------------------------------------------------------------------
    @property
    def slots(self) -> int:
        """How many sample slots the arrays have: n (static) or the maximum (dynamic)."""
        return SAMPLE_COUNTS[self.gene.count] if not self.dynamic else MAX_SAMPLES

    @property
    def n(self) -> Any:
        if not self.dynamic:
            return SAMPLE_COUNTS[self.gene.count]
        return jnp.asarray(SAMPLE_COUNTS, jnp.int32)[self.gene.count]

    def samples_of(self, value: Random) -> tuple[Any, Any]:
        """Samples of a random input, and whether they are fresh: its group's samples when it
        comes from a Monte Carlo node with the same count (connected nodes share samples), fresh
        draws from its fitted distribution otherwise. Freshness is True, False, or a traced
        flag (dynamic policies, whose draws are made inside a branch and not cached)."""
        slots, seed, count = self.slots, self.interp.seed, self.loop_count
        if value.samples is None or value.samples.shape[0] != slots:
            return fresh_samples(seed, value, slots, store=not self.dynamic, count=count), True
        if not self.dynamic and not isinstance(value.mc_n, jax.core.Tracer):
            if value.mc_n == self.n:
                return value.samples, False
            return fresh_samples(seed, value, slots), True
        same = value.mc_n == self.n
        # A real conditional under the population's lax.map: an individual whose input comes
        # from its own Monte Carlo group does not pay for fresh draws.
        samples = lax.cond(same, lambda: value.samples,
                           lambda: fresh_samples(seed, value, slots, store=False, count=count))
        return samples, ~same

    def sample_reduce(self, samples: Any) -> tuple[Any, Any]:
        """(mean, biased variance) over the first n sample slots.

        Non-finite samples are left out (a sample of a fitted Gaussian can fall outside the domain
        of sqrt or log, which the true input distribution never reaches): the estimate is then
        that of the distribution conditioned on the domain. With no finite sample it is NaN."""
        if not jnp.issubdtype(samples.dtype, jnp.floating):
            samples = samples.astype(self.float_dtype)
        if self.loop_count is not None:
            return counted_moments(samples, self.loop_count)
        valid = jnp.isfinite(samples)
        if self.dynamic:
            shape = (MAX_SAMPLES,) + (1,) * (samples.ndim - 1)
            valid = valid & (jnp.arange(MAX_SAMPLES) < self.n).reshape(shape)
        return masked_moments(samples, valid)

    @property
    def loop_count(self) -> Any:
        """The traced count a dynamic node's Monte Carlo work loops to (`Policy.count_loops`),
        or None: every slot is computed (and the first n used)."""
        return self.n if self.dynamic and self.interp.policy.count_loops else None

    # -- quadrature -------------------------------------------------------------------------
    @property
    def quadrature_order(self) -> int:
        """The Gauss-Hermite order of the count gene: a static gene's, or for a dynamic gene
        that of the count branch being traced (`COUNT_BRANCHES`)."""
        count = self._count if self._count is not None else self.gene.count
        return QUADRATURE_ORDER_FOR_COUNT[count]


def slot_map(fn: Callable[[Any], Any], count: Any, slots: int, like: Any) -> Any:
    """`fn(k)` for the slots k < `count` (a traced integer), stacked in `slots` slots, zeros in
    the rest: a dynamic Monte Carlo node's draws and evaluations cost its count's slots, not the
    largest count's. `like`: a pytree of arrays (or ShapeDtypeStructs) shaped as `fn(k)`."""
    init = jax.tree.map(lambda a: jnp.zeros((slots,) + tuple(a.shape), a.dtype), like)

    def body(k, buffers):
        return jax.tree.map(
            lambda b, v: lax.dynamic_update_index_in_dim(b, v.astype(b.dtype), k, 0),
            buffers, fn(k))

    return lax.fori_loop(0, count, body, init)


def _sum_slots(x: Any) -> Any:
    """Sum over axis 0 as a loop over the slots: XLA:CPU's reduction over a leading axis is 4x
    slower than adding the slices, and the loop keeps the sum from being fused (and recomputed)
    into every use of the moments downstream."""
    return lax.fori_loop(1, x.shape[0], lambda k, total: total + x[k], x[0])


def masked_moments(
    values: Any, valid: Any, weights: Any = None, shift_index: int = 0
) -> tuple[Any, Any]:
    """Weighted mean and variance over axis 0 of the entries where `valid`, renormalising the
    weights; NaN where no entry is valid."""
    w = valid.astype(values.dtype) if weights is None else jnp.where(valid, weights, 0.0)
    total = _sum_slots(w)
    safe_total = jnp.where(total > 0, total, 1.0)
    # Moments of the deviations from one sample (`shift_index`: quadrature's central node):
    # equal samples give a variance of exactly 0, where the rounding of a plain mean (eps |x|,
    # 1e23 at 1e30 in float32) squared overflows.
    shift = jnp.where(valid[shift_index], values[shift_index], 0.0)
    dev = jnp.where(valid, values - shift, 0.0)
    dev_mean = _sum_slots(w * dev) / safe_total
    mean = shift + dev_mean
    var = _sum_slots(w * jnp.square(jnp.where(valid, dev - dev_mean, 0.0))) / safe_total
    nan = jnp.asarray(jnp.nan, values.dtype)
    return jnp.where(total > 0, mean, nan), jnp.where(total > 0, var, nan)


def counted_moments(values: Any, count: Any) -> tuple[Any, Any]:
    """`masked_moments` of the finite entries among the first `count` slots (a traced integer),
    the work inside loops that stop there: a dynamic Monte Carlo node's moments cost its count's
    slots. (Static programs keep `masked_moments`, whose smaller loops compile faster.)"""
    def finite(k):
        return jnp.isfinite(values[k])

    def loop_sum(term):
        return lax.fori_loop(1, count, lambda k, total: jax.tree.map(jnp.add, total, term(k)),
                             term(0))

    shift = jnp.where(finite(0), values[0], 0.0)

    def dev(k):
        return jnp.where(finite(k), values[k] - shift, 0.0)

    total, dev_sum = loop_sum(lambda k: (finite(k).astype(values.dtype), dev(k)))
    safe_total = jnp.where(total > 0, total, 1.0)
    dev_mean = dev_sum / safe_total
    var = loop_sum(lambda k: jnp.square(jnp.where(finite(k), dev(k) - dev_mean, 0.0))) / safe_total
    nan = jnp.asarray(jnp.nan, values.dtype)
    return jnp.where(total > 0, shift + dev_mean, nan), jnp.where(total > 0, var, nan)


class _DerivedDraws:
    """Fresh draws of the outputs of a non-node equation, from its inputs' fresh draws."""

    def __init__(self, eqn: Any, invals: list):
        self.eqn, self.invals = eqn, invals
        self.cache: dict[int, list] = {}

    def draws(self, seed: Any, slots: int, store: bool = True) -> list:
        if slots in self.cache:
            return self.cache[slots]
        args = [fresh_samples(seed, v, slots, store) if is_random(v) else v for v in self.invals]
        axes = [0 if is_random(v) else None for v in self.invals]
        draws = jax.vmap(lambda *a: bind(self.eqn, a), in_axes=axes)(*args)
        if store:
            self.cache[slots] = draws
        return draws

    def slot(self, seed: Any, k: Any) -> list:
        """Slot `k` of `draws`: the equation on slot k of its inputs' fresh draws."""
        return bind(self.eqn, [fresh_slot(seed, v, k) if is_random(v) else v for v in self.invals])


def per_slot(fn: Callable, *slots: Any) -> Any:
    """`fn` applied to each slot (leading-axis entry) of `slots`, stacked: Monte Carlo draws or
    quadrature points from per-element moments.

    A loop, not a broadcast: the loop's operands (the moments) are computed once. Written as a
    broadcast over the slots, XLA:CPU fuses the whole analytic chain above the node into the
    per-slot computation and recomputes it for every slot (one Monte Carlo node in a Gaussian
    program measured 10x to 100x slower); an optimization barrier does not stop that fusion on
    the CPU."""
    return lax.map(lambda zs: fn(*zs), slots)


def ready_for_draws(value: Random) -> None:
    """Compute (and cache) what `fresh_samples` reads from `value`'s cache, and from the inputs
    its draws are derived from, so that draws made inside a branch cache nothing."""
    _ = value.std
    if "fresh_from" in value.cache:
        derived, _ = value.cache["fresh_from"]
        for v in derived.invals:
            if is_random(v):
                ready_for_draws(v)


def fresh_samples(seed: Any, value: Random, slots: int, store: bool = True,
                  count: Any = None) -> Any:
    """`slots` independent draws from a random value's fitted distribution: a Gaussian for a real
    value, a Bernoulli for a boolean (counter-based, `_random`); the first n draws do not depend on
    how many slots there are, so the static and dynamic paths agree. `store`: keep the draws in
    the value's cache (not from inside a branch of a dynamic node, whose tracers must not leak
    into another branch). `count`: draw only the first `count` slots (a traced integer; zeros
    in the rest), one at a time, uncached."""
    ready_for_draws(value)  # what the draws read is computed here, not inside their loop
    if count is not None:
        like = jax.ShapeDtypeStruct(value.shape, value.dtype)
        return slot_map(lambda k: fresh_slot(seed, value, k), count, slots, like)
    cache_key = ("fresh", slots)
    if cache_key in value.cache:
        return value.cache[cache_key]
    if "fresh_from" in value.cache:
        derived, k = value.cache["fresh_from"]
        draws = derived.draws(seed, slots, store)[k]
        if store:
            value.cache[cache_key] = draws
        return draws
    z = normals(seed, value.uid, slots, value.shape, jnp.result_type(value.mean))
    draws = (_from_normals(value, z) if value.is_bool
             else per_slot(lambda zk: _from_normals(value, zk), z))
    if store:
        value.cache[cache_key] = draws
    return draws


def fresh_slot(seed: Any, value: Random, k: Any) -> Any:
    """Slot `k` (a traced integer) of `fresh_samples(seed, value, slots)`."""
    if "fresh_from" in value.cache:
        derived, j = value.cache["fresh_from"]
        return derived.slot(seed, k)[j]
    return _from_normals(value, normals_at(seed, value.uid, k, value.shape,
                                           jnp.result_type(value.mean)))


def _from_normals(value: Random, z: Any) -> Any:
    """Draws of `value` from standard normals `z`: mean + std z, or for a boolean the Bernoulli
    of its probability (the normal's CDF below it)."""
    if value.is_bool:
        u = 0.5 * jax.scipy.special.erfc(-z / np.sqrt(2.0))
        return (u < value.mean).astype(value.dtype)
    return (value.mean + value.std * z).astype(value.dtype)
