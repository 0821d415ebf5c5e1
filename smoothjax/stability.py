"""Numerical stability suite: every family on every rule, over extreme and stiff inputs.

Run it as ``python -m smoothjax.stability`` (``--quick`` for a subset, ``--dtype float32`` or
``float64`` for one precision, ``--show N`` to list failing cases). It needs numpy, and scipy when
installed (faster erf); the reference values are float64 numerics written independently of the
rules.

**The grid.** For every family variant (``gaussian``, ``dorn``, ``mc`` with n in {2, 4, 8, 16, 32},
``box``, ``tent``, ``delta``, ``none``, ``quadrature`` with k in {3, 5, 7}), every rule of `RULES`
(the single-primitive programs of the supported primitives, stiff programs, and binary programs of
two random inputs), sigma in {0, 1e-30, 1e-12, 1e-6, 0.5, 1e3, 1e8}, mu in {0, +-1e-30, +-1e-6,
+-1, +-1e6, +-1e30} plus each rule's special points (singularities, discontinuities and points
next to them), in float32 and float64. Sigma is a traced argument (0 included: a random input of
variance 0); the concrete ``sigma = 0`` path (the original program) is checked on its own.
Binary programs take the pairs (mu, mu), (mu, 0.5) and (0.5, mu), both inputs with the same sigma.

**Truth.** The inputs are first rounded to the dtype: mu to the dtype, and the variance to
``fl(fl(sigma)^2)`` as the transform stores it (in float32 a sigma of 1e-30 has variance 0 and *is*
an exact input). Each family is compared with what it is defined to compute, in float64:

- ``gaussian``: E and Var of f under N(mu, sigma^2) (Gauss-Legendre on pieces split at f's jumps,
  kinks and steep transitions, over mu +- 13 sigma (wider for high powers), or an exact formula:
  sin, cos, exp and friends, integer powers, periodic functions in the wide-kernel limit). For the
  singular functions (log, sqrt, 1/x, x^-2, fractional powers, cbrt, tan) the Gaussian integral
  does not exist; the rule is *by design* the box kernel capped at half the distance to the
  singular point, and that truncated box is the truth.
- ``box``, ``tent``: the kernel of the Gaussian's variance (truncated the same way for singular
  functions); fract under the tent is the D7 bimodal-truncation rule; floor, ceil and round under
  the compact kernels are x - fract, with the variance as the family defines it (a Bernoulli for
  narrow kernels, Var[x] + Var[fract] for wide ones). Binary max/min/comparisons under the compact
  kernels are the family's definition (the kernel applied to A - B).
- ``mc``: the Gaussian truth; the estimate must be within 6 sqrt(Var / n) of it.
- ``quadrature``: the k-point Gauss-Hermite sum of f (the family's definition).
- ``none``: f(mu) with the input variance passed on (Dorn's sigma rules for + - * /). The stiff
  programs f(g x) (sin(1000 x), tanh(1e4 x), exp(50 x)) are two nodes, an exact scaling and f:
  the variance passed on is g^2 sigma^2.
- ``delta``: f(mu) and f'(mu)^2 sigma^2 (f' by float64 autodiff of the plain function).
- ``dorn``: the Gaussian rule's mean with Dorn's sigma rules (g^2 sigma^2 as for ``none``).
- Chains of nodes (max(x, 0)**50) compose the per-node definitions; the Monte Carlo truth is the
  Gaussian integral of the whole program. ``x - floor(x)`` is checked for finiteness only under
  ``quadrature``, ``none``, ``delta`` and ``dorn`` (two nodes whose composition those families
  define through correlations they do not track).

A truth is **not finite** where it overflows the dtype (|mean| or variance above 1e-3 times the
largest finite value) or is undefined: f(mu) undefined (log of a negative mean), or, for the
families that sample the Gaussian (``mc``, ``quadrature``), a singular point or the edge of the
domain inside mu +- 13 sigma (E[log X] does not exist for a Gaussian X with mass below 0, which the
truncated box of the other families handles by design). A Monte Carlo mean is judged only where
the variance is representable too: it averages f over samples, which overflow where Var[f(X)]
does (E[sinh X] = 0 at sigma 1e8 is a difference of two infinite halves). A gradient is checked
where the true one is representable: |d mean / d mu| <= sd / sigma (Stein) for Gaussian kernels,
(max f - min f) / h + |f'(mu)| for compact kernels of half-width h, below 1e-3 times the largest
value. For a / b the bound includes the division node's own factor b^-2 (JAX's derivative of a / b
forms it, and so does any chain rule through E[1/B]: it overflows float32 for |b| < 5e-20 even
where a / b^2 does not).

Where a kernel is below float64's resolution at mu (every integration point rounds to mu), the
truth is the linearisation f'(mu)^2 times the kernel's variance, provided f is linear over the
kernel (|f''| h <= 1e-3 |f'|); where it is not (sin(1000 x) at 1e30, whose kernel spans many
periods that float64 cannot place) the truth cannot be computed in float64 and the case is
checked for finiteness only. The standard deviation is carried separately where the variance
underflows float64 (x**50 at sigma 1e-6: sd 1e-261, var 1e-522), so that Monte Carlo's
tolerance 6 sd / sqrt(n) is not 0.

**Checks.** Where the truth is finite: every output finite, every variance >= 0, every gradient
(`jax.grad` of the mean with respect to mu, and to both means of a binary program) finite, and

    |mean - mean_ref| <= r_m |mean_ref| + a S + A
    |sd - sd_ref|     <= r_s sd_ref + a S + A_s

with S = sqrt(mean_ref^2 + var_ref) (the RMS of f under the kernel) and A the *conditioning
allowance*: what rounding the points to the dtype can do, E[sup_{|y - X| <= d(X)} |f(y) - f(X)|]
with d(x) = 2 eps |x| + tiny (jumps within d of a point count whole, smooth parts |f'| d, up to
the range of a bounded f), plus 8 eps S. A_s, for the standard deviation, is the root mean square
of the same sup (Minkowski: |sd(f + D) - sd(f)| <= sqrt(E[D^2])): rounding that moves a few
points a lot (the outer Gauss-Hermite nodes of cos at sigma 1e8) moves the sd more than the mean;
at a comparison of quadrature points that rounding can tie (0.5 + 1.7e8 is 1.7e8 in float32), A
is the points' weight and A_s its square root. For ``delta`` the standard deviation |f'(mu)| sigma
gets the slope's own allowance, sigma (max |f'| - min |f'| over mu +- d(mu), plus |f''(mu)| d(mu)):
at a kink within the rounding radius (max(x, 0.3) at fl(0.3)) the slope is 0, 1/2 or 1 depending on
the rounding. The tolerances (eps the dtype's epsilon):

    class        applies to                                     r_m      r_s      a
    exact        closed forms, kernel integrals, definitions     1e-7     1e-5     1e-12  (float64)
                                                                 2e-4     2e-3     1e-6   (float32)
    approx       gaussian tanh / logistic (Gauss-Hermite below
                 sigma 1.75, asymptotic series above)            0        0        5e-3   (sd: 1e-2)
    mc           mean within 6 sqrt(var_ref / n) + exact tol; variance: finite and >= 0 only

The worst errors printed are |mean - mean_ref| / max(S, range) over the well-conditioned cases
(A <= 1e-3 S; range: the natural scale of a bounded function, 1 for tanh, as in the tolerance),
and the worst ratio error / tolerance over all cases (a case passes at ratio <= 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

try:  # scipy's vectorised erf is much faster than math.erf; fall back when it is absent
    from scipy.special import erf as _np_erf
    from scipy.special import erfc as _np_erfc
except ImportError:  # pragma: no cover
    _np_erf = np.vectorize(math.erf, otypes=[float])
    _np_erfc = np.vectorize(math.erfc, otypes=[float])

SIGMAS = (0.0, 1e-30, 1e-12, 1e-6, 0.5, 1e3, 1e8)
MUS = (0.0, 1e-30, -1e-30, 1e-6, -1e-6, 1.0, -1.0, 1e6, -1e6, 1e30, -1e30)
QUICK_SIGMAS = SIGMAS
QUICK_MUS = (0.0, 1e-30, -1e-6, 1.0, -1e6, 1e30)
WINDOW = 13.0  # Gaussian truths integrate over mu +- 13 sigma
MARGIN = 1e-3  # a truth above MARGIN * max(dtype) counts as not representable
MC_K = 6.0

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
SQ3, SQ6 = math.sqrt(3.0), math.sqrt(6.0)


def _rms(mean, var):
    """sqrt(mean^2 + var) without overflow (inf when either is not finite)."""
    if not (np.isfinite(mean) and np.isfinite(var)):
        return math.inf
    return math.hypot(mean, math.sqrt(max(var, 0.0)))


def _phi(z):
    return np.exp(-0.5 * np.square(z)) / math.sqrt(2.0 * math.pi)


def _cdf(z):
    return 0.5 * _np_erfc(-np.asarray(z, float) / math.sqrt(2.0))


def _sf(z):
    return 0.5 * _np_erfc(np.asarray(z, float) / math.sqrt(2.0))


# ----------------------------------------------------------------------------------------------
# The rule table.


@dataclasses.dataclass(frozen=True)
class Rule:
    """One program of the suite.

    - `fn`: the JAX program (one or two float arguments); `ref`: its float64 numpy twin.
    - `gaussian`: how the Gaussian family treats it: "exact", "approx", "truncated" (the truncated
      box stands in for a Gaussian integral that does not exist).
    - `breaks(lo, hi)`: x-locations of jumps and kinks in [lo, hi]; `period`/`offset`: breaks on
      a grid offset + period * k, handled in local coordinates.
    - `features`: (location, width) of steep smooth transitions (integration refines there).
    - `distance(mu)`: distance to the singular point (truncated rules).
    - `undefined(lo, hi)`: the Gaussian integral over [lo, hi] does not exist.
    - `exact(kind, mu, h)`: an exact formula for the kernel `kind` ("gaussian", "box", "tent") of
      scale h (sigma, half-width), or None where the numeric integral is used.
    - `wide(kind, mu, h)`: the limit for kernels holding too many periods to integrate.
    - `chain`: names of the rules whose composition the program is (several nodes).
    """

    name: str
    fn: Callable
    ref: Callable
    arity: int = 1
    gaussian: str = "exact"
    breaks: Callable | None = None
    period: float | None = None
    offset: float = 0.0
    local: Callable | None = None  # periodic part g: f(c + y) = f(c) + g(y) - g(0) for grid c
    features: tuple = ()
    distance: Callable | None = None
    undefined: Callable | None = None
    exact: Callable | None = None
    wide: Callable | None = None
    specials: tuple = ()
    window: float = WINDOW
    chain: tuple = ()
    arith: bool = False
    checked: tuple | None = None  # families whose error is checked (None: all)
    quick: bool = False
    binary: Callable | None = None  # binary rules: target(kind, ma, mb, v, k) -> (mean, var)
    shift: bool = False  # local rules with f(c + y) = c + g(y) (floor, ceil, round)
    jump: float = 0.0  # size of the jumps of a periodic rule
    unit: float = 0.0  # the natural absolute scale of a bounded function (its range)
    # The program is f(gain x) (or f(x) / gain^-1): an exact scaling node next to f's node, which
    # scales the variance Dorn's rules pass on by gain^2.
    gain: float = 1.0


def _pos(lo, hi):
    return [0.0] if lo <= 0.0 <= hi else []


def _at(*points):
    return lambda lo, hi: [p for p in points if lo <= p <= hi]


def _undef_nonpositive(lo, hi):
    return lo <= 0.0


def _undef_negative(lo, hi):
    return lo < 0.0


def _undef_zero(lo, hi):
    return lo <= 0.0 <= hi


def _tan_poles(lo, hi):
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return True
    k_lo = math.ceil((lo - math.pi / 2) / math.pi)
    k_hi = math.floor((hi - math.pi / 2) / math.pi)
    return k_hi >= k_lo


def _tan_distance(mu):
    u = (mu - 0.5 * np.pi) / np.pi
    return np.pi * abs(u - np.round(u))


def _log1p_exp(x):
    return np.log1p(np.exp(-np.abs(x))) + np.maximum(x, 0.0)


def _log_cosh(x):
    ax = np.abs(x)
    return ax + np.log1p(np.exp(-2.0 * ax)) - math.log(2.0)


def _log_abs_sinh(x):
    ax = abs(x)
    if ax == 0.0:
        return -np.inf
    if ax < 1.0:
        return math.log(math.sinh(ax))
    return ax - math.log(2.0) + math.log1p(-math.exp(-2.0 * ax))


def _log_expm1(v):
    return v + math.log1p(-math.exp(-v)) if v > 1.0 else math.log(math.expm1(v))


def _exp_gauss(a: float, shift: float = 0.0):
    """exp(a x) (+ shift): E = e^(a mu + a^2 v / 2), Var = e^(2 a mu + a^2 v) (e^(a^2 v) - 1)."""

    def exact(kind, mu, h):
        if kind != "gaussian":
            return None
        w = (a * h) ** 2
        lm = a * mu + 0.5 * w
        mean = math.expm1(lm) if shift == -1.0 and abs(lm) < 1.0 else _safe_exp(lm) + shift
        var = _safe_exp(2 * a * mu + w + _log_expm1(w)) if w > 0 else 0.0
        return mean, var

    return exact


def _safe_exp(x):
    return math.exp(x) if x < 709.0 else math.inf


def _sinh_gauss(kind, mu, h):
    if kind != "gaussian":
        return None
    v = h * h
    mean = math.copysign(1.0, mu) * _safe_exp(_log_abs_sinh(mu) + 0.5 * v) if mu != 0 else 0.0
    if v == 0:
        return mean, 0.0
    # Var = (e^v - 1)/2 (cosh(2 mu) e^v + 1)
    lvar = _log_expm1(v) - math.log(2.0) + np.logaddexp(_log_cosh(2 * mu) + v, 0.0)
    return mean, _safe_exp(lvar)


def _cosh_gauss(kind, mu, h):
    if kind != "gaussian":
        return None
    v = h * h
    mean = _safe_exp(_log_cosh(mu) + 0.5 * v)
    if v == 0:
        return mean, 0.0
    # Var = (e^v - 1)/2 (2 sinh^2(mu) e^v + e^v - 1)
    inner = np.logaddexp(math.log(2.0) + 2 * _log_abs_sinh(mu) + v, _log_expm1(v))
    return mean, _safe_exp(_log_expm1(v) - math.log(2.0) + inner)


def _trig(a: float, phase_cos: bool):
    """sin(a x) / cos(a x) under the Gaussian (exact) and, for many oscillations, box and tent."""

    def exact(kind, mu, h):
        theta = a * mu
        if kind == "gaussian":
            w = (a * h) ** 2
            damp, damp2 = math.exp(-0.5 * w), math.exp(-2.0 * w)
            one_minus = -math.expm1(-w)
        else:
            x = a * h
            if x < 1e-2:
                # Narrow compact kernel: the closed form's E[f^2] - E[f]^2 cancels; the series
                # in x (error O(x^6)) does not.
                m2, m4 = (1.0 / 3.0, 1.0 / 5.0) if kind == "box" else (1.0 / 6.0, 1.0 / 15.0)
                s_, c_ = math.sin(theta), math.cos(theta)
                f0, f1, f2, f3 = (c_, -s_, -c_, s_) if phase_cos else (s_, c_, -s_, -c_)
                x2 = x * x
                mean = f0 * (1.0 - m2 * x2 / 2.0 + m4 * x2 * x2 / 24.0)
                var = f1 * f1 * m2 * x2 + x2 * x2 * (f2 * f2 * (m4 - m2 * m2) / 4.0
                                                     + f1 * f3 * m4 / 3.0)
                return mean, max(var, 0.0)
            if kind == "box":
                damp, damp2 = _sinc(x), _sinc(2 * x)
            else:
                damp, damp2 = _sinc(0.5 * x) ** 2, _sinc(x) ** 2
            one_minus = None
        s, c = math.sin(theta), math.cos(theta)
        mean = (c if phase_cos else s) * damp
        if kind == "gaussian":
            # (1 - e^-w)(1 -+ cos(2 theta) e^-w) / 2 with
            # 1 -+ cos(2t) e^-w = 2 (s or c)^2 e^-w + 1 - e^-w
            other = s if phase_cos else c
            var = 0.5 * one_minus * (2.0 * (other * other) * math.exp(-w) + one_minus)
            return mean, var
        second = 0.5 + (0.5 if phase_cos else -0.5) * math.cos(2 * theta) * damp2
        return mean, max(second - mean * mean, 0.0)

    return exact


def _sinc(x):
    return 1.0 if x == 0 else math.sin(x) / x


def _power_gauss(n: int):
    """E and Var of X^n, X ~ N(mu, v), from the binomial expansion about mu: every term of the
    variance sum E[(X^n - mu^n)^2] has the same sign, and the mean's correction too. The sums
    are formed in units of c = max(|mu|, h) and returned with the standard deviation, which stays
    representable where the variance underflows (x**50 at sigma 1e-6: sd 1e-261, var 1e-522)."""

    def exact(kind, mu, h):
        if kind != "gaussian":
            return None
        c = max(abs(mu), h)
        if c == 0:
            return 0.0, 0.0
        mu_, h = mu, h
        mu, h = mu / c, h / c
        try:
            def dfact(m):  # (m - 1)!! = E[Z^m] for even m
                out = 1.0
                for j in range(m - 1, 0, -2):
                    out *= j
                return out

            corr = 0.0
            for j in range(2, n + 1, 2):
                corr += math.comb(n, j) * mu ** (n - j) * h**j * dfact(j)
            second = 0.0
            for j in range(1, n + 1):
                for k in range(1, n + 1):
                    if (j + k) % 2:
                        continue
                    second += (
                        math.comb(n, j) * math.comb(n, k) * mu ** (2 * n - j - k) * h ** (j + k)
                        * dfact(j + k)
                    )
            scale = c**n
            mean = mu_**n + scale * corr
            sd = scale * math.sqrt(max(second - corr * corr, 0.0))
            return mean, sd * sd, sd
        except OverflowError:
            return math.inf, math.inf

    return exact


def _periodic_wide(kind_fn: str, period: float):
    """The limit for a kernel much wider than the period (the e^(-2 pi^2 v / p^2) terms vanish;
    box and tent carry O(p / h), which the caller adds to the tolerance)."""

    def wide(kind, mu, h, var):
        p = period
        if kind_fn == "fract":
            return p / 2.0, p * p / 12.0
        if kind_fn == "floor":
            return mu - 0.5, var + 1.0 / 12.0
        if kind_fn == "ceil":
            return mu + 0.5, var + 1.0 / 12.0
        if kind_fn == "round":
            return mu, var + 1.0 / 12.0
        if kind_fn == "rem":
            if kind == "gaussian":
                neg = float(_cdf(-mu / h))
            else:
                width = h
                neg = min(max((width - mu) / (2 * width), 0.0), 1.0)
            m = 0.5 * p * (1.0 - 2.0 * neg)
            return m, p * p / 3.0 - m * m
        raise ValueError(kind_fn)

    return wide


def _frac(x):
    return x - np.floor(x)


def _relu0(x):
    return np.maximum(x, 0.0)


def _binary_rules() -> list[Rule]:
    def add(a, b):
        return a + b

    def sub(a, b):
        return a - b

    def mul(a, b):
        return a * b

    def div(a, b):
        return a / b

    def gt(a, b):
        return (a > b).astype(a.dtype)

    def select(a, b):
        return jnp.where(a > 0.0, b, -b)

    return [
        Rule("add", add, lambda a, b: a + b, arity=2, quick=True, binary=_bin_add),
        Rule("sub", sub, lambda a, b: a - b, arity=2, binary=_bin_sub),
        Rule("mul", mul, lambda a, b: a * b, arity=2, quick=True, binary=_bin_mul),
        Rule("div", div, lambda a, b: a / b, arity=2, quick=True, binary=_bin_div),
        Rule("max2", jnp.maximum, np.maximum, arity=2, quick=True, binary=_bin_max),
        Rule("min2", jnp.minimum, np.minimum, arity=2, binary=_bin_min),
        Rule("gt2", gt, lambda a, b: (a > b) * 1.0, arity=2, binary=_bin_gt, unit=1.0),
        Rule("select", select, lambda a, b: np.where(a > 0, b, -b), arity=2, quick=True,
             binary=_bin_select),
    ]


def _unary_rules() -> list[Rule]:
    pi2 = math.pi / 2
    fract_local = _frac
    R = Rule
    return [
        R("sin", jnp.sin, np.sin, exact=_trig(1.0, False), quick=True, unit=1.0),
        R("cos", jnp.cos, np.cos, exact=_trig(1.0, True), unit=1.0),
        R("tan", jnp.tan, np.tan, gaussian="truncated", distance=_tan_distance,
          undefined=_tan_poles, specials=(pi2, pi2 - 1e-6, pi2 + 1e-6, 1.5707), quick=True),
        R("exp", jnp.exp, np.exp, exact=_exp_gauss(1.0), quick=True),
        R("exp2", jnp.exp2, np.exp2, exact=_exp_gauss(math.log(2.0))),
        R("expm1", jnp.expm1, np.expm1, exact=_exp_gauss(1.0, -1.0)),
        R("sinh", jnp.sinh, np.sinh, exact=_sinh_gauss, quick=True),
        R("cosh", jnp.cosh, np.cosh, exact=_cosh_gauss),
        R("log", jnp.log, np.log, gaussian="truncated", distance=lambda m: max(m, 0.0),
          undefined=_undef_nonpositive, quick=True),
        # jnp.log2 is log(x) / log(2): the log node, then an exact scaling.
        R("log2", jnp.log2, np.log2, gaussian="truncated", distance=lambda m: max(m, 0.0),
          undefined=_undef_nonpositive, gain=1.0 / math.log(2.0)),
        R("log1p", jnp.log1p, np.log1p, gaussian="truncated", distance=lambda m: max(m + 1.0, 0.0),
          undefined=lambda lo, hi: lo <= -1.0, specials=(-1.0, -1.0 + 1e-6)),
        R("sqrt", jnp.sqrt, np.sqrt, gaussian="truncated", distance=lambda m: max(m, 0.0),
          undefined=_undef_negative, quick=True),
        R("rsqrt", lax.rsqrt, lambda x: 1.0 / np.sqrt(x), gaussian="truncated",
          distance=lambda m: max(m, 0.0), undefined=_undef_nonpositive),
        R("cbrt", jnp.cbrt, np.cbrt, gaussian="truncated", distance=abs, breaks=_pos,
          features=((0.0, 0.0),)),
        R("recip", lambda x: 1.0 / x, lambda x: 1.0 / x, gaussian="truncated", distance=abs,
          undefined=_undef_zero, arith=True, quick=True),
        R("x**-2", lambda x: x**-2, lambda x: x**-2.0, gaussian="truncated", distance=abs,
          undefined=_undef_zero),
        R("x**0.5", lambda x: x**0.5, np.sqrt, gaussian="truncated",
          distance=lambda m: max(m, 0.0), undefined=_undef_negative),
        R("x**2.5", lambda x: x**2.5, lambda x: x**2.5, gaussian="truncated",
          distance=lambda m: max(m, 0.0), undefined=_undef_negative),
        R("tanh", jnp.tanh, np.tanh, gaussian="approx", features=((0.0, 1.0),), quick=True,
          unit=1.0),
        R("logistic", lax.logistic, lambda x: 0.5 * (1.0 + np.tanh(0.5 * x)), gaussian="approx",
          features=((0.0, 2.0),), unit=1.0),
        R("erf", lax.erf, _np_erf, features=((0.0, 1.0),), quick=True, unit=1.0),
        R("erfc", lax.erfc, _np_erfc, features=((0.0, 1.0),), unit=1.0),
        R("abs", jnp.abs, np.abs, breaks=_pos, quick=True),
        R("sign", jnp.sign, np.sign, breaks=_pos, quick=True, unit=1.0),
        R("square", jnp.square, np.square, exact=_power_gauss(2)),
        R("x**2", lambda x: x**2, lambda x: x**2, exact=_power_gauss(2)),
        R("x**3", lambda x: x**3, lambda x: x**3, exact=_power_gauss(3), window=16.0, quick=True),
        R("relu", lambda x: jnp.maximum(x, 0.3), lambda x: np.maximum(x, 0.3), breaks=_at(0.3),
          specials=(0.3,), quick=True),
        R("min_c", lambda x: jnp.minimum(x, -0.2), lambda x: np.minimum(x, -0.2),
          breaks=_at(-0.2), specials=(-0.2,)),
        R("clamp", lambda x: lax.clamp(0.0, x, 1.0), lambda x: np.clip(x, 0.0, 1.0),
          breaks=_at(0.0, 1.0), specials=(0.999,), quick=True, unit=1.0),
        R("step_gt", lambda x: (x > 0.25).astype(x.dtype), lambda x: (x > 0.25) * 1.0,
          breaks=_at(0.25), specials=(0.25,), quick=True, unit=1.0),
        R("step_le", lambda x: (x <= -0.5).astype(x.dtype), lambda x: (x <= -0.5) * 1.0,
          breaks=_at(-0.5), specials=(-0.5,), unit=1.0),
        R("where", lambda x: jnp.where(x > 0.0, 2.0, -1.0), lambda x: np.where(x > 0.0, 2.0, -1.0),
          breaks=_pos, unit=3.0),
        R("floor", jnp.floor, np.floor, period=1.0, local=np.floor, shift=True, jump=1.0,
          wide=_periodic_wide("floor", 1.0), specials=(2.0, 1.0 - 1e-7, 1.0 + 1e-7, 0.5),
          quick=True),
        R("ceil", jnp.ceil, np.ceil, period=1.0, local=np.ceil, shift=True, jump=1.0,
          wide=_periodic_wide("ceil", 1.0), specials=(2.0, 1.0 + 1e-7)),
        R("round", jnp.round, np.round, period=1.0, offset=0.5, local=np.round, shift=True,
          jump=1.0, wide=_periodic_wide("round", 1.0), specials=(0.5, 1.5 - 1e-7, 2.5)),
        R("fract", lambda x: x % 1.0, _frac, period=1.0, local=fract_local, jump=1.0, unit=1.0,
          wide=_periodic_wide("fract", 1.0), specials=(2.0, 1e-7, -1e-7, 0.5), quick=True),
        R("fract_sub", lambda x: x - jnp.floor(x), _frac, period=1.0, local=fract_local, jump=1.0,
          unit=1.0, wide=_periodic_wide("fract", 1.0), specials=(2.0, 0.5),
          checked=("gaussian", "box", "tent", "mc")),
        R("mod_2.5", lambda x: x % 2.5, lambda x: np.mod(x, 2.5), period=2.5, jump=2.5, unit=2.5,
          local=lambda y: np.mod(y, 2.5), wide=_periodic_wide("fract", 2.5),
          specials=(2.5, -2.5, 1.25)),
        R("rem_1.5", lambda x: lax.rem(x, 1.5), lambda x: np.fmod(x, 1.5), period=1.5, jump=1.5,
          unit=1.5, breaks=lambda lo, hi: _grid_points(lo, hi, 1.5),
          wide=_periodic_wide("rem", 1.5), specials=(1.5, 0.75, -1.5)),
        # Stiff programs.
        R("sin(1000x)", lambda x: jnp.sin(1000.0 * x), lambda x: np.sin(1000.0 * x),
          exact=_trig(1000.0, False), specials=(math.pi / 2000,), quick=True, unit=1.0,
          gain=1000.0),
        R("tanh(1e4x)", lambda x: jnp.tanh(1e4 * x), lambda x: np.tanh(1e4 * x), gaussian="approx",
          features=((0.0, 1e-4),), specials=(1e-4, -3e-4), quick=True, unit=1.0, gain=1e4),
        R("exp(50x)", lambda x: jnp.exp(50.0 * x), lambda x: np.exp(50.0 * x),
          exact=_exp_gauss(50.0), specials=(0.5, -0.5), quick=True, gain=50.0),
        R("x**50", lambda x: x**50, lambda x: x**50, exact=_power_gauss(50), window=40.0,
          specials=(0.5, 1.1, -0.9), quick=True),
        R("max(x,0)**50", lambda x: jnp.maximum(x, 0.0) ** 50, lambda x: np.maximum(x, 0.0) ** 50,
          breaks=_pos, window=40.0, chain=("relu0", "x**50"), specials=(0.5, 1.1), quick=True),
    ]


def _grid_points(lo, hi, p, offset=0.0):
    k_lo, k_hi = math.ceil((lo - offset) / p), math.floor((hi - offset) / p)
    if k_hi - k_lo > MAX_BREAKS:
        return None
    return [offset + p * k for k in range(k_lo, k_hi + 1)]


MAX_BREAKS = 12000

# Helper rules used only inside chains.
_HELPERS = {
    "relu0": Rule("relu0", lambda x: jnp.maximum(x, 0.0), _relu0, breaks=_pos),
}


def all_rules() -> list[Rule]:
    return _unary_rules() + _binary_rules()



# ----------------------------------------------------------------------------------------------
# Float64 references.


@dataclasses.dataclass
class Ref:
    """A reference: mean, variance, conditioning allowance, gradient bound; `defined` False where
    the truth does not exist; `check` False where only finiteness is checked."""

    mean: float
    var: float
    allow: float = 0.0
    bound: float = 0.0
    defined: bool = True
    check: bool = True
    cls: str = "exact"
    sd: float | None = None  # the standard deviation where var underflows (x**50 at sigma 1e-6)
    allow_s: float = 0.0  # an allowance on the standard deviation only (delta at a kink)


UNDEFINED = Ref(math.nan, math.nan, defined=False)


@dataclasses.dataclass(frozen=True)
class Precision:
    name: str
    eps: float
    tiny: float
    big: float

    @classmethod
    def of(cls, dtype) -> "Precision":
        info = np.finfo(dtype)
        return cls(np.dtype(dtype).name, float(info.eps), float(info.tiny), float(info.max))

    def round(self, x: float) -> float:
        return float(np.asarray(x, self.name))


def _density(kind, t):
    if kind == "gaussian":
        return _phi(t)
    if kind == "box":
        return np.full_like(t, 0.5)
    return np.maximum(1.0 - np.abs(t), 0.0)


def _kernel_cdf(kind, t):
    t = np.asarray(t, float)
    if kind == "gaussian":
        return _cdf(t)
    tc = np.clip(t, -1.0, 1.0)
    if kind == "box":
        return 0.5 * (tc + 1.0)
    return np.where(tc < 0, 0.5 * (1.0 + tc) ** 2, 1.0 - 0.5 * (1.0 - tc) ** 2)


def _dev(rule: Rule, mu: float, dx):
    """f(mu + dx) - f(mu), in local coordinates for periodic rules."""
    dx = np.asarray(dx, float)
    if rule.local is not None and rule.period is not None:
        p = rule.period
        c = p * math.floor(mu / p + 0.5) if np.isfinite(mu / p) else mu
        r = mu - c
        with np.errstate(all="ignore"):
            return rule.local(r + dx) - rule.local(np.asarray(r))
    with np.errstate(all="ignore"):
        return rule.ref(mu + dx) - rule.ref(np.asarray(mu))


def _f(rule: Rule, x):
    with np.errstate(all="ignore"):
        return float(np.asarray(rule.ref(np.asarray(x, float))))


def _base(rule: Rule, mu: float) -> float:
    """The value the deviations of `_dev` are added to: f(mu), or for a local rule the local
    form's value at mu (the same almost everywhere; at a tie of round it is the side the local
    coordinates take, which is what the integral needs)."""
    if rule.local is not None and rule.period is not None and np.isfinite(mu / rule.period):
        p = rule.period
        c = p * math.floor(mu / p + 0.5)
        with np.errstate(all="ignore"):
            g = float(np.asarray(rule.local(np.asarray(mu - c))))
        return (c if rule.shift else 0.0) + g
    return _f(rule, mu)


def _breaks_t(rule: Rule, mu, h, tlo, thi):
    """Breakpoints in kernel units t = (x - mu) / h inside [tlo, thi]; None if too many."""
    if rule.period is not None and rule.local is not None:
        p = rule.period
        c = p * math.floor(mu / p + 0.5)
        r = mu - c
        lo, hi = r + h * tlo, r + h * thi
        pts = _grid_points(lo, hi, p, rule.offset)
        if pts is None:
            return None
        return (np.asarray(pts, float) - r) / h
    if rule.breaks is None:
        return np.zeros(0)
    if rule.period is not None and h * (thi - tlo) / rule.period > MAX_BREAKS:
        return None
    pts = rule.breaks(mu + h * tlo, mu + h * thi)
    if pts is None:
        return None
    return (np.asarray(pts, float) - mu) / h


def _ladder(rule: Rule, mu, h, tlo, thi, n_sub):
    span = thi - tlo
    out = []
    for loc, width in rule.features:
        tf = (loc - mu) / h
        wt = width / h if width > 0 else 1e-13 * span
        if wt >= span / n_sub or not np.isfinite(tf):
            continue
        steps = wt * 2.0 ** np.arange(-6, 200)
        steps = steps[steps < 2 * span]
        out.append(tf + steps)
        out.append(tf - steps)
        out.append([tf])
    if not out:
        return np.zeros(0)
    pts = np.concatenate(out)
    return pts[(pts > tlo) & (pts < thi)]


def _nodes(rule, kind, mu, h, window, breaks=True):
    """Integration nodes t and normalised weights w of the kernel `kind` with scale h."""
    tlo, thi = (-window, window) if kind == "gaussian" else (-1.0, 1.0)
    n_sub = 96
    tb = _breaks_t(rule, mu, h, tlo, thi) if breaks else np.zeros(0)
    if tb is None:
        return None
    edges = np.concatenate(
        [np.linspace(tlo, thi, n_sub + 1), tb, _ladder(rule, mu, h, tlo, thi, n_sub), [0.0]]
    )
    edges = np.unique(edges[(edges >= tlo) & (edges <= thi)])
    a, b = edges[:-1], edges[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    t = (mid[:, None] + half[:, None] * _GL_X).reshape(-1)
    w = (half[:, None] * _GL_W).reshape(-1) * _density(kind, t)
    return t, w / w.sum(), tb


_OFFSETS = np.array([-1.0, -0.5, -0.25, 0.25, 0.5, 1.0])


def _allowance(rule, mu, h, t, w, kind, prec: Precision, scale) -> tuple[float, float]:
    """What rounding the points to the dtype can do (see the module docstring): for the mean,
    E[sup over the rounding radius of |f(y) - f(X)|] + 8 eps S; for the standard deviation the
    root mean square of the same sup (by Minkowski's inequality |sd(f + D) - sd(f)| <= sd(D) <=
    sqrt(E[D^2]); a large change at a few points moves the sd more than the mean). Returned as
    (mean allowance, extra sd allowance). The smooth part comes from six points within the
    radius of each node and, for bounded functions, |f'| times the radius (capped at the range:
    six samples of sin(1000 x) over a radius of 30 alias); the jumps within the radius of the
    kernel's support are weighted by the kernel's probability of that neighbourhood; a periodic
    rule whose period the radius exceeds can move by a whole jump."""
    x = mu + h * t
    delta = 2.0 * prec.eps * np.abs(x) + prec.tiny
    with np.errstate(all="ignore"):
        base = _dev(rule, mu, h * t)
        moved = _dev(rule, mu, (h * t)[:, None] + delta[:, None] * _OFFSETS)
        omega = np.max(np.abs(moved - base[:, None]), axis=1)
        if rule.unit > 0 and rule.arity == 1 and np.all(np.isfinite(x)):
            slopes = np.abs(_derivatives(rule, x, memo=False)[0])
            lin = np.where(np.isfinite(slopes), slopes * delta, 2.0 * rule.unit)
            omega = np.maximum(omega, np.minimum(lin, 2.0 * rule.unit))
    if not np.all(np.isfinite(omega)):
        return math.inf, math.inf
    total, square = float(np.sum(w * omega)), float(np.sum(w * omega * omega))
    d_max = float(np.max(delta))
    if rule.period is not None and d_max >= rule.period / 4:
        total += rule.jump
        square += rule.jump**2
    elif rule.breaks is not None or rule.period is not None:
        reach = d_max / h if h > 0 else 1.0
        tlo, thi = float(np.min(t)) - reach, float(np.max(t)) + reach
        if h > 0:
            tb = _breaks_t(rule, mu, h, tlo, thi)
        else:
            tb = _breaks_t(rule, mu, d_max, -1.0, 1.0)
        if tb is None:
            total += rule.jump
            square += rule.jump**2
        elif len(tb):
            hh = h if h > 0 else d_max
            xb = mu + hh * tb
            db = 2.0 * prec.eps * np.abs(xb) + prec.tiny
            eta = np.maximum(1e-9 * np.abs(tb), 1e-12)
            with np.errstate(all="ignore"):
                jump = np.abs(_dev(rule, mu, hh * (tb + eta)) - _dev(rule, mu, hh * (tb - eta)))
            jump = np.where(np.isfinite(jump), jump, 0.0)
            if h > 0:
                prob = _kernel_cdf(kind, tb + db / h) - _kernel_cdf(kind, tb - db / h)
            else:
                prob = (np.abs(xb - mu) <= db).astype(float)
            total += float(np.sum(jump * prob))
            square += float(np.sum(jump * jump * prob))
    rounding = 8.0 * prec.eps * scale
    return total + rounding, max(math.sqrt(square) - total, 0.0)


def _point_ref(rule, mu, var, prec, fprime) -> Ref:
    f0 = _f(rule, mu)
    if not np.isfinite(f0):
        return UNDEFINED
    scale = _rms(f0, var)
    allow, allow_s = _allowance(rule, mu, 0.0, np.zeros(1), np.ones(1), "gaussian", prec, scale)
    return Ref(f0, var, allow, abs(fprime), allow_s=allow_s)


def kernel_ref(rule, kind, mu, h, prec: Precision, fprime=0.0, trunc=False) -> Ref:
    """E and Var of `rule` under the kernel `kind` of scale h (sigma for the Gaussian, the
    half-width for box and tent)."""
    if h == 0 or not np.isfinite(h):
        if not np.isfinite(h):
            return UNDEFINED
        return _point_ref(rule, mu, 0.0, prec, fprime)
    window = rule.window
    if kind == "gaussian" and rule.undefined is not None:
        if rule.undefined(mu - window * h, mu + window * h):
            return UNDEFINED
    f0 = _base(rule, mu)
    if not np.isfinite(f0) and rule.period is None:
        return UNDEFINED
    exact = rule.exact(kind, mu, h) if rule.exact is not None else None
    nodes = _nodes(rule, kind, mu, h, window)
    widen = 0.0
    unresolved = False  # the kernel is below float64's resolution and f is not linear over it
    sd_exact = None
    if exact is not None:
        mean, var = exact[:2]
        sd_exact = exact[2] if len(exact) > 2 else None
        if nodes is None:
            nodes = _nodes(rule, kind, mu, h, window, breaks=False)
    elif nodes is None:
        if rule.wide is None:
            return UNDEFINED
        mean, var = rule.wide(
            kind, mu, h, h * h / (1.0 if kind == "gaussian" else (3.0 if kind == "box" else 6.0)))
        if kind != "gaussian":
            widen = 2.0 * (rule.period or 1.0) / h * (abs(mean) + math.sqrt(max(var, 0.0)) + 1.0)
        nodes = _nodes(rule, kind, mu, h, window, breaks=False)
    else:
        t, w, _ = nodes
        dev = _dev(rule, mu, h * t)
        if not np.all(np.isfinite(dev)):
            return UNDEFINED if kind == "gaussian" else Ref(math.inf, math.inf)
        d_mean = float(np.sum(w * dev))
        mean = f0 + d_mean
        var = float(np.sum(w * np.square(dev - d_mean)))
        spread = float(np.max(np.abs(dev - d_mean)))
        if 0.0 < spread < math.inf and var < 1e-250:
            # The standard deviation in units of the spread: it stays representable where the
            # variance underflows (max(x, 0)**50 at sigma 1e-6: sd 1e-261).
            sd_exact = spread * math.sqrt(float(np.sum(w * np.square((dev - d_mean) / spread))))
        if np.all(dev == 0) and fprime != 0 and np.isfinite(fprime):
            # The kernel is below float64's resolution at mu: linearise, where f is linear over
            # the kernel; where it is not (sin(1000 x) at 1e30) float64 cannot give the truth.
            var = fprime * fprime * h * h * _KERNEL_M2[kind]
            unresolved = not _linear_over(rule, mu, h, fprime)
    t, w, tb = nodes
    scale = _rms(mean, var)
    allow, allow_s = _allowance(rule, mu, h, t, w, kind, prec, scale)
    allow += widen
    sd = math.sqrt(var) if var >= 0 else math.nan
    if kind == "gaussian":
        bound = sd / h + abs(fprime)
    else:
        with np.errstate(all="ignore"):
            vals = _dev(rule, mu, h * t)
        spread = float(np.max(vals) - np.min(vals)) if np.all(np.isfinite(vals)) else math.inf
        bound = spread / h * (2.0 if trunc else 1.0) + abs(fprime)
    ref = Ref(mean, var, allow, bound, sd=sd_exact, allow_s=allow_s)
    ref.check = not unresolved
    return ref


def _slope_allowance(rule, mu, prec) -> float:
    """What rounding mu to the dtype can do to |f'(mu)| (delta's standard deviation is
    |f'(mu)| sigma): the spread of |f'| over the rounding radius (a kink inside it: max(x, 0.3)
    at fl(0.3) has slope 0, 1/2 or 1) plus |f''(mu)| times the radius."""
    d = 2.0 * prec.eps * abs(mu) + prec.tiny
    d1, d2 = _derivatives(rule, mu + d * np.array([-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0]))
    slopes = np.abs(d1)
    if not (np.all(np.isfinite(slopes)) and np.isfinite(d2[3])):
        return math.inf
    return float(np.max(slopes) - np.min(slopes) + abs(d2[3]) * d)


def _linear_over(rule, mu, h, fprime) -> bool:
    """Whether f is linear to 1e-3 over [mu - h, mu + h]: no jump or kink inside and
    |f''(mu)| h <= 1e-3 |f'(mu)| (rem(x, 1.5) at 1e30 with sigma 1e3 is not)."""
    if rule.breaks is not None or rule.period is not None:
        tb = _breaks_t(rule, mu, h, -1.0, 1.0)
        if tb is None or len(tb):
            return False
    f2 = float(_derivatives(rule, np.array([mu]))[1][0])
    return np.isfinite(f2) and abs(f2) * h <= 1e-3 * abs(fprime)


