"""The behaviour that defines each family beyond its closed forms: Monte Carlo groups and noise,
linearisation, quadrature exactness, Dorn's sigma rules, correlation modes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import smoothjax
from helpers import kernel_moments


def moments(fn, sigma, policy, *args, key=None, argnums=0):
    return smoothjax.smooth_moments(fn, sigma, argnums=argnums, policy=policy, key=key)(*args)


def test_monte_carlo_is_reproducible_and_key_dependent():
    f = lambda x: jnp.floor(x * 3.0) + jnp.sin(x)  # noqa: E731
    xs = jnp.linspace(0.0, 2.0, 50)
    a = moments(f, 0.3, "mc8", xs, key=jax.random.PRNGKey(1))
    b = moments(f, 0.3, "mc8", xs, key=jax.random.PRNGKey(1))
    c = moments(f, 0.3, "mc8", xs, key=jax.random.PRNGKey(2))
    np.testing.assert_array_equal(a[0], b[0])
    assert float(jnp.max(jnp.abs(a[0] - c[0]))) > 1e-3


def test_connected_monte_carlo_nodes_share_samples():
    """sin(x) - sin(x + 0) is two different nodes: under Monte Carlo they see the same samples of
    x, so the difference is exactly 0; the zero-correlation Gaussian rule cannot know that."""
    f = lambda x: jnp.sin(x) - jnp.sin(x + 0.0)  # noqa: E731
    mean, var = moments(f, 0.5, "mc16", jnp.linspace(0.0, 3.0, 7))
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_array_equal(var, 0.0)
    _, var_g = moments(f, 0.5, "gaussian", jnp.float32(1.0))
    assert float(var_g) > 0.1


@pytest.mark.parametrize("n", [4, 32])
def test_monte_carlo_error_is_sigma_over_root_n(n):
    """The spread of the n-sample estimate over keys is sqrt(Var / n) (paper eq. 4.12):
    checked within 25% over 400 keys (the estimate of a standard deviation from 400 draws is good
    to about 4%)."""
    f = lambda x: jnp.floor(x * 2.0) * 0.5 + jnp.cos(3.0 * x)  # noqa: E731
    mu, sigma = 0.37, 0.4
    run = jax.jit(lambda key: moments(f, sigma, f"mc{n}", jnp.float32(mu), key=key))
    means, variances = jax.vmap(run)(jax.random.split(jax.random.PRNGKey(0), 400))
    ref_mean, ref_var = kernel_moments(
        lambda x: np.floor(x * 2.0) * 0.5 + np.cos(3.0 * x), mu, sigma, "gaussian",
        lambda lo, hi: np.arange(np.ceil(2 * lo), np.floor(2 * hi) + 1) / 2.0,
    )
    predicted = np.sqrt(ref_var / n)
    assert abs(np.std(np.asarray(means)) / predicted - 1.0) < 0.25
    assert abs(np.mean(np.asarray(means)) - ref_mean) < 4 * predicted / np.sqrt(400) + 1e-3
    # Each estimate's own variance (biased, over n samples) estimates Var[f] too.
    assert abs(np.mean(np.asarray(variances)) * n / (n - 1) / ref_var - 1.0) < 0.1


def test_delta_is_exact_on_affine_parts_and_first_order_elsewhere():
    mean, var = moments(lambda x, y: 2.0 * x - 3.0 * y + x * 0.5, (0.2, 0.1), "delta", 1.0, 2.0,
                        argnums=(0, 1))
    np.testing.assert_allclose([mean, var], [2.5 - 6.0, 2.5**2 * 0.04 + 9 * 0.01], rtol=1e-6)
    mean, var = moments(jnp.sin, 0.3, "delta", jnp.float32(0.7))
    np.testing.assert_allclose([mean, var], [np.sin(0.7), np.cos(0.7) ** 2 * 0.09], rtol=1e-6)
    mean, var = moments(jnp.floor, 0.3, "delta", jnp.float32(0.99))
    assert float(mean) == 0.0 and float(var) == 0.0  # blind to the jump just above


def test_quadrature_is_exact_for_polynomials_of_degree_2k_minus_1():
    with jax.enable_x64(True):
        mu, sigma = 0.7, 0.9
        x5 = lambda x: x**5  # noqa: E731
        ref_mean, ref_var = kernel_moments(lambda x: x**5, mu, sigma)
        for preset, exact_var in (("quadrature3", False), ("quadrature7", True)):
            mean, var = moments(x5, sigma, preset, jnp.float64(mu))
            assert abs(float(mean) - ref_mean) < 1e-10  # degree 5 <= 2k - 1 for k >= 3
            if exact_var:  # the variance needs degree 10 <= 13
                assert abs(float(var) - ref_var) < 1e-9 * ref_var
            else:
                assert abs(float(var) - ref_var) > 1e-3 * ref_var
        # Two inputs: a tensor-product rule, exact for the product's moments (degree 4 <= 5).
        mean, var = moments(lambda x, y: x * y, (0.3, 0.5), "quadrature3", 1.5, -0.5,
                            argnums=(0, 1))
        np.testing.assert_allclose([mean, var], [-0.75, 2.25 * 0.25 + 0.25 * 0.09 + 0.09 * 0.25],
                                   rtol=1e-12)


def test_quadrature_overflow_is_inf_not_nan():
    """Where Gauss-Hermite nodes overflow, the sum does: inf, never NaN. (Found on bricks_ripples:
    a 25th power whose input's variance had overflowed made the pixels NaN.)"""
    f32 = jnp.float32
    # Every node of x**25 at mean 64, sd 119 but the central one overflows (64**25 > 3.4e38).
    mean, var = moments(lambda x: x**25, 119.0, "quadrature5", f32(64.0))
    assert float(mean) == np.inf and float(var) == np.inf
    # Its own nodes finite, x**25 at mean 4.9, sd 9.2 has a variance that overflows float32;
    # the product with an independent y is its mean times y's, with variance inf.
    z, w = np.polynomial.hermite_e.hermegauss(5)
    ref = float(np.sum(w * (4.9 + 9.2 * z) ** 25) / np.sqrt(2 * np.pi)) * 0.8
    mean, var = moments(lambda x, y: x**25 * y, (9.2, 0.4), "quadrature5", f32(4.9), f32(0.8),
                        argnums=(0, 1))
    assert abs(float(mean) / ref - 1.0) < 1e-4 and float(var) == np.inf
    # Overflowing symmetric nodes cancel: sinh's mean at 0 stays 0.
    mean, var = moments(jnp.sinh, 1e3, "quadrature5", f32(0.0))
    assert float(mean) == 0.0 and float(var) == np.inf


def test_dorn_sigma_rules():
    """D3: x**2 gives mu**2 + sigma**2 and passes sigma through; + and - add sigmas; the
    product of two random values multiplies them."""
    with jax.enable_x64(True):
        m, v = moments(lambda x: x**2, 0.5, "dorn", jnp.float64(1.5))
        np.testing.assert_allclose([m, v], [2.25 + 0.25, 0.25])
        m, v = moments(lambda x, y: x + y, (0.3, 0.4), "dorn", 1.0, 2.0, argnums=(0, 1))
        np.testing.assert_allclose([m, v], [3.0, 0.7**2])
        m, v = moments(lambda x, y: x * y, (0.3, 0.4), "dorn", 1.0, 2.0, argnums=(0, 1))
        np.testing.assert_allclose([m, v], [2.0, 0.12**2])
        m, v = moments(lambda x: jnp.sin(x) * 3.0, 0.3, "none", jnp.float64(0.4))
        np.testing.assert_allclose([m, v], [3 * np.sin(0.4), 9 * 0.09])


def test_correlation_modes():
    """a = 2x (a new value) and b = x: a - b is x. rho = 0 gets 5 v; the affine mode finds
    rho = 1 from the gradients and gets v exactly."""
    f = lambda x: 2.0 * jnp.sin(x) - jnp.sin(x + 0.0)  # noqa: E731
    sigma = 0.01
    _, v_zero = moments(f, sigma, smoothjax.Policy.uniform("gaussian", "zero"), jnp.float32(0.3))
    _, v_aff = moments(f, sigma, smoothjax.Policy.uniform("gaussian", "affine"), jnp.float32(0.3))
    truth = (np.cos(0.3) * sigma) ** 2
    assert abs(float(v_aff) / truth - 1) < 1e-3
    assert abs(float(v_zero) / truth - 5) < 1e-2
    # x - x: structurally identical operands are fully correlated in every mode.
    _, v_same = moments(lambda x: x * 3.0 - x * 3.0, 0.5, "gaussian", jnp.float32(1.0))
    assert float(v_same) == 0.0
    # x * x is x**2 exactly.
    with jax.enable_x64(True):
        mean, var = moments(lambda x: x * x, 0.5, "gaussian", jnp.float64(1.5))
        np.testing.assert_allclose([mean, var], [2.5, 4 * 2.25 * 0.25 + 2 * 0.0625])


def test_affine_correlation_is_never_nan():
    """A zero gradient (a constant branch) gives rho = 0 through a real `where`."""
    f = lambda x: jnp.floor(x) * jnp.sin(x)  # noqa: E731
    g = jax.grad(smoothjax.smooth(f, 0.3, policy=smoothjax.Policy.uniform("gaussian", "affine")))
    assert np.isfinite(float(g(0.5)))
