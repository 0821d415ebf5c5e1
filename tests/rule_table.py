"""The table of single-primitive programs the rule tests check, with their numpy twins, the
points where they are discontinuous or singular, and the reference kernel each family's rule
must reproduce."""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax.numpy as jnp
import numpy as np
from jax import lax
from scipy import special

from helpers import half_integers_between, integers_between

SIGMAS = (1e-6, 1e-2, 0.3, 1.0, 100.0)
MUS = (-2.3, -1.0, -0.5, 0.0, 0.4, 1.0, 2.7)


def _zero(lo, hi):
    return [0.0]


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    fn: Callable  # jax
    ref: Callable  # numpy, float64
    breaks: Callable | None = None
    extra_mus: tuple = ()
    # The Gaussian-family rule: "exact" (closed form of the Gaussian integral), or
    # "box_truncated" (the box kernel capped at half the distance to the singularity, where
    # the Gaussian integral does not exist), or "box" (the variance-matched box).
    gaussian: str = "exact"
    distance: Callable | None = None  # for truncated rules: distance to the singular point
    domain: Callable | None = None  # mu values where the function is defined
    # or "approx" (a numerical approximation of the Gaussian integral, tested with the bounds of
    # `test_approximate_gaussian_rules`).
    # Relative tolerances (mean, var) for exact rules, and an absolute floor.
    rtol: tuple = (1e-8, 1e-6)
    sigmas: tuple = SIGMAS


def _frac(x):
    return x - np.floor(x)


def _rem(x, c):
    return np.fmod(x, c)


def _tan_distance(mu):
    u = (mu - np.pi / 2) / np.pi
    return np.pi * abs(u - np.round(u))


def _tan_poles(lo, hi):
    k = np.arange(np.ceil((lo - np.pi / 2) / np.pi), np.floor((hi - np.pi / 2) / np.pi) + 1)
    return np.pi / 2 + k * np.pi