_KERNEL_M2 = {"gaussian": 1.0, "box": 1.0 / 3.0, "tent": 1.0 / 6.0}


def gh_ref(rule, mu, s, k, prec, fprime=0.0) -> Ref:
    """The k-point Gauss-Hermite sum (the quadrature family's definition)."""
    if s == 0:
        return _point_ref(rule, mu, 0.0, prec, fprime)
    if rule.undefined is not None and rule.undefined(mu - rule.window * s, mu + rule.window * s):
        return UNDEFINED
    z, w = np.polynomial.hermite_e.hermegauss(k)
    w = w / w.sum()
    f0 = _base(rule, mu)
    dev = _dev(rule, mu, s * z)
    if not np.all(np.isfinite(dev)) or not np.isfinite(f0):
        return UNDEFINED
    d_mean = float(np.sum(w * dev))
    mean, var = f0 + d_mean, float(np.sum(w * np.square(dev - d_mean)))
    unresolved = False
    if np.all(dev == 0) and fprime != 0 and np.isfinite(fprime):
        var = fprime * fprime * s * s  # below float64's resolution: linearise (see kernel_ref)
        unresolved = not _linear_over(rule, mu, s * float(np.max(z)), fprime)
    scale = _rms(mean, var)
    allow, allow_s = _allowance(rule, mu, s, z, w, "gaussian", prec, scale)
    return Ref(mean, var, allow, math.sqrt(var) / s + abs(fprime), check=not unresolved,
               allow_s=allow_s)


