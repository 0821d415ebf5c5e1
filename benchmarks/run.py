"""The benchmark: error against run time on the paper's scenes (its Section 6).

    python -m benchmarks.run                      # quick demo: 3 scenes, a small search
    python -m benchmarks.run --budget paper       # all 21 scenes at the paper's budget
    python -m benchmarks.run --scenes bricks fire_bumps --size 480x320 --out results/
    python -m benchmarks.run --gpu-report         # 1920 x 1080 frame times (on a GPU machine)
    python -m benchmarks.run --budget paper --report-only   # the report of the records there are
    python -m benchmarks.run --budget paper --report-only --out OUT --records-from RUN1 RUN2

Per scene: the ground truth, no AA, MSAA, and the frontiers of ours and of the Dorn-only
baseline; the time-against-error plot, the image row, EXR and PNG files, and a JSON record;
then the markdown report over every finished scene. A finished scene is skipped on a rerun with
the same budget and size if the same code made it on the same machine (`_provenance.py`; other
records are made again, so the records are always of one run), and a search killed midway
resumes from its checkpoint.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import shlex
import sys
import time
from pathlib import Path

from smoothjax._files import write_json_atomic

from ._budget import BUDGETS, default_scenes
from ._provenance import now, provenance, same_run

DEFAULT_OUT = Path("benchmarks/results")


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 480x320, got {text!r}") from None
    if w < 8 or h < 8:
        raise argparse.ArgumentTypeError(f"--size must be at least 8x8, got {text!r}")
    return w, h


def _host_devices(text: str) -> str:
    if text != "auto" and not (text.isdigit() and int(text) >= 1):
        raise argparse.ArgumentTypeError(
            f"--host-devices must be 'auto' or a positive integer, got {text!r}")
    return text


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    p.add_argument("--scenes", nargs="*",
                   help="scene names (default: 3 for quick, all 21 for paper)")
    p.add_argument("--size", type=_parse_size, default=None,
                   help="frame size WxH (default 480x320, the paper's training domain)")
    p.add_argument("--budget", choices=sorted(BUDGETS), default="quick")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--time-budget", type=float, default=20.0,
                   help="the shown variant of ours: the fastest point near the lowest error "
                   "within this time relative to no AA (_scene.CHOICE_ERROR_TOLERANCE)")
    p.add_argument("--fresh", action="store_true",
                   help="recompute scenes already finished, searches included")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: write the report of the records there are, whatever made "
                        "them (the report says which were made by other code)")
    p.add_argument("--records-from", nargs="+", type=Path, metavar="DIR", default=None,
                   help="with --report-only: take each scene's record from the last of these "
                        "run folders that has one (their scenes/), instead of from --out, "
                        "to report records of several runs together (the report says which "
                        "were made by other code)")
    p.add_argument("--multi-output-fusion", choices=("auto", "on", "off"), default="auto",
                   help="XLA:CPU's multi-output fusion (smoothjax/_xla.py). auto: on with jax < "
                        "0.11, where it speeds up MSAA too; off with newer jax, where it slows "
                        "MSAA (msaa8 19-25 -> 47-56 ms on jax 0.12.1), so that the baseline is not "
                        "handicapped. Records up to commit b2e23fd ran with it off")
    p.add_argument("--host-devices", default="auto", type=_host_devices,
                   help="split the CPU into this many XLA devices, over which the search shards "
                        "its populations (auto: one per core; 1: off). Every render is still "
                        "timed as one program on one device")
    p.add_argument("--gpu-report", action="store_true",
                   help="1920 x 1080 frame times of no AA, MSAA 8 and 32 and frontier variants")
    return p


def _start_scene(cache: Path, stem: str, current: dict, fresh: bool) -> None:
    """Let a search killed midway resume only if the same code and machine made its
    checkpoints (and not with --fresh): otherwise delete them."""
    started = cache / f"{stem}-started.json"
    earlier = None
    if started.exists():
        with open(started) as f:
            earlier = json.load(f)
    if fresh or not same_run(earlier, current):
        for stale in cache.glob(f"{stem}-*.npz"):
            stale.unlink()
    cache.mkdir(parents=True, exist_ok=True)
    write_json_atomic(started, current)


def _log(scene: str, index: int, total: int, start: float):
    def log(stage: str) -> None:
        print(f"[{index}/{total} {scene} {time.perf_counter() - start:5.0f}s] {stage}",
              file=sys.stderr, flush=True)
    return log


def _wants_multi_output_fusion(choice: str) -> bool:
    if choice != "auto":
        return choice == "on"
    import jax  # importing jax does not start its backends

    return tuple(int(p) for p in jax.__version__.split(".")[:2]) < (0, 11)


def _use_host_devices(choice: str) -> None:
    """Ask XLA for `choice` host devices ("auto": one per core) unless the XLA_FLAGS already
    say, or JAX's backends already exist (a test calling `main`): then leave them be."""
    import os

    from smoothjax._xla import _backends_initialized

    count = (os.cpu_count() or 1) if choice == "auto" else int(choice)
    flags = os.environ.get("XLA_FLAGS", "")
    if (count > 1 and "xla_force_host_platform_device_count" not in flags
            and not _backends_initialized()):
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


