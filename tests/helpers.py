"""Independent float64 references for the rule tests: numerical integration against the Gaussian,
box and tent kernels, split at the integrand's breakpoints (Gauss-Legendre on every piece)."""

from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def _pieces(lo: float, hi: float, breaks: Iterable[float], n_sub: int) -> np.ndarray:
    grid = np.linspace(lo, hi, n_sub + 1)
    inner = [b for b in breaks if lo < b < hi]
    return np.unique(np.concatenate([grid, np.asarray(inner, float)]))


def kernel_moments(
    f: Callable[[np.ndarray], np.ndarray],
    mu: float,
    sigma: float,
    kernel: str = "gaussian",
    breaks: Callable[[float, float], Iterable[float]] | None = None,
    half_width: float | None = None,
    n_sub: int = 2000,
) -> tuple[float, float]:
    """E[f(X)] and Var[f(X)] for X ~ kernel(mu, sigma) (gaussian, box or tent of variance sigma^2,
    or of the given half-width), in float64, variance about f(mu) to avoid cancellation."""
    if kernel == "gaussian":
        lo, hi = mu - 13.0 * sigma, mu + 13.0 * sigma
        density = lambda x: (  # noqa: E731
            np.exp(-0.5 * ((x - mu) / sigma) ** 2) / (sigma * np.sqrt(2 * np.pi)))
    elif kernel == "box":
        r = np.sqrt(3.0) * sigma if half_width is None else half_width
        lo, hi = mu - r, mu + r
        density = lambda x: np.full_like(x, 1.0 / (2.0 * r))  # noqa: E731
    elif kernel == "tent":
        w = np.sqrt(6.0) * sigma if half_width is None else half_width
        lo, hi = mu - w, mu + w
        density = lambda x: np.maximum(1.0 - np.abs(x - mu) / w, 0.0) / w  # noqa: E731
    else:
        raise ValueError(kernel)
    if hi <= lo:
        value = float(f(np.asarray([mu]))[0])
        return value, 0.0
    pts = list(breaks(lo, hi)) if breaks is not None else []
    if kernel == "tent":
        pts.append(mu)
    edges = _pieces(lo, hi, pts, n_sub)
    a, b = edges[:-1, None], edges[1:, None]
    x = 0.5 * (a + b) + 0.5 * (b - a) * _GL_X[None, :]
    w = 0.5 * (b - a) * _GL_W[None, :] * density(x)
    fx = f(x)
    ref = f(np.asarray([mu]))[0]
    if not np.isfinite(ref):
        ref = 0.0
    total = w.sum()
    mean = (w * fx).sum() / total
    centred = (w * (fx - ref) ** 2).sum() / total - (mean - ref) ** 2
    return float(mean), float(max(centred, 0.0))


def kernel_moments_2d(f, mu_a, s_a, mu_b, s_b, n=400):
    """E and Var of f(A, B) for independent Gaussians, by a tensor Gauss-Hermite rule."""
    z, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    za, zb = np.meshgrid(z, z, indexing="ij")
    ww = np.outer(w, w)
    vals = f(mu_a + s_a * za, mu_b + s_b * zb)
    mean = (ww * vals).sum()
    return float(mean), float((ww * (vals - mean) ** 2).sum())


def integers_between(lo, hi):
    return np.arange(np.ceil(lo), np.floor(hi) + 1)


def half_integers_between(lo, hi):
    return integers_between(lo - 0.5, hi - 0.5) + 0.5


def close(ours: float, ref: float, rtol: float, atol: float) -> bool:
    if np.isinf(ref):
        return bool(np.isinf(ours) and np.sign(ours) == np.sign(ref))
    return bool(abs(ours - ref) <= atol + rtol * abs(ref))


_COMPILED: dict = {}


def compiled_moments(fn: Callable, family: str) -> Callable:
    """One compiled `smooth_moments(fn, sigma, policy=family)` per function and family, taking
    `(x, sigma)` with sigma traced (a program per grid point would spend the tests' time
    compiling)."""
    import jax

    import smoothjax

    key = (fn, family)
    if key not in _COMPILED:
        _COMPILED[key] = jax.jit(lambda x, s: smoothjax.smooth_moments(fn, s, policy=family)(x))
    return _COMPILED[key]