def _d7(rule_fract, mu, sigma, prec) -> Ref:
    """fract under the tent by the original system's bimodal-truncation rule (D7), from its
    definition, in local coordinates around the nearest integer."""
    w = SQ6 * sigma
    loc = mu - math.floor(mu + 0.5)
    a, b = loc - w, loc + w
    length = b - a
    straddles = a < 0.0 <= b and w > 0
    if length >= 0.5 or not straddles:
        # fract' = 1 between the integers: the linearisation where the kernel is below float64's
        # resolution (variance w^2 / 6, not 0).
        ref = kernel_ref(rule_fract, "tent", mu, w, prec, 1.0)
        return ref
    keep_left = -a / length >= 0.5
    if length < 0.25:
        lo, hi = (a, 0.0) if keep_left else (0.0, b)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        value = mid + 1.0 if keep_left else mid
        ref = kernel_ref(rule_fract, "tent", mu, w, prec, 1.0)  # for the allowance only
        return Ref(value, half * half / 6.0, ref.allow, ref.bound, allow_s=ref.allow_s)
    alpha = (length - 0.25) / 0.25
    lo, hi = (a, alpha * b) if keep_left else (alpha * a, b)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    centre = mu - loc + mid
    ref = kernel_ref(rule_fract, "tent", centre, half, prec, 1.0)
    return ref


