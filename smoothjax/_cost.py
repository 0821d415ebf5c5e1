"""Operation counts per node and family: what each rule costs in the traced program.

Every node's rule is traced inside a `jax.named_scope` naming the node; counting the equations
under that scope (and inside the sub-jaxprs they call) attributes the program's operations to
nodes. Each equation is weighted by its number of output elements relative to the node's output
(so Monte Carlo with n samples and quadrature with k points cost what they cost) and by a rough
per-primitive price on this CPU (`cpu-performance.md`: jnp.sin is a scalar libm call, exp and
log are vectorised, ...). Two more traces price what the table's uniform, uncorrelated
programs leave out: a binary node's covariance under a nonzero correlation, and each node's
linearisation (its unsmoothed value and tangents, scoped apart), which a program pays for where
an affine correlation or a delta node reads it. The search's cost model is this table,
calibrated on real timings.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from typing import Any, Callable, Sequence

import jax
import numpy as np

from ._interpreter import node_consumers
from ._policy import CORRELATION_INDEX, CORRELATIONS, FAMILIES, SAMPLE_COUNTS, Policy

# Relative price of one element of each primitive's output.
PRICES: dict[str, float] = {
    "sin": 20.0, "cos": 20.0, "tan": 25.0, "atan2": 25.0,
    "exp": 5.0, "exp2": 5.0, "expm1": 6.0, "log": 5.0, "log1p": 6.0, "log2": 5.0,
    "pow": 12.0, "erf": 6.0, "erfc": 7.0, "erf_inv": 8.0, "tanh": 5.0, "logistic": 5.0,
    "sinh": 10.0, "cosh": 10.0, "sqrt": 2.0, "rsqrt": 2.0, "cbrt": 6.0, "div": 2.0,
    "integer_pow": 2.0,
}
# The families that evaluate the primitive at the input means, reading the input variances only
# for their own output's variance (what the others' means read: `NodeCosts._mean_reads`).
_AT_MEANS = (FAMILIES.index("delta"), FAMILIES.index("none"))
_FREE = {"broadcast_in_dim", "reshape", "squeeze", "convert_element_type", "jit", "pjit",
         "copy", "copy_p", "expand_dims", "iota"}
_SCOPE = re.compile(r"sj(node|lin)_(\d+)")
# What the rules read, for the liveness of variances, correlations and linearisations (XLA
# drops what nothing reads). The families whose rule for a binary node reads the operands'
# correlation (`Node.rho`): Dorn's takes none, Monte Carlo samples; delta reads the affine one
# whatever the gene says.
_READS_RHO = tuple(FAMILIES.index(f) for f in ("gaussian", "box", "tent", "quadrature"))
# Linear primitives: the mean of a + b is the means' sum under every family but quadrature (which
# integrates) and Monte Carlo (which samples), so it reads neither variances nor correlation;
# Dorn's mean of any arithmetic operation is the operation on the means.
_LINEAR = ("add", "add_any", "sub")
_GAUSSIAN_PRODUCT = tuple(FAMILIES.index(f) for f in ("gaussian", "box", "tent"))  # mean + cov
# So is a selection's: the case means weighted by the predicate's probability (its mean), the
# case variances read for the output variance only (`_closed_forms.mixture`).
_EXACT_MEAN = {FAMILIES.index(f): _LINEAR + ("select_n",) for f in ("gaussian", "box", "tent")} | {
    FAMILIES.index("dorn"): ("add", "add_any", "sub", "mul", "div")}
_ZERO, _AFFINE = CORRELATION_INDEX["zero"], CORRELATION_INDEX["affine"]


def table_price(primitive: str) -> float:
    """The price of one output element of a primitive: `PRICES`, 1 for the rest."""
    return PRICES.get(primitive, 1.0)


def _price(eqn: Any, price_of: Callable[[str], float] = table_price) -> float:
    name = eqn.primitive.name
    if name in _FREE:
        return 0.0
    elements = sum(int(np.prod(v.aval.shape, dtype=np.int64)) for v in eqn.outvars
                   if hasattr(v.aval, "shape"))
    return price_of(name) * max(elements, 1)


def _subjaxprs(eqn: Any):
    for value in eqn.params.values():
        values = value if isinstance(value, (tuple, list)) else (value,)
        for v in values:
            inner = getattr(v, "jaxpr", None)
            if inner is not None and hasattr(inner, "eqns"):
                yield inner
            elif hasattr(v, "eqns"):
                yield v


def attribute(jaxpr: Any, owner: int | None, costs: dict, loops: int = 1,
              in_while: bool = False, price_of: Callable[[str], float] = table_price) -> None:
    """Add every equation's price to the node whose scope it is in: key `i` for node i's rule,
    `("lin", i)` for its linearisation (sub-jaxprs inherit the scope of the equation that calls
    them); unscoped work goes to key None. A scan's body counts once per step; a while loop's
    trip count is not known when tracing, so its body counts once, and a node rule's share of
    it goes to key `("while", i)` as well (`NodeCosts.looped`). `price_of`: a primitive's
    price per output element (`table_price`)."""
    for eqn in jaxpr.eqns:
        match = _SCOPE.search(str(eqn.source_info.name_stack))
        if match:
            node = int(match.group(2)) if match.group(1) == "node" else ("lin", int(match.group(2)))
        else:
            node = owner
        price = _price(eqn, price_of) * loops
        costs[node] = costs.get(node, 0.0) + price
        if in_while and isinstance(node, int):
            costs[("while", node)] = costs.get(("while", node), 0.0) + price
        name = eqn.primitive.name
        inner_loops = loops * int(eqn.params.get("length", 1)) if name == "scan" else loops
        for inner in _subjaxprs(eqn):
            attribute(inner, node, costs, inner_loops, in_while or name == "while", price_of)


@dataclasses.dataclass(frozen=True)
class NodeCosts:
    """Priced operations per node, family and count: `table[node, family, count]` (families in
    `smoothjax.FAMILIES` order, counts in `SAMPLE_COUNTS` order; a family that does not apply
    to a node costs what its fallback, the Gaussian rule, costs), plus the policy-independent
    work `base` (exact parts of the program, structural operations), and `lin[node]`: what
    carrying the node's linearisation costs (the unsmoothed value and its tangents, for the
    affine correlations and the delta rule downstream; `linearisation`),
    `correlated[node, mode]`: what a correlation mode adds to the Gaussian rule of a binary
    node (the table is traced with the zero mode, under which the rules skip the covariance),
    and `looped[node, family, count]`: the share of `table` inside while loops (`looped_ops`;
    None where there is none).

    !!! Example
        ```python
        costs = smoothjax.node_costs(f, x, sigma=0.5)
        costs.of(genome), costs.by_family(genome)  # a genome's priced operations, in all and per family
        ```
    """

    table: np.ndarray
    base: float
    nodes: tuple
    lin: np.ndarray | None = None
    correlated: np.ndarray | None = None
    looped: np.ndarray | None = None

    def _effective(self, genome: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each node's family and price in a `(..., num_nodes, 3)` genome: a `delta` or `none`
        node whose output variance no later node reads (`variance_read`) computes what `none`
        does once XLA drops the dead variance, so it is priced and counted as `none`; a binary
        node whose rule reads a nonzero correlation (`_reads_rho`) pays its `correlated`
        surcharge."""
        family = genome[..., 0]
        index = np.arange(genome.shape[-2])
        price = self.table[index, family, genome[..., 2]]
        if not self.nodes:
            return family, price
        none = FAMILIES.index("none")
        read = self.variance_read(genome)
        if self.correlated is not None:
            price = price + np.where(self._reads_rho(genome, read),
                                     self.correlated[index, genome[..., 1]], 0.0)
        cheap = ~read & np.isin(self._applied(family), _AT_MEANS)
        return np.where(cheap, none, family), np.where(cheap, self.table[:, none, 0], price)

    def _reads_rho(self, genome: np.ndarray, variance_read: np.ndarray) -> np.ndarray:
        """Whether each node's rule computes its operands' correlation: a binary node under a
        rule that reads it, where its output variance is read or its mean needs it."""
        rule_reads = np.isin(self._applied(genome[..., 0]), _READS_RHO) & (genome[..., 1] != _ZERO)
        return self._binary & rule_reads & (variance_read | self._mean_reads(genome))

    def _applied(self, family: np.ndarray) -> np.ndarray:
        """The family each node runs: its gene's, or the fallback (Gaussian) where that one does
        not apply."""
        applies = self._applies[np.arange(family.shape[-1]), family]
        return np.where(applies, family, FAMILIES.index("gaussian"))

    @functools.cached_property
    def _applies(self) -> np.ndarray:
        """`[node, family]`: whether the family applies to the node."""
        return np.array([[f in node.families for f in FAMILIES] for node in self.nodes], bool)

    @functools.cached_property
    def _flat(self) -> np.ndarray:
        return np.array([node.flat for node in self.nodes], bool)

    def variance_read(self, genome: Any) -> np.ndarray:
        """Whether each node's output variance is read by a later node, `(..., num_nodes)`: by
        a node whose mean reads it (`_mean_reads`: not `delta` or `none`, which evaluate at the
        means, nor a linear operation, nor a product without correlation), or by a node that
        passes it on to its own variance, which is read (a comparison passes none on when
        linearised). The program's outputs keep only their means.

        !!! Example
            ```python
            costs = smoothjax.node_costs(lambda x: jnp.sin(x) > 0, x, sigma=0.5)
            costs.variance_read(uniform_genome(2, "delta"))  # [False, False]: gt is a comparison
            ```
        """
        genome = np.asarray(genome)
        family = self._applied(genome[..., 0])
        reads_mean = self._mean_reads(genome)
        # What does not read the input variances for its mean passes them on to its own
        # variance, but for a comparison linearised (delta gives it no variance; at a flat
        # floor, its variance (0 * sigma)^2 still reads sigma).
        passes = ~reads_mean & ~(self._boolean & (family == FAMILIES.index("delta")))
        read = np.zeros(family.shape, bool)
        for node in reversed(self.nodes):  # a node's consumers come after it
            for j in self._consumers[node.index]:
                read[..., node.index] |= reads_mean[..., j] | (passes[..., j] & read[..., j])
        return read

    def of(self, genome: Any) -> np.ndarray:
        """Total priced operations of each genome in a `(..., num_nodes, 3)` array."""
        return self.base + self._effective(np.asarray(genome))[1].sum(axis=-1)

    def looped_ops(self, genome: Any) -> np.ndarray:
        """Priced operations inside while loops of each genome's nodes, `(...,)`: counted once
        in `of`, though they run once per trip, and the trip count (data-dependent: Gabor
        noise's impulses per cell) is not known when tracing; the cost model fits them a slope
        of their own. Zeros where no node's rule has a while loop."""
        return self.family_sums(genome)[1]

    def by_family(self, genome: Any) -> np.ndarray:
        """Priced operations of each genome's nodes summed per family: `(..., len(FAMILIES))`
        (the policy-independent `base` is not included)."""
        return self.family_sums(genome)[0]

    def family_sums(self, genome: Any) -> tuple[np.ndarray, np.ndarray]:
        """(`by_family`, `looped_ops`) of each genome from one pass over its nodes' effective
        families (the cost model reads both for every individual it predicts)."""
        genome = np.asarray(genome)
        family, price = self._effective(genome)
        per_family = np.stack([np.where(family == f, price, 0.0).sum(axis=-1)
                               for f in range(len(FAMILIES))], axis=-1)
        if self.looped is None or not self.nodes:
            return per_family, np.zeros(genome.shape[:-2])
        looped = self.looped[np.arange(genome.shape[-2]), family, genome[..., 2]].sum(axis=-1)
        return per_family, looped

    @functools.cached_property
    def _consumers(self) -> dict[int, list[int]]:
        """The nodes each node feeds (the inverse of `NodeInfo.inputs`)."""
        return node_consumers(self.nodes)

    def linearisation(self, genome: Any) -> np.ndarray:
        """Priced operations of the linearisation each genome's program carries, `(...,)`.

        One affine correlation or delta node makes the program carry every node's unsmoothed
        value and tangents (`jax.jvp`), but XLA drops them where nothing reads them: a node's
        tangents are paid where a later node reads them (a binary node whose correlation is
        affine, or a delta one, with its variance read) or computes its own from them (through
        a node that is not flat), its unsmoothed value where a later node's tangents need it.
        The family table is traced without linearisation, so it prices none of this.

        !!! Example
            ```python
            costs = smoothjax.node_costs(lambda x: jnp.sin(x) * x, x, sigma=0.5)
            costs.linearisation(uniform_genome(2, "gaussian", correlation="affine"))
            ```
        """
        genome = np.asarray(genome)
        if self.lin is None or not self.nodes:
            return np.zeros(genome.shape[:-2])
        tangents, values = self.linearised(genome)
        none = FAMILIES.index("none")
        return (np.where(tangents, self.lin, 0.0)
                + np.where(values & ~tangents, self.table[:, none, 0], 0.0)).sum(axis=-1)

    def linearised(self, genome: Any) -> tuple[np.ndarray, np.ndarray]:
        """Which nodes' tangents and which nodes' unsmoothed values are live in each genome's
        program, two `(..., num_nodes)` boolean arrays (see `linearisation`)."""
        genome = np.asarray(genome)
        family = self._applied(genome[..., 0])
        variance_read = self.variance_read(genome)
        affine = self._reads_rho(genome, variance_read) & (genome[..., 1] == _AFFINE)
        delta = self._binary & (family == FAMILIES.index("delta")) & variance_read
        reads = affine | delta
        tangents = np.zeros(family.shape, bool)
        primals = np.zeros(family.shape, bool)
        for node in reversed(self.nodes):  # a node's consumers come after it
            i = node.index
            for k in self._consumers[i]:  # a flat node's tangents are zeros, made of nothing
                passes = tangents[..., k] & ~self._flat[k]
                tangents[..., i] |= reads[..., k] | passes
                primals[..., i] |= passes | primals[..., k]
        return tangents & ~self._flat, primals

    @functools.cached_property
    def _binary(self) -> np.ndarray:
        return np.array([node.random_operands >= 2 for node in self.nodes], bool)

    def _mean_reads(self, genome: np.ndarray) -> np.ndarray:
        """Whether each node's mean reads its inputs' variances (and, on a binary node under a
        family in `_READS_RHO`, their correlation), `(..., num_nodes)`: the Gaussian mean of a
        product reads them only through a nonzero correlation."""
        family = self._applied(genome[..., 0])
        reads = self._family_mean_reads[np.arange(family.shape[-1]), family]
        product = self._is_mul & np.isin(family, _GAUSSIAN_PRODUCT)
        return reads & ~(product & (genome[..., 1] == _ZERO))

    @functools.cached_property
    def _family_mean_reads(self) -> np.ndarray:
        """`[node, family]`: whether the family's mean at the node reads the inputs' moments."""
        return np.array([[f not in _AT_MEANS and node.primitive not in _EXACT_MEAN.get(f, ())
                          for f in range(len(FAMILIES))] for node in self.nodes], bool)

    @functools.cached_property
    def _boolean(self) -> np.ndarray:
        return np.array([node.dtype == "bool" for node in self.nodes], bool)

    @functools.cached_property
    def _is_mul(self) -> np.ndarray:
        return np.array([node.primitive == "mul" for node in self.nodes], bool)

    def mc_boundaries(self, genome: Any) -> np.ndarray:
        """Where each genome's Monte Carlo nodes meet the rest of the program: `(..., 2)` of
        (inputs drawn afresh, reductions to (mean, variance)), each weighted by the node's
        sample count. A Monte Carlo node draws fresh samples of an input unless it comes from a
        Monte Carlo node with the same count (a node with no node input draws the program's
        inputs), and reduces its samples unless every consumer is in its group. The priced
        table has neither: it is traced on uniform programs, where XLA drops the draws and
        reductions that a group's interior nodes trace but do not use."""
        genome = np.asarray(genome)
        family, count = genome[..., 0], genome[..., 2]
        in_mc = family == FAMILIES.index("mc")
        n = np.where(in_mc, np.asarray(SAMPLE_COUNTS)[count], 0)
        fresh = np.zeros(genome.shape[:-2])
        reduce = np.zeros(genome.shape[:-2])
        for node in self.nodes:
            i = node.index
            for j in node.inputs or (None,):
                shared = False if j is None else in_mc[..., j] & (count[..., j] == count[..., i])
                fresh = fresh + n[..., i] * ~np.asarray(shared)
            grouped = [in_mc[..., k] & (count[..., k] == count[..., i]) for k in self._consumers[i]]
            inside = np.all(grouped, axis=0) if grouped else np.zeros(genome.shape[:-2], bool)
            reduce = reduce + n[..., i] * ~inside
        return np.stack([fresh, reduce], axis=-1)

    def summary(self) -> list[dict[str, Any]]:
        """One row per node: its primitive and the cost of each family (count 8 for mc)."""
        rows = []
        for node in self.nodes:
            row = {"index": node.index, "primitive": node.primitive, "source": node.source}
            for f, fam in enumerate(FAMILIES):
                row[fam] = float(self.table[node.index, f, SAMPLE_COUNTS.index(8)])
            rows.append(row)
        return rows


