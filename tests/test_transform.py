"""The transform's semantics: exactness, accuracy order, composition with jit / vmap / grad,
dtypes, and clear errors for bad input."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import smoothjax
from corpus import PROGRAMS, lighting
from helpers import kernel_moments

XS = jnp.linspace(-2.0, 2.5, 23)


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_sigma_zero_is_the_original(name):
    """sigma = 0 (concrete): every input is exact and the program is the original, bit for bit."""
    fn = PROGRAMS[name]
    expected = jax.vmap(fn)(XS)
    got = jax.vmap(smoothjax.smooth(fn, 0.0))(XS)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))


# The two probe shaders compose the primitives of the other programs; all families are checked
# on those, and the probes (slow to compile: up to a minute each on 2 cores) under two families.
_LARGE = ("probe_shader", "probe_shader2")
_ZERO_VARIANCE_CASES = [(name, family) for name in sorted(PROGRAMS) for family in smoothjax.FAMILIES
                        if name not in _LARGE or family in ("gaussian", "mc")]


@pytest.mark.parametrize("name, family", _ZERO_VARIANCE_CASES)
def test_zero_variance_reproduces_the_original(name, family):
    """A traced sigma of 0 makes every input a random value of variance 0: every rule of every
    family must then give the original values (to float32 rounding: 2e-6 relative) and zero
    variance (up to rounding of averages of equal samples: 1e-10 (1 + mean^2))."""
    fn = PROGRAMS[name]
    expected = np.asarray(jax.vmap(fn)(XS))

    @jax.jit
    def run(x, sigma):
        return smoothjax.smooth_moments(fn, sigma, policy=family)(x)

    mean, var = jax.vmap(run, in_axes=(0, None))(XS, jnp.float32(0.0))
    np.testing.assert_allclose(np.asarray(mean), expected, rtol=2e-6, atol=2e-6)
    assert np.all(np.asarray(var) >= 0)
    assert np.all(np.asarray(var) <= 1e-10 * (1 + expected**2)), np.asarray(var)


def test_affine_programs_are_exact():
    def f(x, y):
        return 3.0 * x - 2.0 * y + 1.0, -x + 0.5 * y

    mean, var = smoothjax.smooth_moments(f, (0.3, 0.7), argnums=(0, 1))(1.5, -0.5)
    np.testing.assert_allclose(mean, (3.0 * 1.5 + 1.0 + 1.0, -1.5 - 0.25), rtol=1e-6)
    np.testing.assert_allclose(var, (9 * 0.09 + 4 * 0.49, 0.09 + 0.25 * 0.49), rtol=1e-6)


@pytest.mark.parametrize("fn, closed", [
    (jnp.sin, lambda m, v: np.sin(m) * np.exp(-v / 2)),
    (jnp.cos, lambda m, v: np.cos(m) * np.exp(-v / 2)),
    (jnp.exp, lambda m, v: np.exp(m + v / 2)),
])
def test_trig_and_exp_of_an_affine_gaussian_are_exact(fn, closed):
    with jax.enable_x64(True):
        for mu, sigma in [(0.3, 0.1), (1.2, 0.7), (-2.0, 1.5)]:
            g = smoothjax.smooth(lambda x: fn(2.0 * x - 0.5), sigma)
            got = float(g(jnp.float64(mu)))
            assert abs(got - closed(2 * mu - 0.5, 4 * sigma**2)) <= 1e-13 * (1 + abs(got))


# (function, numpy twin, mu, correlation mode). A product of two values that depend on the same
# input needs their correlation: with rho = 0 its covariance, a sigma^2 term, is lost.
COMPOSITIONS = {
    "sin(x^2) + x^2/100": (lambda x: jnp.sin(x**2) + x**2 / 100,
                           lambda x: np.sin(x**2) + x**2 / 100, 1.3, "zero"),
    "cos(exp(x/3))": (lambda x: jnp.cos(jnp.exp(x / 3)), lambda x: np.cos(np.exp(x / 3)), 0.7,
                      "zero"),
    "exp(-sin(x)^2)": (lambda x: jnp.exp(-jnp.sin(x) ** 2), lambda x: np.exp(-np.sin(x) ** 2),
                       0.9, "zero"),
    "exp(sin(x)) * x": (lambda x: jnp.exp(jnp.sin(x)) * x, lambda x: np.exp(np.sin(x)) * x, 0.4,
                        "affine"),
    "sin(x) * cos(x) + x^3": (lambda x: jnp.sin(x) * jnp.cos(x) + x**3,
                              lambda x: np.sin(x) * np.cos(x) + x**3, -0.8, "affine"),
}


@pytest.mark.parametrize("name", sorted(COMPOSITIONS))
def test_error_shrinks_like_sigma_to_the_fourth(name):
    """The paper's accuracy property (section 4.4, Appendix D): for compositions of analytic
    functions the adaptive Gaussian rule is exact up to the sigma^2 term, so the log-log slope
    of |error| against sigma is about 4 for small sigma (asserted: at least 3.5)."""
    fn, ref, mu, correlation = COMPOSITIONS[name]
    policy = smoothjax.Policy.uniform("gaussian", correlation)
    sigmas = np.array([0.01, 0.02, 0.04, 0.08])
    with jax.enable_x64(True):
        errors = []
        for sigma in sigmas:
            ours = float(smoothjax.smooth(fn, float(sigma), policy=policy)(jnp.float64(mu)))
            truth, _ = kernel_moments(ref, mu, float(sigma), "gaussian")
            errors.append(abs(ours - truth))
    slope = np.polyfit(np.log(sigmas), np.log(errors), 1)[0]
    assert slope >= 3.5, (slope, errors)


def test_products_of_dependent_values_need_the_correlation():
    """The same product with rho = 0 loses its sigma^2 covariance term: the slope is 2."""
    fn, ref, mu, _ = COMPOSITIONS["exp(sin(x)) * x"]
    sigmas = np.array([0.01, 0.02, 0.04, 0.08])
    with jax.enable_x64(True):
        errors = [
            abs(float(smoothjax.smooth(fn, float(s))(jnp.float64(mu)))
                - kernel_moments(ref, mu, float(s))[0])
            for s in sigmas
        ]
    slope = np.polyfit(np.log(sigmas), np.log(errors), 1)[0]
    assert 1.8 <= slope <= 2.2, slope


def test_jit_vmap_grad():
    f = lambda x: lighting(x, 2.0 * x + 1.0)  # noqa: E731
    g = smoothjax.smooth(f, 0.5)
    xs = jnp.linspace(0.0, 30.0, 5)
    eager = jnp.stack([g(x) for x in xs])  # op-by-op interpretation: slow, so few points
    np.testing.assert_allclose(jax.jit(jax.vmap(g))(xs), eager, rtol=2e-6, atol=1e-7)
    # Array-wise: the same function applied to the whole array at once.
    np.testing.assert_allclose(smoothjax.smooth(f, 0.5)(xs), eager, rtol=2e-6, atol=1e-7)
    with jax.enable_x64(True):
        g64 = jax.jit(smoothjax.smooth(f, 0.5))
        grad64 = jax.jit(jax.grad(smoothjax.smooth(f, 0.5)))
        for x in (3.3, 12.7, 21.1):
            grad = float(grad64(jnp.float64(x)))
            h = 1e-5
            fd = (float(g64(jnp.float64(x + h))) - float(g64(jnp.float64(x - h)))) / (2 * h)
            assert np.isfinite(grad) and abs(grad - fd) <= 1e-6 * (1 + abs(fd)), (x, grad, fd)


@pytest.mark.parametrize("family", smoothjax.FAMILIES)
def test_gradients_are_finite_for_every_family(family):
    """Finite gradients through a shader-like composite under each family (the stability suite
    checks every rule's gradient on its own; the probe shader's gradient program takes minutes
    to compile for some families on 2 cores)."""
    def f(x):
        return PROGRAMS["lighting"](x) + jnp.floor(x) + x % 1.5

    g = jax.jit(jax.vmap(jax.grad(smoothjax.smooth(f, 0.3, policy=family))))
    grads = g(XS)
    assert bool(jnp.all(jnp.isfinite(grads))), grads


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_dtypes_are_kept(dtype):
    with jax.enable_x64(True):
        x = jnp.asarray(0.3, dtype)
        mean, var = smoothjax.smooth_moments(lambda v: jnp.sin(v) * v, 0.1)(x)
        assert mean.dtype == dtype and var.dtype == dtype


def test_decorator_and_pytrees():
    @smoothjax.smooth(sigma=0.5)
    def f(x, scale):
        return {"a": jnp.floor(x) * scale, "b": (x, x * 2.0)}

    out = f(0.0, 2.0)
    np.testing.assert_allclose(out["a"], -1.0, atol=1e-6)  # E[floor(0.5 Z)] = -1/2, times 2
    np.testing.assert_allclose(out["b"][1], 0.0, atol=1e-7)

    g = smoothjax.smooth(lambda p: jnp.floor(p["x"]) + p["y"], {"x": 0.5, "y": None})
    np.testing.assert_allclose(g({"x": 0.0, "y": 1.0}), 0.5, atol=1e-6)


def test_errors_for_bad_sigma_and_inputs():
    f = lambda x: x * 2.0  # noqa: E731
    with pytest.raises(ValueError, match="non-negative"):
        smoothjax.smooth(f, -1.0)(1.0)
    with pytest.raises(ValueError, match="finite"):
        smoothjax.smooth(f, float("nan"))(1.0)
    with pytest.raises(TypeError, match="floating"):
        smoothjax.smooth(f, 0.5)(jnp.int32(3))
    with pytest.raises(TypeError, match="floating"):
        smoothjax.smooth(f, 0.5)(jnp.complex64(1.0))
    with pytest.raises(ValueError, match="structure"):
        smoothjax.smooth(lambda p: p["a"], {"b": 0.5})({"a": 1.0})
    with pytest.raises(ValueError, match="out of range"):
        smoothjax.smooth(f, 0.5, argnums=3)(1.0)
    with pytest.raises(TypeError, match="sigma"):
        smoothjax.smooth(f)(1.0)


def test_unsupported_primitive_names_it_and_the_line():
    def f(x):
        return jnp.arcsinh(x) + 1.0  # the line the error must point at

    line = f.__code__.co_firstlineno + 1
    with pytest.raises(smoothjax.UnsupportedPrimitiveError) as err:
        smoothjax.smooth(f, 0.5)(1.0)
    message = str(err.value)
    assert "`asinh`" in message
    assert re.search(rf"test_transform.py:{line}\b", message), message
    assert "Supported primitives" in message and "sin" in message


def test_integer_arithmetic_on_a_smoothed_value_is_a_clear_error():
    def hashed(x):
        cell = jnp.floor(x).astype(jnp.int32)  # hashing a cell index
        return (cell * 1103515245 + 12345) % 7

    line = hashed.__code__.co_firstlineno + 1
    with pytest.raises(smoothjax.IntegerSmoothingError) as err:
        smoothjax.smooth(hashed, 0.5)(1.0)
    assert "custom_smooth" in str(err.value)
    assert re.search(rf"test_transform.py:{line}\b", str(err.value)), str(err.value)

    def indexed(x):
        table = jnp.arange(10.0)
        return table[jnp.floor(x).astype(jnp.int32)]

    with pytest.raises(smoothjax.IntegerSmoothingError):
        smoothjax.smooth(indexed, 0.5)(1.0)


def test_a_complex_smoothed_value_is_a_clear_error():
    def spectrum(x):
        return jnp.fft.fft(x).real

    with pytest.raises(smoothjax.IntegerSmoothingError, match="complex64") as err:
        smoothjax.smooth(spectrum, 0.5)(jnp.ones(4))
    message = str(err.value)
    assert "real and imaginary parts" in message and "integer arithmetic" not in message
    assert re.search(rf"test_transform.py:{spectrum.__code__.co_firstlineno + 1}\b",
                     message), message


def test_custom_smooth_rule():
    @smoothjax.custom_smooth
    def bump(x, width):
        return jnp.exp(-x * x / width)

    @bump.defsmooth
    def _(x, width):
        # E[exp(-X^2/w)] for X ~ N(m, v): sqrt(w / (w + 2v)) exp(-m^2 / (w + 2v)).
        m, v = x
        mean = jnp.sqrt(width / (width + 2 * v)) * jnp.exp(-m * m / (width + 2 * v))
        second = jnp.sqrt(width / (width + 4 * v)) * jnp.exp(-2 * m * m / (width + 4 * v))
        return smoothjax.Moments(mean, second - mean**2)

    assert float(bump(0.5, 2.0)) == pytest.approx(np.exp(-0.125))
    assert (float(jax.jit(jax.vmap(bump, in_axes=(0, None)))(jnp.ones(3), 2.0)[0])
            == pytest.approx(np.exp(-0.5)))
    with jax.enable_x64(True):
        for family in ("gaussian", "quadrature"):
            got = smoothjax.smooth(lambda x: bump(x, 2.0) * 3.0, 0.7, policy=family)(
                jnp.float64(0.4))
            truth, _ = kernel_moments(lambda x: np.exp(-x * x / 2.0) * 3.0, 0.4, 0.7, "gaussian")
            tol = 1e-12 if family == "gaussian" else 2e-3
            assert abs(float(got) - truth) <= tol, (family, float(got), truth)
    node_list = smoothjax.nodes(lambda x: bump(x, 2.0), 0.4, sigma=0.7)
    assert len(node_list) == 1 and "bump" in node_list[0].primitive


def test_custom_smooth_without_rule_says_so():
    plain = smoothjax.custom_smooth(lambda x: x * 2.0)
    with pytest.raises(smoothjax.UnsupportedPrimitiveError, match="defsmooth"):
        smoothjax.smooth(lambda x: plain(x), 0.5)(1.0)
