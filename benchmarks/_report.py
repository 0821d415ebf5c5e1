"""The benchmark's markdown report and its time-against-error plots (the paper's Fig. 6)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

from smoothjax.search import error_at_time, spearman_interval

from ._compare import dominates
from ._paper import PAPER_RESULTS, paper_ratios
from ._provenance import same_run


def _geomean(values: Sequence[float]) -> float:
    values = [v for v in values if v > 0 and math.isfinite(v)]
    return math.exp(sum(math.log(v) for v in values) / len(values)) if values else math.nan


def plot_scene(record: dict[str, Any], path: Path) -> Path:
    """Relative time (log) against full-image L2 error for every method of one scene."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.6, 3.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    series = [("ours", record["ours"], "C0", "o-"),
              ("Dorn et al. 2015", record["dorn"], "C1", "s-"),
              ("MSAA", record["msaa"], "C2", "^-")]
    for label, variants, colour, style in series:
        pts = sorted((v["relative_time"], v["error"]) for v in variants)
        ax.plot([p[1] for p in pts], [p[0] for p in pts], style, color=colour, label=label, ms=4)
    for v in record["msaa"]:
        ax.annotate(v["label"].replace("msaa", ""), (v["error"], v["relative_time"]), fontsize=6,
                    xytext=(3, 2), textcoords="offset points", color="C2")
    no_aa = record["no_aa"]
    ax.plot([no_aa["error"]], [1.0], "kx", label="no AA")
    chosen = record["chosen"]["ours"]
    ax.plot([chosen["error"]], [chosen["relative_time"]], "o", mfc="none", mec="C3", ms=9,
            label="ours shown")
    ax.set_yscale("log")
    ax.set_xlabel("L2 error")
    ax.set_ylabel("time relative to no AA")
    ax.set_title(f"{record['scene']} ({record['width']} x {record['height']})", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path


def _fmt_t(x: float) -> str:
    return f"{x:.1f}x" if x < 100 else f"{x:.0f}x"


def _flag(value: float, extrapolated: bool) -> str:
    return f"{'>' if extrapolated else ''}{value:.1f}x" if math.isfinite(value) else "n/a"


#: The coverage of the cost model's Spearman intervals in the report.
SPEARMAN_LEVEL = 0.9


def _spearman_bounds(cost_model: dict[str, Any]) -> tuple[float, float] | None:
    """The interval of a record's validation Spearman (none under 4 programs)."""
    if cost_model["count"] < 4:
        return None
    return spearman_interval(cost_model["spearman"], cost_model["count"], SPEARMAN_LEVEL)


def _spearman_cell(cost_model: dict[str, Any]) -> str:
    bounds = _spearman_bounds(cost_model)
    interval = f" ({bounds[0]:.2f}-{bounds[1]:.2f})" if bounds else ""
    return f"{cost_model['spearman']:.2f}{interval}"


def scene_row(r: dict[str, Any]) -> str:
    c, ch = r["comparison"], r["chosen"]
    o, d, m = ch["ours"], ch["dorn"], ch["msaa"]
    cm = r["search"].get("cost_model") or {}
    spear = _spearman_cell(cm) if cm else "-"
    return (
        f"| {r['scene']} | {r['nodes']} | {r['no_aa']['error']:.3f} | "
        f"{_fmt_t(o['relative_time'])} {o['error']:.3f} | "
        f"{_fmt_t(d['relative_time'])} {d['error']:.3f} | "
        f"{m['label']} {_fmt_t(m['relative_time'])} {m['error']:.3f} | "
        f"{c['ours_over_msaa_error']:.2f} ({c['best_ours_over_msaa_error']:.2f}) | "
        f"{_flag(c['msaa_time_over_ours'], c['msaa_time_extrapolated'])} | "
        f"{_dominance(r)} | "
        f"{_search_time(r)} | {spear} |"
    )


#: Differences counted as ties in the dominance column: repeated timings of one program on this
#: CPU spread by several percent, and 0.5% of an error of 0.2 is 0.26 of an 8-bit grey level.
TIE_TIME, TIE_ERROR = 1.1, 0.005


def _choice_tolerances(records: list[dict[str, Any]]) -> str:
    """The error tolerances the records chose our shown variant with (records made before it
    was recorded took the lowest error: 0)."""
    found = sorted({r.get("choice_error_tolerance", 0.0) for r in records})
    return " or ".join(f"{t:.0%}" for t in found) + (" (by record)" if len(found) > 1 else "")


def _points(r: dict[str, Any], method: str) -> list[tuple[float, float]]:
    """(time, error) of each variant of a record's `method` frontier ("ours", "dorn", ...)."""
    return [(v["relative_time"], v["error"]) for v in r[method]]


def _dominance(r: dict[str, Any]) -> str:
    """'yes' when our frontier dominates Dorn-only's; 'tie' when it does once timings within
    10% and errors within 0.5% count as equal; else 'no'."""
    if r["comparison"]["dominates_dorn"]:
        return "yes"
    return "tie" if dominates(_points(r, "ours"), _points(r, "dorn"), TIE_TIME, TIE_ERROR) else "no"


def _undominated_lines(records: list[dict[str, Any]]) -> list[str]:
    """Each Dorn-only point our frontier does not dominate, beside no AA's error and the fastest
    of our points within `TIE_ERROR` of its error."""
    lines = ["| scene | Dorn point (time, L2) | L2 below no AA's (relative) | our fastest within "
             f"{TIE_ERROR:.1%} of its L2 (time, L2) |", "|---|---|---|---|"]
    for r in records:
        ours = _points(r, "ours")
        for t, e in _points(r, "dorn"):
            if dominates(ours, [(t, e)]):
                continue
            near = min((p for p in ours if p[1] <= (1 + TIE_ERROR) * e), default=None)
            ours_text = f"{near[0]:.3f}x {near[1]:.5f}" if near else "none"
            lines.append(f"| {r['scene']} | {t:.3f}x {e:.5f} | "
                         f"{(r['no_aa']['error'] - e) / r['no_aa']['error']:.1e} | {ours_text} |")
    return lines


def _search_time(r: dict[str, Any]) -> str:
    """The search without and (in brackets) with the cost model's validation, or 'resumed'
    where the search went on from a checkpoint of an earlier process (its time is not measured
    end to end)."""
    if r["search"].get("resumed"):
        return "resumed"
    return f"{_search_seconds(r, False):.0f} s ({_search_seconds(r):.0f} s)"


def _search_seconds(r: dict[str, Any], validation: bool = True) -> float:
    """Preparation + our search; without `validation`, less the timing of the random programs
    that check the cost model (what `run(..., validate=0)` would have taken; a record made
    before the search kept its phases counts its validation as search)."""
    s = r["search"]
    left_out = 0.0 if validation else s.get("phases_s", {}).get("validation", 0.0)
    return s["prepare_s"] + s["ours_s"] - left_out


def _made(r: dict[str, Any]) -> str:
    """When, at which commit and with which XLA flags a record was made (older records do not
    say)."""
    m = r.get("made")
    if not m:
        return ""
    code = f", code `{m['code']}`" if m.get("code") else ""
    return (f" Record made {m['date']} at commit {m['commit']}{code} (JAX {m['jax_version']}, "
            f"XLA flags `{m['xla_flags'] or '(none)'}`).")


def _phases(r: dict[str, Any]) -> str:
    """Where the search's time went (records from before phases were kept have none)."""
    p = r["search"].get("phases_s")
    if not p:
        return ""
    stride = r["search"].get("block_stride", 1)
    where = f" on one block of rows in {stride}" if stride > 1 else ""
    bred = (f", timing {p['calibration']:.0f} s of its individuals for the cost model"
            if "calibration" in p else "")
    timer = r["search"].get("timer_s")
    spent = (f"; of all its real timings' {timer['warmup'] + timer['runs']:.0f} s, "
             f"{timer['warmup']:.0f} s were warm-up calls (compilation)") if timer else ""
    return (f"; genetic search {p['genetic']:.0f} s{bred}, "
            f"cost-model validation {p['validation']:.0f} s, "
            f"frontier timing {p['retime']:.0f} s, {p['timed']} programs timed{where}{spent}")


def _summary(records: list[dict[str, Any]]) -> list[str]:
    n = len(records)
    ratios = [r["comparison"]["ours_over_msaa_error"] for r in records]
    best = [r["comparison"]["best_ours_over_msaa_error"] for r in records]
    times = [r["comparison"]["msaa_time_over_ours"] for r in records]
    half = sum(x <= 0.5 for x in ratios)
    ten = sum(x >= 10 for x in times)
    dom = sum(r["comparison"]["dominates_dorn"] for r in records)
    ties = sum(_dominance(r) == "tie" for r in records)
    timed = [r for r in records if not r["search"].get("resumed")]
    quick = sum(_search_seconds(r, False) <= 600 for r in timed)
    checked = sum(_search_seconds(r) <= 600 for r in timed)
    validated = [r["search"]["cost_model"] for r in records if r["search"].get("cost_model")]
    ranked = sum(cm["spearman"] >= 0.9 for cm in validated)
    below = sum(bounds[1] < 0.9 for bounds in map(_spearman_bounds, validated) if bounds)
    return [
        f"| **summary ({n} scenes)** | | | | | | "
        f"geo-mean {_geomean(ratios):.2f} ({_geomean(best):.2f}) "
        f"| geo-mean {_geomean(times):.1f}x | {dom}/{n} | | |",
        "",
        "Targets (reported, not asserted): our error at most half of MSAA's at equal time on every "
        f"scene: **{half}/{n}** scenes (shown variant); MSAA needing at least 10x our time for our "
        f"error on two thirds of the scenes: **{ten}/{n}**; our frontier dominating Dorn-only's "
        f"everywhere: **{dom}/{n}** (and {ties} more, 'tie' in the table, where each Dorn point "
        f"is matched by one of ours at most {TIE_TIME - 1:.0%} slower and at most {TIE_ERROR:.1%} "
        f"less accurate: repeated timings of one program spread by several percent, and "
        f"{TIE_ERROR:.1%} of an error of 0.2 is {0.2 * TIE_ERROR * 255:.2f} of an 8-bit grey "
        f"level); search (preparation, genetic search and the real timing of its frontier) "
        f"within 10 minutes: **{quick}/{len(timed)}** scenes timed end to end, and "
        f"**{checked}/{len(timed)}** with the cost model's validation too; the "
        f"cost model's rank correlation with measured times at least 0.9 (the aim): "
        f"**{ranked}/{len(validated)}** scenes, and its {SPEARMAN_LEVEL:.0%} interval (in "
        f"brackets in the table: Fisher's z with Bonett and Wright's variance, over the scene's "
        f"validation programs) wholly below 0.9 on **{below}/{len(validated)}**.",
    ]


#: Ratios within this of 1 count as level with MSAA in `_msaa_count_lines` (an MSAA-like program
#: on our frontier is often the MSAA render itself, ratio exactly 1).
LEVEL_WITH_MSAA = 0.01


def _msaa_count_lines(records: list[dict[str, Any]]) -> list[str]:
    """Our frontier's lowest error within each MSAA count's time over that count's error."""
    counts = sorted({_count(m) for r in records for m in r["msaa"]})
    lines = ["| scene | " + " | ".join(f"msaa{n}" for n in counts) + " |",
             "|---|" + "---|" * len(counts)]
    ratios = {r["scene"]: {_count(m): _ours_over_msaa_at(r, m) for m in r["msaa"]}
              for r in records}
    for scene, by_count in ratios.items():
        cells = [f"{by_count[n]:.2f}" if n in by_count else "-" for n in counts]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    every = [x for by_count in ratios.values() for x in by_count.values()]
    below = sum(x < 1 - LEVEL_WITH_MSAA for x in every)
    above = sum(x > 1 + LEVEL_WITH_MSAA for x in every)
    slack = sum(ratios[r["scene"]][_count(m)] > 1 + LEVEL_WITH_MSAA
                and _ours_over_msaa_at(r, m, TIE_TIME) <= 1 + LEVEL_WITH_MSAA
                for r in records for m in r["msaa"])
    somewhere = sum(min(by_count.values()) < 1 - LEVEL_WITH_MSAA for by_count in ratios.values())
    lines += ["", f"Of the {len(every)} (scene, count) pairs our frontier is more accurate than "
              f"MSAA within MSAA's time on **{below}**, level (within {LEVEL_WITH_MSAA:.0%}) on "
              f"{len(every) - below - above} and less accurate on **{above}** ({slack} of them "
              f"level within {TIE_TIME - 1:.0%} more time, the dominance column's time slack); "
              f"more accurate at some count on **{somewhere}/{len(records)}** scenes."]
    return lines


def _count(msaa_variant: dict[str, Any]) -> int:
    return int(msaa_variant["label"].removeprefix("msaa"))


def _ours_over_msaa_at(r: dict[str, Any], msaa_variant: dict[str, Any],
                       time_slack: float = 1.0) -> float:
    """Our frontier's lowest error within the MSAA variant's time (times the slack) over its
    error."""
    time = time_slack * msaa_variant["relative_time"]
    return error_at_time(_points(r, "ours"), time) / msaa_variant["error"]


def _paper_table(records: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| scene | paper: ours / MSAA error | ours here | paper: ours / Dorn error | ours here | "
        "paper: ours time, error | here: ours time, error |",
        "|---|---|---|---|---|---|---|",
    ]
    by_name = {r["scene"]: r for r in records}
    for scene in PAPER_RESULTS:
        p = paper_ratios(scene)
        r = by_name.get(scene)
        if r is None:
            here = ("not run", "not run", "not run")
        else:
            o, d = r["chosen"]["ours"], r["chosen"]["dorn"]
            m = r["chosen"]["msaa"]
            here = (f"{o['error'] / m['error']:.2f}", f"{o['error'] / d['error']:.2f}",
                    f"{_fmt_t(o['relative_time'])}, {o['error']:.3f}")
        lines.append(
            f"| {scene} | {p['ours_over_msaa_error']:.2f} | {here[0]} | "
            f"{p['ours_over_dorn_error']:.2f} | {here[1]} | "
            f"{p['ours_time']:.0f}x, {p['ours_error']:.3f} | {here[2]} |"
        )
    return lines


def _shares(records: list[dict[str, Any]]) -> list[str]:
    families: dict[str, float] = {}
    corr: dict[str, float] = {}
    for r in records:
        for k, v in r["search"]["shares"]["families"].items():
            families[k] = families.get(k, 0.0) + v / len(records)
        for k, v in r["search"]["shares"]["correlations"].items():
            corr[k] = corr.get(k, 0.0) + v / len(records)
    fam = ", ".join(f"{k} {100 * v:.0f}%" for k, v in families.items())
    cor = ", ".join(f"{k} {100 * v:.0f}%" for k, v in corr.items())
    return [
        f"- families: {fam}",
        f"- correlation modes (two-operand nodes): {cor}",
        "- the paper's Table 2 over its 21 frontiers: dorn 29%, gaussian 15%, mc 25%, none 30%; "
        "rho zero 87%, constant 4%, gradient 6%.",
    ]


def _improvement_lines(records: list[dict[str, Any]]) -> list[str]:
    lines = ["| scene | variant | training error before -> after | image L2 before -> after | "
             "groups | steps |", "|---|---|---|---|---|---|"]
    for r in records:
        for a in r.get("variance_adjustment", []):
            lines.append(
                f"| {r['scene']} | {a['label']} | "
                f"{a['training_before']:.4f} -> {a['training_after']:.4f} "
                f"| {a['image_before']:.4f} -> {a['image_after']:.4f} | {a['groups']} | "
                f"{a['steps']} |")
    denoised = [d for r in records for d in r.get("denoised", [])]
    better = sum(d["error"] < d["before"] for d in denoised)
    lines += ["", f"Denoising lowered the image error of {better} of {len(denoised)} variants; "
              "one no "
              "more accurate than its input is dominated by it (it costs the input's render and "
              "more) and, in records that say 'not timed', was not timed.", "",
              "| scene | variant | h | time | image L2 before -> after |", "|---|---|---|---|---|"]
    for r in records:
        for d in r.get("denoised", []):
            time = "not timed" if d["relative_time"] is None else _fmt_t(d["relative_time"])
            lines.append(f"| {r['scene']} | {d['label']} | {d['h']:g} | {time} "
                         f"| {d['before']:.4f} -> {d['error']:.4f} |")
    return lines


def _one_run(records: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """Whether the records are one run: made by one code on one machine, with one JAX and one
    set of XLA flags (`benchmarks/_provenance.py`), whether that is this checkout's code, and
    which records are of other runs."""
    commits = sorted({r["made"]["commit"] for r in records if r.get("made")})
    others = [r["scene"] for r in records if not same_run(r.get("made"), meta)]
    if not others:
        return (f"All {len(records)} records are of one run: made by the same code (fingerprint "
                f"`{meta['code']}`, commits {', '.join(commits)}) on this machine with this JAX "
                "and these XLA flags.")
    first = records[0].get("made")
    if first and all(same_run(r.get("made"), first) for r in records):
        return (f"All {len(records)} records are of one run, made by code `{first['code']}` "
                f"(commits {', '.join(commits)}) with JAX {first['jax_version']}: **not this "
                f"checkout's code** (`{meta['code']}`), which a new run would remake them with.")
    return (f"**Not one run**: the records of {', '.join(others)} were made by other code than "
            f"this (fingerprint `{meta['code']}`) or on another machine; commits "
            f"{', '.join(commits)}.")


def _reused(meta: dict[str, Any]) -> str:
    names = meta.get("reused") or []
    return f" (records of {', '.join(names)} reused from earlier runs)" if names else ""


def write_report(path: Path, records: list[dict[str, Any]], meta: dict[str, Any]) -> Path:
    """The markdown report of a run (written atomically)."""
    lines = [
        "# smoothjax benchmark: error against run time",
        "",
        f"Command: `{meta['command']}`  ",
        f"Date: {meta['date']}; commit {meta.get('commit', 'unknown')}; "
        f"budget `{meta['budget']}`; frame {meta['width']} x {meta['height']}; "
        f"run time {meta['seconds'] / 60:.1f} min{_reused(meta)}.  ",
        f"Machine: {meta['machine']}; device {meta['device']}; JAX {meta['jax_version']}; "
        f"XLA flags `{meta['xla_flags'] or '(none)'}`; Python {meta['python']}.  ",
        _one_run(records, meta),
        "",
        "Times are medians of 5 whole-frame renders relative to the no-AA render timed alternately "
        "in the same process (D13); errors are full-image L2 (RMSE of the clipped 8-bit values) "
        "against a 1000-sample ground truth. MSAA is the whole shader at n Gaussian-jittered "
        "positions per pixel (sigma 0.5 px), vectorised over the samples (the transform's uniform "
        "Monte Carlo policy, the same code path as ours). Shown variants as the paper picks them: "
        "ours, the "
        f"fastest point within {meta['time_budget']:g}x no AA whose error is within "
        f"{_choice_tolerances(records)} of the lowest there; MSAA, the count closest in time to "
        "ours; "
        "Dorn et al., its lowest error. 'ours / MSAA' is our error over MSAA's interpolated at our "
        "time (in brackets: the best such ratio over our frontier); 'MSAA time / ours' is the "
        "time MSAA needs for our error over our time ('>' where it is extrapolated past 32 "
        "samples with error ~ 1/sqrt(time)). Search time: preparation (nodes, correlations, "
        "evaluator, the cost model's calibration timings), the genetic search and the real timing "
        "of its frontier, and in brackets with the timing of the random programs that validate the "
        "cost model too ('resumed': the search went on from an earlier process's checkpoint, so "
        "its time was not measured end to end).",
        "",
        "| scene | nodes | no AA L2 | ours (time, L2) | Dorn (time, L2) | MSAA (n, time, L2) | "
        "ours / MSAA error | MSAA time / ours | dominates Dorn | search | "
        "cost-model Spearman (90% interval) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [scene_row(r) for r in records]
    lines += _summary(records)
    lines += ["", "## Beside the paper (Fig. 1 and Fig. 5)", "",
              "The paper's ratios at its chosen variants (Fig. 5's row order is reconstructed "
              "from scrambled PDF text; see `benchmarks/_paper.py`), and ours at the shown "
              "variants of this run (paper times are relative to its own no AA).", ""]
    lines += _paper_table(records)
    lines += ["", "## Ours against MSAA at each sample count", "",
              "Our frontier's lowest error within the time of each MSAA count, over that count's "
              "error (below 1: ours is more accurate at MSAA's time; above 1: no program on our "
              "frontier is as accurate within that time, where the search's MSAA-like "
              "individuals were dominated on its training points, or timed slower there than "
              "the MSAA render is here).", ""]
    lines += _msaa_count_lines(records)
    lines += ["", "## Families on our frontiers (the paper's Table 2)", ""] + _shares(records)
    lines += (["", "## Dorn-only points our frontier does not dominate", ""]
              + _undominated_lines(records))
    lines += ["", "## Variance adjustment (D10) and denoised variants (D11)", ""]
    lines += _improvement_lines(records)
    lines += ["", "## Per scene", ""]
    for r in records:
        lines += [f"### {r['scene']}", "",
                  f"![{r['scene']} time against error](plots/{r['scene']}.png) "
                  f"![{r['scene']} images]({r.get('images_folder', 'images')}/{r['scene']}.png)",
                  "",
                  f"Shown variant: `{r['chosen']['ours']['label']}` "
                  f"({r['chosen']['ours']['note']}). "
                  f"Frontier sizes: ours {len(r['ours'])}, Dorn {len(r['dorn'])}; "
                  f"{r['search']['individuals']} individuals evaluated in "
                  f"{r['search']['ours_s']:.0f} s "
                  f"(preparation {r['search']['prepare_s']:.0f} s{_phases(r)}); "
                  f"scene total {r['seconds']:.0f} s.{_made(r)}", ""]
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path