def _record_path(out: Path, folders: list[Path] | None, name: str) -> Path:
    """Where the scene's record is: in `out`, or in the last of `folders` that has one."""
    for folder in reversed(folders or []):
        if (folder / "scenes" / f"{name}.json").exists():
            return folder / "scenes" / f"{name}.json"
    return out / "scenes" / f"{name}.json"


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.records_from and not args.report_only:
        parser.error("--records-from only goes with --report-only")
    if args.gpu_report:
        from ._gpu import gpu_report

        return gpu_report(args.out, args.scenes, *(args.size or (1920, 1080)))
    _use_host_devices(args.host_devices)
    if _wants_multi_output_fusion(args.multi_output_fusion):
        from smoothjax import enable_multi_output_fusion

        enable_multi_output_fusion()
    import jax
    from smoothjax.scenes import list_scenes

    from ._report import plot_scene, write_report
    from ._scene import load_record, run_scene

    budget = BUDGETS[args.budget]
    scenes = args.scenes or default_scenes(args.budget)
    unknown = [s for s in scenes if s not in list_scenes()]
    if unknown:
        print(f"unknown scenes {unknown}; the scenes are {list_scenes()}", file=sys.stderr)
        return 2
    width, height = args.size or (480, 320)
    out = args.out
    start = time.perf_counter()
    records, reused = [], []
    current = provenance()
    for i, name in enumerate(scenes, 1):
        path = _record_path(out, args.records_from, name)
        log = _log(name, i, len(scenes), start)
        record = None if args.fresh else load_record(path, budget, width, height)
        if args.report_only:
            if record is None:
                log("no record at this budget and size: left out of the report")
                continue
        elif record is not None and not same_run(record.get("made"), current):
            log("its record was made by other code or elsewhere (benchmarks/_provenance.py): "
                "running it again")
            record = None
        if record is None:
            _start_scene(out / "cache", f"{name}-{width}x{height}", current, fresh=args.fresh)
            record = run_scene(name, width, height, budget, out, time_budget=args.time_budget,
                               log=log)
            record["made"] = provenance()
            write_json_atomic(path, record)
        else:
            log("finished in an earlier run: reusing its record")
            reused.append(name)
        plot_scene(record, out / "plots" / f"{name}.png")
        if path.parent.parent != out:  # a record of another run folder: its images are there
            record["images_folder"] = os.path.relpath(path.parent.parent / "images", out)
        records.append(record)
        # Each scene compiles a few hundred programs; kept alive across 21 scenes they exhaust
        # the memory LLVM maps code into ("LLVM compilation error: Cannot allocate memory"
        # in the third scene of a paper-budget run).
        jax.clear_caches()
        gc.collect()
        c = record["comparison"]
        log(f"done: ours {record['chosen']['ours']['error']:.4f} at "
            f"{record['chosen']['ours']['relative_time']:.1f}x; ours/MSAA error "
            f"{c['ours_over_msaa_error']:.2f}; MSAA time/ours {c['msaa_time_over_ours']:.1f}x")
    meta = {
        "command": "python -m benchmarks.run"
                   + (" " + shlex.join(argv if argv is not None else sys.argv[1:])).rstrip(),
        **current, "date": now(),
        "budget": budget.name, "width": width, "height": height,
        "time_budget": args.time_budget, "seconds": time.perf_counter() - start,
        "reused": reused,
    }
    report = write_report(out / "report.md", records, meta)
    write_json_atomic(out / "run.json", {"meta": meta, "scenes": [r["scene"] for r in records]})
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
