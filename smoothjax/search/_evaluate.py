"""Error of a whole population in one compiled program, sharded over the devices.

The genome is a runtime argument of the dynamic smoothed program, so a population is evaluated by
one compiled function: `lax.map` over the individuals (each node's family a real conditional, so
only the chosen rules run), inside a `shard_map` that splits the population axis over
`jax.devices()`. The training inputs and targets are runtime arguments too (as closure constants
XLA would fold the exact parts of the program at compile time). Monte Carlo nodes loop over
their own count's sample slots (`Policy(count_loops=True)`): an individual pays for the samples
it chose, not for the largest count's.
"""

from __future__ import annotations

import concurrent.futures
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from .. import _api, _compat
from .._policy import Policy
from .._losses import rmse

Loss = Callable[[Any, Any], Any]


class PopulationEvaluator:
    """`evaluator(genomes)` -> training error of every genome, one compilation in all.

    **Arguments:**

    - `fun`, `sigma`, `argnums`: the function and its smoothing, as for `smoothjax.smooth`.
    - `train_args`: the training inputs (a tuple of arrays, the arguments of `fun`).
    - `target`: the reference outputs at the training inputs.
    - `nodes`: the program's nodes (`smoothjax.nodes`); `rho`: the calibrated constant
      correlations (or None).
    - `families`: the families genomes may select (the program computes only these).
    - `loss`: `loss(estimate, target)` -> scalar (default `rmse`).
    - `key`: PRNG key for Monte Carlo nodes (the same for every individual: common random
      numbers make the comparison fair).
    - `devices`: the devices to shard the population over (default all).
    - `chunk`: individuals per compiled call (rounded up to a multiple of the devices): any
      number of genomes is evaluated in chunks of this fixed shape, so one compilation serves
      populations of every size (a search evaluates only the genomes it has not seen).

    !!! Example
        ```python
        nodes = smoothjax.nodes(f, xs, sigma=0.3)
        target = sampled_ground_truth(f, 0.3, 0, (xs,))
        evaluator = PopulationEvaluator(f, 0.3, 0, (xs,), target, nodes, families=smoothjax.FAMILIES)
        evaluator(np.stack([uniform_genome(len(nodes), g) for g in ("gaussian", "none")]))
        ```
    """

    def __init__(
        self,
        fun: Callable,
        sigma: Any,
        argnums: int | Sequence[int],
        train_args: Sequence[Any],
        target: Any,
        nodes: Sequence[Any],
        *,
        rho: Any = None,
        families: Sequence[str],
        loss: Loss = rmse,
        key: Any = None,
        devices: Sequence[Any] | None = None,
        chunk: int = 10,
    ):
        self.devices = list(devices) if devices is not None else jax.devices()
        self.chunk = -(-max(int(chunk), 1) // len(self.devices)) * len(self.devices)
        self.mesh = Mesh(np.asarray(self.devices), ("pop",))
        self.paths = tuple(n.path for n in nodes)
        self.num_nodes = len(nodes)
        self.train_args = tuple(jnp.asarray(a) for a in train_args)
        self.target = jax.tree_util.tree_map(jnp.asarray, target)
        rho = np.zeros(self.num_nodes, np.float32) if rho is None else np.asarray(rho, np.float32)
        self.rho = jnp.asarray(rho)
        key = key if key is not None else jax.random.PRNGKey(0)
        families = tuple(families)
        paths = self.paths

        def one(genome, rho, args, target):
            policy = Policy(genome, rho, node_paths=paths, fingerprint=None, families=families,
                            count_loops=True)
            smoothed = _api.smooth(fun, sigma, argnums=argnums, policy=policy, key=key)
            return loss(smoothed(*args), target)

        def shard(genomes, rho, args, target):
            return jax.lax.map(lambda g: one(g, rho, args, target), genomes)

        spec = PartitionSpec("pop")
        replicated = PartitionSpec()
        mapped = _compat.shard_map(
            shard,
            self.mesh,
            in_specs=(spec, replicated, replicated, replicated),
            out_specs=spec,
        )
        self._fn = jax.jit(mapped)
        self.calls = 0
        self._compiling: concurrent.futures.Future | None = None

    def compile_in_background(self, genome: np.ndarray) -> concurrent.futures.Future:
        """Compile the population program in a thread (a first call on a chunk of `genome`),
        so that XLA compiles it while the caller does other work, such as compiling the cost
        model's calibration programs. The next call waits for it (and raises its error).

        **Returns:** the compilation's future (done once the program is compiled).

        !!! Example
            ```python
            compiling = evaluator.compile_in_background(uniform_genome(len(nodes), "gaussian"))
            ...  # other work, not timed: XLA is busy on the CPU
            evaluator(population)  # waits for the compilation first
            ```
        """
        if self._compiling is None:
            chunk = jnp.asarray(np.repeat(np.asarray(genome, np.int32)[None], self.chunk, 0))
            pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="smoothjax-compile")
            self._compiling = pool.submit(
                lambda: jax.block_until_ready(
                    self._fn(chunk, self.rho, self.train_args, self.target)))
            pool.shutdown(wait=False)  # the thread ends with its one task
        return self._compiling

    def __call__(self, genomes: np.ndarray) -> np.ndarray:
        if self._compiling is not None:
            self._compiling.result()
        genomes = np.asarray(genomes, np.int32)
        count = genomes.shape[0]
        padded = -(-count // self.chunk) * self.chunk
        if padded != count:  # repeat the last individual to fill the last chunk
            genomes = np.concatenate([genomes, np.repeat(genomes[-1:], padded - count, 0)])
        errors = [self._fn(jnp.asarray(part), self.rho, self.train_args, self.target)
                  for part in np.split(genomes, padded // self.chunk)]
        self.calls += 1
        return np.concatenate([np.asarray(e, np.float64) for e in errors])[:count]


def sampled_ground_truth(
    fun: Callable,
    sigma: Any,
    argnums: int | Sequence[int],
    args: Sequence[Any],
    *,
    samples: int = 1000,
    seed: int = 0,
) -> Any:
    """E[fun(x + sigma Z)] at the given inputs by Monte Carlo with `samples` draws (the search's
    reference when none is given), accumulated in a loop so memory stays bounded.

    !!! Example
        ```python
        target = sampled_ground_truth(lambda x: jnp.floor(x) % 2, 0.3, 0, (xs,), samples=4000)
        ```
    """
    prep = _api._Prepared(fun, sigma, argnums, tuple(args), {})
    leaves = [jnp.asarray(v) for v in prep.flat]
    smoothed = prep.smoothed_leaves
    key = jax.random.PRNGKey(seed)

    def sample(k):
        keys = jax.random.split(jax.random.fold_in(key, k), len(smoothed))
        jittered = list(leaves)
        for sub, i in zip(keys, smoothed):
            z = jax.random.normal(sub, jnp.shape(leaves[i]), jnp.result_type(leaves[i]))
            jittered[i] = leaves[i] + jnp.asarray(prep.sigmas[i], z.dtype) * z
        return jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.float32),
                                      prep.flat_fun(*jittered))

    @jax.jit
    def run():
        first = sample(0)
        total = jax.lax.fori_loop(
            1, samples, lambda k, acc: jax.tree_util.tree_map(jnp.add, acc, sample(k)), first
        )
        return jax.tree_util.tree_map(lambda v: v / samples, total)

    return run()