# ----------------------------------------------------------------------------------------------
# Binary references (two independent Gaussian inputs of variance v each).


def _clark(ma, mb, v):
    theta = math.sqrt(2.0 * v)
    alpha = (ma - mb) / theta
    pa, pb, dens = float(_cdf(alpha)), float(_sf(alpha)), float(_phi(alpha))
    mean = ma * pa + mb * pb + theta * dens
    da = theta * (alpha * pb - dens)  # ma - mean
    db = -theta * (alpha * pa + dens)  # mb - mean
    var = (da * da + v) * pa + (db * db + v) * pb + (da + db) * theta * dens
    return mean, max(var, 0.0)


def _gh2(f, ma, mb, s, k):
    z, w = np.polynomial.hermite_e.hermegauss(k)
    w = w / w.sum()
    za, zb = np.meshgrid(z, z, indexing="ij")
    ww = np.outer(w, w)
    vals = f(za, zb)
    mean = float(np.sum(ww * vals))
    return mean, float(np.sum(ww * np.square(vals - mean)))


_RECIP = Rule("recip", lambda x: 1.0 / x, lambda x: 1.0 / x, gaussian="truncated", distance=abs,
              undefined=_undef_zero, arith=True)
_STEP0 = Rule("step0", lambda x: (x > 0).astype(x.dtype), lambda x: (x > 0) * 1.0, breaks=_pos)


