"""The errors smoothjax raises, each saying what was wrong and where."""

from __future__ import annotations


class SmoothingError(Exception):
    """Base class of every error raised by the smoothing transform."""


class UnsupportedPrimitiveError(SmoothingError, NotImplementedError):
    """A primitive of the traced program has no smoothing rule."""


class IntegerSmoothingError(SmoothingError, TypeError):
    """A random (smoothed) value reached integer arithmetic or indexing."""


class PolicyMismatchError(SmoothingError, ValueError):
    """A policy was applied to a program it was not made for."""


CUSTOM_RULE_HINT = (
    "Smoothing through integer arithmetic (hashing a cell index, indexing an array with a smoothed "
    "value, ...) is undefined. Wrap the computation in `@smoothjax.custom_smooth` and give it a "
    "smoothing rule with `.defsmooth`, or make the value exact (sigma 0)."
)
