"""The training losses shared by the search and the variance adjustment."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def rmse(estimate: Any, target: Any) -> Any:
    """Root mean square difference over every value of two matching pytrees.

    **Arguments:**

    - `estimate`, `target`: pytrees with the same number of leaves, leaf by leaf of one shape.

    **Returns:** the RMSE, a traced float32 scalar.

    !!! Example
        ```python
        rmse((a, b), (a_true, b_true))
        ```
    """
    leaves = jax.tree_util.tree_leaves(estimate)
    targets = jax.tree_util.tree_leaves(target)
    if len(leaves) != len(targets):
        raise ValueError(f"the estimate has {len(leaves)} leaves, the target {len(targets)}")
    total = sum(jnp.sum(jnp.square(jnp.asarray(e, jnp.float32) - jnp.asarray(t, jnp.float32)))
                for e, t in zip(leaves, targets))
    count = sum(int(np.size(t)) for t in targets)
    return jnp.sqrt(total / count)


def _planes(estimate: Any, target: Any) -> tuple[Any, Any]:
    """A shader's `(r, g, b)` estimate (or one grey plane) and its target as matching planes;
    the target may be the planes themselves or an (n, 3) array."""
    if not isinstance(estimate, (tuple, list)):
        estimate = (estimate,) * 3
    if not isinstance(target, (tuple, list)):
        target = jnp.asarray(target)
        target = tuple(target[..., c] for c in range(target.shape[-1]))
    return tuple(estimate), tuple(target)


def clipped_rmse(estimate: Any, target: Any) -> Any:
    """The shader error (D12): RMSE of the values clipped to [0, 1], NaN counted as 0.

    **Arguments:**

    - `estimate`: `(r, g, b)` planes of n values each, or one grey plane.
    - `target`: the reference, as planes or as an (n, 3) array
      (`smoothjax.render.TrainingSet.ground_truth`).

    **Returns:** the RMSE, a traced float32 scalar (equal to `smoothjax.render.training_error`).

    !!! Example
        ```python
        clipped_rmse(smoothed(x, y, t), ts.ground_truth)
        ```
    """
    def clip(v):
        v = jnp.asarray(v, jnp.float32)
        return jnp.clip(jnp.where(jnp.isnan(v), 0.0, v), 0.0, 1.0)

    estimate, target = _planes(estimate, target)
    return rmse(tuple(clip(e).reshape(-1) for e in estimate),
                tuple(clip(t).reshape(-1) for t in target))
