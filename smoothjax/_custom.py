"""User-defined smoothing rules for whole functions, as `jax.custom_jvp` defines derivatives.

A function decorated with `custom_smooth` is traced as one `jit` equation with a unique name, so
the interpreter sees it as a single node. Its plain definition still gives its value on exact
inputs, on Monte Carlo samples, under the `none`, `delta` and `quadrature` families, and
everywhere outside smoothing (it works under jit, vmap and grad like any function); the rule given
with `defsmooth` is its `gaussian` (and `dorn`) rule.
"""

from __future__ import annotations

import functools
import re
from typing import Any, Callable

import jax
import jax.numpy as jnp

from ._errors import UnsupportedPrimitiveError
from ._registry import register_family
from ._values import Moments, Random, is_random

_NAMES: dict[str, "custom_smooth"] = {}


def _stable_name(fun: Callable) -> str:
    """A jit name derived from the function's module and qualified name (stable across runs, so
    node ids and fingerprints are too); a numeric suffix only if two functions share it."""
    qual = f"{getattr(fun, '__module__', '')}.{getattr(fun, '__qualname__', 'fn')}"
    base = "smoothjax_custom_" + re.sub(r"\W", "_", qual).strip("_")
    name, k = base, 1
    while name in _NAMES:
        k += 1
        name = f"{base}_{k}"
    return name


class custom_smooth:
    """Give a function its own smoothing rule.

    **Arguments:**

    - `fun`: a JAX function of positional array arguments, elementwise over its inputs' elements
      (the generic families assume so).

    The decorated function behaves as `fun`. Call `.defsmooth(rule)` to give it a rule:
    `rule(*args)` receives, for every argument, a `smoothjax.Moments(mean, var)` if it is smoothed
    and the plain array if it is exact, and returns a `Moments` (or a tuple of them, one per
    output; a plain array for an output that is exact).

    !!! Example
        ```python
        @smoothjax.custom_smooth
        def soft_sin(x):
            return jnp.sin(x)

        @soft_sin.defsmooth
        def _(x):
            return smoothjax.Moments(jnp.sin(x.mean) * jnp.exp(-x.var / 2), x.var)
        ```
    """

    def __init__(self, fun: Callable):
        functools.update_wrapper(self, fun)
        self.fun = fun
        self.rule: Callable | None = None
        self.name = _stable_name(fun)
        _NAMES[self.name] = self

        def plain(*args):
            return fun(*args)

        plain.__name__ = self.name
        plain.__qualname__ = self.name
        self._jitted = jax.jit(plain)
        register_family(f"jit:{self.name}", "gaussian", elementwise=True)(self._gaussian_rule)

    def __call__(self, *args: Any) -> Any:
        return self._jitted(*args)

    def defsmooth(self, rule: Callable) -> Callable:
        """Register `rule` as this function's smoothing rule (see the class docstring)."""
        self.rule = rule
        return rule

    def _gaussian_rule(self, node, *invals, **params):
        if self.rule is None:
            raise UnsupportedPrimitiveError(
                f"`{self.fun.__name__}` is a custom_smooth function without a rule (at "
                f"{node.source()}): give it one with `.defsmooth`"
            )
        args = [Moments(v.mean, v.var) if is_random(v) else v for v in invals]
        result = self.rule(*args)
        outs = (result if isinstance(result, (tuple, list)) and not isinstance(result, Moments)
                else [result])
        if len(outs) != len(node.avals):
            raise ValueError(
                f"the smoothing rule of `{self.fun.__name__}` returned {len(outs)} outputs; the "
                f"function has {len(node.avals)}"
            )
        converted = []
        for k, out in enumerate(outs):
            if isinstance(out, Moments):
                converted.append(node.output(out.mean, out.var, k))
            else:
                value = jnp.asarray(out)
                converted.append(
                    node.output(value, jnp.zeros_like(value, dtype=node.float_dtype), k))
        return converted


__all__ = ["custom_smooth", "Random"]