CASES = [
    Case("sin", jnp.sin, np.sin),
    Case("cos", jnp.cos, np.cos),
    Case("exp", jnp.exp, np.exp, sigmas=SIGMAS[:-1]),  # e^(v/2) overflows at sigma 100
    Case("exp2", jnp.exp2, np.exp2, sigmas=SIGMAS[:-1]),  # e^(v/2) overflows at sigma 100
    Case("expm1", jnp.expm1, np.expm1, sigmas=SIGMAS[:-1]),  # e^(v/2) overflows at sigma 100
    Case("sinh", jnp.sinh, np.sinh, sigmas=SIGMAS[:-1]),  # e^(v/2) overflows at sigma 100
    Case("cosh", jnp.cosh, np.cosh, sigmas=SIGMAS[:-1]),  # e^(v/2) overflows at sigma 100
    Case("square", jnp.square, np.square),
    Case("x**2", lambda x: x**2, lambda x: x**2),
    Case("x**3", lambda x: x**3, lambda x: x**3),
    Case("x**25", lambda x: x**25, lambda x: x**25, sigmas=(1e-6, 1e-2, 0.3, 1.0),
         rtol=(1e-8, 1e-5)),
    Case("abs", jnp.abs, np.abs, _zero, (1e-7, -1e-7)),
    Case("sign", jnp.sign, np.sign, _zero, (1e-7, -1e-7)),
    Case("relu", lambda x: jnp.maximum(x, 0.3), lambda x: np.maximum(x, 0.3), lambda lo, hi: [0.3],
         (0.3,)),
    Case("min_c", lambda x: jnp.minimum(x, -0.2), lambda x: np.minimum(x, -0.2),
         lambda lo, hi: [-0.2], (-0.2,)),
    Case(
        "clamp",
        lambda x: lax.clamp(0.0, x, 1.0),
        lambda x: np.clip(x, 0.0, 1.0),
        lambda lo, hi: [0.0, 1.0],
        (0.999,),
    ),
    Case("step_gt", lambda x: (x > 0.25).astype(x.dtype), lambda x: (x > 0.25) * 1.0,
         lambda lo, hi: [0.25], (0.25,)),
    Case("step_le", lambda x: (x <= -0.5).astype(x.dtype), lambda x: (x <= -0.5) * 1.0,
         lambda lo, hi: [-0.5]),
    Case(
        "where",
        lambda x: jnp.where(x > 0.0, 2.0, -1.0),
        lambda x: np.where(x > 0.0, 2.0, -1.0),
        _zero,
    ),
    Case("floor", jnp.floor, np.floor, integers_between, (1.0 - 1e-7, 2.0, 0.5)),
    Case("ceil", jnp.ceil, np.ceil, integers_between, (1.0 + 1e-7, 2.0)),
    Case("round", jnp.round, np.round, half_integers_between, (0.5, 1.5 - 1e-7)),
    Case("fract", lambda x: x % 1.0, _frac, integers_between, (2.0, 1e-7, -1e-7, 0.5)),
    Case("fract_sub", lambda x: x - jnp.floor(x), _frac, integers_between, (2.0,)),
    Case("mod_2.5", lambda x: x % 2.5, lambda x: np.mod(x, 2.5),
         lambda lo, hi: 2.5 * integers_between(lo / 2.5, hi / 2.5), (2.5, -2.5)),
    Case(
        "rem_1.5",
        lambda x: lax.rem(x, 1.5),
        lambda x: _rem(x, 1.5),
        lambda lo, hi: 1.5 * integers_between(lo / 1.5, hi / 1.5),
        (1.5, 0.75),
        sigmas=(1e-6, 1e-2, 0.3, 1.0),
    ),
    Case("erf", lax.erf, special.erf, rtol=(1e-8, 3e-5)),
    Case("erfc", lax.erfc, special.erfc, rtol=(1e-8, 3e-5)),
    Case("tanh", jnp.tanh, np.tanh, gaussian="approx"),
    Case("logistic", lax.logistic, special.expit, gaussian="approx"),
    Case("log", jnp.log, np.log, _zero, (1e-3, 5.0), "box_truncated", lambda m: max(m, 0.0),
         lambda m: m > 0),
    Case("log1p", jnp.log1p, np.log1p, lambda lo, hi: [-1.0], (0.5,), "box_truncated",
         lambda m: max(m + 1, 0.0), lambda m: m > -1),
    Case("sqrt", jnp.sqrt, np.sqrt, _zero, (1e-3, 5.0), "box_truncated", lambda m: max(m, 0.0),
         lambda m: m > 0),
    Case("x**0.5", lambda x: x**0.5, np.sqrt, _zero, (5.0,), "box_truncated",
         lambda m: max(m, 0.0), lambda m: m > 0),
    Case("x**2.5", lambda x: x**2.5, lambda x: x**2.5, _zero, (5.0,), "box_truncated",
         lambda m: max(m, 0.0), lambda m: m > 0),
    Case("rsqrt", lax.rsqrt, lambda x: 1 / np.sqrt(x), _zero, (5.0,), "box_truncated",
         lambda m: max(m, 0.0), lambda m: m > 0),
    Case("recip", lambda x: 1.0 / x, lambda x: 1.0 / x, _zero, (5.0, -0.01), "box_truncated", abs,
         lambda m: m != 0),
    Case("x**-2", lambda x: x**-2, lambda x: x**-2.0, _zero, (5.0,), "box_truncated", abs,
         lambda m: m != 0),
    Case("cbrt", jnp.cbrt, np.cbrt, _zero, (5.0,), "box_truncated", abs, lambda m: m != 0),
    Case("tan", jnp.tan, np.tan, _tan_poles, (1.5, np.pi / 2 - 0.01), "box_truncated",
         _tan_distance, lambda m: _tan_distance(m) > 0),
]

BY_NAME = {case.name: case for case in CASES}
