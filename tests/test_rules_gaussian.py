"""Every Gaussian-family rule against float64 numerical integration.

The reference (`helpers.kernel_moments`) integrates f against the kernel with Gauss-Legendre on
pieces split at f's discontinuities, in float64. The grid: mu in MUS plus each function's special
points (on and next to discontinuities and singularities), sigma in {1e-6, 1e-2, 0.3, 1, 100}.

Tolerances, per case: |mean - ref| <= 1e-12 + 8 eps sqrt(ref_var + ref_mean^2) + rtol_mean |ref|
and |var - ref| <= 1e-9 sigma^2 + 1e-24 + rtol_var |ref| (the absolute parts sit at the accuracy
of the float64 reference itself: its sum of f against the kernel rounds at eps times the size of
f, so an odd f with a true mean of 0, x**3 at sigma 100, comes out at 1e-10). Exact rules use rtol
(1e-8, 1e-6) unless the table says otherwise; rules that are not the Gaussian integral (the
box-kernel stand-ins) are checked against the kernel they implement, and separately against the
Gaussian with looser, stated bounds.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from helpers import compiled_moments as _compiled, kernel_moments
from rule_table import CASES, MUS


def _grid(case):
    for mu in MUS + case.extra_mus:
        if case.domain is not None and not case.domain(mu):
            continue
        for sigma in case.sigmas:
            yield mu, sigma


def _ours(case, mu, sigma, dtype=jnp.float64, family="gaussian"):
    mean, var = _compiled(case.fn, family)(jnp.asarray(mu, dtype), jnp.asarray(sigma, dtype))
    return float(mean), float(var)


def _reference(case, mu, sigma, kernel):
    if kernel == "approx":
        kernel = "gaussian"
    if kernel == "box_truncated":
        r = min(np.sqrt(3.0) * sigma, 0.5 * case.distance(mu))
        return kernel_moments(case.ref, mu, sigma, "box", case.breaks, half_width=r)
    return kernel_moments(case.ref, mu, sigma, "box" if kernel == "box" else "gaussian",
                          case.breaks)


def _check(case, mu, sigma, ours, ref, rtol):
    (m, v), (rm, rv) = ours, ref
    roundoff = 8 * np.finfo(np.float64).eps * np.sqrt(abs(rv) + rm * rm)
    assert abs(m - rm) <= 1e-12 + roundoff + rtol[0] * abs(rm), (
        case.name, mu, sigma, "mean", m, rm,
    )
    assert abs(v - rv) <= 1e-9 * sigma**2 + 1e-24 + rtol[1] * abs(rv), (
        case.name, mu, sigma, "var", v, rv,
    )
    assert v >= 0


@pytest.mark.parametrize(
    "case", [c for c in CASES if c.gaussian != "approx"], ids=lambda c: c.name
)
def test_gaussian_rule_against_quadrature(case):
    rtol = case.rtol if case.gaussian == "exact" else (1e-6, 1e-5)
    with jax.enable_x64(True):
        for mu, sigma in _grid(case):
            ours = _ours(case, mu, sigma)
            _check(case, mu, sigma, ours, _reference(case, mu, sigma, case.gaussian), rtol)


def _approx_bound(sigma):
    """Stated accuracy of the tanh / logistic rule (Gauss-Hermite below sigma 1.75, asymptotic
    expansion above): 1e-4 for sigma <= 1, 5e-3 for 1 < sigma < 3, 2e-4 from 3 on."""
    if sigma <= 1.0:
        return 1e-4
    return 5e-3 if sigma < 3.0 else 2e-4


@pytest.mark.parametrize("name", ["tanh", "logistic"])
def test_approximate_gaussian_rules(name):
    case = next(c for c in CASES if c.name == name)
    scale = 1.0 if name == "tanh" else 0.5  # logistic(x) = (1 + tanh(x/2)) / 2
    with jax.enable_x64(True):
        for mu in MUS + (5.0, 20.0):
            for sigma in case.sigmas + (1.5, 2.0, 3.0, 6.0):
                m, v = _ours(case, mu, sigma)
                rm, rv = kernel_moments(case.ref, mu, sigma, "gaussian", case.breaks)
                bound = _approx_bound(sigma * scale)
                assert abs(m - rm) <= bound * scale, (mu, sigma, m, rm)
                assert abs(v - rv) <= bound * scale**2, (mu, sigma, v, rv)


FLOAT32_CASES = [c for c in CASES if c.name not in ("x**25",)]


@pytest.mark.parametrize("case", FLOAT32_CASES, ids=lambda c: c.name)
def test_gaussian_rule_in_float32(case):
    """The same rules in float32, against the float64 reference: mean within
    1e-5 (1 + |ref|), variance within 1e-4 |ref| + 1e-6 sigma^2 (float32 rounding of the inputs
    and of the formulas; a probability near 1 holds 1 - p to only ~1e-4 relative), on sigma
    in {1e-2, 0.3, 1}."""
    for mu in MUS + case.extra_mus:
        if case.domain is not None and not case.domain(mu):
            continue
        # mu itself is rounded to float32: the reference is evaluated at the rounded value.
        mu32 = float(np.float32(mu))
        for sigma in (1e-2, 0.3, 1.0):
            m, v = _ours(case, mu32, sigma, jnp.float32)
            rm, rv = _reference(case, mu32, float(np.float32(sigma)), case.gaussian)
            assert abs(m - rm) <= 1e-5 * (1 + abs(rm)), (case.name, mu, sigma, m, rm)
            assert abs(v - rv) <= 1e-4 * abs(rv) + 1e-6 * sigma**2, (case.name, mu, sigma, v, rv)
