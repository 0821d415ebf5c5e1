"""What the probes' command lines share: the usage taken from the probe's docstring, and a
scene name checked against the registry before any work starts."""
import argparse


def parser(module: str, doc: str) -> argparse.ArgumentParser:
    """A parser whose description is the first line of `doc` and whose epilog (the examples) is
    the rest, kept as written. `module` is the probe's dotted name (its `__spec__.name`)."""
    head, _, rest = doc.strip().partition("\n")
    return argparse.ArgumentParser(prog=f"python -m {module}", description=head,
                                   epilog=rest.strip() or None,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def add_scene(parser: argparse.ArgumentParser) -> None:
    """A positional SCENE, one of `smoothjax.scenes.list_scenes()`."""
    from smoothjax.scenes import list_scenes  # starts no XLA backend: probes set devices after

    parser.add_argument("scene", choices=list_scenes(), metavar="SCENE",
                        help="a scene name, e.g. bricks_ripples (one of the 21 benchmark scenes)")


def fuse_as_benchmark() -> None:
    """Turn on XLA:CPU's multi-output fusion where the benchmark turns it on (`benchmarks.run
    --fusion auto`), so that a probe times the programs the benchmark times. Call it before
    JAX starts its backend."""
    from .run import _wants_multi_output_fusion

    if _wants_multi_output_fusion("auto"):
        from smoothjax import enable_multi_output_fusion

        enable_multi_output_fusion()


def benchmark_frame(name: str):
    """`(scene, truth, plain)` at the benchmark's 480 x 320: the scene, its cached ground truth
    and a zero-argument no-AA render (the baseline every probe times against, as the
    benchmark's: `smoothjax.unsmoothed` of the shader). Call it after XLA's flags are set: it
    starts JAX."""
    from smoothjax import unsmoothed
    from smoothjax.render import render_ground_truth, render_planar
    from smoothjax.scenes import get_scene

    scene = get_scene(name, width=480, height=320)
    plain = unsmoothed(scene.fn)
    return scene, render_ground_truth(scene), lambda: render_planar(plain, 480, 320)


def frame_of(fn, compile_now: bool = False):
    """A zero-argument 480 x 320 frame render of the pixel function `fn`, a fresh wrapper each
    time so that each gets its own trace (jit caches by function), compiled at once when
    `compile_now` (for instance inside a context that changes how it is traced)."""
    from smoothjax.render import render_planar

    def pixel(x, y, t):
        return fn(x, y, t)

    call = lambda: render_planar(pixel, 480, 320)  # noqa: E731
    if compile_now:
        call()
    return call


def renderer_frame(scene, samples: int):
    """A zero-argument 480 x 320 render of `scene` by the renderer's own supersampling with
    `samples` Gaussian-jittered samples per pixel (sigma 0.5 px)."""
    from smoothjax.render import SIGMA_PX, render_planar

    return lambda: render_planar(scene.fn, 480, 320, samples=samples, sigma=SIGMA_PX)


def error_of(call, truth) -> float:
    """The full-image L2 error against `truth` of the frame a zero-argument render `call`
    returns (three planes)."""
    import numpy as np

    from smoothjax.render import l2_error

    return float(l2_error(np.stack([np.asarray(p) for p in call()], axis=-1), truth))


def time_and_error(call, plain, truth) -> tuple[float, float]:
    """(time relative to the no-AA render `plain`, timed alternately with it; full-image L2
    against `truth`) of a zero-argument frame render `call`, compiled by its first call."""
    from smoothjax.render import time_render

    error = error_of(call, truth)
    return time_render(call, baseline=plain).ratio, error
