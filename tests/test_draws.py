"""How Monte Carlo nodes key their draws (`smooth(..., draws=...)`). Keyed by the input point
(`"point"`, `smoothjax._random.input_sites`), the same points give the same estimates however they
are split into tiles or batches, and different points get independent draws. Keyed by the index
(`"pattern"`, the default), every call of a shape gets one pattern of offsets: a renderer's tiles
repeat it, and XLA computes it once for the loop over tiles."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import smoothjax
from smoothjax._random import input_sites
from smoothjax.render import render_planar

SIGMA = 0.5


def _grid(rows: int = 16, cols: int = 12):
    return jnp.meshgrid(jnp.arange(cols, dtype=jnp.float32) + 0.5,
                        jnp.arange(rows, dtype=jnp.float32) + 0.5)


def _smoothed(fn, preset: str = "mc8", draws: str = "point"):
    return smoothjax.smooth(fn, SIGMA, argnums=(0, 1), policy=smoothjax.Policy.preset(preset),
                            key=jax.random.PRNGKey(0), draws=draws)


def _standard_errors(preset: str = "mc2"):
    """The Monte Carlo estimate of E[sin(4 (x + sigma Z))] minus its exact value, over the
    estimate's standard deviation: independent draws make these standard (mean 0, sd 1)."""
    f = _smoothed(lambda x, y: jnp.sin(4.0 * x) + 0.0 * y, preset)
    n = int(preset[2:])

    def errors(x, y):
        a, b = 4.0 * np.asarray(x, np.float64), 4.0 * SIGMA
        exact = np.sin(a) * np.exp(-b**2 / 2)
        var = (1.0 - np.cos(2 * a) * np.exp(-2 * b**2)) / 2 - exact**2
        return (np.asarray(f(x, y), np.float64) - exact) / np.sqrt(var / n)

    return errors


