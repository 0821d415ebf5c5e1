"""Timing of whole-frame jitted renders (decision D13).

Every figure is the median of at least 5 runs after a warm-up (which also compiles), each run
ended by `jax.block_until_ready`, with the minimum and maximum, and is reported beside the
no-antialiasing render of the same scene timed in the same session (the two are run
alternately, so drift on a noisy machine affects both). The device, the JAX version and the XLA
flags are recorded with each figure.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import statistics
import time
from typing import Any, Callable

import jax


@dataclasses.dataclass(frozen=True)
class Timing:
    """One timed render.

    - `label`: what was timed; `runs`: the per-run wall times in seconds.
    - `median_s`, `min_s`, `max_s`: over `runs`; `first_call_s`: the warm-up call (compile + run).
    - `cpu_per_wall`: process CPU time over wall time in the timed runs (about 2 when both cores
      worked, 1 for one).
    - `baseline_label`, `baseline_median_s`, `ratio`: the no-AA render timed in the same run and
      median / baseline median (None without a baseline).
    - `device`, `jax_version`, `xla_flags`, `host`: where it ran.

    !!! Example
        ```python
        tm = time_render(lambda: render_planar(fn, 480, 320), label="no AA")
        tm.median_ms, tm.min_s, tm.as_dict()["jax_version"]
        ```
    """

    label: str
    runs: tuple[float, ...]
    median_s: float
    min_s: float
    max_s: float
    first_call_s: float
    cpu_per_wall: float
    baseline_label: str | None
    baseline_median_s: float | None
    baseline_runs: tuple[float, ...] | None
    ratio: float | None
    device: str
    jax_version: str
    xla_flags: str
    host: str

    @property
    def median_ms(self) -> float:
        return 1e3 * self.median_s

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        d = dataclasses.asdict(self)
        d["runs"] = list(self.runs)
        d["baseline_runs"] = list(self.baseline_runs) if self.baseline_runs is not None else None
        return d


def environment() -> dict[str, str]:
    """The device, JAX version, XLA flags and host the timings ran on.

    !!! Example
        ```python
        environment()["device"]  # 'cpu: TFRT_CPU_0 (2 cpus)'
        ```
    """
    dev = jax.devices()[0]
    return {
        "device": (f"{dev.platform}: {dev.device_kind} x{len(jax.devices())} "
                   f"({os.cpu_count()} cpus)"),
        "jax_version": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "host": platform.node(),
    }


def _once(call: Callable[[], Any]) -> tuple[float, float]:
    c0 = time.process_time()
    t0 = time.perf_counter()
    jax.block_until_ready(call())
    return time.perf_counter() - t0, time.process_time() - c0


def time_render(call: Callable[[], Any], *, label: str = "render", runs: int = 5,
                warmup: int = 1, baseline: Callable[[], Any] | None = None,
                baseline_label: str = "no AA", min_seconds: float = 0.0,
                max_runs: int = 40) -> Timing:
    """Time a whole-frame render.

    **Arguments:**

    - `call`: a zero-argument function that renders one frame and returns jax arrays (for
      example `lambda: render_planar(scene.fn, 480, 320)`); it should be jitted inside.
    - `label`: a name for the figure.
    - `runs`: timed runs (at least 5); `warmup`: untimed calls first (the first compiles; 0
      only for a `call` already made, whose compilation is done: its `first_call_s` is then 0).
    - `baseline`: the no-antialiasing render of the same scene, timed alternately with `call`.
    - `min_seconds`, `max_runs`: more runs for a quick render: timing goes on past `runs` until
      the timed runs of `call` add up to `min_seconds` (or `max_runs` are done).

    **Returns:** a `Timing`.

    !!! Example
        ```python
        tm = time_render(lambda: render_planar(fn, 480, 320, samples=8, sigma=0.5),
                         label="msaa8", baseline=lambda: render_planar(fn, 480, 320))
        tm.median_ms, tm.ratio
        ```
    """
    if runs < 5:
        raise ValueError(f"runs must be at least 5 (D13), got {runs}")
    if warmup < 0:
        raise ValueError(f"warmup must be non-negative, got {warmup}")
    first = _once(call)[0] if warmup else 0.0
    for _ in range(warmup - 1):
        _once(call)
    if baseline is not None:
        for _ in range(max(warmup, 1)):
            _once(baseline)
    times, cpus, base = [], [], []
    while len(times) < runs or (sum(times) < min_seconds and len(times) < max_runs):
        w, c = _once(call)
        times.append(w)
        cpus.append(c)
        if baseline is not None:
            base.append(_once(baseline)[0])
    med = statistics.median(times)
    bmed = statistics.median(base) if base else None
    env = environment()
    return Timing(
        label=label,
        runs=tuple(times),
        median_s=med,
        min_s=min(times),
        max_s=max(times),
        first_call_s=first,
        cpu_per_wall=sum(cpus) / max(sum(times), 1e-12),
        baseline_label=baseline_label if baseline is not None else None,
        baseline_median_s=bmed,
        baseline_runs=tuple(base) if base else None,
        ratio=(med / bmed) if bmed else None,
        **env,
    )


__all__ = ["Timing", "environment", "time_render"]
