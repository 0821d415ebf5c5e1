"""Time the no-AA render, MSAA 8 and the 1000-sample ground truth of the 21 benchmark scenes at
480 x 320 and print a markdown table (the same as `python -m smoothjax.render.report timing`).

    .venv/bin/python benchmarks/scene_timing.py [--scenes bricks fire ...] [--json out/timing.json]
"""

import sys

from smoothjax.render.report import main

if __name__ == "__main__":
    sys.exit(main(["timing", *sys.argv[1:]]))
