"""The paper's reported results for its 7 shown scenes (Yang & Barnes 2018, Fig. 1 and Fig. 5),
as (milliseconds, time relative to no AA, L2 error) per method.

Fig. 1 (bricks) is unambiguous. Fig. 5's PDF text lists its numbers out of order; the rows here
are reconstructed by reading each row as (no AA, ours, Dorn, MSAA) with the no-AA entry carrying
no ratio, anchored by the one row whose no-AA figure the text places next to its name
(circles, 20 ms, 0.148). Treat the Fig. 5 assignment of rows to scenes as a reconstruction; the
ratios inside each row are the paper's.
"""

from __future__ import annotations

#: scene -> method -> (ms, relative time, L2 error); relative time 1.0 for no AA.
PAPER_RESULTS: dict[str, dict[str, tuple[float, float, float]]] = {
    "bricks": {
        "no AA": (2115, 1.0, 0.117), "ours": (4041, 2.0, 0.021),
        "dorn": (1892, 1.0, 0.095), "msaa": (3659, 2.0, 0.072),
    },
    "checkerboard_ripples": {
        "no AA": (30, 1.0, 0.194), "ours": (54, 2.0, 0.071),
        "dorn": (50, 2.0, 0.102), "msaa": (47, 2.0, 0.233),
    },
    "circles": {
        "no AA": (20, 1.0, 0.148), "ours": (71, 4.0, 0.035),
        "dorn": (39, 2.0, 0.063), "msaa": (67, 3.0, 0.087),
    },
    "color_circles_bumps": {
        "no AA": (37, 1.0, 0.098), "ours": (149, 4.0, 0.039),
        "dorn": (56, 2.0, 0.079), "msaa": (112, 3.0, 0.061),
    },
    "fire_bumps": {
        "no AA": (39, 1.0, 0.170), "ours": (698, 18.0, 0.037),
        "dorn": (67, 2.0, 0.136), "msaa": (705, 18.0, 0.037),
    },
    "sin_quadratic_ripples": {
        "no AA": (38, 1.0, 0.184), "ours": (81, 2.0, 0.045),
        "dorn": (59, 2.0, 0.094), "msaa": (99, 3.0, 0.158),
    },
    "zigzag_ripples": {
        "no AA": (57, 1.0, 0.139), "ours": (77, 1.0, 0.045),
        "dorn": (59, 1.0, 0.072), "msaa": (83, 1.0, 0.122),
    },
}


def paper_ratios(scene: str) -> dict[str, float] | None:
    """The paper's ours / MSAA error (at its chosen, comparable times) and ours / Dorn error for
    one of its 7 shown scenes, or None for the others."""
    row = PAPER_RESULTS.get(scene)
    if row is None:
        return None
    return {
        "ours_time": row["ours"][1], "ours_error": row["ours"][2],
        "msaa_time": row["msaa"][1], "msaa_error": row["msaa"][2],
        "dorn_error": row["dorn"][2], "no_aa_error": row["no AA"][2],
        "ours_over_msaa_error": row["ours"][2] / row["msaa"][2],
        "ours_over_dorn_error": row["ours"][2] / row["dorn"][2],
    }
