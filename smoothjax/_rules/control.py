"""Calls and control flow, re-expressed through public JAX APIs (never re-bound with hand-built
parameters).

- Calls (`jit`, `eval_jaxpr` / `closed_call`, `remat2`, `custom_jvp_call`, `custom_vjp_call`) are
  interpreted inline; custom derivative rules describe derivatives, not values, so they are
  ignored (the smoothed program is itself differentiable). A `jit` whose name has a rule of its
  own (`remainder`, i.e. `%`; functions decorated with `custom_smooth`) is one node instead.
- `cond` with an exact index becomes `lax.switch` over the smoothed branches; with a random
  (Bernoulli) index every branch runs and the outputs are the mixture.
- `scan` and `while` with exact trip counts run their smoothed bodies through `lax.scan` and
  `lax.while_loop`, after the carry's exact/random types reach a fixed point.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jax import lax

from .. import _compat
from .._errors import UnsupportedPrimitiveError
from .._registry import lookup, register_control
from .._values import Random, is_random, mean_of, var_of
from . import _closed_forms as cf


def _inline(interp, eqn, invals, path, key="call"):
    body = _compat.call_subjaxpr(eqn.params)
    return interp.eval_jaxpr(body, invals, path + (key,))


@register_control("jit")
def _jit(interp, eqn, invals, path):
    name = eqn.params.get("name", "")
    entry = lookup(f"jit:{name}")
    if entry is not None and _named_rule_applies(name, invals):
        return interp.apply_node(entry, eqn, invals, path)
    return _inline(interp, eqn, invals, path, "jit")


def _named_rule_applies(name: str, invals) -> bool:
    if name == "remainder":  # x % c with an exact divisor
        return len(invals) == 2 and is_random(invals[0]) and not is_random(invals[1])
    return True


for _name in ("eval_jaxpr", "remat2", "custom_jvp_call", "custom_vjp_call"):
    register_control(_name)(_inline)


# -- cond ------------------------------------------------------------------------------------------


def _promote(value: Any, like_random: bool) -> Any:
    if like_random and not is_random(value):
        value = jnp.asarray(value)
        return Random(value, jnp.zeros(value.shape, _float_of(value)), dtype=value.dtype)
    return value


def _float_of(value):
    dt = jnp.result_type(value)
    return dt if jnp.issubdtype(dt, jnp.floating) else jnp.result_type(float)


def _strip(value: Any) -> Any:
    """A Random as it may cross a control-flow boundary: mean and variance only."""
    if not is_random(value):
        return value
    return Random(value.mean, value.var, dtype=value.dtype)


@register_control("cond")
def _cond(interp, eqn, invals, path):
    index, *operands = invals
    branches = _compat.cond_branches(eqn.params)
    paths = [path + ("cond", f"b{i}") for i in range(len(branches))]
    if is_random(index):
        return _cond_mixture(interp, eqn, index, operands, branches, paths)
    # Which outputs are random in any branch: a direct run whose results are discarded (unused
    # values are removed from the compiled program).
    kinds = [False] * len(eqn.outvars)
    for branch, bpath in zip(branches, paths):
        outs = interp.eval_jaxpr(branch, operands, bpath)
        kinds = [k or is_random(o) for k, o in zip(kinds, outs)]
    stripped = [_strip(v) for v in operands]

    def make(branch, bpath):
        def run(*ops):
            outs = interp.eval_jaxpr(branch, list(ops), bpath)
            return [_strip(_promote(o, k)) for o, k in zip(outs, kinds)]

        return run

    fns = [make(b, p) for b, p in zip(branches, paths)]
    return list(lax.switch(index, fns, *stripped))


def _cond_mixture(interp, eqn, index, operands, branches, paths):
    if len(branches) != 2:
        raise UnsupportedPrimitiveError(
            f"`cond` / `switch` with {len(branches)} branches chosen by a smoothed value "
            f"(at {interp.source_of(eqn)}): only two-way conditions are supported"
        )
    outs0 = interp.eval_jaxpr(branches[0], operands, paths[0])
    outs1 = interp.eval_jaxpr(branches[1], operands, paths[1])
    p = index.mean
    results = []
    for o0, o1, var in zip(outs0, outs1, eqn.outvars):
        fdt = _float_of(mean_of(o1) if is_random(o1) else mean_of(o0))
        m0 = jnp.asarray(mean_of(o0)).astype(fdt)
        m1 = jnp.asarray(mean_of(o1)).astype(fdt)
        mean, variance = cf.mixture(p.astype(fdt), m0, var_of(o0), m1, var_of(o1))
        results.append(Random(mean, jnp.maximum(variance, 0.0), dtype=var.aval.dtype))
    return results


# -- loops -----------------------------------------------------------------------------------------


def _slice0(value):
    if is_random(value):
        return Random(value.mean[0], value.var[0], dtype=value.dtype)
    return jnp.asarray(value)[0]


def _stable_carry(run_body, carry, extra):
    """Promote exact carries that the body makes random until the kinds stop changing."""
    kinds = [is_random(c) for c in carry]
    for _ in range(len(carry) + 1):
        outs = run_body([_promote(c, k) for c, k in zip(carry, kinds)], extra)
        new = [k or is_random(o) for k, o in zip(kinds, outs[: len(carry)])]
        if new == kinds:
            return kinds
        kinds = new
    return kinds


@register_control("scan")
def _scan(interp, eqn, invals, path):
    params = eqn.params
    n_consts, n_carry, _ = _compat.scan_groups(params, len(invals))
    consts = invals[:n_consts]
    carry = invals[n_consts : n_consts + n_carry]
    xs = invals[n_consts + n_carry :]
    body = params["jaxpr"]
    bpath = path + ("scan",)

    def run_body(carry_vals, x_vals):
        return interp.eval_jaxpr(body, list(consts) + list(carry_vals) + list(x_vals), bpath)

    length = int(params["length"])
    x_probe = [_slice0(x) for x in xs] if length > 0 else []
    kinds = _stable_carry(run_body, carry, x_probe) if length > 0 else [is_random(c) for c in carry]
    init = [_strip(_promote(c, k)) for c, k in zip(carry, kinds)]

    def step(carry_vals, x_vals):
        outs = run_body(carry_vals, x_vals)
        new_carry = [_strip(_promote(o, k)) for o, k in zip(outs[:n_carry], kinds)]
        return new_carry, [_strip(o) for o in outs[n_carry:]]

    final, ys = lax.scan(
        step,
        init,
        [_strip(x) for x in xs],
        length=length,
        reverse=bool(params.get("reverse", False)),
        unroll=params.get("unroll", 1),
    )
    return list(final) + list(ys)


@register_control("while")
def _while(interp, eqn, invals, path):
    n_cond, n_body = _compat.while_groups(eqn.params)
    cond_consts = invals[:n_cond]
    body_consts = invals[n_cond : n_cond + n_body]
    carry = invals[n_cond + n_body :]
    cpath, bpath = path + ("while", "cond"), path + ("while", "body")

    def run_body(carry_vals, _):
        return interp.eval_jaxpr(eqn.params["body_jaxpr"], list(body_consts) + list(carry_vals),
                                 bpath)

    def run_cond(carry_vals):
        (pred,) = interp.eval_jaxpr(eqn.params["cond_jaxpr"],
                                    list(cond_consts) + list(carry_vals), cpath)
        if is_random(pred):
            raise UnsupportedPrimitiveError(
                "a `while` loop whose condition depends on a smoothed value (at "
                f"{interp.source_of(eqn)}): its trip count must be exact"
            )
        return pred

    kinds = _stable_carry(run_body, carry, None)
    init = [_strip(_promote(c, k)) for c, k in zip(carry, kinds)]
    run_cond(init)  # raise early, outside the loop, if the predicate is random

    def body_fn(carry_vals):
        outs = run_body(carry_vals, None)
        return [_strip(_promote(o, k)) for o, k in zip(outs, kinds)]

    return list(lax.while_loop(lambda c: run_cond(c), body_fn, init))
