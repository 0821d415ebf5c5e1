"""A small search, run in its own process by tests/test_search.py (kill -9 and resumption,
simulated devices): `python tests/search_job.py OUT.json CHECKPOINT CACHE_DIR [SLEEP]`.

It writes the individuals it evaluated and its frontier as JSON. With SLEEP, it pauses that many
seconds after every generation (so the test can kill it midway)."""

import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from smoothjax.search import GeneticConfig, prepare, run

CONFIG = GeneticConfig(population=8, generations=3, restarts=2, seed=3, bred_calibration=6)
# The search machinery (checkpoints, sharding) does not depend on which families there are:
# leaving out tent and quadrature halves the compile time of the population program.
FAMILIES = ("gaussian", "box", "delta", "dorn", "none", "mc")


def shader(x):
    """A 1-D shader-like program: a smooth part, a product, a step and a periodic part."""
    ring = jnp.sin(x * x * 0.5) * jnp.exp(-0.05 * x)
    stripes = jnp.where(jnp.cos(3.0 * x) > 0.2, 1.0, 0.25)
    return ring * stripes + 0.1 * (x - jnp.floor(x))


TRAIN = (jnp.linspace(0.0, 6.0, 256),)
TIME = (jnp.linspace(0.0, 6.0, 4096),)


MIXED_CALIBRATION = 2


def make_setup(cache_dir):
    return prepare(shader, 0.3, TRAIN, time_args=TIME, cache_dir=cache_dir, families=FAMILIES,
                   ground_truth_samples=256, calibration=("gaussian", "box", "msaa2", "msaa8"),
                   mixed_calibration=MIXED_CALIBRATION)


def summary(result):
    return {
        "genomes": np.asarray(result.genomes).tolist(),
        "errors": np.asarray(result.errors).tolist(),
        "frontier": [(p.label, np.asarray(p.policy.genome).tolist(), p.error)
                     for p in result.frontier],
        "devices": len(jax.devices()),
    }


def main(out, checkpoint, cache_dir, pause=0.0):
    setup = make_setup(cache_dir)
    if pause:  # slow the generations down, so that the parent can kill us midway
        inner = setup.evaluator.__call__

        class Slow:
            def __call__(self, genomes):
                errors = inner(genomes)
                time.sleep(pause)
                return errors

        setup.evaluator = Slow()
    result = run(setup, CONFIG, checkpoint=checkpoint, progress=False, retime=False)
    with open(out, "w") as f:
        json.dump(summary(result), f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]) if len(sys.argv) > 4 else 0.0)
