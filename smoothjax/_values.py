"""The values that flow through the smoothing interpreter.

A jaxpr variable is either *exact* (it does not depend on a smoothed input; it is held as the plain
array and its equations bind the original primitives) or *random*: a `Random`, holding the mean and
the variance of the variable under the input distribution, element by element.

A `Random` may also carry
- Monte Carlo samples (`samples`, shape `(n, *shape)`) when it was produced by a Monte Carlo node,
  so that connected Monte Carlo nodes share samples;
- a lazily computed linearisation of the *unsmoothed* program at the input means (`primal` and one
  tangent per smoothed input direction, already weighted by that input's sigma), which the affine
  correlation mode reads.

Variances, samples and linearisations are computed on first use: what no consumer reads is never
emitted into the traced program.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

REAL = "real"
BERNOULLI = "bernoulli"


class Moments(NamedTuple):
    """Mean and variance of a smoothed value (a pytree with two leaves).

    **Arguments:**

    - `mean`: the mean, E[f(X)].
    - `var`: the variance, Var[f(X)] (never negative).

    !!! Example
        ```python
        m = smoothjax.Moments(jnp.float32(0.5), jnp.float32(0.01))
        ```
    """

    mean: Any
    var: Any


def _force(slot: Any) -> Any:
    return slot() if callable(slot) else slot


class Random:
    """A random intermediate of the smoothed program (see the module docstring)."""

    __slots__ = ("mean", "_var", "kind", "dtype", "samples", "mc_n", "uid", "_lin", "cache")

    def __init__(
        self,
        mean: Any,
        var: Any | Callable[[], Any],
        *,
        dtype: Any = None,
        samples: Any = None,
        mc_n: Any = None,
        uid: int = 0,
        lin: Any | Callable[[], Any] = None,
    ):
        self.mean = mean
        self._var = var
        self.dtype = np.dtype(dtype if dtype is not None else jnp.result_type(mean))
        # Booleans (and integers converted from them) are Bernoulli values whose mean is p.
        self.kind = REAL if jnp.issubdtype(self.dtype, jnp.floating) else BERNOULLI
        self.samples = samples
        self.mc_n = mc_n
        self.uid = uid
        self._lin = lin
        self.cache: dict[Any, Any] = {}

    @property
    def var(self) -> Any:
        if callable(self._var):
            self._var = self._var()
        return self._var

    @property
    def std(self) -> Any:
        """sqrt(var), with a finite gradient where the variance is exactly 0."""
        key = "std"
        if key not in self.cache:
            var = self.var
            positive = var > 0
            self.cache[key] = jnp.where(positive, jnp.sqrt(jnp.where(positive, var, 1.0)), 0.0)
        return self.cache[key]

    @property
    def lin(self) -> Any:
        """`(primal, tangents)` of the unsmoothed program at the input means, or None."""
        if callable(self._lin):
            self._lin = self._lin()
        return self._lin

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(jnp.shape(self.mean))

    @property
    def is_bool(self) -> bool:
        return self.kind == BERNOULLI

    def __repr__(self) -> str:
        return f"Random(shape={self.shape}, dtype={self.dtype}, kind={self.kind})"


def is_random(value: Any) -> bool:
    return isinstance(value, Random)


def mean_of(value: Any) -> Any:
    return value.mean if isinstance(value, Random) else value


def var_of(value: Any) -> Any:
    """The variance of a value; a zero *Python scalar* for exact values (a symbolic zero)."""
    return value.var if isinstance(value, Random) else 0.0


# Random values cross control-flow boundaries (scan / while / cond) as pytrees of (mean, var).
# Samples and linearisations do not cross: Monte Carlo groups and affine correlations restart
# inside a loop body.
def _flatten(value: Random):
    return (value.mean, value.var), value.dtype.str


def _unflatten(aux, children):
    mean, var = children
    return Random(mean, var, dtype=np.dtype(aux))


jax.tree_util.register_pytree_node(Random, _flatten, _unflatten)


def float_dtype_for(dtype: Any) -> Any:
    """The floating dtype that holds the mean of a variable of `dtype` (bools and ints -> float)."""
    dtype = np.dtype(dtype)
    if jnp.issubdtype(dtype, jnp.floating):
        return dtype
    return jnp.result_type(float)
