"""Two benchmark runs side by side, over the scenes both have: geometric means of the shown
variant's error ratio to MSAA (and of the best ratio on the frontier), of the time MSAA needs for
our error over our time, the count of scenes at half of MSAA's error or better, the cost
model's rank correlation with measured times (mean, and scenes at 0.9 or more), and the total
search time (with and without the cost model's validation) and scene time.

    python -m benchmarks.compare_runs OLD/scenes NEW/scenes

For example, the records made without multi-output fusion (commit ec03200) against the current
ones:

    mkdir -p /tmp/old && git archive ec03200 benchmarks/results/paper/scenes | tar -x -C /tmp/old
    python -m benchmarks.compare_runs /tmp/old/benchmarks/results/paper/scenes benchmarks/results/paper/scenes
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ._report import _search_seconds


def _summary(records: list[dict]) -> dict[str, float]:
    def geo(key: str) -> float:
        return math.exp(sum(math.log(r["comparison"][key]) for r in records) / len(records))

    spearman = [r["search"]["cost_model"]["spearman"] for r in records if r["search"].get("cost_model")]

    return {
        "ours/MSAA": geo("ours_over_msaa_error"),
        "best ours/MSAA": geo("best_ours_over_msaa_error"),
        "MSAA time/ours": geo("msaa_time_over_ours"),
        "half of MSAA's error": sum(r["comparison"]["ours_over_msaa_error"] <= 0.5 for r in records),
        "Spearman (mean)": sum(spearman) / len(spearman) if spearman else float("nan"),
        "Spearman >= 0.9": sum(x >= 0.9 for x in spearman),
        "search s (total)": sum(_search_seconds(r) for r in records),
        "without validation": sum(_search_seconds(r, validation=False) for r in records),
        "scene s (total)": sum(r["seconds"] for r in records),
    }


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folders = [Path(a) for a in argv]
    shared = sorted(set.intersection(*({p.stem for p in f.glob("*.json")} for f in folders)))
    if not shared:
        print(f"no scene has a record in both {folders[0]} and {folders[1]}", file=sys.stderr)
        return 2
    rows = [_summary([json.loads((f / f"{n}.json").read_text()) for n in shared]) for f in folders]
    print(f"{len(shared)} scenes in both: {' '.join(shared)}")
    print("| | " + " | ".join(rows[0]) + " |")
    print("|---" * (len(rows[0]) + 1) + "|")
    for folder, row in zip(folders, rows):
        print(f"| {folder} | " + " | ".join(f"{v:.2f}" if isinstance(v, float) and v < 100 else f"{v:.0f}"
                                             for v in row.values()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