def _kernel_of(fam):
    return {"box": ("box", SQ3), "tent": ("tent", SQ6)}.get(fam, ("gaussian", 1.0))


def _bin_lin(sign):
    def target(fam, ma, mb, v, k, prec):
        mean = ma + sign * mb
        var = 4.0 * v if fam in ("none", "dorn") else 2.0 * v
        allow = 4 * prec.eps * (abs(ma) + abs(mb))
        return Ref(mean, var, allow + 8 * prec.eps * _rms(mean, var), 2.0)

    return target


_bin_add, _bin_sub = _bin_lin(1.0), _bin_lin(-1.0)


def _bin_mul(fam, ma, mb, v, k, prec):
    mean = ma * mb
    if fam in ("none", "dorn"):
        var = v * v
    elif fam == "delta":
        var = (ma * ma + mb * mb) * v
    else:
        var = (ma * ma + mb * mb) * v + v * v
    scale = _rms(mean, var)
    sd = math.sqrt(var) if np.isfinite(var) else math.inf
    bound = abs(ma) + abs(mb) + (2 * sd / math.sqrt(v) if v > 0 else 0.0)
    return Ref(mean, var, 4 * prec.eps * abs(mean) + 8 * prec.eps * scale, bound)


def _bin_div(fam, ma, mb, v, k, prec):
    s = math.sqrt(v)
    if fam in ("none", "dorn", "delta"):
        if mb == 0:
            return UNDEFINED
        mean = ma / mb
        var = (1.0 if v > 0 else 0.0) if fam != "delta" else v / mb**2 + ma * ma * v / mb**4
        scale = _rms(mean, var)
        # The bound holds the division's own partial derivative factor b^-2 (JAX's derivative
        # of a / b forms it; it overflows float32 for |b| < 5e-20 even where a / b^2 does not).
        return Ref(mean, var, 8 * prec.eps * scale, abs(1 / mb) + abs(ma / mb**2) + mb**-2)
    if fam == "mc":
        inv = kernel_ref(_RECIP, "gaussian", mb, s, prec)
    elif fam == "quadrature":
        inv = gh_ref(_RECIP, mb, s, k, prec)
    else:
        kind, c = _kernel_of(fam)
        kind = "box" if kind == "gaussian" else kind
        c = SQ3 if fam == "gaussian" else c
        h = min(c * s, 0.5 * abs(mb))
        inv = kernel_ref(_RECIP, kind, mb, h, prec, trunc=True)
    if not inv.defined:
        return UNDEFINED
    mi, vi = inv.mean, inv.var
    mean = ma * mi
    var = ma * ma * vi + v * (vi + mi * mi)
    scale = _rms(mean, var)
    sd = math.sqrt(var) if np.isfinite(var) else math.inf
    # With the reciprocal node's own gradient bound (see above): a gradient of a / b passes
    # through d E[1/B] / d mu_b, whatever a is.
    recip_bound = max(inv.bound, mb**-2) if mb != 0 else inv.bound
    bound = abs(mi) + abs(ma) * inv.bound + recip_bound + (2 * sd / s if s > 0 else 0.0)
    allow = abs(ma) * inv.allow + 4 * prec.eps * abs(mean) + 8 * prec.eps * scale
    return Ref(mean, var, allow, bound)


def _relu_kernel(kind, md, h, prec):
    return kernel_ref(_HELPERS["relu0"], kind, md, h, prec)


