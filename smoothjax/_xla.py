"""XLA settings that smoothed programs need to run fast on the CPU.

XLA:CPU does not fuse multiple outputs into one loop by default. A smoothed program is a wide
elementwise graph (every node carries a mean and a variance, and most closed forms share
sub-expressions between the two), so without multi-output fusion XLA duplicates each shared
chain into every fusion that consumes it. On checkerboard_ripples (56 nodes, all Gaussian, one
480x320 frame) the 3800-line program became 49723 optimised HLO lines in 177 fusions (4442
lines, 15 fusions with the option), compiled in 9-10 s instead of 2 s and ran in 240-275 ms
instead of 15-22 ms (`python -m benchmarks.probe_compile
checkerboard_ripples gaussian`, with and without the option). Plain supersampling gains less
(about 1.3-1.8x), so the option also changes the comparison with MSAA.

That is jax 0.10.2. With jax 0.12.1 the option still speeds up the analytic programs (the same
frame: 216 -> 26 ms, compile 11 -> 1 s) but slows plain supersampling (msaa8 19-25 -> 47-56 ms,
msaa32 139 -> 203 ms), so the benchmark turns it on only with jax < 0.11 (its
`--multi-output-fusion auto`).

XLA reads its flags once, when JAX creates its first backend, so the option has to be set
before the first JAX computation of the process.

The XLA of jax 0.10 has two code generators for fused loops on the CPU: its fusion emitters
(the default) and the older loop emitters (`LOOP_EMITTERS`, a per-compilation option, so it
can differ from program to program; jax 0.12.1's XLA no longer knows the option). The fusion
emitters are faster on most smoothed programs, but not on checkerboard_bumps: its uniform
Gaussian program ran 2.9x slower than with the loop emitters, and with affine correlations on
every node 1700x (`python -m benchmarks.probe_emitters checkerboard_bumps --stride 10`; they
seem to recompute shared work). The benchmark times both and keeps the loop emitters only
where they win (`benchmarks/_scene.py`).
"""

from __future__ import annotations

import functools
import os
import shlex
import warnings

MULTI_OUTPUT_FUSION = "xla_cpu_use_multi_output_fusion"
_EXTRA = "--xla_backend_extra_options="

#: Compiler options (`jax.jit(..., compiler_options=...)`) that make XLA:CPU use its loop
#: emitters instead of its fusion emitters (see the module docstring).
LOOP_EMITTERS = {"xla_cpu_use_fusion_emitters": False}


def _backends_initialized() -> bool:
    try:  # private, but the only way to know whether XLA_FLAGS can still take effect
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without the module: assume it is too late
        return True
    return bool(getattr(xla_bridge, "_backends", True))  # no such attribute: assume started


def with_multi_output_fusion(flags: str) -> str:
    """`flags` (an XLA_FLAGS string) with multi-output fusion added to its backend options.

    !!! Example
        ```python
        with_multi_output_fusion("--xla_force_host_platform_device_count=4")
        # '--xla_force_host_platform_device_count=4 --xla_backend_extra_options=xla_cpu_use_multi_output_fusion'
        ```
    """
    parts = shlex.split(flags)
    for i, part in enumerate(parts):
        if part.startswith(_EXTRA):
            options = [o for o in part[len(_EXTRA):].split(",") if o]
            if MULTI_OUTPUT_FUSION not in options:
                parts[i] = _EXTRA + ",".join(options + [MULTI_OUTPUT_FUSION])
            return " ".join(parts)
    return " ".join(parts + [_EXTRA + MULTI_OUTPUT_FUSION])


def multi_output_fusion_enabled() -> bool:
    """Whether the process's XLA_FLAGS ask for multi-output fusion (it takes effect only if
    they did so before JAX created its backends)."""
    return MULTI_OUTPUT_FUSION in os.environ.get("XLA_FLAGS", "")


def enable_multi_output_fusion() -> bool:
    """Turn on XLA:CPU's multi-output fusion for this process (the module docstring says what it
    changes). Call it before the first JAX computation;
    it changes the whole process, so smoothjax never calls it on import.

    **Returns:** True if the option is (or already was) in effect; False, with a warning, if
    JAX's backends already exist, so that the option could not take effect.

    !!! Example
        ```python
        import smoothjax
        smoothjax.enable_multi_output_fusion()   # first thing, before any jnp computation
        ```
    """
    if multi_output_fusion_enabled():
        return True
    flags = os.environ.get("XLA_FLAGS", "")
    if _backends_initialized():
        warnings.warn(
            "smoothjax.enable_multi_output_fusion() was called after JAX created its backends, "
            "so XLA will not see it; call it before the first JAX computation, or start Python "
            f"with XLA_FLAGS='{with_multi_output_fusion(flags)}'",
            RuntimeWarning,
            stacklevel=2,
        )
        return False
    os.environ["XLA_FLAGS"] = with_multi_output_fusion(flags)
    return True


def compiler_options_supported(options: dict) -> bool:
    """Whether this JAX's XLA accepts `options` as per-compilation options (an option XLA does
    not know is an error at compile time; a JAX upgrade may drop one).

    !!! Example
        ```python
        compiler_options_supported(LOOP_EMITTERS)  # True with jax 0.10.2; False with 0.12.1
        ```
    """
    return _options_compile(tuple(sorted(options.items())))


@functools.lru_cache(maxsize=None)
def _options_compile(options: tuple) -> bool:
    """`compiler_options_supported`, once per process and options (a test compile each)."""
    import jax

    try:
        jax.jit(lambda x: x + 1, compiler_options=dict(options)).lower(1.0).compile()
    except Exception:  # noqa: BLE001 - XLA reports an unknown option as a runtime error
        return False
    return True