#: The counts traced per family (indices into `SAMPLE_COUNTS`): the others are interpolated or
#: equal to a traced one (`_fill_untraced`); a family not listed is traced at count 8 only.
#: Monte Carlo is traced at the fewest and most samples: its prices are affine in n (arrays of
#: n slots, loops of n - 1 trips).
_TRACED_COUNTS = {"mc": (0, len(SAMPLE_COUNTS) - 1), "quadrature": (0, 2, 3)}


def _fill_untraced(table: np.ndarray, node_list: Sequence) -> None:
    """Complete a `[node, family, count]` table traced at `_TRACED_COUNTS`: Monte Carlo's counts
    between the fewest and most samples interpolated, quadrature's untraced counts copied, and
    the families that do not apply to a node given the Gaussian rule's prices (its fallback)."""
    m = FAMILIES.index("mc")
    fewest, most = SAMPLE_COUNTS[0], SAMPLE_COUNTS[-1]
    for c, count in enumerate(SAMPLE_COUNTS[1:-1], 1):
        w = (count - fewest) / (most - fewest)
        table[:, m, c] = (1 - w) * table[:, m, 0] + w * table[:, m, -1]
    # Quadrature count 1 (k = 3) equals count 0; count 4 (k = 7) equals count 3
    # (QUADRATURE_ORDER_FOR_COUNT).
    q = FAMILIES.index("quadrature")
    table[:, q, 1], table[:, q, 4] = table[:, q, 0], table[:, q, 3]
    g = FAMILIES.index("gaussian")
    for node in node_list:
        for f, family in enumerate(FAMILIES):
            if family not in node.families:
                table[node.index, f, :] = table[node.index, g, :]


