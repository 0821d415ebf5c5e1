"""Command-line reports for the quality improvements (every figure of their report comes from
here).

    python -m smoothjax.quality.report variance [--scene checkerboard] [--policy gaussian]
                                                [--points 2000] [--start 1.0] [--groups auto]
                                                [--max-groups 8] [--max-steps 300]
    python -m smoothjax.quality.report denoise  [--size 480 320] [--radius 10]
    python -m smoothjax.quality.report variants [--scene checkerboard] [--size 240 160]
                                                [--msaa 2] [--radius 10]

`variance` fits the D10 factors of a scene variant on the first `--points` of the scene's 5000
training points (optionally starting from every std factor at `--start`) and prints the
training error before and after on those points and on the remaining (held-out) ones, with
the factors, the steps and the wall time. `denoise` prints the RMSE of the D11 denoiser and of
plain NLM and scikit-image's NLM on the noisy synthetic test images of the tests, and the
denoiser's run time at `--size` (median of 5, D13). `variants` renders MSAA-n of a scene at a
reduced size, denoises it with h in {5, 10, 15, 20} and prints each variant's full-image error
against a 256-sample ground truth, with its render + denoise time beside MSAA-n's and no AA's.
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import smoothjax
from smoothjax.render import (
    environment,
    l2_error,
    render_planar,
    render_points,
    time_render,
    training_error,
    training_set,
)
from smoothjax.scenes import get_scene

from ._denoise import denoise, nl_means
from ._variance import adjust_variance, per_node_policy
from ._variants import DENOISE_HS, denoised_variants


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


def _variance(args) -> int:
    scene = get_scene(args.scene)
    ts = training_set(scene)
    n = int(args.points)
    fit, held = slice(0, n), slice(n, None)
    x, y, t = (jnp.asarray(a) for a in (ts.x, ts.y, ts.t))
    node_list = smoothjax.nodes(scene.fn, x[:n], y[:n], t[:n], sigma=0.5, argnums=(0, 1))
    policy = per_node_policy(args.policy, node_list)
    if args.start != 1.0:
        policy = policy.with_std_scale(np.full(len(node_list), args.start, np.float32))
    adjusted, info = adjust_variance(scene.fn, policy, x[fit], y[fit], t[fit],
                                     ts.ground_truth[fit], groups=args.groups,
                                     max_groups=args.max_groups, max_steps=args.max_steps,
                                     nodes=node_list)

    def errors(p):
        est = render_points(smoothjax.smooth(scene.fn, 0.5, argnums=(0, 1), policy=p), ts.x,
                            ts.y, ts.t)
        return (training_error(est[fit], ts.ground_truth[fit]),
                training_error(est[held], ts.ground_truth[held]) if n < len(ts.x) else float("nan"))

    (fb, hb), (fa, ha) = errors(policy), errors(adjusted)
    noaa = training_error(render_points(scene.fn, ts.x, ts.y, ts.t), ts.ground_truth)
    print(f"# {environment()['device']}; scene {scene.name}, policy {args.policy}, start factor "
          f"{args.start}, {len(node_list)} nodes, groups {info.grouping} ({len(info.groups)})")
    print(f"no-AA training error (5000 points): {noaa:.4f}")
    print(f"fit points ({n}): {fb:.4f} -> {fa:.4f} (solver's own: {info.error_before:.4f} -> "
          f"{info.error_after:.4f})")
    print(f"held-out points ({len(ts.x) - n}): {hb:.4f} -> {ha:.4f}")
    print(f"steps {info.num_steps}, converged {info.converged}, {info.seconds:.1f} s "
          f"(compile included)")
    for g, f in zip(info.groups, info.factors):
        prims = sorted({node_list[i].primitive for i in g})
        print(f"  factor {f:8.4f}  nodes {list(g)}  ({', '.join(prims)})")
    return 0


def _test_images():
    h, w = 64, 96
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.where(((xx // 16) + (yy // 16)) % 2 == 0, 0.25, 0.75)
    clean = np.stack([base, 0.5 + 0.3 * np.sin(xx / 9.0) * (yy > 32), base * (xx / w)], -1)
    clean = clean.astype(np.float32)
    noisy = (clean + np.random.default_rng(0).normal(0, 0.1, clean.shape)).astype(np.float32)
    h, w = 96, 128
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    step = 0.5 + 0.6 * np.where(xx < w / 2, -0.5, 0.5)
    ramp = 0.3 + 0.4 * (yy / h)
    sclean = np.stack([step, ramp, 0.5 * step + 0.25 * ramp], -1).astype(np.float32)
    snoisy = np.clip(sclean + np.random.default_rng(0).normal(0, 0.1, sclean.shape), 0, 1)
    dist = np.abs(xx - w / 2 + 0.5)
    return (clean, noisy), (sclean, snoisy.astype(np.float32), dist < 3, dist > 16)


def _denoise(args) -> int:
    from skimage.restoration import denoise_nl_means

    (clean, noisy), (sclean, snoisy, band, flat) = _test_images()
    print(f"# {environment()['device']}")
    print(f"checker/sine image 64x96, noise 0.1: noisy RMSE {_rmse(noisy, clean):.4f}")
    sk = denoise_nl_means(noisy, patch_size=5, patch_distance=5, h=0.1, fast_mode=True,
                          channel_axis=-1)
    ours = np.asarray(nl_means(noisy, 0.125, search_radius=5))
    print(f"  single-level NLM r=5: ours (h=0.125) {_rmse(ours, clean):.4f}, scikit-image fast "
          f"(h=0.1) {_rmse(sk, clean):.4f}, ours vs scikit-image {_rmse(ours, sk):.4f}")
    for hh in DENOISE_HS:
        out = np.asarray(denoise(np.clip(noisy, 0, 1), hh, search_radius=args.radius))
        print(f"  pyramid h={hh:g} (coarse 10): {_rmse(out, clean):.4f}")
    print(f"step image 96x128 (contrast 0.6), noise 0.1: noisy RMSE {_rmse(snoisy, sclean):.4f},"
          f" flat {_rmse(snoisy[flat], sclean[flat]):.4f}, edge band "
          f"{_rmse(snoisy[band], sclean[band]):.4f}")
    cases = [(f"pyramid h={hh:g} coarse_h={ch:g}", lambda hh=hh, ch=ch: denoise(
        snoisy, hh, coarse_h=ch, search_radius=args.radius)) for hh in (10.0, 20.0)
        for ch in (10.0, 3.0)]
    cases.append(("single-level NLM h=0.1", lambda: nl_means(snoisy, 0.1,
                                                             search_radius=args.radius)))
    for label, run in cases:
        out = np.asarray(run())
        print(f"  {label}: all {_rmse(out, sclean):.4f}, flat {_rmse(out[flat], sclean[flat]):.4f}"
              f", edge band {_rmse(out[band], sclean[band]):.4f}")
    w, h = args.size
    img = jnp.asarray(np.random.default_rng(5).random((h, w, 3)).astype(np.float32))
    for radius in sorted({5, args.radius}):
        tm = time_render(lambda r=radius: denoise(img, 10.0, search_radius=r), runs=5,
                         label=f"denoise r={radius}")
        print(f"denoise {w}x{h}, radius {radius}: median {tm.median_ms:.0f} ms "
              f"[{1e3 * tm.min_s:.0f}, {1e3 * tm.max_s:.0f}], first call {tm.first_call_s:.1f} s,"
              f" cpu/wall {tm.cpu_per_wall:.2f}")
    return 0


def _variants(args) -> int:
    w, h = args.size
    scene = get_scene(args.scene, width=w, height=h)
    fn = scene.fn
    gt = np.stack([np.asarray(p) for p in render_planar(fn, w, h, samples=256, sigma=0.5,
                                                        seed=7)], -1)
    msaa = lambda: render_planar(fn, w, h, samples=args.msaa, sigma=0.5)
    plain = lambda: render_planar(fn, w, h)
    base = time_render(msaa, label=f"msaa{args.msaa}", runs=5, baseline=plain)
    err = l2_error(np.stack([np.asarray(p) for p in msaa()], -1), gt)
    print(f"# {environment()['device']}; {scene.name} {w}x{h}, 256-sample ground truth")
    print(f"MSAA {args.msaa}: error {err:.4f}, {base.median_ms:.1f} ms (x{base.ratio:.2f} no AA "
          f"{base.baseline_median_s * 1e3:.1f} ms)")
    for v in denoised_variants(msaa, reference=gt, search_radius=args.radius, baseline=plain):
        print(f"  + denoise h={v.h:g}: error {v.error:.4f}, render+denoise "
              f"{v.timing.median_ms:.1f} ms (x{v.timing.ratio:.2f} no AA)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m smoothjax.quality.report")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("variance")
    p.add_argument("--scene", default="checkerboard")
    p.add_argument("--policy", default="gaussian")
    p.add_argument("--points", type=int, default=2000)
    p.add_argument("--start", type=float, default=1.0)
    p.add_argument("--groups", default="auto")
    p.add_argument("--max-groups", type=int, default=8)
    p.add_argument("--max-steps", type=int, default=300)
    p = sub.add_parser("denoise")
    p.add_argument("--size", type=int, nargs=2, default=(480, 320), metavar=("W", "H"))
    p.add_argument("--radius", type=int, default=10)
    p = sub.add_parser("variants")
    p.add_argument("--scene", default="checkerboard")
    p.add_argument("--size", type=int, nargs=2, default=(240, 160), metavar=("W", "H"))
    p.add_argument("--msaa", type=int, default=2)
    p.add_argument("--radius", type=int, default=10)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    code = {"variance": _variance, "denoise": _denoise, "variants": _variants}[args.command](args)
    print(f"# {time.perf_counter() - start:.1f} s, jax {jax.__version__}")
    return code


if __name__ == "__main__":
    sys.exit(main())
