"""Every access to JAX internals that has changed, or may change, between JAX versions.

The interpreter reads jaxprs: their equations, parameters, sub-jaxprs and source information.
JAX keeps renaming primitives (`pjit` -> `jit`, `closed_call` -> `eval_jaxpr`), merging types
(`Jaxpr` and `ClosedJaxpr` in 0.12) and changing parameters (`scan`'s `ft_in` in 0.11). All of that
is handled here, by feature detection rather than version numbers, so that the rest of the package
only sees the small surface below. Nothing here imports `jax._src`.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.extend.core as jex_core

JAX_VERSION: str = jax.__version__

Literal = jex_core.Literal
DropVar = getattr(jex_core, "DropVar", None)

# Canonical names for primitives that JAX has renamed. Rules are registered under the canonical
# name.
PRIMITIVE_ALIASES: dict[str, str] = {
    "pjit": "jit",
    "closed_call": "eval_jaxpr",
    "core_call": "eval_jaxpr",
    "custom_vjp_call_jaxpr": "custom_vjp_call",
    "checkpoint": "remat2",
    "remat": "remat2",
}


def canonical_name(primitive: Any) -> str:
    """The canonical name of an equation's primitive (aliases resolved)."""
    name = primitive.name
    return PRIMITIVE_ALIASES.get(name, name)


def bind_equation(eqn: Any, args: Any) -> Any:
    """Bind an equation's primitive to new arguments, as `jax.core.eval_jaxpr` does.

    `get_bind_params` turns stored parameters into bind parameters (custom_jvp_call's `subfuns`);
    it returns a dict in current JAX and a `(subfuns, params)` tuple in older releases."""
    bind_params = eqn.primitive.get_bind_params(eqn.params)
    if isinstance(bind_params, tuple):
        subfuns, params = bind_params
        return eqn.primitive.bind(*subfuns, *args, **params)
    return eqn.primitive.bind(*args, **bind_params)


def is_literal(atom: Any) -> bool:
    return isinstance(atom, Literal)


def is_dropvar(atom: Any) -> bool:
    if DropVar is not None:
        return isinstance(atom, DropVar)
    return type(atom).__name__ == "DropVar"


def open_jaxpr(jaxpr_like: Any) -> tuple[Any, list[Any]]:
    """Return `(jaxpr, consts)` for a closed or open jaxpr, on every supported JAX version.

    Before 0.12 a `ClosedJaxpr` wraps an open `Jaxpr` plus `consts`; from 0.12 the two types are one
    class whose `.jaxpr` returns itself. Open sub-jaxprs (for example `remat2`'s) have no consts.
    """
    consts = getattr(jaxpr_like, "consts", None)
    if consts is None:
        consts = getattr(jaxpr_like, "literals", None)
    inner = getattr(jaxpr_like, "jaxpr", jaxpr_like)
    if consts is None:
        return inner, []
    return inner, list(consts)


def jaxpr_invars(jaxpr: Any) -> list[Any]:
    return list(jaxpr.invars)


def jaxpr_constvars(jaxpr: Any) -> list[Any]:
    return list(getattr(jaxpr, "constvars", ()))


_SUBJAXPR_KEYS = ("jaxpr", "call_jaxpr", "fun_jaxpr")


def call_subjaxpr(params: dict[str, Any]) -> Any:
    """The body of a call-like primitive (jit, eval_jaxpr, remat2, custom_jvp_call,
    custom_vjp_call)."""
    for key in _SUBJAXPR_KEYS:
        if key in params:
            return params[key]
    raise KeyError(f"no sub-jaxpr among the parameters {sorted(params)}")


def custom_call_nconsts(params: dict[str, Any]) -> int:
    return int(params.get("num_consts", 0))


def scan_groups(params: dict[str, Any], num_operands: int) -> tuple[int, int, int]:
    """(num_consts, num_carry, num_xs) of a scan equation.

    JAX <= 0.10 stores `num_consts` / `num_carry`; 0.11+ stores `FlatTree`s `ft_in` / `ft_out`.
    """
    if "num_consts" in params and "num_carry" in params:
        num_consts = int(params["num_consts"])
        num_carry = int(params["num_carry"])
        return num_consts, num_carry, num_operands - num_consts - num_carry
    ft_in = params["ft_in"]
    groups = [len(list(group)) for group in ft_in.unpack()]
    if len(groups) != 3:
        raise NotImplementedError(f"unexpected scan parameter layout: {groups}")
    consts, carry, xs = groups
    if consts + carry + xs != num_operands:
        # FlatTree groups count pytree leaves; these are the operands one to one.
        raise NotImplementedError(
            f"scan groups {groups} do not add up to the {num_operands} operands"
        )
    return consts, carry, xs


def while_groups(params: dict[str, Any]) -> tuple[int, int]:
    return int(params["cond_nconsts"]), int(params["body_nconsts"])


def cond_branches(params: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(params["branches"])


_JAX_DIR = os.path.dirname(jax.__file__)
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def user_source(eqn: Any) -> str:
    """`file:line (function)` of the innermost user frame that created an equation.

    Frames inside JAX or inside smoothjax's transform (its private `_*` modules) are skipped;
    smoothjax's scenes are user code. '<unknown>' when there is none.
    """
    traceback = getattr(getattr(eqn, "source_info", None), "traceback", None)
    frames = getattr(traceback, "frames", None) or ()
    for frame in frames:
        path = os.path.abspath(frame.file_name)
        if path.startswith(_JAX_DIR):
            continue
        if path.startswith(_PACKAGE_DIR) and os.path.relpath(path, _PACKAGE_DIR).startswith("_"):
            continue
        if os.sep + "jaxlib" + os.sep in path or "<frozen" in path:
            continue
        return f"{path}:{frame.line_num} ({frame.function_name})"
    return "<unknown>"


def user_source_short(eqn: Any) -> str:
    """Like `user_source`, with the path shortened to its last two components."""
    text = user_source(eqn)
    if text == "<unknown>":
        return text
    path, _, rest = text.partition(":")
    short = os.sep.join(path.split(os.sep)[-2:])
    return f"{short}:{rest}"


def shard_map(fun, mesh, in_specs, out_specs):
    """`jax.shard_map` (JAX >= 0.7) or `jax.experimental.shard_map.shard_map` before it, with
    the replication checks off: the smoothed program mixes values that vary over the population
    (they depend on the genome) with values that do not, inside conditionals."""
    if hasattr(jax, "shard_map"):
        try:
            return jax.shard_map(
                fun, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False
            )
        except TypeError:  # pragma: no cover - older keyword
            return jax.shard_map(
                fun, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_rep=False
            )
    from jax.experimental.shard_map import shard_map as legacy  # pragma: no cover

    return legacy(fun, mesh, in_specs, out_specs, check_rep=False)
