"""The numerical stability suite (`smoothjax.stability`): a quick subset runs clean, and its
checks are not vacuous (the comparison flags wrong values; the references match closed forms)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smoothjax import stability as st

# A subset that touches every kind of rule the suite has: closed forms, a truncated singular
# function, a periodic one, the stiff programs and a chain of two nodes, binary programs.
SUBSETS = {
    "float32": (
        ("sin", "log", "floor", "tanh(1e4x)", "max(x,0)**50", "div"),
        ("gaussian", "box", "mc", "quadrature"),
    ),
    "float64": (
        ("exp(50x)", "fract", "clamp", "x**50", "sin(1000x)"),
        ("tent", "dorn", "delta"),
    ),
}


@pytest.mark.parametrize("dtype", sorted(SUBSETS))
def test_quick_subset_is_clean(dtype):
    rules, families = SUBSETS[dtype]
    report = st.run(quick=True, dtypes=(dtype,), rules=rules, families=families)
    t = report.total
    text = st.format_report(report, show=10)
    assert t.checked > 0.8 * t.finite > 0, text
    assert t.grads > 0, text
    assert (t.nonfinite, t.negvar, t.badgrad, t.tolfail) == (0, 0, 0, 0), text
    assert not report.errors, text
    assert report.exact_mismatches == 0, text


F32 = st.Precision.of(np.float32)
F64 = st.Precision.of(np.float64)


def _compare(ref, out, prec=F64, variant=st.Variant("gaussian")):
    tally, failures = st.Tally(), []
    st.compare(ref, out, prec, variant, tally, lambda what, ours, r: failures.append(what))
    return tally, failures


def test_compare_flags_wrong_values():
    ref = st.Ref(1.0, 0.25, bound=1.0)
    tally, failures = _compare(ref, (1.0, 0.25, 0.5, 0.0))
    assert failures == [] and tally.checked == 1
    cases = {
        "error": (1.001, 0.25, 0.5, 0.0),  # a mean off by 1e-3 (tolerance about 1e-7)
        "sd": (1.0, 0.26, 0.5, 0.0),  # a standard deviation off by 2 %
        "non-finite output": (math.nan, 0.25, 0.5, 0.0),
        "negative variance": (1.0, -1e-3, 0.5, 0.0),
        "non-finite gradient": (1.0, 0.25, math.inf, 0.0),
    }
    for what, out in cases.items():
        tally, failures = _compare(ref, out)
        if what in ("error", "sd"):
            assert tally.tolfail == 1 and failures[0].startswith("error"), (what, failures)
        else:
            assert failures[0] == what, (what, failures)
    # float32 tolerances are wider, but not wide enough for a 1e-3 error.
    assert _compare(ref, (1.001, 0.25, 0.5, 0.0), F32)[1]
    assert not _compare(ref, (1.00001, 0.25, 0.5, 0.0), F32)[1]


def test_compare_skips_what_the_truth_does_not_define():
    tally, failures = _compare(st.UNDEFINED, (math.nan, math.nan, math.nan, math.nan))
    assert failures == [] and tally.cases == 1 and tally.finite == 0
    # A truth beyond the dtype's range: a non-finite output is not a failure.
    tally, failures = _compare(st.Ref(1e300, 0.0), (math.inf, 0.0, 0.0, 0.0), F32)
    assert failures == [] and tally.finite == 0
    # Monte Carlo: the mean is judged against 6 sqrt(var / n); the variance only for sign.
    mc = st.Ref(0.0, 1.0, cls="mc")
    assert not _compare(mc, (1.0, 3.0, 0.0, 0.0), variant=st.Variant("mc", 32))[1]
    assert _compare(mc, (1.5, 3.0, 0.0, 0.0), variant=st.Variant("mc", 32))[1]
    assert _compare(mc, (2.0, 3.0, 0.0, 0.0), variant=st.Variant("mc", 2))[1] == []
    assert _compare(mc, (5.0, 3.0, 0.0, 0.0), variant=st.Variant("mc", 2))[1]


def _rule(name):
    return st._BY_NAME[name]


@pytest.mark.parametrize(
    "name, mu, sigma",
    [("exp", 0.3, 0.7), ("sin", 1.0, 0.4), ("x**3", -0.5, 1.3), ("sinh", 2.0, 0.5)],
)
def test_numeric_reference_matches_the_closed_form(name, mu, sigma):
    """The Gauss-Legendre reference (the rule's exact formula switched off) agrees with it."""
    rule = _rule(name)
    numeric = dataclasses.replace(rule, exact=None)
    closed = st.kernel_ref(rule, "gaussian", mu, sigma, F64)
    integrated = st.kernel_ref(numeric, "gaussian", mu, sigma, F64)
    assert integrated.mean == pytest.approx(closed.mean, rel=1e-12, abs=1e-14)
    assert integrated.var == pytest.approx(closed.var, rel=1e-10)


def test_references_of_the_other_families():
    relu = _rule("relu")  # max(x, 0.3)
    # Box of half-width sqrt(3) s fully above the kink: the identity.
    ref = st.kernel_ref(relu, "box", 5.0, math.sqrt(3.0) * 0.5, F64)
    assert ref.mean == pytest.approx(5.0) and ref.var == pytest.approx(0.25)
    # Quadrature with 3 points is exact for x**3 (degree 5 at most).
    cube = _rule("x**3")
    gh = st.gh_ref(cube, 0.5, 0.7, 3, F64)
    assert gh.mean == pytest.approx(0.5**3 + 3 * 0.5 * 0.49)
    # The singular functions' truth is the truncated box: at mu = 1 with a wide sigma, the
    # half-width is capped at half the distance to 0.
    log = _rule("log")
    ref = st.gaussian_target(log, 1.0, 10.0, F64, 1.0)
    lo, hi = 0.5, 1.5
    exact_mean = (hi * math.log(hi) - hi - lo * math.log(lo) + lo) / (hi - lo)
    assert ref.mean == pytest.approx(exact_mean, rel=1e-12)
    # Dorn passes the scaled input variance on through sin(1000 x).
    stiff = _rule("sin(1000x)")
    ref = st.node_target(stiff, "dorn", 8, 0.0, 1e-12, F64, 1000.0)
    assert ref.var == pytest.approx(1e-6)


def test_stiff_and_singular_programs_are_in_the_suite():
    names = {rule.name for rule in st.RULES}
    assert {"sin(1000x)", "tanh(1e4x)", "exp(50x)", "x**50", "max(x,0)**50"} <= names
    assert 0.0 in st.MUS and math.pi / 2 in _rule("tan").specials
    assert {2.0} <= set(_rule("floor").specials) and {2.0} <= set(_rule("fract").specials)
    assert set(st.SIGMAS) == {0.0, 1e-30, 1e-12, 1e-6, 0.5, 1e3, 1e8}
    assert {1e-30, -1e-30, 1e-6, -1e-6, 1.0, -1.0, 1e6, -1e6, 1e30, -1e30} <= set(st.MUS)
