"""The short GPU report: 1920 x 1080 frame times of no AA, MSAA 8 and 32, and the frontier
variants of two scenes (their policies from a finished CPU run), with their errors.

Absolute times are quoted only from a GPU; on a CPU the command still runs (the test suite runs
it at a tiny size) and says which device it measured.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

GPU_SCENES = ("checkerboard", "circles")


def _policies(out: Path, scene: str):
    import smoothjax

    path = out / "scenes" / f"{scene}.json"
    if not path.exists():
        return [("gaussian", smoothjax.Policy.preset("gaussian"))]
    with open(path) as f:
        record = json.load(f)
    return [(v["label"], smoothjax.Policy.from_json(v["policy"])) for v in record["ours"]
            if v.get("policy") is not None]


def gpu_report(out: Path, scenes=None, width: int = 1920, height: int = 1080,
               ground_truth_samples: int = 1000) -> int:
    """Time and score the variants; write `out/gpu/report.md` and `report.json`."""
    import jax

    import smoothjax
    from smoothjax.render import l2_error, render, render_planar, time_render
    from smoothjax.scenes import get_scene

    from ._provenance import machine, now

    start = time.perf_counter()
    rows = []
    for name in scenes or GPU_SCENES:
        scene = get_scene(name, width=width, height=height)
        gt = render(scene.fn, width, height, samples=ground_truth_samples, sigma=0.5,
                    seed=1_000_003)
        unsmoothed = smoothjax.unsmoothed(scene.fn)  # no AA, as the CPU benchmark's
        plain = lambda: render_planar(unsmoothed, width, height)  # noqa: E731
        calls = [("no AA", plain)]
        for n in (8, 32):  # vectorised over the samples, as in the CPU report
            msaa = smoothjax.smooth(scene.fn, 0.5, argnums=(0, 1), policy=f"msaa{n}")
            calls.append((f"msaa{n}", lambda f=msaa: render_planar(f, width, height)))
        for label, policy in _policies(out, name):
            smoothed = smoothjax.smooth(scene.fn, 0.5, argnums=(0, 1), policy=policy)
            calls.append((f"ours {label}", lambda f=smoothed: render_planar(f, width, height)))
        for label, call in calls:
            timing = time_render(call, label=label, baseline=plain)
            image = np.stack([np.asarray(p, np.float32) for p in call()], axis=-1)
            rows.append({"scene": name, "variant": label, "ms": timing.median_ms,
                         "relative_time": timing.ratio, "error": l2_error(image, gt)})
            print(f"{name:14s} {label:28s} {timing.median_ms:9.2f} ms {timing.ratio:6.2f}x "
                  f"L2 {rows[-1]['error']:.4f}", flush=True)
    meta = {"date": now(),
            "width": width, "height": height, "seconds": time.perf_counter() - start,
            "platform": jax.devices()[0].platform, **machine()}
    folder = out / "gpu"
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f"# GPU report: {width} x {height} frames", "",
             f"Command: `python -m benchmarks.run --gpu-report`; {meta['date']}; device "
             f"{meta['device']}; JAX {meta['jax_version']}; {meta['seconds']:.0f} s.", "",
             "| scene | variant | ms | time / no AA | L2 error |", "|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {r['variant']} | {r['ms']:.2f} | {r['relative_time']:.2f}x | "
              f"{r['error']:.4f} |" for r in rows]
    for name, text in (("report.md", "\n".join(lines) + "\n"),
                       ("report.json", json.dumps({"meta": meta, "rows": rows}, indent=1))):
        tmp = folder / (name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, folder / name)
    print(f"report: {folder / 'report.md'}")
    return 0
