"""PNG previews and paper-style comparison grids (matplotlib, Agg; no pyplot state).

PNG values are the shader outputs treated as display values, clipped to [0, 1] (NaN as 0) and
quantised as the original does: byte = floor(256 v - 1e-4), no gamma.
"""

from __future__ import annotations

import dataclasses
import io
import os
from typing import Any, Sequence

import numpy as np

from .._files import write_bytes_atomic
from ._metrics import clip01, error_heatmap, l2_error


def to_uint8(image: Any) -> np.ndarray:
    """8-bit RGB from an image: clipped to [0, 1], NaN as 0, byte = floor(256 v - 1e-4); grey
    (H, W) images are replicated to RGB.

    !!! Example
        ```python
        to_uint8(np.ones((2, 2)))[0, 0]  # [255, 255, 255]
        ```
    """
    a = clip01(image).astype(np.float64)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"expected an (H, W, 3) or (H, W) image, got shape {a.shape}")
    return np.clip(np.floor(256.0 * a - 1e-4), 0, 255).astype(np.uint8)


def save_png(path: str | os.PathLike, image: Any) -> str:
    """Write an 8-bit PNG preview (see `to_uint8`), atomically.

    !!! Example
        ```python
        save_png("out/bricks.png", render_plain(get_scene("bricks")))
        ```
    """
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(to_uint8(image), mode="RGB").save(buf, format="PNG")
    write_bytes_atomic(path, buf.getvalue())
    return os.fspath(path)


@dataclasses.dataclass
class Panel:
    """One image of a comparison grid.

    - `title`: e.g. "ours", "MSAA 8".
    - `image`: (H, W, 3) or (H, W).
    - `time_ms`: frame time (shown with its ratio to `baseline_ms` when both are given).
    - `error`: the L2 error against the ground truth; `heatmap`: the (H, W) per-pixel error, drawn
      as an inset with the "hot" colormap on [0, 1].

    !!! Example
        ```python
        Panel("ours", image, time_ms=12.0, error=0.05, baseline_ms=4.0).caption()
        # two lines: "ours" and "12 ms (3.0x), L2 0.050"
        ```
    """

    title: str
    image: Any
    time_ms: float | None = None
    error: float | None = None
    heatmap: Any = None
    baseline_ms: float | None = None

    def caption(self) -> str:
        parts = []
        if self.time_ms is not None:
            t = f"{self.time_ms:.0f} ms" if self.time_ms >= 10 else f"{self.time_ms:.2f} ms"
            if self.baseline_ms:
                t += f" ({self.time_ms / self.baseline_ms:.1f}x)"
            parts.append(t)
        if self.error is not None:
            parts.append(f"L2 {self.error:.3f}")
        return self.title + ("\n" + ", ".join(parts) if parts else "")


def comparison_panels(ground_truth: Any, renders: Sequence[tuple[str, Any, float | None]], *,
                      ground_truth_ms: float | None = None,
                      baseline_ms: float | None = None) -> list[Panel]:
    """The paper's row: the ground truth, then each render with its error and heatmap.

    **Arguments:**

    - `ground_truth`: the reference image.
    - `renders`: `(title, image, time_ms)` for each column, e.g. no AA, ours, Dorn, MSAA.
    - `ground_truth_ms`: its render time, if wanted in the caption.
    - `baseline_ms`: the no-AA time, for the "(2x)" ratios.

    **Returns:** a list of `Panel`.

    !!! Example
        ```python
        panels = comparison_panels(gt, [("no AA", f, 12.0), ("MSAA 8", m, 90.0)], baseline_ms=12.0)
        ```
    """
    panels = [Panel("ground truth", ground_truth, ground_truth_ms)]
    for title, image, ms in renders:
        panels.append(Panel(title, image, ms, l2_error(image, ground_truth),
                            error_heatmap(image, ground_truth), baseline_ms))
    return panels


def image_grid(path: str | os.PathLike, panels: Sequence[Panel] | Sequence[Sequence[Panel]], *,
               title: str | None = None, row_titles: Sequence[str] | None = None,
               panel_width_in: float = 3.2, inset_fraction: float = 0.33, dpi: int = 150) -> str:
    """Draw panels in a grid (one row per scene, as in the paper's Fig. 1 and 5) and save it.

    **Arguments:**

    - `path`: the image file (PNG or anything matplotlib writes), written atomically.
    - `panels`: a list of `Panel` (one row) or a list of rows.
    - `title`: a figure title; `row_titles`: one label per row (e.g. the scene names).
    - `panel_width_in`: panel width in inches; `inset_fraction`: heatmap inset size.
    - `dpi`: resolution.

    **Returns:** the path written.

    !!! Example
        ```python
        image_grid("out/bricks_grid.png", comparison_panels(gt, renders), title="bricks")
        ```
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [list(panels)] if panels and isinstance(panels[0], Panel) else [list(r) for r in panels]
    if not rows or not rows[0]:
        raise ValueError("no panels to draw")
    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    h0, w0 = np.asarray(rows[0][0].image).shape[:2]
    ph = panel_width_in * h0 / w0
    fig = Figure(figsize=(n_cols * panel_width_in, n_rows * (ph + 0.55) + (0.4 if title else 0.0)))
    FigureCanvasAgg(fig)
    for i, row in enumerate(rows):
        for j in range(n_cols):
            ax = fig.add_subplot(n_rows, n_cols, i * n_cols + j + 1)
            ax.set_xticks([])
            ax.set_yticks([])
            if j >= len(row):
                ax.set_axis_off()
                continue
            p = row[j]
            ax.imshow(to_uint8(p.image), interpolation="nearest")
            ax.set_title(p.caption(), fontsize=8)
            if j == 0 and row_titles is not None and i < len(row_titles):
                ax.set_ylabel(row_titles[i], fontsize=9)
            if p.heatmap is not None:
                ins = ax.inset_axes([1.0 - inset_fraction, 0.0, inset_fraction, inset_fraction])
                ins.imshow(np.asarray(p.heatmap), cmap="hot", vmin=0.0, vmax=1.0,
                           interpolation="nearest")
                ins.set_xticks([])
                ins.set_yticks([])
                for s in ins.spines.values():
                    s.set_edgecolor("white")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    buf = io.BytesIO()
    ext = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    fig.savefig(buf, format=ext, dpi=dpi)
    write_bytes_atomic(path, buf.getvalue())
    return os.fspath(path)


__all__ = ["Panel", "comparison_panels", "image_grid", "save_png", "to_uint8"]
