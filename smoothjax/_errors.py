"""The errors smoothjax raises, each saying what was wrong and where."""

from __future__ import annotations


class SmoothingError(Exception):
    """Base class of every error raised by the smoothing transform.

    !!! Example
        ```python
        try:
            smoothjax.smooth(f, sigma=0.5)(x)
        except smoothjax.SmoothingError as err:  # any of the three below
            print(err)
        ```
    """


class UnsupportedPrimitiveError(SmoothingError, NotImplementedError):
    """A primitive of the traced program has no smoothing rule (the message names it and the
    user's source line, and lists the supported primitives).

    !!! Example
        ```python
        smoothjax.smooth(lambda x: jax.lax.cummax(x), sigma=0.5)(jnp.ones(3))
        # UnsupportedPrimitiveError: smoothjax has no smoothing rule for the primitive `cummax` (at ...)
        ```
    """


class IntegerSmoothingError(SmoothingError, TypeError):
    """A random (smoothed) value reached integer arithmetic or indexing (or became complex).

    !!! Example
        ```python
        smoothjax.smooth(lambda x: jnp.arange(4.0)[x.astype(jnp.int32)], sigma=0.5)(1.0)
        # IntegerSmoothingError: at ...: a smoothed value is converted to int32. ...
        ```
    """


class PolicyMismatchError(SmoothingError, ValueError):
    """A policy was applied to a program it was not made for.

    !!! Example
        ```python
        policy = smoothjax.Policy.from_genome(smoothjax.nodes(f, x, sigma=0.5), genome)
        smoothjax.smooth(g, sigma=0.5, policy=policy)(x)
        # PolicyMismatchError: the policy (program fingerprint ...) has no gene for node '0:cos' ...
        ```
    """


CUSTOM_RULE_HINT = (
    "Smoothing through integer arithmetic (hashing a cell index, indexing an array with a smoothed "
    "value, ...) is undefined. Wrap the computation in `@smoothjax.custom_smooth` and give it a "
    "smoothing rule with `.defsmooth`, or make the value exact (sigma 0)."
)
