"""Structural primitives: they move, copy or reshape elements, so the mean, the variance and the
samples all go through the primitive unchanged."""

from __future__ import annotations

from .._registry import register_structural

_ALL_DATA = (
    "broadcast_in_dim",
    "reshape",
    "squeeze",
    "expand_dims",
    "transpose",
    "rev",
    "slice",
    "concatenate",
    "stack",
    "unstack",
    "split",
    "pad",
    "real",
    "reduce_precision",
)

for _name in _ALL_DATA:
    register_structural(_name)

# Operands that are indices, not data: a smoothed value there is an error.
register_structural("dynamic_slice", lambda n: (0,))
register_structural("dynamic_update_slice", lambda n: (0, 1))
register_structural("gather", lambda n: (0,))
register_structural("scatter-add", lambda n: (0, 2))
register_structural("scatter_add", lambda n: (0, 2))