def node_costs(
    fun: Callable, *example_args: Any, sigma: Any, argnums: int | Sequence[int] = 0,
    price_of: Callable[[str], float] = table_price, **kwargs: Any
) -> NodeCosts:
    """Price every node under every family (and count) by tracing the static program once per
    (family, count) with all nodes in that family. `price_of` prices one output element of a
    primitive by its name (default `table_price`; structural primitives are free whatever it
    says): a study can count one class of primitives alone.

    **Returns:** a `NodeCosts` table.

    !!! Example
        ```python
        costs = smoothjax.node_costs(f, xs, sigma=0.5)
        for row in costs.summary(): print(row)
        ```
    """
    from . import _api

    node_list = _api.nodes(fun, *example_args, sigma=sigma, argnums=argnums, **kwargs)
    n = len(node_list)
    # The operations of each node's rule, and their share inside while loops.
    table, looped = (np.zeros((n, len(FAMILIES), len(SAMPLE_COUNTS))) for _ in range(2))
    g = FAMILIES.index("gaussian")
    base_values = []
    sizes = np.array([max(int(np.prod(nd.shape)), 1) for nd in node_list], float)
    for f, family in enumerate(FAMILIES):
        for c in _TRACED_COUNTS.get(family, (SAMPLE_COUNTS.index(8),)):
            policy = Policy.uniform(family, n=SAMPLE_COUNTS[c])
            costs = _traced_costs(fun, example_args, kwargs, sigma, argnums, policy, price_of)
            base_values.append(costs.pop(None, 0.0))
            counts = [c] if family in _TRACED_COUNTS else slice(None)  # without counts: all
            table[:, f, counts] = _per_node(costs, n, lambda i: i, sizes)[:, None]
            looped[:, f, counts] = _per_node(costs, n, lambda i: ("while", i), sizes)[:, None]
    for out in (table, looped):
        _fill_untraced(out, node_list)
    # The Gaussian rule under the other correlation modes (a nonzero constant), and every
    # node's linearisation, read by an affine correlation everywhere.
    correlated = np.zeros((n, len(CORRELATIONS)))
    lin = np.zeros(n)
    for mode in ("constant", "affine") if n else ():
        gene = (g, CORRELATION_INDEX[mode], SAMPLE_COUNTS.index(8))
        policy = Policy.from_genome(node_list, np.tile(np.asarray(gene, np.int32), (n, 1)),
                                    rho=np.full(n, 0.5, np.float32))
        costs = _traced_costs(fun, example_args, kwargs, sigma, argnums, policy, price_of)
        rule = _per_node(costs, n, lambda i: i, sizes)
        correlated[:, CORRELATION_INDEX[mode]] = np.maximum(
            rule - table[:, g, SAMPLE_COUNTS.index(8)], 0.0)
        if mode == "affine":
            lin = _per_node(costs, n, lambda i: ("lin", i), sizes)
    size0 = max(int(np.prod(node_list[0].shape)), 1) if node_list else 1
    return NodeCosts(table, float(np.median(base_values)) / size0, tuple(node_list), lin,
                     correlated, looped if looped.any() else None)


def _per_node(costs: dict, n: int, key: Callable[[int], Any], sizes: np.ndarray) -> np.ndarray:
    """The `attribute` prices under `key(i)` for nodes 0..n-1, per element of each node's output."""
    return np.array([costs.get(key(i), 0.0) for i in range(n)]) / sizes


def _traced_costs(fun, args, kwargs, sigma, argnums, policy, price_of=table_price) -> dict:
    from . import _api

    prep = _api._Prepared(fun, sigma, argnums, args, kwargs)

    def run(*leaves):
        outs, _, _ = _api._run(prep, leaves, policy, None, record=True, scope_nodes=True)
        return [o.mean if hasattr(o, "mean") else o for o in outs]

    closed = jax.make_jaxpr(run)(*prep.flat)
    costs: dict = {}
    attribute(closed.jaxpr, None, costs, price_of=price_of)
    return costs