def _bin_max(fam, ma, mb, v, k, prec, negate=False):
    if negate:
        ma, mb = -ma, -mb
    s = math.sqrt(v)
    hard = max(ma, mb)
    if v == 0 or fam in ("none", "delta"):
        if fam == "delta" and v > 0:
            var = v if ma != mb else 0.5 * v
        else:
            var = v if fam == "none" else 0.0
        mean = hard
    elif fam in ("gaussian", "mc", "dorn"):
        mean, var = _clark(ma, mb, v)
        if fam == "dorn":
            var = v
    elif fam == "quadrature":
        c = hard
        m, var = _gh2(lambda za, zb: np.maximum(ma - c + s * za, mb - c + s * zb), ma, mb, s, k)
        mean = c + m
    else:
        kind, factor = _kernel_of(fam)
        md, h = ma - mb, factor * math.sqrt(2 * v)
        relu = _relu_kernel(kind, md, h, prec)
        p = 1.0 - float(_kernel_cdf(kind, -md / h))
        mean = mb + relu.mean
        var = max(v + relu.var - 2.0 * v * p, 0.0)
    if negate:
        mean = -mean
    scale = _rms(mean, var)
    allow = 4 * prec.eps * (abs(ma) + abs(mb)) + 8 * prec.eps * scale
    return Ref(mean, var, allow, 2 * (math.sqrt(var) / s if s > 0 else 0.0) + 2.0)


def _bin_min(fam, ma, mb, v, k, prec):
    return _bin_max(fam, ma, mb, v, k, prec, negate=True)


def _prob_greater(fam, md, t2, k, prec, s=None):
    """P(D > 0) for D of mean md and variance t2 under the family's kernel."""
    if t2 == 0 or fam in ("none", "delta"):
        return 1.0 if md > 0 else 0.0
    if fam in ("gaussian", "mc", "dorn"):
        return float(_sf(-md / math.sqrt(t2)))
    if fam == "quadrature":
        raise AssertionError("handled by the caller")
    kind, factor = _kernel_of(fam)
    h = factor * math.sqrt(t2)
    return 1.0 - float(_kernel_cdf(kind, -md / h))


def _bin_gt(fam, ma, mb, v, k, prec):
    s = math.sqrt(v)
    if fam == "quadrature" and v > 0:
        p, _ = _gh2(lambda za, zb: ((ma - mb) + s * (za - zb) > 0) * 1.0, ma, mb, s, k)
    else:
        p = _prob_greater(fam, ma - mb, 2 * v, k, prec)
    if fam in ("none", "dorn"):
        var = v
    elif fam == "delta":
        var = 0.0
    else:
        var = p * (1.0 - p)
    delta = 2 * prec.eps * (abs(ma) + abs(mb)) + prec.tiny
    if fam == "quadrature" and v > 0:
        jump = _gh_flips(k, prec, ma, mb, s)
    else:
        jump = _jump_probability(fam, ma - mb, 2 * v, delta)
    smooth = v > 0 and fam not in ("none", "delta", "quadrature")
    # A probability `jump` of flipping a 0/1 value moves the sd by up to sqrt(jump).
    return Ref(p, var, jump + 8 * prec.eps, 1.0 / math.sqrt(2 * v) if smooth else 0.0,
               allow_s=math.sqrt(jump) - jump)


def _gh_flips(k, prec, ma, mb=None, s=0.0):
    """The Gauss-Hermite weight of the points where a comparison a > b (a > 0 without mb) can
    flip when the points a = ma + s z_i, b = mb + s z_j are rounded to the dtype: |a - b| within
    2 eps (|a| + |b|) (in float32 0.5 + 1.7e8 rounds to 1.7e8)."""
    z, w = np.polynomial.hermite_e.hermegauss(k)
    w = w / w.sum()
    if mb is None:
        a = ma + s * z
        return float(np.sum(w * (np.abs(a) <= 2 * prec.eps * np.abs(a) + prec.tiny)))
    za, zb = np.meshgrid(z, z, indexing="ij")
    a, b = ma + s * za, mb + s * zb
    near = np.abs(a - b) <= 2 * prec.eps * (np.abs(a) + np.abs(b)) + prec.tiny
    return float(np.sum(np.outer(w, w) * near))


def _jump_probability(fam, md, t2, delta):
    if t2 == 0 or fam in ("none", "delta", "quadrature"):
        return 1.0 if abs(md) <= delta else 0.0
    kind, factor = _kernel_of(fam)
    h = factor * math.sqrt(t2)
    return float(_kernel_cdf(kind, (delta - md) / h) - _kernel_cdf(kind, (-delta - md) / h))


def _bin_select(fam, ma, mb, v, k, prec):
    """where(x > 0, y, -y): the comparison node's probability p, then the mixture."""
    s = math.sqrt(v)
    if fam == "quadrature" and v > 0:
        z, w = np.polynomial.hermite_e.hermegauss(k)
        p = float(np.sum(w / w.sum() * ((ma + s * z) > 0)))
    else:
        p = _prob_greater(fam, ma, v, k, prec)
    mean = (2 * p - 1) * mb
    if fam in ("none", "dorn", "delta"):
        var = v
    else:
        var = v + 4 * p * (1 - p) * mb * mb
    delta = 2 * prec.eps * abs(ma) + prec.tiny
    if fam == "quadrature" and v > 0:
        jump = 2 * abs(mb) * _gh_flips(k, prec, ma, s=s)
    else:
        jump = 2 * abs(mb) * _jump_probability(fam, ma, v, delta)
    scale = _rms(mean, var)
    allow = jump + 4 * prec.eps * abs(mb) + 8 * prec.eps * scale
    smooth = v > 0 and fam not in ("none", "delta", "quadrature")
    return Ref(mean, var, allow, (abs(mb) / s if smooth else 0.0) + 1.0)


# ----------------------------------------------------------------------------------------------
# Targets: what each family is defined to compute.


def _quad_order(n: int) -> int:
    from ._policy import QUADRATURE_ORDER_FOR_COUNT, SAMPLE_COUNTS

    return QUADRATURE_ORDER_FOR_COUNT[SAMPLE_COUNTS.index(n)]


def gaussian_target(rule: Rule, mu, s, prec, fprime) -> Ref:
    if rule.gaussian == "truncated":
        h = min(SQ3 * s, 0.5 * rule.distance(mu))
        return kernel_ref(rule, "box", mu, h, prec, fprime, trunc=True)
    ref = kernel_ref(rule, "gaussian", mu, s, prec, fprime)
    if rule.gaussian == "approx" and s > 0:
        ref.cls = "approx"
    return ref


_FLOORS = {"floor": (1.0, 0.0), "ceil": (-1.0, 0.0), "round": (1.0, 0.5)}
_FRACTS = {"fract": 1.0, "fract_sub": 1.0, "mod_2.5": 2.5}


def _fract_rule() -> Rule:
    return _BY_NAME["fract"]


def compact_target(rule: Rule, kind: str, mu, s, prec, fprime) -> Ref:
    c = SQ3 if kind == "box" else SQ6
    if rule.gaussian == "truncated":
        h = min(c * s, 0.5 * rule.distance(mu))
        return kernel_ref(rule, kind, mu, h, prec, fprime, trunc=True)
    if rule.name in _FRACTS:
        p = _FRACTS[rule.name]
        if kind == "box":
            return kernel_ref(rule, "box", mu, c * s, prec, fprime)
        ref = _d7(_fract_rule(), prec.round(mu / p) if p != 1 else mu, s / p, prec)
        return Ref(p * ref.mean, p * p * ref.var, p * ref.allow, ref.bound, cls=ref.cls,
                   allow_s=p * ref.allow_s)
    if rule.name in _FLOORS:
        sign, shift = _FLOORS[rule.name]
        mu1 = sign * mu + shift
        fr = (kernel_ref(_fract_rule(), "box", mu1, c * s, prec, 1.0) if kind == "box"
              else _d7(_fract_rule(), mu1, s, prec))
        mean1 = mu1 - fr.mean
        width = c * s
        if width < 0.5:
            local = mu1 - math.floor(mu1 + 0.5)
            p = 1.0 - float(_kernel_cdf(kind, -local / width)) if width > 0 else float(local >= 0)
            var = p * (1.0 - p)
        else:
            var = s * s + fr.var
        mean = sign * mean1
        allow = fr.allow + 4 * prec.eps * abs(mu)
        return Ref(mean, var, allow, fr.bound + 1.0, allow_s=fr.allow_s)
    return kernel_ref(rule, kind, mu, c * s, prec, fprime)


def node_target(rule: Rule, eff: str, n: int, mu, v, prec, fprime) -> Ref:
    s = math.sqrt(v)
    if eff == "mc":
        ref = kernel_ref(rule, "gaussian", mu, s, prec, fprime)
        if s > 0:
            ref.cls = "mc"
        return ref
    if eff == "quadrature":
        return gh_ref(rule, mu, s, _quad_order(n), prec, fprime)
    if eff in ("none", "delta"):
        ref = _point_ref(rule, mu, 0.0, prec, fprime)
        if not ref.defined:
            return ref
        if eff == "none":
            # The variance passed on is the node's input variance: gain^2 v after the exact
            # scaling node of f(gain x).
            ref.var = 0.0 if rule.arith else v * rule.gain**2
        else:
            ref.var = fprime * fprime * v
            ref.allow_s += s * _slope_allowance(rule, mu, prec)
        return ref
    if eff == "dorn":
        if rule.arith:
            ref = _point_ref(rule, mu, 0.0, prec, fprime)
            return ref
        ref = gaussian_target(rule, mu, s, prec, fprime)
        if ref.defined:
            ref.var, ref.sd = v * rule.gain**2, None
            if ref.cls == "approx":
                ref.cls = "approx_mean"
        return ref
    if eff == "gaussian":
        return gaussian_target(rule, mu, s, prec, fprime)
    return compact_target(rule, eff, mu, s, prec, fprime)


_FPRIME: dict[str, Callable] = {}


def _fprime(rule: Rule, x: float) -> float:
    """f'(x) of the plain program in float64 (autodiff), for delta and the gradient bounds."""
    return float(_derivatives(rule, np.array([x]))[0][0])


_DERIVATIVE_CACHE: dict = {}


