"""Two benchmark runs side by side, over the scenes both have: geometric means of the shown
variant's error ratio to MSAA (and of the best ratio on the frontier), of the time MSAA needs for
our error over our time, the count of scenes at half of MSAA's error or better, the cost
model's rank correlation with measured times (mean, and scenes at 0.9 or more), and the total
search time (with and without the cost model's validation) and scene time; then scene by
scene, old -> new, the no-AA frame's time, the MSAA baseline's 8-sample time relative to it,
the shown variant's ratio, the Spearman, the frontier's size, and how the
two frontiers differ at equal time (`error_ratio_at_equal_time`), with the mean and spread of
the per-scene changes.

    python -m benchmarks.compare_runs OLD/scenes NEW/scenes

Two runs of the same code and seeds differ only through timing noise (the cost model is
calibrated on measured times, and the frontier's points are timed for real), so comparing such
a pair gives the scale of run-to-run differences that a comparison of two codes has to exceed.

For example, the records made without multi-output fusion (commit ec03200) against the current
ones:

    mkdir -p /tmp/old && git archive ec03200 benchmarks/results/paper/scenes | tar -x -C /tmp/old
    python -m benchmarks.compare_runs /tmp/old/benchmarks/results/paper/scenes benchmarks/results/paper/scenes
"""

from __future__ import annotations

import json
import math
import statistics
import sys
from pathlib import Path

from smoothjax.search import error_at_time

from ._report import _points, _search_seconds


def _summary(records: list[dict]) -> dict[str, float]:
    def geo(key: str) -> float:
        return math.exp(sum(math.log(r["comparison"][key]) for r in records) / len(records))

    spearman = [r["search"]["cost_model"]["spearman"] for r in records
                if r["search"].get("cost_model")]

    return {
        "ours/MSAA": geo("ours_over_msaa_error"),
        "best ours/MSAA": geo("best_ours_over_msaa_error"),
        "MSAA time/ours": geo("msaa_time_over_ours"),
        "half of MSAA's error": sum(r["comparison"]["ours_over_msaa_error"] <= 0.5
                                    for r in records),
        "Spearman (mean)": sum(spearman) / len(spearman) if spearman else float("nan"),
        "Spearman >= 0.9": sum(x >= 0.9 for x in spearman),
        "search s (total)": sum(_search_seconds(r) for r in records),
        "without validation": sum(_search_seconds(r, validation=False) for r in records),
        "scene s (total)": sum(r["seconds"] for r in records),
    }


def error_ratio_at_equal_time(old: list[tuple[float, float]],
                              new: list[tuple[float, float]]) -> float:
    """Geometric mean, over the times of both frontiers' points where both have a point at most
    that slow, of the new frontier's best error there over the old one's (below 1: new is
    lower at equal time; 1 for the same frontier).

    !!! Example
        ```python
        error_ratio_at_equal_time([(1.0, 0.2), (2.0, 0.1)], [(1.0, 0.1)])  # sqrt(0.5 * 1) = 0.71
        ```
    """
    times = sorted({t for t, _ in old} | {t for t, _ in new})
    ratios = [error_at_time(new, t) / error_at_time(old, t) for t in times]
    logs = [math.log(r) for r in ratios if math.isfinite(r) and r > 0]
    return math.exp(sum(logs) / len(logs)) if logs else float("nan")


def _spearman(record: dict) -> float:
    return record["search"].get("cost_model", {}).get("spearman", float("nan"))


def _msaa8_time(record: dict) -> float:
    """The MSAA baseline's 8-sample frame time relative to no AA (nan without one)."""
    times = [m["relative_time"] for m in record.get("msaa", []) if m["label"] == "msaa8"]
    return float(times[0]) if times else float("nan")


def _mean_and_spread(values: list[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (nan for fewer than two values) of the finite values."""
    values = [v for v in values if math.isfinite(v)]
    mean = statistics.fmean(values) if values else float("nan")
    return mean, statistics.stdev(values) if len(values) > 1 else float("nan")


def _scene_row(name: str, old: dict, new: dict, ratio: float) -> str:
    def pair(value) -> str:
        a, b = value(old), value(new)
        return f"{a:.2f} -> {b:.2f}" if isinstance(a, float) else f"{a} -> {b}"

    cells = [pair(lambda r: float(r["no_aa"]["ms"])), pair(_msaa8_time),
             pair(lambda r: r["comparison"]["ours_over_msaa_error"]),
             pair(lambda r: r["comparison"]["best_ours_over_msaa_error"]),
             pair(_spearman), pair(lambda r: len(r["ours"])), f"{ratio:.2f}"]
    return f"| {name} | " + " | ".join(cells) + " |"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folders = [Path(a) for a in argv]
    shared = sorted(set.intersection(*({p.stem for p in f.glob("*.json")} for f in folders)))
    if not shared:
        print(f"no scene has a record in both {folders[0]} and {folders[1]}", file=sys.stderr)
        return 2
    runs = [[json.loads((f / f"{n}.json").read_text()) for n in shared] for f in folders]
    rows = [_summary(records) for records in runs]
    print(f"{len(shared)} scenes in both: {' '.join(shared)}")
    print("| | " + " | ".join(rows[0]) + " |")
    print("|---" * (len(rows[0]) + 1) + "|")
    for folder, row in zip(folders, rows):
        print(f"| {folder} | "
              + " | ".join(f"{v:.2f}" if isinstance(v, float) and v < 100 else f"{v:.0f}"
                           for v in row.values()) + " |")
    print()
    print("| scene | no AA ms | msaa8 x no AA | ours/MSAA | best ours/MSAA | Spearman "
          "| frontier points | new/old error at equal time |")
    print("|---" * 8 + "|")
    ratios, spearman_changes = [], []
    for name, old, new in zip(shared, *runs):
        ratios.append(error_ratio_at_equal_time(_points(old, "ours"), _points(new, "ours")))
        print(_scene_row(name, old, new, ratios[-1]))
        spearman_changes.append(_spearman(new) - _spearman(old))
    logs = [math.log(r) for r in ratios if math.isfinite(r)]
    log_mean, log_spread = _mean_and_spread(logs)
    print(f"| geo-mean ({len(logs)} scenes) | | | | | | | "
          f"{math.exp(log_mean):.2f} (lower on {sum(r < 1 for r in ratios)}) |")
    change, change_spread = _mean_and_spread(spearman_changes)
    print(f"\nper scene, new - old: Spearman mean {change:+.3f}, sd {change_spread:.3f}; "
          f"log of the error ratio at equal time mean {log_mean:+.3f}, sd {log_spread:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
