"""Denoised variants for the benchmark's frontier (D11, `original-system.md` 9.2 fine-tuning).

The original adds, for every frontier individual that contains a Monte Carlo node (MSAA
included), four denoised variants with h in {5, 10, 15, 20}, each measured by the full-frame path
(render plus denoise), and recomputes the frontier. A caller does:

```python
if contains_monte_carlo(policy):
    call = lambda: render_planar(smoothed_fn, 480, 320)          # the variant's frame
    for v in denoised_variants(call, reference=gt, baseline=lambda: render_planar(fn, 480, 320)):
        frontier_candidates.append((v.timing.median_s, v.error, ("denoise", v.h)))
```

and re-runs its Pareto selection on the enlarged set. The training-point error cannot score a
denoised variant (denoising needs the whole frame), so its error is the full-image `l2_error`
against the ground-truth render: compare it with the other variants' full-image errors.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np

from smoothjax import FAMILIES, Policy
from smoothjax.render import Timing, l2_error, time_render

from ._denoise import denoise

#: The original's fine-tuning strengths on the finest level.
DENOISE_HS: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0)


@dataclasses.dataclass(frozen=True)
class DenoisedVariant:
    """One denoised variant.

    - `h`: the finest-level strength (byte scale); `image`: the denoised (H, W, 3) float32 image.
    - `timing`: the render + denoise `Timing` (median of >= 5 runs, D13), or None when the
      variant was not timed (its error was not below `time_below`).
    - `error`: `l2_error(image, reference)` when a reference was given, else None.

    !!! Example
        ```python
        best = min(denoised_variants(call, reference=gt), key=lambda d: d.error)
        best.h, best.error, best.timing.ratio
        ```
    """

    h: float
    image: np.ndarray
    timing: Timing | None
    error: float | None


def contains_monte_carlo(policy: Policy | str | None) -> bool:
    """Whether a variant qualifies for denoised variants: some node uses the `mc` family
    (a uniform `mc` policy is MSAA).

    **Arguments:**

    - `policy`: a `Policy` or preset name (None is the default gaussian policy).

    **Returns:** True when any node's family is `mc`.

    !!! Example
        ```python
        contains_monte_carlo("msaa8"), contains_monte_carlo("gaussian")  # True, False
        ```
    """
    if policy is None:
        return False
    if isinstance(policy, str):
        policy = Policy.preset(policy)
    mc = FAMILIES.index("mc")
    if policy.is_uniform:
        return policy.uniform_gene[0] == mc
    if not policy.is_static:
        raise ValueError("a dynamic policy has no fixed families")
    return bool(np.any(np.asarray(policy.genome)[..., 0] == mc))


def _as_image(frame: Any) -> Any:
    if isinstance(frame, (tuple, list)):
        return jnp.stack([jnp.asarray(p) for p in frame], axis=-1)
    return jnp.asarray(frame)


def denoised_variant(render_call: Callable[[], Any], h: float, *, search_radius: int = 10,
                     coarse_h: float = 10.0, levels: int = 3, runs: int = 5,
                     baseline: Callable[[], Any] | None = None, reference: Any = None,
                     label: str | None = None, time_below: float | None = None) -> DenoisedVariant:
    """Denoise a variant's frame and time the whole path (render + denoise) with `time_render`.

    **Arguments:**

    - `render_call`: a zero-argument function rendering the variant's frame: `(r, g, b)` planes
      (`render_planar`) or an (H, W, 3) array. It is called on every timed run.
    - `h`: the finest-level strength (byte scale, e.g. one of `DENOISE_HS`).
    - `search_radius`, `coarse_h`, `levels`: as for `denoise`.
    - `runs`: timed runs (>= 5); `baseline`: the no-AA render, timed alternately (D13).
    - `reference`: the ground-truth image, to fill `error`; `label`: the timing's label.
    - `time_below`: time the variant only when its error is below this (for a frontier, the
      undenoised variant's error: render + denoise costs more than the render alone, so a
      variant no more accurate than its input is dominated by it and need not be timed).
      Needs `reference`.

    **Returns:** a `DenoisedVariant`.

    !!! Example
        ```python
        v = denoised_variant(lambda: render_planar(smoothed, 480, 320), 10.0, reference=gt)
        v.timing.median_ms, v.error
        ```
    """
    if time_below is not None and reference is None:
        raise ValueError("time_below compares the variant's error: pass the reference image too")
    h32 = jnp.float32(h)

    def call() -> Any:
        return denoise(_as_image(render_call()), h32, search_radius=search_radius,
                       coarse_h=jnp.float32(coarse_h), levels=levels)

    image = np.asarray(call(), np.float32)
    error = l2_error(image, reference) if reference is not None else None
    timing = None
    if time_below is None or error < time_below:
        timing = time_render(call, label=label or f"denoise h={h:g}", runs=runs, baseline=baseline)
    return DenoisedVariant(float(h), image, timing, error)


def denoised_variants(render_call: Callable[[], Any], hs: Sequence[float] = DENOISE_HS,
                      **kwargs: Any) -> list[DenoisedVariant]:
    """`denoised_variant` for every strength in `hs` (default the original's 5, 10, 15, 20);
    `h` is traced, so one compile serves them all.

    **Arguments:**

    - `render_call`: as for `denoised_variant`; `hs`: the strengths.
    - `kwargs`: passed to `denoised_variant`.

    **Returns:** a list of `DenoisedVariant`, one per h.

    !!! Example
        ```python
        variants = denoised_variants(lambda: render_planar(fn, 480, 320, samples=4, sigma=0.5),
                                     reference=gt)
        ```
    """
    return [denoised_variant(render_call, h, **kwargs) for h in hs]


__all__ = ["DENOISE_HS", "DenoisedVariant", "contains_monte_carlo", "denoised_variant",
           "denoised_variants"]