def _derivatives(rule: Rule, xs, memo: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """f' and f'' of the plain program in float64 at the points xs (autodiff; memoised for a
    few points: they recur for every sigma and family)."""
    xs = np.asarray(xs, np.float64)
    if not memo:
        # Padded to a power of two: one compilation per size class, not per point count.
        size = 1 << max(int(len(xs) - 1).bit_length(), 0)
        d1, d2 = _derivatives_uncached(rule, np.concatenate([xs, np.zeros(size - len(xs))]))
        return d1[: len(xs)], d2[: len(xs)]
    key = (rule.name, xs.tobytes())
    if key not in _DERIVATIVE_CACHE:
        _DERIVATIVE_CACHE[key] = _derivatives_uncached(rule, xs)
    return _DERIVATIVE_CACHE[key]


def _derivatives_uncached(rule: Rule, xs) -> tuple[np.ndarray, np.ndarray]:
    if rule.name not in _FPRIME:
        with jax.enable_x64(True):
            g1 = jax.grad(lambda y: rule.fn(y))
            g2 = jax.grad(g1)
            _FPRIME[rule.name] = jax.jit(jax.vmap(lambda y: (g1(y), g2(y))))
    with jax.enable_x64(True):
        d1, d2 = _FPRIME[rule.name](jnp.asarray(xs, jnp.float64))
    return np.asarray(d1), np.asarray(d2)


def unary_target(rule: Rule, fam: str, effs: Sequence[str], n: int, mu, v, prec) -> Ref:
    fp = _fprime(rule, mu) if np.isfinite(mu) else 0.0
    if not np.isfinite(fp):
        fp = math.inf
    if rule.chain and fam != "mc":
        m, var = mu, v
        for name, eff in zip(rule.chain, effs):
            node_rule = _HELPERS.get(name) or _BY_NAME[name]
            fpn = _fprime(node_rule, m) if np.isfinite(m) else 0.0
            ref = node_target(node_rule, eff, n, m, var, prec, fpn)
            if not ref.defined or not (np.isfinite(ref.mean) and np.isfinite(ref.var)):
                return UNDEFINED
            m, var = ref.mean, ref.var
        kind = fam if fam in ("box", "tent") else "gaussian"
        scale = {"box": SQ3, "tent": SQ6}.get(kind, 1.0)
        whole = kernel_ref(rule, kind, mu, scale * math.sqrt(v), prec, fp)
        bound = whole.bound if fam not in ("none", "delta") else abs(fp)
        return Ref(m, var, whole.allow + 8 * prec.eps * _rms(m, var), bound,
                   allow_s=whole.allow_s)
    if rule.checked is not None and fam not in rule.checked:
        ref = kernel_ref(rule, "gaussian", mu, math.sqrt(v), prec, fp)
        ref.check = False
        return ref
    return node_target(rule, effs[0], n, mu, v, prec, fp)


def _target(rule: Rule, variant: "Variant", effs, ad, bd, v, prec) -> Ref:
    if rule.arity == 1:
        return unary_target(rule, variant.family, effs, variant.n, ad, v, prec)
    return binary_target(rule, effs, variant.n, ad, bd, v, prec)


def binary_target(rule: Rule, effs: Sequence[str], n: int, ma, mb, v, prec) -> Ref:
    k = _quad_order(n) if effs[0] == "quadrature" else 0
    if v == 0:
        with np.errstate(all="ignore"):
            value = float(np.asarray(rule.ref(np.float64(ma), np.float64(mb))))
        if not np.isfinite(value):
            return UNDEFINED
        return Ref(value, 0.0, 8 * prec.eps * abs(value) + _bin_rounding(rule, ma, mb, prec), 1e300)
    ref = rule.binary(effs[0], ma, mb, v, k, prec)
    if effs[0] == "mc" and ref.defined:
        ref.cls = "mc"
    return ref


def _bin_rounding(rule, ma, mb, prec):
    delta = 2 * prec.eps * (abs(ma) + abs(mb)) + prec.tiny
    if rule.name in ("gt2",):
        return 1.0 if abs(ma - mb) <= delta else 0.0
    if rule.name == "select":
        return 2 * abs(mb) if abs(ma) <= 2 * prec.eps * abs(ma) + prec.tiny else 0.0
    return 4 * prec.eps * (abs(ma) + abs(mb)) * max(1.0, abs(ma), abs(mb))


# ----------------------------------------------------------------------------------------------
# Running the smoothed programs.


@dataclasses.dataclass(frozen=True)
class Variant:
    family: str
    n: int = 8

    @property
    def label(self) -> str:
        if self.family == "mc":
            return f"mc{self.n}"
        if self.family == "quadrature":
            return f"quadrature{_quad_order(self.n)}"
        return self.family


def variants(quick: bool = False) -> list[Variant]:
    from ._policy import FAMILIES, SAMPLE_COUNTS

    out = []
    for fam in FAMILIES:
        if fam == "mc":
            counts = (2, 32) if quick else SAMPLE_COUNTS
            out.extend(Variant("mc", n) for n in counts)
        elif fam == "quadrature":
            out.extend(Variant("quadrature", n) for n in ((2,) if quick else (2, 8, 16)))
        else:
            out.append(Variant(fam))
    return out


def _grid(rule: Rule, quick: bool) -> list[tuple[float, float, float]]:
    mus = QUICK_MUS if quick else MUS
    sigmas = QUICK_SIGMAS if quick else SIGMAS
    if rule.arity == 1:
        points = list(dict.fromkeys(mus + rule.specials))
        return [(m, 0.0, s) for m in points for s in sigmas]
    pairs = []
    for m in mus:
        pairs += [(m, m), (m, 0.5), (0.5, m)]
    pairs = list(dict.fromkeys(pairs))
    return [(a, b, s) for a, b in pairs for s in sigmas]


def _effective(rule: Rule, family: str) -> tuple[str, ...]:
    from ._api import nodes

    args = (1.0,) if rule.arity == 1 else (1.0, 0.5)
    argnums = 0 if rule.arity == 1 else (0, 1)
    node_list = nodes(rule.fn, *args, sigma=0.5, argnums=argnums)
    return tuple(family if family in nd.families else "gaussian" for nd in node_list)


def _evaluate(rules: Sequence[Rule], variant: Variant, grids, dtype, errors: dict):
    """Means, variances and gradients of every rule on its grid, in one compiled program."""
    from ._api import smooth_moments
    from ._policy import Policy

    policy = Policy.uniform(variant.family, n=variant.n)
    width = max(len(g) for g in grids)

    def pad(values):
        values = list(values)
        return values + [values[-1]] * (width - len(values))

    ma = np.array([pad([p[0] for p in g]) for g in grids], dtype)
    mb = np.array([pad([p[1] for p in g]) for g in grids], dtype)
    ss = np.array([pad([p[2] for p in g]) for g in grids], dtype)

    def one(rule):
        def run(a, b, s):
            if rule.arity == 1:
                def mean(x):
                    m, v = smooth_moments(rule.fn, s, policy=policy)(x)
                    return m, v

                (m, v), ga = jax.value_and_grad(mean, has_aux=True)(a)
                return m, v, ga, jnp.zeros_like(ga)

            def mean2(x, y):
                m, v = smooth_moments(rule.fn, (s, s), argnums=(0, 1), policy=policy)(x, y)
                return m, v

            (m, v), (ga, gb) = jax.value_and_grad(mean2, argnums=(0, 1), has_aux=True)(a, b)
            return m, v, ga, gb

        return run

    def batch(MA, MB, SS):
        outs = []
        for i, rule in enumerate(rules):
            try:
                outs.append(jax.vmap(one(rule))(MA[i], MB[i], SS[i]))
            except Exception as err:  # a rule that fails to trace is reported, not fatal
                errors[(variant.label, np.dtype(dtype).name, rule.name)] = (
                    f"{type(err).__name__}: {str(err).splitlines()[0][:160]}"
                )
                nan = jnp.full(MA[i].shape, jnp.nan, MA.dtype)
                outs.append((nan, nan, nan, nan))
        return outs

    results = jax.jit(batch)(ma, mb, ss)
    return [tuple(np.asarray(x, np.float64) for x in r) for r in results]


# ----------------------------------------------------------------------------------------------
# Comparison and report.

TOLERANCES = {
    "float64": {"exact": (1e-7, 1e-5, 1e-12)},
    "float32": {"exact": (2e-4, 2e-3, 1e-6)},
}
APPROX_MEAN, APPROX_SD = 5e-3, 1e-2


@dataclasses.dataclass
class Tally:
    cases: int = 0
    finite: int = 0
    nonfinite: int = 0
    negvar: int = 0
    grads: int = 0
    badgrad: int = 0
    checked: int = 0
    tolfail: int = 0
    errors: int = 0
    worst_rel: float = 0.0
    worst_ratio: float = 0.0

    def add(self, other: "Tally") -> None:
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            setattr(self, f.name, max(a, b) if f.name.startswith("worst") else a + b)


@dataclasses.dataclass
class Failure:
    variant: str
    dtype: str
    rule: str
    mu: tuple
    sigma: float
    what: str
    ours: tuple
    ref: tuple


def _representable(x, prec):
    return bool(np.isfinite(x)) and abs(x) <= MARGIN * prec.big


def compare(ref: Ref, out, prec: Precision, variant: Variant, tally: Tally, fail: Callable,
            unit: float = 0.0):
    """Check one case; update `tally`; call `fail(what, ours, ref)` on a failure."""
    mean, var, ga, gb = out
    tally.cases += 1
    if not ref.defined:
        return
    mean_ok = _representable(ref.mean, prec)
    if ref.cls == "mc" and not _representable(ref.var, prec):
        # A Monte Carlo mean is f averaged over samples; where Var[f(X)] overflows, so do the
        # samples (E[sinh X] = 0 for sigma 1e8 is a difference of two infinite halves).
        mean_ok = False
    # A variance is judged only where the mean is representable too.
    var_ok = mean_ok and _representable(ref.var, prec) and ref.var >= 0
    if mean_ok or var_ok:
        tally.finite += 1
    bad = (mean_ok and not np.isfinite(mean)) or (var_ok and not np.isfinite(var))
    if bad:
        tally.nonfinite += 1
        fail("non-finite output", (mean, var), (ref.mean, ref.var))
    if np.isfinite(var) and var < 0:
        tally.negvar += 1
        fail("negative variance", (mean, var), (ref.mean, ref.var))
    if mean_ok and np.isfinite(ref.bound) and ref.bound <= MARGIN * prec.big:
        tally.grads += 1
        if not (np.isfinite(ga) and np.isfinite(gb)):
            tally.badgrad += 1
            fail("non-finite gradient", (ga, gb), (ref.bound,))
    if not (ref.check and mean_ok and var_ok) or bad:
        return
    r_m, r_s, a = TOLERANCES[prec.name]["exact"]
    scale = _rms(ref.mean, ref.var)
    unit_scale = max(scale, unit)
    allow = ref.allow if np.isfinite(ref.allow) else math.inf
    sd, sd_ref = math.sqrt(max(var, 0.0)), math.sqrt(ref.var)
    if ref.sd is not None:
        sd_ref = ref.sd
    # Below the smallest normal number the dtype has no relative precision (results underflow).
    floor = 4.0 * prec.tiny
    tol_m = r_m * abs(ref.mean) + a * unit_scale + allow + floor
    tol_s = r_s * sd_ref + a * unit_scale + allow + ref.allow_s + math.sqrt(floor)
    if ref.cls == "approx":
        tol_m += APPROX_MEAN * unit_scale
        tol_s += APPROX_SD * unit_scale
    elif ref.cls == "approx_mean":
        tol_m += APPROX_MEAN * unit_scale
    elif ref.cls == "mc":
        tol_m += MC_K * sd_ref / math.sqrt(variant.n)
        tol_s = math.inf
    err_m, err_s = abs(mean - ref.mean), abs(sd - sd_ref)
    ratio = max(_ratio(err_m, tol_m), _ratio(err_s, tol_s))
    tally.checked += 1
    tally.worst_ratio = max(tally.worst_ratio, ratio)
    if scale > 0 and allow <= 1e-3 * scale:
        tally.worst_rel = max(tally.worst_rel, err_m / unit_scale)
    if ratio > 1.0:
        tally.tolfail += 1
        fail(f"error {ratio:.3g} x tolerance", (mean, sd), (ref.mean, sd_ref, tol_m, tol_s))


def _ratio(err, tol):
    if err == 0:
        return 0.0
    return err / tol if tol > 0 else math.inf


def _check_exact_path(rule: Rule, grid, dtype) -> tuple[int, int]:
    """The concrete sigma = 0 path is the original program: identical outputs."""
    from ._api import smooth

    mus_a = np.array(sorted({p[0] for p in grid}), dtype)
    mus_b = np.array([0.5] * len(mus_a), dtype)
    if rule.arity == 1:
        ours = jax.vmap(smooth(rule.fn, 0.0))(mus_a)
        plain = jax.vmap(rule.fn)(mus_a)
    else:
        ours = jax.vmap(smooth(rule.fn, 0.0, argnums=(0, 1)))(mus_a, mus_b)
        plain = jax.vmap(rule.fn)(mus_a, mus_b)
    ours, plain = np.asarray(ours), np.asarray(plain)
    same = (ours == plain) | (np.isnan(ours) & np.isnan(plain))
    return len(mus_a), int(np.sum(~same))


@dataclasses.dataclass
class Report:
    by_rule: dict
    by_variant: dict
    total: Tally
    failures: list
    errors: dict
    exact_cases: int
    exact_mismatches: int
    seconds: float
    dtypes: tuple


def run(quick: bool = False, dtypes: Sequence[str] = ("float32", "float64"),
        rules: Sequence[str] | None = None, families: Sequence[str] | None = None,
        progress: Callable[[str], None] | None = None) -> Report:
    """Run the suite and return the tallies (see the module docstring)."""
    start = time.time()
    selected = [r for r in all_rules() if (rules is None or r.name in rules)
                and (not quick or r.quick or rules is not None)]
    chosen = [v for v in variants(quick) if families is None or v.family in families
              or v.label in families]
    by_rule = {r.name: Tally() for r in selected}
    by_variant = {v.label: Tally() for v in chosen}
    total, failures, errors = Tally(), [], {}
    exact_cases = exact_bad = 0
    cache: dict = {}
    effective = {}
    for dname in dtypes:
        dtype = np.dtype(dname)
        prec = Precision.of(dtype)
        with jax.enable_x64(dname == "float64"):
            for rule in selected:
                c, b = _check_exact_path(rule, _grid(rule, quick), dtype)
                exact_cases += c
                exact_bad += b
            for variant in chosen:
                if progress:
                    progress(f"{dname} {variant.label}")
                for arity in (1, 2):
                    group = [r for r in selected if r.arity == arity]
                    if not group:
                        continue
                    grids = [_grid(r, quick) for r in group]
                    outs = _evaluate(group, variant, grids, dtype, errors)
                    for rule, grid, out in zip(group, grids, outs):
                        key = (rule.name, variant.family)
                        if key not in effective:
                            effective[key] = _effective(rule, variant.family)
                        effs = effective[key]
                        tally = Tally()
                        if (variant.label, dname, rule.name) in errors:
                            tally.errors += len(grid)
                        for i, (a, b, s) in enumerate(grid):
                            ad, bd = prec.round(a), prec.round(b)
                            sd_ = prec.round(s)
                            v = float(np.square(np.asarray(sd_, dtype)))
                            ckey = (rule.name, effs,
                                    variant.n if variant.family in ("mc", "quadrature") else 0,
                                    ad, bd, v, dname)
                            if ckey not in cache:
                                # Overflow to inf is expected (and handled) in the references.
                                with np.errstate(all="ignore"):
                                    cache[ckey] = _target(rule, variant, effs, ad, bd, v, prec)
                            ref = dataclasses.replace(cache[ckey])
                            case = tuple(float(x[i]) for x in out)

                            def fail(what, ours, refv, a=a, b=b, s=s):
                                failures.append(Failure(variant.label, dname, rule.name,
                                                        (a,) if rule.arity == 1 else (a, b), s,
                                                        what, ours, refv))

                            compare(ref, case, prec, variant, tally, fail, rule.unit)
                        by_rule[rule.name].add(tally)
                        by_variant[variant.label].add(tally)
                        total.add(tally)
    return Report(by_rule, by_variant, total, failures, errors, exact_cases, exact_bad,
                  time.time() - start, tuple(dtypes))


_HEADER = ("cases", "finite", "nonfin", "negvar", "grads", "badgrad", "checked", "tolfail",
           "errors", "worst_rel", "worst/tol")


def _row(name: str, t: Tally, width: int) -> str:
    cells = [t.cases, t.finite, t.nonfinite, t.negvar, t.grads, t.badgrad, t.checked, t.tolfail,
             t.errors]
    return (f"{name:<{width}}" + "".join(f"{c:>8d}" for c in cells)
            + f"{t.worst_rel:>10.2e}{t.worst_ratio:>10.2e}")


def format_report(report: Report, show: int = 0) -> str:
    width = max([len(k) for k in list(report.by_rule) + list(report.by_variant)] + [12]) + 2
    head = (f"{'':<{width}}" + "".join(f"{h:>8}" for h in _HEADER[:9])
            + f"{_HEADER[9]:>10}{_HEADER[10]:>10}")
    lines = [
        f"smoothjax stability suite: {', '.join(report.dtypes)}; {len(report.by_variant)} family "
        f"variants x {len(report.by_rule)} rules; {report.seconds:.0f} s",
        "columns: cases tried | truth finite | non-finite outputs where the truth is finite | "
        "negative variances | gradients checked | non-finite gradients | errors checked | "
        "beyond tolerance | trace errors | worst |mean error| / max(RMS, range) "
        "(well-conditioned) | "
        "worst error / tolerance",
        "",
        "per rule",
        head,
    ]
    lines += [_row(name, t, width) for name, t in report.by_rule.items()]
    lines += ["", "per family", head]
    lines += [_row(name, t, width) for name, t in report.by_variant.items()]
    lines += ["", head, _row("TOTAL", report.total, width), ""]
    lines.append(
        f"exact path (concrete sigma = 0): {report.exact_cases} cases, "
        f"{report.exact_mismatches} differ from the original program"
    )
    t = report.total
    lines.append(
        f"SUMMARY cases={t.cases} finite_truth={t.finite} nonfinite={t.nonfinite} "
        f"negative_variance={t.negvar} nonfinite_gradient={t.badgrad} "
        f"beyond_tolerance={t.tolfail} trace_errors={len(report.errors)} "
        f"exact_path_mismatches={report.exact_mismatches}"
    )
    for key, msg in sorted(report.errors.items()):
        lines.append(f"trace error {key}: {msg}")
    if show:
        groups: dict = {}
        for f in report.failures:
            kind = f.what.split(" ")[0] if f.what.startswith("error") else f.what
            groups.setdefault((f.rule, f.variant, f.dtype, kind), []).append(f)
        lines.append("")
        lines.append(f"{len(report.failures)} failures in {len(groups)} groups (rule, family, "
                     f"dtype, kind); first {show} groups, with up to 3 cases each:")
        for (rule, variant, dname, kind), items in list(groups.items())[:show]:
            lines.append(f"  {rule} / {variant} / {dname}: {kind} x {len(items)}")
            for f in items[:3]:
                lines.append(f"      mu={f.mu} sigma={f.sigma:g}: {f.what}; ours={_fmt(f.ours)} "
                             f"ref={_fmt(f.ref)}")
    return "\n".join(lines)


def _fmt(values):
    return "(" + ", ".join(f"{v:.6g}" for v in values) + ")"


RULES: tuple[Rule, ...] = tuple(all_rules())
_BY_NAME = {r.name: r for r in RULES}
RULE_NAMES = tuple(_BY_NAME)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m smoothjax.stability",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a fast subset (rules, means, counts)")
    parser.add_argument("--dtype", choices=("float32", "float64", "both"), default="both")
    parser.add_argument("--rules", nargs="*", help="only these rules")
    parser.add_argument("--families", nargs="*", help="only these families or variants")
    parser.add_argument("--show", type=int, default=0, help="list the first N failures")
    parser.add_argument("--progress", action="store_true")
    args = parser.parse_args(argv)
    dtypes = ("float32", "float64") if args.dtype == "both" else (args.dtype,)
    report = run(args.quick, dtypes, args.rules, args.families,
                 progress=((lambda s: print(s, file=sys.stderr, flush=True))
                           if args.progress else None))
    print(format_report(report, args.show))
    t = report.total
    bad = t.nonfinite + t.negvar + t.badgrad + len(report.errors) + report.exact_mismatches
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
