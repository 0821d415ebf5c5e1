"""Sparse-convolution Gabor noise with an integer-hash PRNG (`original-system.md` section 2).

The noise is a sum of Gabor kernels k(dx, dy; w) = K exp(-pi a^2 (dx^2 + dy^2))
cos(2 pi F0 (dx cos w + dy sin w)) placed at random impulses: a Poisson number (mean N_imp / pi)
of impulses in each square cell of side r = sqrt(-ln 0.05 / pi) / a, each with a uniform position
in its cell, a uniform weight in [-1, 1] and a uniform orientation w in [0, 2 pi) (the noise is
isotropic; the `omega0` parameter is ignored, as in the original). A point sums the impulses of
the 3 x 3 cells around it that lie within one cell radius. The random numbers come from an LCG
seeded by the cell index (period P cells), so the noise is a deterministic, reproducible function
of (x, y), identical under jit, vmap and on any backend.

For the smoothing transform the noise is **one node**: `gabor_noise` is a
`smoothjax.custom_smooth` function whose plain definition is the noise above and whose rule is
the filtered Gabor noise of section 2.2 (the kernel refiltered by the input variances).

Implementation notes (none changes a value):

- The LCG is s <- s * 3039177861 mod 2^32, plus 1 if the product equals s. That fix-up fires
  only when s is a multiple of 2^30 (3039177860 = 4 * odd). The sequence s0 A^k stays off those
  values unless s0 is one of them, and after a fix-up s is odd, so the fix-up can only happen at
  the very first step of a cell. It is applied there and skipped afterwards (the test suite checks
  this against a literal scalar implementation).
- The impulse loop runs, vectorised over every element, up to the largest impulse count among the
  9 cells of the whole batch, with masks; the Poisson loop likewise.
- The three trigonometric calls per impulse use vectorisable float32 polynomials (`_fastmath`,
  absolute error about 1e-7): `jnp.cos` is a scalar libm call on XLA:CPU.
- Everything is float32, as in the original (its inputs are cast to single precision).
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax import lax

import smoothjax

from ._fastmath import fast_cos, fast_sincos_turns

#: -ln(0.05): the kernel is truncated where its envelope falls to 5%.
_LN20 = -math.log(0.05)
#: sqrt(-ln 0.05 / pi): the cell radius times a.
_RADIUS_A = math.sqrt(_LN20 / math.pi)
#: The LCG multiplier.
LCG_MULTIPLIER = 3039177861
_MASK32 = 0xFFFFFFFF
_TWO_PI32 = float(np.float32(2.0 * math.pi))

#: The parameters bricks uses: K, a, F0, omega0, N_imp, P.
BRICKS_PARAMS = dict(K=1.0, a=0.05, F0=0.05, omega0=0.0, n_imp=64, period=256)


def _mulA(s: Any, power: int = 1) -> Any:
    return s * jnp.uint32(pow(LCG_MULTIPLIER, power, 1 << 32))


def _uniform(s: Any) -> Any:
    # float32(s) / float32(4294967295): the divisor rounds to 2^32 in float32.
    return s.astype(jnp.float32) * jnp.float32(2.0**-32)


def scale_f(K: float, a: float, F0: float, n_imp: int) -> float:
    """The normalisation of the plain noise: 3 sqrt(var_f), var_f = K^2 (1 + e^{-2 pi F0^2/a^2})
    N_imp / (12 (-ln 0.05)).

    !!! Example
        ```python
        scale_f(1.0, 0.05, 0.05, 64)  # 4.00658
        ```
    """
    var = K * K * (1.0 + math.exp(-2.0 * math.pi * F0 * F0 / (a * a))) * n_imp / (12.0 * _LN20)
    return 3.0 * math.sqrt(var)


def scale_g(K: float, a: float, F0: float, n_imp: int) -> float:
    """The normalisation the filtered rule uses: as `scale_f` with e^{-2 pi^2 F0^2/a^2} (the
    original's two normalisations differ by about 0.09% for bricks; smoothjax keeps both as the
    original has them).

    !!! Example
        ```python
        scale_g(1.0, 0.05, 0.05, 64)  # 4.00285
        ```
    """
    var = K * K * (1.0 + math.exp(-2.0 * math.pi**2 * F0 * F0 / (a * a))) * n_imp / (12.0 * _LN20)
    return 3.0 * math.sqrt(var)


def gabor_sum(x: Any, y: Any, K: Any, a: Any, F0: Any, n_imp: int = 64, period: int = 256) -> Any:
    """The unnormalised sparse-convolution sum at (x, y) (section 2.1, steps 1 to 4).

    **Arguments:**

    - `x`, `y`: coordinates (cast to float32), arrays that broadcast.
    - `K`, `a`, `F0`: kernel magnitude, bandwidth and frequency: Python floats, or float32
      arrays broadcasting with x and y (the filtered rule passes per-element values).
    - `n_imp`: impulses per kernel area (the Poisson mean per cell is n_imp / pi).
    - `period`: the cell-index period P of the PRNG seeds.

    **Returns:** a float32 array of the broadcast shape.

    !!! Example
        ```python
        gabor_sum(jnp.float32(3.0), jnp.float32(4.0), 1.0, 0.05, 0.05)
        ```
    """
    f32 = jnp.float32
    x = jnp.asarray(x, f32)
    y = jnp.asarray(y, f32)
    x, y = jnp.broadcast_arrays(x, y)
    if isinstance(a, (int, float)):
        radius = float(np.float32(_RADIUS_A / a))  # computed in double, stored as float
        env_c = -math.pi * a * a * radius * radius
    else:
        a = jnp.asarray(a, f32)
        radius = f32(_RADIUS_A) / a
        env_c = f32(-math.pi) * a * a * radius * radius
    if isinstance(F0, (int, float)) and isinstance(radius, float):
        car_c = 2.0 * math.pi * F0 * radius
    else:
        car_c = f32(2.0 * math.pi) * jnp.asarray(F0, f32) * radius
    K = K if isinstance(K, (int, float)) else jnp.asarray(K, f32)

    xs = x / radius
    ys = y / radius
    fx = jnp.floor(xs)
    fy = jnp.floor(ys)
    phx = xs - fx
    phy = ys - fy
    ci = fx.astype(jnp.int32)
    cj = fy.astype(jnp.int32)

    offsets = [(di, dj) for dj in (-1, 0, 1) for di in (-1, 0, 1)]
    g = f32(math.exp(-n_imp / math.pi))

    # Seeds and first LCG step (with the fix-up; see the module docstring).
    states = []
    for di, dj in offsets:
        P = jnp.int32(period)
        seed = lax.rem(cj + jnp.int32(dj), P) * P + lax.rem(ci + jnp.int32(di), P)
        seed = lax.bitcast_convert_type(seed, jnp.uint32)
        s1 = _mulA(seed)
        states.append(jnp.where(s1 == seed, s1 + jnp.uint32(1), s1))
    prods = [_uniform(s) for s in states]
    counts = [jnp.zeros(x.shape, jnp.int32) for _ in offsets]

    # Knuth's Poisson sampler, vectorised: while g < t: count += 1; t *= U.
    def p_cond(carry):
        _, prods, _ = carry
        going = jnp.any(g < prods[0])
        for p in prods[1:]:
            going = going | jnp.any(g < p)
        return going

    def p_body(carry):
        states, prods, counts = carry
        new_s, new_p, new_c = [], [], []
        for s, p, c in zip(states, prods, counts):
            active = g < p
            s2 = _mulA(s)
            new_s.append(jnp.where(active, s2, s))
            new_p.append(jnp.where(active, p * _uniform(s2), p))
            new_c.append(c + active.astype(jnp.int32))
        return new_s, new_p, new_c

    states, prods, counts = lax.while_loop(p_cond, p_body, (states, prods, counts))
    kmax = jnp.int32(0)
    for c in counts:
        kmax = jnp.maximum(kmax, jnp.max(c, initial=0))

    def i_body(k, carry):
        states, acc = carry
        new_states = []
        for (di, dj), s, c in zip(offsets, states, counts):
            u_x = _uniform(_mulA(s, 1))
            u_y = _uniform(_mulA(s, 2))
            u_w = _uniform(_mulA(s, 3))
            u_o = _uniform(_mulA(s, 4))
            new_states.append(_mulA(s, 4))
            w = 2.0 * u_w - 1.0
            # omega = 2 pi U: its sine and cosine are taken in turns (exact reduction).
            sin_o, cos_o = fast_sincos_turns(u_o)
            dx = (phx - di) - u_x
            dy = (phy - dj) - u_y
            d2 = dx * dx + dy * dy
            env = K * jnp.exp(env_c * d2)
            car = fast_cos(car_c * (dx * cos_o + dy * sin_o))
            keep = (d2 < 1.0) & (k < c)
            acc = acc + jnp.where(keep, w * env * car, 0.0)
        return new_states, acc

    _, acc = lax.fori_loop(0, kmax, i_body, (states, jnp.zeros(x.shape, f32)))
    return acc


def gabor_plain(x: Any, y: Any, K: float = 1.0, a: float = 0.05, F0: float = 0.05,
                n_imp: int = 64, period: int = 256) -> Any:
    """The plain (unfiltered) noise of section 2.1: `gabor_sum / scale_f`.

    !!! Example
        ```python
        n = gabor_plain(jnp.arange(4.0), jnp.zeros(4))
        ```
    """
    return gabor_sum(x, y, K, a, F0, n_imp, period) / np.float32(scale_f(K, a, F0, n_imp))


def filtered_gabor(x_mean: Any, x_var: Any, y_mean: Any, y_var: Any, K: float = 1.0,
                   a: float = 0.05, F0: float = 0.05, omega0: float = 0.0, n_imp: int = 64,
                   period: int = 256) -> tuple[Any, Any]:
    """The filtered Gabor noise of section 2.2: mean and variance of the noise when its inputs
    are Gaussian with the given means and variances (tx = x_var, ty = y_var).

    The kernel is refiltered (s^2 = 1): sigma_G = a^2/(2 pi), sigma_FG = a^2 / (4 pi^2 t a^2 +
    2 pi), sigma = sigma_G + 1/(4 pi^2 t) per axis, mu_G = F0 (cos w0, sin w0), mu_FG = sigma_FG /
    sigma_G mu_G, a'^2 = 2 pi sqrt(sigma_FG,x sigma_FG,y), K' = K a'^2/a^2 exp(-(mu_G,x^2/sigma_x +
    mu_G,y^2/sigma_y)/2), F0' = |mu_FG|. The mean is the plain sum with (K', a', F0') over
    `scale_g`; the variance K'^2/(4 a'^2) (1 + e^{-2 pi^2 F0'^2/a'^2}) (N_imp/3) a'^2/(-ln 0.05)
    over scale_g^2. With zero variances the mean is the plain sum over scale_g (0.09% off the plain
    noise, as in the original). Like the original, the filtered noise uses the cell grid of a',
    so it draws a different impulse realisation wherever a variance is positive.

    **Returns:** `(mean, var)`, float32 arrays of the broadcast shape.

    !!! Example
        ```python
        m, v = filtered_gabor(jnp.float32(3.0), 4.0, jnp.float32(5.0), 4.0)
        ```
    """
    f32 = jnp.float32
    tx = jnp.asarray(x_var, f32)
    ty = jnp.asarray(y_var, f32)
    two_pi = 2.0 * math.pi
    four_pi2 = 4.0 * math.pi**2
    sig_g = a * a / two_pi
    sfg_x = (a * a) / (four_pi2 * tx * (a * a) + two_pi)
    sfg_y = (a * a) / (four_pi2 * ty * (a * a) + two_pi)
    # 1 / sigma_x = 1 / (sigma_G + 1 / (4 pi^2 tx)) = 4 pi^2 tx / (1 + 4 pi^2 tx sigma_G):
    # 0 at tx = 0.
    inv_sx = four_pi2 * tx / (1.0 + four_pi2 * tx * sig_g)
    inv_sy = four_pi2 * ty / (1.0 + four_pi2 * ty * sig_g)
    mgx = F0 * math.cos(omega0)
    mgy = F0 * math.sin(omega0)
    mfx = sfg_x / sig_g * mgx
    mfy = sfg_y / sig_g * mgy
    a2p = two_pi * jnp.sqrt(sfg_x * sfg_y)
    ap = jnp.sqrt(a2p)
    kp = K * (a2p / (a * a)) * jnp.exp(-0.5 * (mgx * mgx * inv_sx + mgy * mgy * inv_sy))
    f0p = jnp.sqrt(mfx * mfx + mfy * mfy)
    sg = np.float32(scale_g(K, a, F0, n_imp))
    mean = gabor_sum(x_mean, y_mean, kp, ap, f0p, n_imp, period) / sg
    var_p = (kp * kp / (4.0 * a2p) * (1.0 + jnp.exp(-2.0 * math.pi**2 * f0p * f0p / a2p))
             * (n_imp / 3.0) * a2p / _LN20)
    var = jnp.broadcast_to(var_p / (sg * sg), mean.shape)
    return mean, var


def make_gabor_noise(K: float = 1.0, a: float = 0.05, F0: float = 0.05, omega0: float = 0.0,
                     n_imp: int = 64, period: int = 256) -> smoothjax.custom_smooth:
    """A Gabor noise function of (x, y) with fixed parameters, as one smoothing node.

    **Arguments:** the parameters of section 2 (bricks: K = 1, a = 0.05, F0 = 0.05, omega0 = 0,
    n_imp = 64, period = 256).

    **Returns:** a `smoothjax.custom_smooth` function `noise(x, y)` (plain values: `gabor_plain`;
    smoothing rule: `filtered_gabor` with the variances of x and y).

    !!! Example
        ```python
        noise = make_gabor_noise()
        noise(jnp.arange(3.0), jnp.zeros(3))
        ```
    """

    def gabor_noise(x, y):
        dtype = jnp.result_type(x, y, jnp.float32)
        out = gabor_plain(x, y, K, a, F0, n_imp, period)
        return out.astype(dtype) if jnp.issubdtype(dtype, jnp.floating) else out

    noise = smoothjax.custom_smooth(gabor_noise)

    @noise.defsmooth
    def _(x, y):
        xm, xv = (x.mean, x.var) if isinstance(x, smoothjax.Moments) else (x, 0.0)
        ym, yv = (y.mean, y.var) if isinstance(y, smoothjax.Moments) else (y, 0.0)
        dtype = jnp.result_type(xm, ym, jnp.float32)
        mean, var = filtered_gabor(xm, xv, ym, yv, K, a, F0, omega0, n_imp, period)
        return smoothjax.Moments(mean.astype(dtype), var.astype(dtype))

    return noise


#: The bricks shader's noise (K = 1, a = 0.05, F0 = 0.05, N_imp = 64, P = 256), one smoothing node.
gabor_noise = make_gabor_noise(**BRICKS_PARAMS)


# -- a literal scalar implementation, for tests ----------------------------------------------------


def _f32(v: float) -> float:
    return float(np.float32(v))


def gabor_reference(x: float, y: float, K: float = 1.0, a: float = 0.05, F0: float = 0.05,
                    n_imp: int = 64, period: int = 256) -> float:
    """The plain noise at one point, written literally from section 2.1 in scalar Python (float32
    rounding for the coordinates and uniforms, the LCG fix-up at every step, Knuth's loop). Slow:
    for tests only.

    !!! Example
        ```python
        gabor_reference(3.0, 4.0)
        ```
    """
    radius = _f32(_RADIUS_A / a)
    xs = _f32(_f32(x) / radius)
    ys = _f32(_f32(y) / radius)
    ix, iy = math.floor(xs), math.floor(ys)
    phx, phy = _f32(xs - ix), _f32(ys - iy)
    mean = n_imp / math.pi
    g = _f32(math.exp(-mean))
    total = 0.0
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            rem = lambda n: int(math.fmod(n, period))  # noqa: E731  (C truncated remainder)
            s = (rem(iy + dj) * period + rem(ix + di)) & _MASK32

            def uniform():
                nonlocal s
                new = (s * LCG_MULTIPLIER) & _MASK32
                if new == s:
                    new = (new + 1) & _MASK32
                s = new
                return _f32(_f32(s) / _f32(4294967295.0))

            t = uniform()
            count = 0
            while g < t:
                count += 1
                t = _f32(t * uniform())
            for _ in range(count):
                xk, yk = uniform(), uniform()
                wk = _f32(-1.0 + 2.0 * uniform())
                ok = _f32(_TWO_PI32 * uniform())
                dx = _f32(_f32(phx - di) - xk)
                dy = _f32(_f32(phy - dj) - yk)
                if dx * dx + dy * dy < 1.0:
                    X, Y = dx * radius, dy * radius
                    env = K * math.exp(-math.pi * a * a * (X * X + Y * Y))
                    car = math.cos(2.0 * math.pi * F0 * (X * math.cos(ok) + Y * math.sin(ok)))
                    total += wk * env * car
    return total / scale_f(K, a, F0, n_imp)


def poisson_counts(n_imp: int = 64, period: int = 256) -> np.ndarray:
    """The impulse count of every one of the period^2 distinct cell seeds (numpy, exact).

    **Returns:** an int array indexed by seed s = j * period + i for 0 <= i, j < period (the
    negative-index seeds are other values; `gabor_sum` handles them the same way).

    !!! Example
        ```python
        poisson_counts().max()
        ```
    """
    s = np.arange(period * period, dtype=np.uint64)
    g = np.float32(math.exp(-n_imp / math.pi))
    s = (s * LCG_MULTIPLIER) & _MASK32
    s = np.where(s == np.arange(period * period, dtype=np.uint64), s + 1, s)
    t = (s.astype(np.float32) * np.float32(2.0**-32)).astype(np.float32)
    count = np.zeros(s.shape, np.int64)
    while np.any(g < t):
        act = g < t
        s2 = (s * LCG_MULTIPLIER) & _MASK32
        s = np.where(act, s2, s)
        t = np.where(act, (t * (s2.astype(np.float32) * np.float32(2.0**-32))).astype(np.float32),
                     t)
        count += act
    return count


__all__ = [
    "BRICKS_PARAMS",
    "filtered_gabor",
    "gabor_noise",
    "gabor_plain",
    "gabor_reference",
    "gabor_sum",
    "make_gabor_noise",
    "poisson_counts",
    "scale_f",
    "scale_g",
]
