"""Command-line reports for the benchmark scenes.

    python -m smoothjax.render.report timing   [--scenes NAME ...] [--samples 1000] [--json FILE]
    python -m smoothjax.render.report fidelity [--full]
    python -m smoothjax.render.report images   [--out out/scenes] [--scenes NAME ...]
    python -m smoothjax.render.report smoothed [--policy gaussian] [--size 96 64]

`timing` times, at 480 x 320 on this machine, the no-AA render (median of 5 after a warm-up, with
min and max), MSAA 8 (median of 5, alternating with no-AA, ratio) and one run of the
1000-sample ground truth (after a compile-only warm-up: the sample count is a traced argument),
and stores each ground truth in the cache. `fidelity` prints our scenes against the paper's
renders. `images` writes PNG previews (no AA, MSAA 8, ground truth from the cache) and one
paper-style grid per scene. `smoothed` renders every scene through the smoothing transform at
a small size and prints its error beside the no-AA error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from ..scenes import get_scene, list_scenes
from ._exr import write_exr
from ._frame import render_planar
from ._images import comparison_panels, image_grid, save_png
from ._renderers import (
    GROUND_TRUTH_SAMPLES,
    GROUND_TRUTH_SEED,
    MSAA_SEED,
    SIGMA_PX,
    ground_truth_path,
    render_ground_truth,
    render_msaa,
    render_plain,
)
from ._timing import environment, time_render


def _timing(args) -> int:
    names = args.scenes or list_scenes()
    env = environment()
    print(f"# device {env['device']}, jax {env['jax_version']}, XLA_FLAGS={env['xla_flags']!r}, "
          f"480 x 320, t = 0")
    print(f"| scene | no AA ms (median [min, max], cpu/wall) | MSAA 8 ms (ratio) | "
          f"{args.samples}-sample ground truth s (cpu/wall) | under 60 s |")
    print("|---|---|---|---|---|")
    rows = []
    for name in names:
        scene = get_scene(name)
        fn = scene.fn
        plain = time_render(lambda: render_planar(fn, 480, 320), label=f"{name} no AA", runs=5)
        msaa = time_render(lambda: render_planar(fn, 480, 320, samples=8, sigma=SIGMA_PX,
                                                 seed=MSAA_SEED),
                           label=f"{name} MSAA 8", runs=5,
                           baseline=lambda: render_planar(fn, 480, 320))
        # compile the ground-truth program with a short run (the sample count is traced)
        jax.block_until_ready(render_planar(fn, 480, 320, samples=1, sigma=SIGMA_PX,
                                            seed=GROUND_TRUTH_SEED))
        c0, t0 = time.process_time(), time.perf_counter()
        planes = jax.block_until_ready(render_planar(fn, 480, 320, samples=args.samples,
                                                     sigma=SIGMA_PX, seed=GROUND_TRUTH_SEED))
        gt_s = time.perf_counter() - t0
        gt_cpu = (time.process_time() - c0) / gt_s
        image = np.stack([np.asarray(p, np.float32) for p in planes], axis=-1)
        write_exr(ground_truth_path(scene, samples=args.samples), image, header={
            "smoothjax_scene": name, "smoothjax_samples": int(args.samples),
            "smoothjax_seed": int(GROUND_TRUTH_SEED), "smoothjax_time": 0.0,
            "smoothjax_sigma_px": float(SIGMA_PX)})
        row = dict(scene=name, no_aa=plain.as_dict(), msaa8=msaa.as_dict(), ground_truth_s=gt_s,
                   ground_truth_cpu_per_wall=gt_cpu, samples=args.samples)
        rows.append(row)
        print(f"| {name} | {plain.median_ms:.1f} "
              f"[{1e3 * plain.min_s:.1f}, {1e3 * plain.max_s:.1f}], "
              f"{plain.cpu_per_wall:.2f} | {msaa.median_ms:.1f} ({msaa.ratio:.1f}x) | "
              f"{gt_s:.1f} ({gt_cpu:.2f}) | {'yes' if gt_s < 60 else 'no'} |", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(dict(environment=env, rows=rows), indent=1))
    return 0


def _fidelity(args) -> int:
    from ._fidelity import ground_truth_fidelity, no_aa_fidelity
    from ..scenes import SHADER_NAMES

    from ._metrics import l2_error

    paper = dict(bricks=0.116, checkerboard=0.164, circles=0.148, color_circles=0.067,
                 fire=0.129, sin_quadratic=0.128, zigzag=0.118)  # original-renders/README.md
    extra = " no-AA L2 vs our ground truth (paper's) |" if args.full else ""
    print("| shader | no AA f32, all px | no AA f32, excluded (%) | no AA f64, all | "
          f"no AA f64, w/o discontinuities | ground truth | noise floor |{extra}")
    print("|---|---|---|---|---|---|---|" + ("---|" if args.full else ""))
    for shader in SHADER_NAMES:
        r = no_aa_fidelity(shader)
        g = ground_truth_fidelity(shader, n_pixels=None if args.full else 3000)
        col = ""
        if args.full:
            scene = get_scene(shader)
            err = l2_error(render_plain(scene), render_ground_truth(scene))
            col = f" {err:.3f} ({paper[shader]:.3f}) |"
        print(f"| {shader} | {r['rmse_all']:.5f} | {r['rmse_excluded']:.5f} "
              f"({100 * r['excluded_fraction']:.2f}%) | {r['rmse64_all']:.5f} | "
              f"{r['rmse64_excluded']:.5f} | {g['rmse']:.5f} | {g['floor']:.5f} |{col}", flush=True)
    where = "the whole frame" if args.full else "3000 random pixels"
    print(f"(ground truth: our {GROUND_TRUTH_SAMPLES}-sample estimate vs the paper's over {where}; "
          "noise floor: ours vs ours with an independent jitter stream)")
    return 0


def _images(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.scenes or list_scenes():
        scene = get_scene(name)
        plain = render_plain(scene)
        msaa = render_msaa(scene, 8)
        gt = render_ground_truth(scene, samples=args.samples)
        save_png(out / f"{name}_f.png", plain)
        save_png(out / f"{name}_msaa8.png", msaa)
        save_png(out / f"{name}_ground.png", gt)
        panels = comparison_panels(gt, [("no AA", plain, None), ("MSAA 8", msaa, None)])
        image_grid(out / f"{name}_grid.png", panels, title=name)
        print(f"wrote {out / name}_*.png", flush=True)
    return 0


def _smoothed(args) -> int:
    import jax.numpy as jnp

    import smoothjax

    from ._metrics import l2_error
    from ._renderers import render_smoothed

    w, h = args.size
    print(f"# {w} x {h}, t = 0, policy {args.policy!r}, ground truth {args.samples} samples")
    print("| scene | nodes | no-AA L2 | smoothed L2 | smoothed max value | trace+compile+run s |")
    print("|---|---|---|---|---|---|")
    for name in args.scenes or list_scenes():
        scene = get_scene(name, width=w, height=h)
        probe = jnp.zeros((4,), jnp.float32)
        n_nodes = len(smoothjax.nodes(scene.fn, probe, probe, 0.0, sigma=SIGMA_PX, argnums=(0, 1)))
        t0 = time.perf_counter()
        sm = render_smoothed(scene, args.policy)
        secs = time.perf_counter() - t0
        gt = render_ground_truth(scene, samples=args.samples, cache=False)
        print(f"| {name} | {n_nodes} | {l2_error(render_plain(scene), gt):.3f} | "
              f"{l2_error(sm, gt):.3f} | {np.nanmax(sm):.3g} | {secs:.1f} |", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point: see the module docstring.

    !!! Example
        ```python
        main(["timing", "--scenes", "zigzag"])
        ```
    """
    parser = argparse.ArgumentParser(prog="python -m smoothjax.render.report")
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("timing", help="time no-AA, MSAA 8 and the ground truth of each scene")
    t.add_argument("--scenes", nargs="*")
    t.add_argument("--samples", type=int, default=GROUND_TRUTH_SAMPLES)
    t.add_argument("--json")
    f = sub.add_parser("fidelity", help="our base shaders against the paper's renders")
    f.add_argument("--full", action="store_true", help="whole-frame ground truths (slow)")
    i = sub.add_parser("images", help="PNG previews and comparison grids")
    i.add_argument("--out", default="out/scenes")
    i.add_argument("--scenes", nargs="*")
    i.add_argument("--samples", type=int, default=GROUND_TRUTH_SAMPLES)
    m = sub.add_parser("smoothed", help="the transform on every scene at a small size")
    m.add_argument("--scenes", nargs="*")
    m.add_argument("--policy", default="gaussian")
    m.add_argument("--size", type=int, nargs=2, default=(96, 64))
    m.add_argument("--samples", type=int, default=512)
    args = parser.parse_args(argv)
    return {"timing": _timing, "fidelity": _fidelity, "images": _images,
            "smoothed": _smoothed}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
