"""The compact-kernel families (`box`, `tent`) against float64 numerical integration.

The box is U[mu - r, mu + r] with r = sqrt(3) sigma, the tent has half-width w = sqrt(6) sigma
(both have the Gaussian's variance); for singular functions the half-width is capped at half the
distance to the singular point (lambda = 1/2). Same grid and tolerances as the Gaussian tests:
|mean - ref| <= 1e-12 + 1e-7 |ref|, |var - ref| <= 1e-9 sigma^2 + 1e-24 + 1e-5 |ref|, in float64.

fract under the tent follows the original system's bimodal-truncation rule (D7); the reference
for it is an independent numerical implementation of that rule's definition.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from helpers import compiled_moments as _compiled, kernel_moments
from rule_table import BY_NAME, MUS

SQ3, SQ6 = np.sqrt(3.0), np.sqrt(6.0)

PLAIN = ["sin", "cos", "exp", "exp2", "expm1", "sinh", "cosh", "x**2", "x**3", "square", "abs",
         "sign", "relu", "min_c", "clamp", "step_gt", "step_le"]
BOX_ONLY = ["tanh", "logistic", "erf"]
TRUNCATED = ["log", "log1p", "sqrt", "x**0.5", "x**2.5", "rsqrt", "recip", "x**-2", "cbrt", "tan"]


def _ours(case, mu, sigma, family):
    mean, var = _compiled(case.fn, family)(jnp.asarray(mu, jnp.float64),
                                           jnp.asarray(sigma, jnp.float64))
    return float(mean), float(var)


def _check(name, mu, sigma, ours, ref, rtol=(1e-7, 1e-5)):
    (m, v), (rm, rv) = ours, ref
    assert abs(m - rm) <= 1e-12 + rtol[0] * abs(rm), (name, mu, sigma, "mean", m, rm)
    assert abs(v - rv) <= 1e-9 * sigma**2 + 1e-24 + rtol[1] * abs(rv), (
        name, mu, sigma, "var", v, rv,
    )


def _grid(case, sigmas=None):
    for mu in MUS + case.extra_mus:
        if case.domain is not None and not case.domain(mu):
            continue
        for sigma in sigmas or case.sigmas:
            yield mu, sigma


@pytest.mark.parametrize("family", ["box", "tent"])
@pytest.mark.parametrize("name", PLAIN + BOX_ONLY)
def test_untruncated_kernels(family, name):
    if family == "tent" and name in BOX_ONLY:
        pytest.skip("no elementary second antiderivative: the tent falls back to the Gaussian rule")
    case = BY_NAME[name]
    sigmas = tuple(s for s in case.sigmas if s <= 1.0)  # sinh(r) / r overflows at sigma 100
    with jax.enable_x64(True):
        for mu, sigma in _grid(case, sigmas):
            ref = kernel_moments(case.ref, mu, sigma, family, case.breaks)
            _check(name, mu, sigma, _ours(case, mu, sigma, family), ref)


@pytest.mark.parametrize("family", ["box", "tent"])
@pytest.mark.parametrize("name", TRUNCATED)
def test_truncated_kernels(family, name):
    case = BY_NAME[name]
    factor = SQ3 if family == "box" else SQ6
    with jax.enable_x64(True):
        for mu, sigma in _grid(case):
            width = min(factor * sigma, 0.5 * case.distance(mu))
            ref = kernel_moments(case.ref, mu, sigma, family, case.breaks, half_width=width)
            _check(name, mu, sigma, _ours(case, mu, sigma, family), ref, rtol=(1e-6, 1e-5))


FRACT_MUS = (-1.3, -0.5, 0.0, 1e-7, -1e-7, 0.05, 0.4, 0.999, 2.0, 7.25)
FRACT_SIGMAS = (1e-6, 1e-2, 0.05, 0.09, 0.15, 0.3, 1.0, 100.0)


def _frac(x):
    return x - np.floor(x)


def _integers(lo, hi):
    return np.arange(np.ceil(lo), np.floor(hi) + 1)


@pytest.mark.parametrize("fn_name", ["fract", "fract_sub", "mod_2.5"])
def test_fract_box(fn_name):
    case = BY_NAME[fn_name]
    scale = 2.5 if fn_name == "mod_2.5" else 1.0
    with jax.enable_x64(True):
        for mu in FRACT_MUS:
            for sigma in FRACT_SIGMAS:
                ref = kernel_moments(case.ref, mu * scale, sigma * scale, "box", case.breaks)
                ours = _ours(case, mu * scale, sigma * scale, "box")
                _check(fn_name, mu, sigma, ours, ref, rtol=(1e-7, 1e-6))


def _d7_reference(mu, sigma):
    """The D7 rule from its definition, by numerical integration."""
    w = SQ6 * sigma
    a, b = mu - w, mu + w
    f_a, f_b = np.floor(a), np.floor(b)
    length = b - a
    if not (length < 0.5 and f_b > f_a):
        return kernel_moments(_frac, mu, sigma, "tent", _integers)
    keep_left = (f_b - a) / length >= 0.5
    alpha = 0.0 if length < 0.25 else (length - 0.25) / 0.25
    lo, hi = (a, alpha * b + (1 - alpha) * f_b) if keep_left else (alpha * a + (1 - alpha) * f_b, b)
    if hi - lo <= 0:
        return float(_frac(np.asarray([mu]))[0]), 0.0
    # A tent fitted to [lo, hi]; fract evaluated from inside the interval at its end points.
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return kernel_moments(_frac, mid, None, "tent", _integers, half_width=half) if alpha > 0 else (
        _one_side(lo, hi, keep_left, f_b)
    )


def _one_side(lo, hi, keep_left, f_b):
    # Narrow case: the kept interval lies on one side of the integer f_b; fract is linear there.
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    value = mid - (f_b - 1.0 if keep_left else f_b)
    return value, half**2 / 6.0


def test_fract_tent_is_the_bimodal_truncation_rule():
    case = BY_NAME["fract"]
    with jax.enable_x64(True):
        for mu in FRACT_MUS:
            for sigma in FRACT_SIGMAS:
                ours = _ours(case, mu, sigma, "tent")
                ref = _d7_reference(mu, sigma)
                _check("fract/tent", mu, sigma, ours, ref, rtol=(1e-7, 1e-6))


@pytest.mark.parametrize("family", ["box", "tent"])
@pytest.mark.parametrize("fn_name", ["floor", "ceil", "round"])
def test_floor_family_means_and_narrow_variances(family, fn_name):
    """floor = x - fract: the mean follows the fract rule exactly; the variance is exact (a
    Bernoulli) while the support is narrower than 1 and, for wider kernels, Var[x] + Var[fract]
    (the covariance is neglected): checked there within 15% for the box."""
    case = BY_NAME[fn_name]
    fract_case = BY_NAME["fract"]
    shift = {"floor": 0.0, "round": 0.5, "ceil": 0.0}[fn_name]
    sign = -1.0 if fn_name == "ceil" else 1.0
    with jax.enable_x64(True):
        for mu in FRACT_MUS:
            for sigma in (1e-6, 1e-2, 0.05, 0.15, 1.0, 3.0):
                m, v = _ours(case, mu, sigma, family)
                fm, _ = _ours(fract_case, sign * mu + shift, sigma, family)
                assert abs(m - sign * (sign * mu + shift - fm)) <= 1e-9, (mu, sigma, m)
                factor = SQ3 if family == "box" else SQ6
                if factor * sigma < 0.5:
                    ref = kernel_moments(case.ref, mu, sigma, family, case.breaks)
                    assert abs(v - ref[1]) <= 1e-9 + 1e-6 * ref[1], (mu, sigma, v, ref)
                elif family == "box":
                    ref = kernel_moments(case.ref, mu, sigma, family, case.breaks)
                    assert abs(v - ref[1]) <= 0.15 * ref[1], (mu, sigma, v, ref)
