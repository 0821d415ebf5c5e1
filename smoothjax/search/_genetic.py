"""The genetic operators, on integer genomes of shape (num_nodes, 3) (the original's section 8).

All randomness comes from one `numpy.random.Generator`, so a search is deterministic for a seed
and can be checkpointed (the generator's state is plain JSON).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from .._policy import (
    CORRELATIONS,
    FAMILIES,
    SAMPLE_COUNTS,
    correlation_index,
    count_index,
    family_index,
)


@dataclasses.dataclass(frozen=True)
class GeneticConfig:
    """The search's parameters (defaults: the paper's and the released tuner's).

    - `population`, `generations`, `restarts`: 40, 20 (the initial population counts as the
      first), 3 restarts with seeds `seed`, `seed + 1`, ...
    - `tournament`: 4; `elitism`: 0.25; `crossover`: 0.4, half plain two-point, half with an
      initial guess; the rest (0.35) mutation.
    - `mutation_sizes`: drawn uniformly; 0 means "the whole subtree" (so 1/2 subtree, 1/6 each of
      1, 2 and 4 consecutive genes, as in the released code).
    - `families`: the families genes may take (the Dorn baseline uses ("none", "dorn")).
    - `family_weight`, `msaa_weight`: copies of each uniform family guess and of each MSAA guess
      in the weighted list that crossover with an initial guess draws from (5 and 1: each family
      as much weight as all five MSAA counts together).
    - `max_retries`: attempts at an unseen genome before accepting a duplicate.
    - `bred_calibration`, `calibration_generation`: after generation `calibration_generation`
      of the first restart (or its last generation), this many of the individuals evaluated so
      far are timed for real and the cost model is refitted with them, so that the rest of the
      search ranks programs with a model calibrated on programs like the ones it breeds (0, the
      default: never; on eight scenes it ranked no better than `prepare`'s random mixed
      programs and made the frontier's timing longer, see the README).

    !!! Example
        ```python
        GeneticConfig()                                             # 40 x 20 x 3, the paper's budget
        GeneticConfig(population=16, generations=5, families=("none", "dorn"))  # a Dorn-only search
        ```
    """

    population: int = 40
    generations: int = 20
    restarts: int = 3
    seed: int = 0
    tournament: int = 4
    elitism: float = 0.25
    crossover: float = 0.4
    mutation_sizes: tuple[int, ...] = (0, 0, 0, 1, 2, 4)
    families: tuple[str, ...] = FAMILIES
    max_retries: int = 100
    family_weight: int = 5
    msaa_weight: int = 1
    bred_calibration: int = 0
    calibration_generation: int = 4

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def uniform_genome(num_nodes: int, family: str, n: int = 8,
                   correlation: str = "zero") -> np.ndarray:
    """The genome giving every node the same gene: (family, correlation mode, sample count),
    stored as indices into `FAMILIES`, `CORRELATIONS` and `SAMPLE_COUNTS`.

    **Arguments:**

    - `num_nodes`: the program's node count (`len(smoothjax.nodes(...))`).
    - `family`, `n`, `correlation`: the gene (`n` matters only for `mc` and `quadrature`).

    **Returns:** an int32 array of shape (num_nodes, 3).

    !!! Example
        ```python
        uniform_genome(3, "mc", n=16)  # MSAA 16 on a 3-node program: rows [2, 0, 3]
        ```
    """
    row = (family_index(family), correlation_index(correlation), count_index(n))
    return np.tile(np.asarray(row, np.int32), (num_nodes, 1))


def initial_guesses(num_nodes: int, config: GeneticConfig,
                    ) -> tuple[list[np.ndarray], list[str], list[int]]:
    """Each allowed family on every node, and MSAA (Monte Carlo everywhere) with 2 to 32 samples.

    Returns (genomes, labels, weights).

    !!! Example
        ```python
        genomes, labels, weights = initial_guesses(5, GeneticConfig())
        labels[:4]  # ['gaussian', 'dorn', 'msaa2', 'msaa4']
        ```
    """
    genomes, labels, weights = [], [], []
    for family in config.families:
        if family == "mc":
            for n in SAMPLE_COUNTS:
                genomes.append(uniform_genome(num_nodes, "mc", n))
                labels.append(f"msaa{n}")
                weights.append(config.msaa_weight)
        else:
            genomes.append(uniform_genome(num_nodes, family))
            labels.append(family)
            weights.append(config.family_weight)
    return genomes, labels, weights


#: The label of the calibration program with an affine correlation on every node (Gaussian
#: rules): the one that carries the linearisation everywhere (`NodeCosts.linearisation`).
LINEARISATION_PRESET = "gaussian-affine"


def calibration_presets(num_nodes: int, families: Sequence[str],
                        labels: Sequence[str] | None = None) -> list[np.ndarray]:
    """The uniform programs timed to fit the cost model: the initial guesses (each family,
    MSAA 2 to 32) and, where the Gaussian rules are allowed, `LINEARISATION_PRESET`: no family
    preset carries a linearisation, and a few mixed programs do not tell its slope from the
    rest (on bricks_bumps it was fitted 0, and a program whose affine correlation reads the
    Gabor noise's tangents, 3.5x no AA, was predicted at 1.2x). `labels`: only those (None:
    all).

    !!! Example
        ```python
        presets = calibration_presets(5, FAMILIES, labels=("gaussian", "gaussian-affine"))
        ```
    """
    genomes, names, _ = initial_guesses(num_nodes, GeneticConfig(families=tuple(families)))
    if "gaussian" in families:
        genomes.append(uniform_genome(num_nodes, "gaussian", correlation="affine"))
        names.append(LINEARISATION_PRESET)
    return [g for g, name in zip(genomes, names) if labels is None or name in labels]


class Operators:
    """Crossover and mutation for one program's nodes."""

    def __init__(self, nodes: Sequence, config: GeneticConfig):
        self.config = config
        self.num_nodes = len(nodes)
        allowed = [f for f in FAMILIES if f in config.families]
        self.node_families = [
            np.asarray([FAMILIES.index(f) for f in allowed if f in node.families] or
                       [FAMILIES.index(allowed[0])], np.int32)
            for node in nodes
        ]
        self.subtrees = [self._ancestors(nodes, i) for i in range(len(nodes))]
        self.guesses, self.guess_labels, weights = initial_guesses(len(nodes), config)
        self.guess_list = [g for g, w in zip(self.guesses, weights) for _ in range(w)]

    @staticmethod
    def _ancestors(nodes, index) -> np.ndarray:
        """The node and every node it depends on (its sub-DAG)."""
        seen, stack = {index}, [index]
        while stack:
            for parent in nodes[stack.pop()].inputs:
                if parent not in seen:
                    seen.add(parent)
                    stack.append(parent)
        return np.asarray(sorted(seen), np.int64)

    def crossover(self, a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Two-point crossover: swap the parents with probability 1/2, copy the first and take
        the second's genes on [lo, hi] (inclusive, lo < hi)."""
        if rng.random() < 0.5:
            a, b = b, a
        child = a.copy()
        if self.num_nodes >= 2:
            lo, hi = sorted(rng.choice(self.num_nodes, size=2, replace=False))
            child[lo : hi + 1] = b[lo : hi + 1]
        else:
            child[:] = b
        return child

    def random_gene(self, node: int, rng: np.random.Generator) -> np.ndarray:
        families = self.node_families[node]
        return np.asarray(
            (rng.choice(families), rng.integers(len(CORRELATIONS)),
             rng.integers(len(SAMPLE_COUNTS))),
            np.int32,
        )

    def mutate(self, parent: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Give one new gene to 1, 2 or 4 consecutive nodes, or to a random node's whole subtree
        (its sub-DAG); families are drawn among those the nodes support."""
        child = parent.copy()
        size = int(rng.choice(self.config.mutation_sizes))
        if size == 0:
            targets = self.subtrees[int(rng.integers(self.num_nodes))]
        else:
            start = int(rng.integers(self.num_nodes))
            targets = np.arange(start, min(start + size, self.num_nodes))
        gene = self.random_gene(int(targets[-1]), rng)
        for t in targets:
            row = gene.copy()
            if row[0] not in self.node_families[t]:
                row[0] = rng.choice(self.node_families[t])
            child[t] = row
        return child

    def random_guess(self, rng: np.random.Generator) -> np.ndarray:
        return self.guess_list[int(rng.integers(len(self.guess_list)))]


def mixed_genomes(ops: Operators, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """`count` genomes with a random gene on every node and Monte Carlo counts of at most 8
    (quick to time): calibration programs for a cost model, full of the Monte Carlo group
    boundaries that uniform presets lack."""
    cheap = SAMPLE_COUNTS.index(8) + 1
    genomes = []
    for _ in range(count):
        genome = np.stack([ops.random_gene(i, rng) for i in range(ops.num_nodes)])
        genome[:, 2] = rng.integers(cheap, size=ops.num_nodes)
        genomes.append(genome)
    return genomes


def tournament(ranks: np.ndarray, size: int, rng: np.random.Generator) -> int:
    """The best-ranked of `size` individuals drawn without replacement."""
    picks = rng.choice(len(ranks), size=min(size, len(ranks)), replace=False)
    return int(picks[np.argmin(ranks[picks])])


def genome_key(genome: np.ndarray) -> bytes:
    return np.ascontiguousarray(genome, np.int32).tobytes()


def initial_population(ops: Operators, rng: np.random.Generator, seen: set) -> list[np.ndarray]:
    """The uniform guesses, then crossovers of two random members of the weighted guess list."""
    size = ops.config.population
    population = [g.copy() for g in ops.guesses][:size]
    for g in population:
        seen.add(genome_key(g))
    while len(population) < size:
        population.append(_unseen(
            lambda: ops.crossover(ops.random_guess(rng), ops.random_guess(rng), rng), ops, seen))
    return population


def next_generation(population: list[np.ndarray], ranks: np.ndarray, ops: Operators,
                    rng: np.random.Generator, seen: set) -> list[np.ndarray]:
    """Elitism by Pareto rank, crossover, crossover with an initial guess, mutation."""
    cfg = ops.config
    size = cfg.population
    n_elite = int(round(cfg.elitism * size))
    n_cross = int(round(cfg.crossover * size / 2))
    order = np.argsort(ranks)
    children = [population[i].copy() for i in order[:n_elite]]

    def pick():
        return population[tournament(ranks, cfg.tournament, rng)]

    for _ in range(n_cross):
        children.append(_unseen(lambda: ops.crossover(pick(), pick(), rng), ops, seen))
    for _ in range(n_cross):
        children.append(_unseen(lambda: ops.crossover(pick(), ops.random_guess(rng), rng), ops,
                                seen))
    while len(children) < size:
        children.append(_unseen(lambda: ops.mutate(pick(), rng), ops, seen))
    return children


def _unseen(make, ops: Operators, seen: set) -> np.ndarray:
    """Retry an operator until it gives a genome never seen before (or give up)."""
    child = make()
    for _ in range(ops.config.max_retries):
        if genome_key(child) not in seen:
            break
        child = make()
    seen.add(genome_key(child))
    return child
