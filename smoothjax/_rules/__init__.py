"""Importing this package registers every rule."""

from . import (  # noqa: F401
    box,
    control,
    delta,
    dorn,
    gaussian,
    linear,
    montecarlo,
    none,
    quadrature,
    structural,
    tent,
)
