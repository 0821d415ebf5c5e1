"""Binding a program's own primitives inside a smoothed program (Monte Carlo samples, quadrature
points, the unsmoothed parts), with exact substitutes where XLA:CPU would call a scalar library
routine.

`rem` (C's fmod, under `%`, `jnp.remainder` and the scenes' `fract`) is the one such primitive
found so far: XLA:CPU compiles a float remainder to a scalar call to `fmodf` per element
where the divisor is not a constant of the fusion, and multi-output fusion (jax < 0.11) can
make it a parameter: inside a smoothed program every sample then pays the call
(checkerboard's MSAA with 8 samples took 18.2x no AA with the call and 6.4x with the
substitute: `python -m benchmarks.probe_remainder checkerboard msaa2 msaa8 dorn r8`, the same
errors), and so can the program as written (10 of the 21 scenes: `python -m
benchmarks.probe_remainder sin_quadratic_bumps plain`). `smoothjax.unsmoothed(fun)` evaluates
a program through this module without smoothing it, the fair baseline for timing smoothed
programs.

For a divisor c = +-2^k with k >= 0 (fract's 1, a period of 2), x - c trunc(x / c) is fmod
exactly: x / c and c trunc(x / c) are exact scalings by a power of two, and the subtraction is
exact by Sterbenz's lemma (|c trunc(x / c)| lies in [|x| / 2, |x|] unless it is 0). A zero
result takes the sign of x, as fmod's does, |x| < c is returned as it is (XLA:CPU's arithmetic
flushes subnormals to zero), and inf and NaN give NaN: bitwise fmod on every float. Other
divisors keep `rem`.
"""

from __future__ import annotations

import contextlib
import functools
from typing import Any, Iterator, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import _compat


def bind(eqn: Any, args: Sequence[Any]) -> list[Any]:
    """The equation's primitive applied to `args` (a list of its outputs), through the exact
    substitutes of this module where they apply."""
    if _SUBSTITUTING and eqn.primitive is lax.rem_p:
        divisor = _power_of_two_divisor(args)
        if divisor is not None:
            return [exact_fmod(args[0], divisor)]
    elif _SUBSTITUTING and eqn.primitive.name in ("jit", "pjit", "closed_call") and _has_rem(eqn):
        return _eval_inline(eqn, args)
    out = _compat.bind_equation(eqn, args)
    return list(out) if eqn.primitive.multiple_results else [out]


_SUBSTITUTING = True


@contextlib.contextmanager
def library_remainder() -> Iterator[None]:
    """Within the block, programs traced bind `rem` itself (XLA's library call), for probes
    and tests that measure what the substitute changes.

    !!! Example
        ```python
        with library_remainder():
            slow = jax.jit(smoothjax.smooth(fn, 0.5, policy=smoothjax.Policy.preset("msaa8")))
            slow(x)  # traced, and so compiled, inside the block
        ```
    """
    global _SUBSTITUTING
    saved, _SUBSTITUTING = _SUBSTITUTING, False
    try:
        yield
    finally:
        _SUBSTITUTING = saved


@functools.partial(jax.custom_jvp, nondiff_argnums=(1,))
def exact_fmod(x: Any, divisor: float) -> Any:
    """fmod(x, divisor) for a float array `x` and a divisor +-2^k (k >= 0), without the
    library call (see the module docstring for why it is exact). Its derivative in x is 1, as
    `rem`'s (the sign fix of a zero result would otherwise make it 0 there).

    !!! Example
        ```python
        exact_fmod(jnp.array([-2.5, 3.25, 4.0]), 1.0)  # [-0.5, 0.25, 0.0]
        ```
    """
    x = jnp.asarray(x)
    c = np.asarray(abs(float(divisor)), x.dtype)
    r = x - c * jnp.trunc(x / c)
    r = jnp.where(r == 0, x * np.asarray(0, x.dtype), r)  # fmod's zero has x's sign
    # |x| < c is its own remainder (also where XLA:CPU would flush a subnormal x to zero).
    return jnp.where(jnp.abs(x) < c, x, r)


@exact_fmod.defjvp
def _exact_fmod_jvp(divisor, primals, tangents):
    (x,), (dx,) = primals, tangents
    return exact_fmod(x, divisor), dx


def _power_of_two_divisor(args: Sequence[Any]) -> float | None:
    """The divisor of `rem(x, y)` when x is a float and y a known scalar +-2^k, k >= 0."""
    if len(args) != 2 or not jnp.issubdtype(jnp.result_type(args[0]), jnp.floating):
        return None
    y = args[1]
    if isinstance(y, jax.core.Tracer):
        return None
    value = np.asarray(y)
    if value.size != 1 or not np.issubdtype(value.dtype, np.floating):
        return None
    c = abs(float(value.reshape(())))
    if not np.isfinite(c) or c < 1.0:
        return None
    mantissa, _ = np.frexp(c)
    return float(value.reshape(())) if mantissa == 0.5 else None


def _has_rem(eqn: Any) -> bool:
    """Whether a call's body (not nested calls) contains `rem`: only such calls are opened."""
    jaxpr, _ = _compat.open_jaxpr(_compat.call_subjaxpr(eqn.params))
    return any(inner.primitive is lax.rem_p for inner in jaxpr.eqns)


def _eval_inline(eqn: Any, args: Sequence[Any]) -> list[Any]:
    """A call evaluated equation by equation through `bind`, so that a divisor passed to it as
    an argument (`jnp.remainder(x, 1.0)`) is known where its `rem` is bound. XLA inlines calls,
    so the compiled program is the same but for the substitutes."""
    jaxpr, consts = _compat.open_jaxpr(_compat.call_subjaxpr(eqn.params))
    return eval_jaxpr(jaxpr, consts, args)


def eval_jaxpr(jaxpr: Any, consts: Sequence[Any], args: Sequence[Any]) -> list[Any]:
    """The outputs of an open `jaxpr` on `consts` and `args`, every equation bound through
    `bind`. An equation whose inputs are all known is evaluated at trace time, so that a known
    value (the divisor's dtype conversion in `jnp.remainder`) stays known for the `rem` after
    it."""
    env: dict[Any, Any] = {}

    def read(atom):
        return atom.val if _compat.is_literal(atom) else env[atom]

    env.update(zip(_compat.jaxpr_constvars(jaxpr), consts))
    env.update(zip(_compat.jaxpr_invars(jaxpr), args, strict=True))
    for inner in jaxpr.eqns:
        inputs = [read(atom) for atom in inner.invars]
        if any(isinstance(v, jax.core.Tracer) for v in inputs):
            outs = bind(inner, inputs)
        else:
            with jax.ensure_compile_time_eval():
                outs = bind(inner, inputs)
        for var, val in zip(inner.outvars, outs, strict=True):
            if not _compat.is_dropvar(var):
                env[var] = val
    return [read(atom) for atom in jaxpr.outvars]