@pytest.mark.parametrize("preset", ["mc2", "mc8"])
def test_estimates_do_not_depend_on_tiling(preset):
    """A frame in one call, in two 8-row tiles and under vmap over its rows: the same values."""
    f = _smoothed(lambda x, y: jnp.sin(1.7 * x) * jnp.floor(y / 3.0), preset)
    x, y = _grid()
    whole = np.asarray(f(x, y))
    tiles = np.concatenate([np.asarray(f(x[:8], y[:8])), np.asarray(f(x[8:], y[8:]))])
    rows = np.asarray(jax.vmap(f)(x, y))
    np.testing.assert_allclose(tiles, whole, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(rows, whole, rtol=1e-6, atol=1e-6)


def test_tiles_get_independent_draws():
    """Rows r and r + 8 (different tiles, the same index in their tile, the same x) get
    uncorrelated errors; keyed by the index within a tile they were equal. The renderer's
    8-row tiles give the values of one call on the whole frame. Tolerance: five standard errors
    of a correlation over 512 pairs."""
    errors = _standard_errors()
    x, y = _grid(16, 64)
    first, second = errors(x[:8], y[:8]), errors(x[8:], y[8:])
    assert abs(np.corrcoef(first.ravel(), second.ravel())[0, 1]) < 5 / np.sqrt(512)
    f = _smoothed(lambda px, py: jnp.sin(4.0 * px) + 0.0 * py, "mc2")
    r, _, _ = render_planar(lambda px, py, t: f(px, py), 64, 16)
    px, py = jnp.meshgrid(jnp.arange(64.0), jnp.arange(16.0))  # the renderer's pixel grid
    np.testing.assert_allclose(np.asarray(r), np.asarray(f(px, py)), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("preset", ["mc2", "mc8"])
def test_errors_are_standard_across_a_frame(preset):
    """Over a 64 x 64 grid the standardised errors have mean 0 and sd 1, and neighbouring
    pixels' are uncorrelated. Tolerances: 5 / 64, five standard errors of a mean or a
    correlation over 4096 values, and 0.1 for the sd (a mean of 2 draws of a bounded function
    has heavier or lighter tails than a normal's, so the sd's standard error is not 1 / 90)."""
    x, y = _grid(64, 64)
    e = _standard_errors(preset)(x, y)
    assert abs(e.mean()) < 5 / 64
    assert abs(e.std() - 1.0) < 0.1
    assert abs(np.corrcoef(e[:, :-1].ravel(), e[:, 1:].ravel())[0, 1]) < 5 / 64
    assert abs(np.corrcoef(e[:-1].ravel(), e[1:].ravel())[0, 1]) < 5 / 64


def test_input_sites():
    """Sites exist for floating inputs that broadcast to a non-scalar shape, are distinct on a
    frame, and see both words of a float64."""
    x, y = _grid(320, 480)
    sites = np.asarray(input_sites([x, y, 0.0]))
    assert sites.shape == (320, 480) and sites.dtype == np.uint32
    assert len(np.unique(sites)) > sites.size - 20  # a 32-bit hash: a few collisions at most
    assert input_sites([jnp.float32(1.0), 2.0]) is None  # scalars: index keyed
    assert input_sites([jnp.arange(3)]) is None  # no floating leaf
    assert input_sites([jnp.ones(3), jnp.ones(4)]) is None  # do not broadcast
    with jax.enable_x64():
        a = jnp.asarray([1.0, 1.0 + 2.0**-40], jnp.float64)  # equal in float32
        low = np.asarray(input_sites([a]))
    assert low[0] != low[1]


def test_gradient_through_keyed_draws():
    """Reverse mode through a Monte Carlo program: the sites are not differentiated, the
    gradient is that of the mean of the sampled function (finite, and the mean of 3 cos(3 x_k)
    over the same draws)."""
    f = _smoothed(lambda x, y: jnp.sin(3.0 * x) + 0.0 * y, "mc32")
    x, y = _grid(4, 8)
    grad = np.asarray(jax.grad(lambda a: jnp.sum(f(a, y)))(x))
    assert np.all(np.isfinite(grad))
    # E[3 cos(3 (x + 0.5 z))] = 3 cos(3x) exp(-9 * 0.25 / 2): 32 draws, loose tolerance
    expected = 3.0 * np.cos(3.0 * np.asarray(x)) * np.exp(-9.0 * SIGMA**2 / 2.0)
    assert np.sqrt(np.mean((grad - expected) ** 2)) < 0.6


def test_only_point_draws_of_a_sampling_policy_hash_the_inputs():
    """The inputs' bits are hashed (a float -> uint32 bit cast in the traced program) only for
    `draws="point"` and a policy that may sample: not for the Gaussian program, nor for the
    default pattern."""
    x, y = _grid()

    def hashes(preset, draws="point"):
        f = _smoothed(lambda a, b: jnp.sin(a) * b, preset, draws=draws)
        return "bitcast_convert_type[new_dtype=uint32" in str(jax.make_jaxpr(f)(x, y))

    assert hashes("mc8")
    assert not hashes("gaussian")
    assert not hashes("mc8", draws="pattern")


def test_pattern_draws_repeat_every_call_of_a_shape():
    """The default keys draws by element index: two 8-row tiles with the same x get the same
    estimates (the pattern repeats), and the values equal those of the point-keyed draws' in
    distribution only, not elementwise."""
    f = _smoothed(lambda px, py: jnp.sin(4.0 * px) + 0.0 * py, "mc2", draws="pattern")
    x, y = _grid(16, 64)
    np.testing.assert_array_equal(np.asarray(f(x[:8], y[:8])), np.asarray(f(x[8:], y[8:])))
    point = _smoothed(lambda px, py: jnp.sin(4.0 * px) + 0.0 * py, "mc2")
    assert not np.allclose(np.asarray(f(x, y)), np.asarray(point(x, y)), atol=1e-3)


def test_pattern_draws_are_computed_once_for_a_loop_over_tiles():
    """Under `lax.map` over tiles XLA hoists the pattern's draws out of the loop: the inverse
    error function's polynomial is in the entry computation, outside the loop; the point-keyed
    draws depend on each tile's points and stay in the loop. This is why the default is
    cheaper."""
    x, y = _grid(32, 64)
    tiles = (x.reshape(4, 8, 64), y.reshape(4, 8, 64))
    erfinv_coefficient = "2.83297682"  # one of the float32 erf_inv polynomial's constants

    def entry(draws):
        f = _smoothed(lambda a, b: jnp.sin(4.0 * a) + 0.0 * b, "mc8", draws=draws)
        hlo = jax.jit(lambda a, b: jax.lax.map(lambda ab: f(*ab), (a, b))).lower(
            *tiles).compile().as_text()
        if erfinv_coefficient not in hlo:
            pytest.skip("this XLA's program does not hold the marker constant (jax 0.12's "
                        "lowers erf_inv otherwise), so where it is computed cannot be read")
        main = hlo[hlo.index("\nENTRY"):]
        return main[:main.index("\n}")]

    assert erfinv_coefficient not in entry("point")
    assert erfinv_coefficient in entry("pattern")


def test_unknown_draws_is_a_clear_error():
    with pytest.raises(ValueError, match="draws must be one of"):
        smoothjax.smooth(jnp.sin, 0.5, draws="pixel")(1.0)
