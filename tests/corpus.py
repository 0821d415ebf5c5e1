"""Programs that exercise the primitives the transform supports, including the two probe programs
of the reference material (`shader` and `shader2` in jax-primitives/), rewritten here."""

import jax
import jax.numpy as jnp
from jax import lax


def probe_shader(p, t):
    """The probe of jax-primitives/shader_jaxpr_and_params: sin, floor, %, sign, norm, powers,
    max/min/clip, a dot with a constant vector, where, exp, log, tanh, relu, cond, a static
    fori_loop and comparisons combined with & and |."""
    q = p * 2.0 + jnp.sin(t)
    k = jnp.floor(q)
    m = q % 1.0
    s = jnp.sign(q)
    d = jnp.linalg.norm(m - 0.5)
    a = d**2
    b = jnp.abs(d) ** 0.5
    c = d**2.5
    e = jnp.clip(jnp.maximum(a, 0.1) + jnp.minimum(b, 0.9), 0.0, 1.0)
    n = p / (jnp.linalg.norm(p) + 1e-6)
    lam = jnp.dot(n, jnp.array([0.3, 0.5, 0.8]))
    w = jnp.where(lam > 0.0, lam, 0.0)
    g = jnp.exp(-d) + jnp.log(1.0 + d) + jnp.tanh(d - 0.5) + jax.nn.relu(d - 0.3)
    h = lax.cond(d < 0.25, lambda x: x * 2.0, lambda x: x - 1.0, e)

    def body(i, acc):
        return acc * 0.5 + jnp.sum(k) * 0.01 + i

    loop = lax.fori_loop(0, 3, body, c)
    mask = ((d > 0.2) & (d < 0.8)) | (d >= 0.9) | (d <= 0.05)
    return g + h + w + loop + jnp.sum(s) * 0.1 + jnp.where(mask, 1.0, 0.0) + (d != 0.5) * 0.1


def probe_shader2(x):
    """The probe of shader2: round, clamp, rsqrt, logistic, erf, square, exp2, expm1, log1p, cos,
    ceil, structural ops, stack, a traced-bound while loop and a three-way switch."""
    v = jnp.stack([x, x * 0.5, x + 1.0])
    r = jnp.round(v[0] * 3.0) + lax.clamp(0.0, v[1], 1.0)
    s = lax.rsqrt(v[2] * v[2] + 1.0) + jax.nn.sigmoid(v[0]) + lax.erf(v[1]) + jnp.square(v[2])
    u = jnp.exp2(v[0] * 0.1) + jnp.expm1(v[1] * 0.1) + jnp.log1p(jnp.abs(v[2])) + jnp.cos(x)
    w = jnp.ceil(v[1]) + jnp.concatenate([v[:1], v[1:]])[2] + v.reshape(3, 1)[0, 0]
    n = lax.while_loop(lambda c: c[0] < 3, lambda c: (c[0] + 1, c[1] * 0.9 + 0.1), (0, s))
    z = lax.switch(2, [lambda a: a, lambda a: a * 2.0, lambda a: a + 3.0], u)
    return r + n[1] + z + w


def lighting(x, y):
    """A shader-like function: a lit, textured plane with a specular term."""
    px, py = x * 0.1, y * 0.1
    checker = ((px % 2.0) >= 1.0).astype(x.dtype) * 0.5 + 0.25
    nx, ny = jnp.sin(px) * 0.2, jnp.cos(py) * 0.2
    inv = lax.rsqrt(nx * nx + ny * ny + 1.0)
    ln = jnp.maximum((0.3 * nx + 0.5 * ny + 0.8) * inv, 0.0)
    spec = jnp.maximum(ln * 1.2 - 0.3, 0.0) ** 25
    return checker * ln + spec


PROGRAMS = {
    "affine": lambda x: 3.0 * x - 2.0,
    "trig": lambda x: jnp.sin(x) * jnp.cos(2.0 * x) + jnp.tan(x * 0.1),
    "hyperbolic": lambda x: jnp.sinh(x * 0.3) + jnp.cosh(x * 0.2) + jnp.tanh(x),
    "powers": lambda x: (x**2 + x**3 * 0.1 + jnp.abs(x) ** 0.5 + (x * x + 1.0) ** -1
                         + jnp.sqrt(x * x + 2.0)),
    "steps": lambda x: jnp.floor(x) + jnp.ceil(x * 0.5) + jnp.round(x) + jnp.sign(x - 0.1),
    "remainders": lambda x: x % 1.5 + lax.rem(x, 2.0) + (x - jnp.floor(x)),
    "minmax": lambda x: jnp.maximum(x, 0.2) + jnp.minimum(x * x, 1.0) + jnp.clip(x, -1.0, 1.0),
    "select": lambda x: jnp.where(x > 0.3, jnp.exp(-x), x * x) + jnp.where(x < 0, 1.0, 2.0),
    "logic": lambda x: jnp.where((x > 0) & (x < 1) | ~(x > -1), 1.0, 0.0),
    "special": lambda x: lax.erf(x) + jax.nn.sigmoid(x) + jnp.log1p(x * x) + jnp.expm1(-x * x),
    "vector": lambda x: jnp.sum(jnp.stack([x, 2.0 * x, x * x]) ** 2) + jnp.max(jnp.stack([x, -x])),
    "lighting": lambda x: lighting(x, x * 0.7 + 3.0),
    "probe_shader": lambda x: probe_shader(jnp.stack([x, x * 0.3, x + 0.2]), x * 0.1),
    "probe_shader2": probe_shader2,
}
