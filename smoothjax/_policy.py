"""Per-node approximation policies: which family, correlation mode and sample count each node uses.

A *gene* is three integers: (family, correlation mode, count). The count indexes `SAMPLE_COUNTS` for
Monte Carlo nodes and `QUADRATURE_ORDER_FOR_COUNT` for Gauss-Hermite nodes. A *genome* is an integer
array of shape `(num_nodes, 3)`, one gene per node in the order `smoothjax.nodes` lists them.

A `Policy` is a pytree: its genome (and the per-node constant correlations) are leaves, so a policy
can be passed to a jitted function and vmapped over. A policy whose genome is a concrete array is
*static*: the smoothed program contains only the chosen rules. A policy whose genome is traced is
*dynamic*: every applicable rule is computed and the genome selects among them at run time, so one
compiled program serves a whole population.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ._compat import JAX_VERSION
from ._files import write_json_atomic  # noqa: F401  (used by the search too)
from ._errors import PolicyMismatchError

FAMILIES: tuple[str, ...] = ("gaussian", "dorn", "mc", "box", "tent", "delta", "none", "quadrature")
CORRELATIONS: tuple[str, ...] = ("zero", "constant", "affine")
SAMPLE_COUNTS: tuple[int, ...] = (2, 4, 8, 16, 32)
# Gauss-Hermite orders for the count gene: a budget of about n evaluations per random input.
QUADRATURE_ORDER_FOR_COUNT: tuple[int, ...] = (3, 3, 5, 7, 7)
QUADRATURE_ORDERS: tuple[int, ...] = (3, 5, 7)
MAX_SAMPLES: int = max(SAMPLE_COUNTS)
FALLBACK_FAMILY = "gaussian"

FAMILY_INDEX = {name: i for i, name in enumerate(FAMILIES)}
CORRELATION_INDEX = {name: i for i, name in enumerate(CORRELATIONS)}


def family_index(name: str) -> int:
    try:
        return FAMILY_INDEX[name]
    except KeyError:
        raise ValueError(f"unknown family {name!r}; the families are {FAMILIES}") from None


def correlation_index(name: str) -> int:
    try:
        return CORRELATION_INDEX[name]
    except KeyError:
        raise ValueError(
            f"unknown correlation mode {name!r}; the modes are {CORRELATIONS}"
        ) from None


def count_index(n: int) -> int:
    if n not in SAMPLE_COUNTS:
        raise ValueError(f"sample count {n} is not one of {SAMPLE_COUNTS}")
    return SAMPLE_COUNTS.index(n)


@dataclasses.dataclass(frozen=True)
class Gene:
    """The choice for one node. Fields are Python ints (static) or traced int32 scalars
    (dynamic)."""

    family: Any
    correlation: Any
    count: Any

    @property
    def is_static(self) -> bool:
        return isinstance(self.family, (int, np.integer))

    def describe(self) -> str:
        if not self.is_static:
            return "dynamic"
        family = FAMILIES[self.family]
        text = f"{family}/{CORRELATIONS[self.correlation]}"
        if family == "mc":
            text += f"/n={SAMPLE_COUNTS[self.count]}"
        elif family == "quadrature":
            text += f"/k={QUADRATURE_ORDER_FOR_COUNT[self.count]}"
        return text


def _is_concrete(x: Any) -> bool:
    return not isinstance(x, jax.core.Tracer)


@jax.tree_util.register_pytree_node_class
class Policy:
    """Which approximation every node of a smoothed program uses.

    Build one with `Policy.uniform` (the same gene on every node: the presets), `Policy.from_genome`
    (one gene per node, for the nodes listed by `smoothjax.nodes`), `Policy.random`, or
    `Policy.load`.

    **Arguments:**

    - `genome`: integer array `(num_nodes, 3)` of (family, correlation, count) indices, or `None`
      for a uniform policy.
    - `rho`: float array `(num_nodes,)` of calibrated constant correlations (see
      `smoothjax.calibrate`), or `None`.
    - `std_scale`: float array `(num_nodes,)` of factors on each node's output standard deviation
      (the variance adjustment), or `None`.
    - `node_paths`: the stable node ids the genome rows belong to (from `smoothjax.nodes`).
    - `uniform`: the gene of a uniform policy, as a `(family, correlation, count)` tuple of ints.
    - `fingerprint`: a fingerprint of the program the policy was made for.
    - `families`: the families a dynamic genome may select (default all); the dynamic program
      computes only these.
    - `count_loops`: a dynamic genome's Monte Carlo nodes loop over their count's sample slots
      only, where by default they mask the largest count's: the population evaluator's choice
      (a 2-sample node costs 2 slots, not 32), at the price of reverse-mode differentiation
      (JAX cannot transpose a loop of traced length).

    !!! Example
        ```python
        policy = smoothjax.Policy.uniform("mc", n=8)          # MSAA with 8 samples
        smoothed = smoothjax.smooth(f, 0.5, policy=policy)
        ```
    """

    def __init__(
        self,
        genome: Any = None,
        rho: Any = None,
        *,
        std_scale: Any = None,
        node_paths: Sequence[str] | None = None,
        uniform: tuple[int, int, int] | None = None,
        fingerprint: str | None = None,
        families: Sequence[str] = FAMILIES,
        count_loops: bool = False,
    ):
        if (genome is None) == (uniform is None):
            raise ValueError("a Policy needs exactly one of `genome` or `uniform`")
        if genome is not None and node_paths is None:
            raise ValueError("a genome policy needs the node ids (`node_paths`) its rows belong to")
        if genome is not None and _is_concrete(genome):
            genome = np.asarray(genome, dtype=np.int32)
            if genome.ndim < 2 or genome.shape[-1] != 3 or genome.shape[-2] != len(node_paths):
                raise ValueError(
                    f"genome must have shape ({len(node_paths)}, 3) (or a batch of them), "
                    f"got {genome.shape}"
                )
            _check_gene_ranges(genome.reshape(-1, 3))
        self.genome = genome
        self.rho = rho
        self.std_scale = std_scale
        self.node_paths = tuple(node_paths) if node_paths is not None else None
        self.uniform_gene = tuple(int(v) for v in uniform) if uniform is not None else None
        self.fingerprint = fingerprint
        self.families = tuple(f for f in FAMILIES if f in families)
        self.count_loops = bool(count_loops)
        self._row = (
            {path: i for i, path in enumerate(self.node_paths)} if self.node_paths else {}
        )

    # -- pytree -----------------------------------------------------------------------------
    def tree_flatten(self):
        children = (self.genome, self.rho, self.std_scale)
        return children, (self.node_paths, self.uniform_gene, self.fingerprint, self.families,
                          self.count_loops)

    @classmethod
    def tree_unflatten(cls, aux, children):
        node_paths, uniform, fingerprint, families, count_loops = aux
        genome, rho, std_scale = children
        obj = object.__new__(cls)
        obj.genome, obj.rho, obj.std_scale = genome, rho, std_scale
        obj.node_paths, obj.uniform_gene, obj.fingerprint = node_paths, uniform, fingerprint
        obj.families, obj.count_loops = families, count_loops
        obj._row = {path: i for i, path in enumerate(node_paths)} if node_paths else {}
        return obj

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def uniform(cls, family: str = "gaussian", correlation: str = "zero", n: int = 8) -> "Policy":
        """The same gene on every node (a preset). `n` is the Monte Carlo sample count, which
        also sets the Gauss-Hermite order for `quadrature` (2-4 -> 3, 8 -> 5, 16-32 -> 7)."""
        gene = (family_index(family), correlation_index(correlation), count_index(n))
        return cls(uniform=gene)

    @classmethod
    def preset(cls, name: str) -> "Policy":
        """A named uniform policy: a family name ("gaussian", "dorn", ...), "mcN" or "msaaN"
        (Monte Carlo with N samples on every node, which is MSAA), or "quadratureK"."""
        return cls.uniform(**parse_preset(name))

    @classmethod
    def from_genome(
        cls, nodes: Sequence[Any], genome: Any, rho: Any = None, fingerprint: str | None = None
    ) -> "Policy":
        """A policy with one gene per node of `nodes` (the list `smoothjax.nodes` returns)."""
        paths = [node.path for node in nodes]
        if fingerprint is None:
            fingerprint = program_fingerprint(paths)
        return cls(genome, rho, node_paths=paths, fingerprint=fingerprint)

    @classmethod
    def from_genes(cls, nodes: Sequence[Any], genes: dict[Any, tuple], default="gaussian"):
        """A policy from `{node index or path: (family, correlation, n)}`; others get `default`."""
        genome = np.tile(_gene_row(default, "zero", 8), (len(nodes), 1))
        by_path = {node.path: node.index for node in nodes}
        for key, spec in genes.items():
            row = by_path[key] if isinstance(key, str) else int(key)
            genome[row] = _gene_row(*spec)
        return cls.from_genome(nodes, genome)

    @classmethod
    def random(cls, nodes: Sequence[Any], seed: int = 0, families: Sequence[str] = FAMILIES):
        """A random policy: each node gets a family it supports, a random mode and count."""
        rng = np.random.default_rng(seed)
        genome = np.zeros((len(nodes), 3), np.int32)
        for node in nodes:
            allowed = [f for f in families if f in node.families] or [FALLBACK_FAMILY]
            genome[node.index] = (
                family_index(str(rng.choice(allowed))),
                rng.integers(len(CORRELATIONS)),
                rng.integers(len(SAMPLE_COUNTS)),
            )
        return cls.from_genome(nodes, genome)

    # -- queries ----------------------------------------------------------------------------
    @property
    def is_uniform(self) -> bool:
        return self.uniform_gene is not None

    @property
    def is_static(self) -> bool:
        return self.is_uniform or _is_concrete(self.genome)

    def gene(self, path: str) -> Gene:
        if self.is_uniform:
            return Gene(*self.uniform_gene)
        try:
            row = self._row[path]
        except KeyError:
            raise PolicyMismatchError(
                f"the policy (program fingerprint {self.fingerprint}) has no gene for node "
                f"{path!r}: it was made for a different program or different input shapes"
            ) from None
        if self.is_static:
            family, corr, count = (int(v) for v in np.asarray(self.genome[row]))
            return Gene(family, corr, count)
        genome = jnp.asarray(self.genome)
        return Gene(genome[row, 0], genome[row, 1], genome[row, 2])

    def rho_constant(self, path: str) -> Any:
        if self.rho is None or self.is_uniform:
            return 0.0
        row = self._row[path]
        return self.rho[row] if not self.is_static else float(np.asarray(self.rho)[row])

    def std_factor(self, path: str) -> Any:
        """The multiplicative factor on this node's output standard deviation (D10), or None."""
        if self.std_scale is None or self.is_uniform:
            return None
        row = self._row[path]
        if _is_concrete(self.std_scale):
            return float(np.asarray(self.std_scale)[row])
        return jnp.asarray(self.std_scale)[row]

    def with_rho(self, rho: Any) -> "Policy":
        if self.is_uniform:
            raise ValueError("constant correlations need a per-node policy (Policy.from_genome)")
        return self.replace(rho=rho)

    def with_std_scale(self, std_scale: Any) -> "Policy":
        """The same policy with per-node factors on the output standard deviations (D10's
        variance adjustment): an array of one factor per node, 1 meaning unchanged."""
        if self.is_uniform:
            raise ValueError("variance factors need a per-node policy (Policy.from_genome)")
        return self.replace(std_scale=std_scale)

    def replace(self, **changes: Any) -> "Policy":
        fields = {
            "genome": self.genome,
            "rho": self.rho,
            "std_scale": self.std_scale,
            "families": self.families,
            "count_loops": self.count_loops,
        }
        fields.update(changes)
        return Policy(
            fields["genome"],
            fields["rho"],
            std_scale=fields["std_scale"],
            node_paths=self.node_paths,
            fingerprint=self.fingerprint,
            families=fields["families"],
            count_loops=fields["count_loops"],
        )

    def restricted(self, families: Sequence[str]) -> "Policy":
        """The same genome, declaring that it only ever selects these families: a dynamic program
        then computes only them (genes naming another family fall back to the Gaussian rule)."""
        return self.replace(families=families)

    def family_names(self) -> list[str]:
        """The family of every node (static genome policies only)."""
        genome = np.asarray(self.genome)
        return [FAMILIES[int(f)] for f in genome[:, 0]]

    def describe(self) -> str:
        if self.is_uniform:
            return Gene(*self.uniform_gene).describe()
        if not self.is_static:
            return "dynamic policy"
        counts: dict[str, int] = {}
        for name in self.family_names():
            counts[name] = counts.get(name, 0) + 1
        return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))

    def check(self, nodes: Sequence[Any]) -> None:
        """Raise `PolicyMismatchError` unless this policy was made for these nodes."""
        if self.is_uniform:
            return
        paths = tuple(node.path for node in nodes)
        if paths != self.node_paths:
            raise PolicyMismatchError(
                f"policy for program {self.fingerprint} applied to program "
                f"{program_fingerprint(paths)} ({len(self.node_paths)} vs {len(paths)} nodes)"
            )

    # -- JSON -------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        if not self.is_static:
            raise ValueError("only a static policy (concrete genome) can be saved")
        data: dict[str, Any] = {
            "format": "smoothjax-policy/1",
            "jax_version": JAX_VERSION,
            "fingerprint": self.fingerprint,
        }
        if self.is_uniform:
            data["uniform"] = _gene_names(self.uniform_gene)
            return data
        data["nodes"] = list(self.node_paths)
        data["genes"] = [_gene_names(row) for row in np.asarray(self.genome).tolist()]
        if self.rho is not None:
            data["rho"] = [float(r) for r in np.asarray(self.rho)]
        if self.std_scale is not None:
            data["std_scale"] = [float(r) for r in np.asarray(self.std_scale)]
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Policy":
        if data.get("format") != "smoothjax-policy/1":
            raise ValueError(f"not a smoothjax policy (format {data.get('format')!r})")
        if "uniform" in data:
            return cls(uniform=_gene_row(*data["uniform"]), fingerprint=data.get("fingerprint"))
        genome = np.array([_gene_row(*g) for g in data["genes"]], np.int32).reshape(-1, 3)
        rho = np.asarray(data["rho"], np.float32) if "rho" in data else None
        scale = np.asarray(data["std_scale"], np.float32) if "std_scale" in data else None
        return cls(
            genome, rho, std_scale=scale, node_paths=data["nodes"], fingerprint=data["fingerprint"]
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write the policy as JSON (atomically: a temporary file renamed into place)."""
        write_json_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike, nodes: Sequence[Any] | None = None) -> "Policy":
        """Read a policy saved with `save`. With `nodes`, check that it belongs to that program
        (`PolicyMismatchError` otherwise)."""
        with open(path) as f:
            policy = cls.from_json(json.load(f))
        if nodes is not None:
            policy.check(nodes)
        return policy

    def __repr__(self) -> str:
        return f"Policy({self.describe()})"


def _check_gene_ranges(genome: np.ndarray) -> None:
    limits = (len(FAMILIES), len(CORRELATIONS), len(SAMPLE_COUNTS))
    for column, limit in enumerate(limits):
        values = genome[:, column]
        if values.size and (values.min() < 0 or values.max() >= limit):
            raise ValueError(f"genome column {column} has values outside [0, {limit})")


def _gene_row(family: str, correlation: str = "zero", n: int = 8) -> tuple[int, int, int]:
    return family_index(family), correlation_index(correlation), count_index(int(n))


def _gene_names(row: Sequence[int]) -> list[Any]:
    family, corr, count = (int(v) for v in row)
    return [FAMILIES[family], CORRELATIONS[corr], SAMPLE_COUNTS[count]]


def parse_preset(name: str) -> dict[str, Any]:
    """Parse a preset name ("gaussian", "mc8", "msaa16", "quadrature5", ...) to `uniform` args."""
    lowered = name.lower()
    for prefix in ("msaa", "mc"):
        if lowered.startswith(prefix) and lowered[len(prefix):].isdigit():
            return {"family": "mc", "n": int(lowered[len(prefix):])}
    if lowered.startswith("quadrature") and lowered[10:].isdigit():
        k = int(lowered[10:])
        if k not in QUADRATURE_ORDERS:
            raise ValueError(f"quadrature order {k} is not one of {QUADRATURE_ORDERS}")
        return {"family": "quadrature", "n": SAMPLE_COUNTS[QUADRATURE_ORDER_FOR_COUNT.index(k)]}
    if lowered in FAMILIES:
        return {"family": lowered}
    raise ValueError(
        f"unknown preset {name!r}: use a family {FAMILIES}, 'mcN'/'msaaN' with N in "
        f"{SAMPLE_COUNTS}, or 'quadratureK' with K in {QUADRATURE_ORDERS}"
    )


def program_fingerprint(node_paths: Sequence[str]) -> str:
    """A short hash of a program's node list (structure and primitives, not shapes or lines)."""
    digest = hashlib.sha256("\n".join(node_paths).encode()).hexdigest()
    return digest[:16]
