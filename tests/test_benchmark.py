"""A smoke test of the benchmark command (tiny frame, tiny budget): every output is written,
the numbers in the report are the records' numbers, a rerun reuses finished scenes, and the GPU
report runs (on the CPU, at a tiny size)."""

import json
import math
import os

import jax
import pytest

from benchmarks import run as bench
from benchmarks import _provenance
from benchmarks._provenance import CpuSteal, fingerprint_sources, provenance, same_run


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    mp = pytest.MonkeyPatch()
    mp.setenv("SMOOTHJAX_CACHE_DIR", str(out / "user-cache"))
    args = ["--budget", "smoke", "--scenes", "checkerboard", "--size", "48x32", "--out", str(out)]
    assert bench.main(args) == 0
    yield out, args
    mp.undo()


def test_outputs_and_record(smoke):
    out, _ = smoke
    record = json.loads((out / "scenes" / "checkerboard.json").read_text())
    for name in ("report.md", "run.json", "plots/checkerboard.png", "images/checkerboard.png",
                 "exr/checkerboard/ground_truth.exr", "exr/checkerboard/ours.exr"):
        assert (out / name).exists(), name
    assert record["ours"] and record["dorn"] and len(record["msaa"]) == 5
    for v in record["ours"] + record["dorn"] + record["msaa"]:
        assert v["relative_time"] > 0 and 0 <= v["error"] < 1
    times = [v["relative_time"] for v in record["ours"]]
    errors = [v["error"] for v in record["ours"]]
    assert times == sorted(times) and errors == sorted(errors, reverse=True)  # a frontier
    c = record["comparison"]
    assert math.isfinite(c["ours_over_msaa_error"]) and c["msaa_time_for_our_error"] > 0
    assert record["search"]["cost_model"]["count"] == 3
    report = (out / "report.md").read_text()
    assert "| checkerboard |" in report and "cost-model Spearman" in report
    assert "## Ours against MSAA at each sample count" in report
    assert f"{record['chosen']['ours']['error']:.3f}" in report
    assert "python -m benchmarks.run --budget smoke" in report
    assert f"at commit {record['made']['commit']}" in report
    phases = record["search"]["phases_s"]
    assert f"genetic search {phases['genetic']:.0f} s" in report and phases["timed"] >= 1
    # The cost model was calibrated with the no-AA and MSAA times measured just before.
    (timings,) = (out / "cache" / "checkerboard-48x32").glob("timings-*.json")
    cached = set(json.loads(timings.read_text()).values())
    # (as the timer records: relative to no AA's, times no AA's)
    noaa_ms = record["no_aa"]["ms"]
    assert {noaa_ms / 1e3} | {v["relative_time"] * noaa_ms / 1e3 for v in record["msaa"]} <= cached


def test_a_resumed_search_shows_no_search_time(smoke):
    """A search that went on from an earlier process's checkpoint was not timed end to end:
    the report says 'resumed' and leaves it out of the 10-minute count."""
    from benchmarks._report import scene_row, write_report

    out, _ = smoke
    record = json.loads((out / "scenes" / "checkerboard.json").read_text())
    assert record["search"]["resumed"] is False
    total = record["search"]["prepare_s"] + record["search"]["ours_s"]
    searched = total - record["search"]["phases_s"]["validation"]  # as run(..., validate=0)
    assert f"| {searched:.0f} s ({total:.0f} s) |" in scene_row(record)
    record["search"]["resumed"] = True
    assert "| resumed |" in scene_row(record)
    text = write_report(out / "resumed" / "report.md", [record], {
        "command": "test", "date": "today", "budget": "smoke", "width": 48, "height": 32,
        "time_budget": 20.0, "seconds": 1.0, **provenance()}).read_text()
    assert "within 10 minutes: **0/0** scenes timed end to end, and **0/0** with" in text
    assert "All 1 records are of one run" in text


def test_rerun_reuses_the_finished_scene(smoke, capsys):
    out, args = smoke
    before = (out / "scenes" / "checkerboard.json").read_text()
    assert bench.main(args) == 0
    assert "finished in an earlier run" in capsys.readouterr().err
    assert "(records of checkerboard reused from earlier runs)" in (out / "report.md").read_text()
    assert (out / "scenes" / "checkerboard.json").read_text() == before


def test_a_record_made_by_other_code_is_made_again(smoke, capsys):
    """Records are one run only if the same code made them on the same machine: a rerun
    remakes a record whose code fingerprint differs; --report-only reuses it and says so."""
    out, args = smoke
    path = out / "scenes" / "checkerboard.json"
    record = json.loads(path.read_text())
    assert same_run(record["made"], provenance())
    record["made"]["code"] = "0" * 16
    path.write_text(json.dumps(record))
    assert bench.main(args + ["--report-only"]) == 0
    assert ("All 1 records are of one run, made by code `0000000000000000`" in
            (out / "report.md").read_text()
            and "**not this checkout's code**" in (out / "report.md").read_text())
    assert json.loads(path.read_text())["made"]["code"] == "0" * 16
    capsys.readouterr()
    assert bench.main(args) == 0
    assert "made by other code" in capsys.readouterr().err
    assert json.loads(path.read_text())["made"]["code"] == provenance()["code"]
    assert "All 1 records are of one run" in (out / "report.md").read_text()


def test_records_of_two_codes_are_not_one_run():
    from benchmarks._report import _one_run

    made = provenance()
    records = [{"scene": "a", "made": made}, {"scene": "b", "made": {**made, "code": "0" * 16}}]
    assert _one_run(records, made).startswith("**Not one run**: the records of b ")
    assert _one_run(records[:1], made).startswith(
        "All 1 records are of one run: made by the same code")


@pytest.mark.parametrize("edit, same", [
    ("x = 1  # a comment\n", True),
    ('"""A docstring."""\nx = 1\n', True),
    ("x = 2\n", False),
])
def test_the_code_fingerprint_ignores_comments_and_docstrings(edit, same):
    assert (fingerprint_sources({"m.py": edit}) == fingerprint_sources({"m.py": "x = 1\n"})) == same


def test_gpu_report_runs_at_a_tiny_size(smoke):
    out, _ = smoke
    assert bench.main(["--gpu-report", "--scenes", "checkerboard", "--size", "32x24",
                       "--out", str(out)]) == 0
    rows = json.loads((out / "gpu" / "report.json").read_text())["rows"]
    assert [r["variant"] for r in rows[:3]] == ["no AA", "msaa8", "msaa32"]
    assert any(r["variant"].startswith("ours") for r in rows)
    assert all(r["ms"] > 0 and 0 <= r["error"] < 1 for r in rows)


def test_bad_arguments_are_clear_errors(capsys):
    with pytest.raises(SystemExit):
        bench.main(["--size", "big"])
    assert "--size must look like 480x320" in capsys.readouterr().err
    assert bench.main(["--scenes", "teapot", "--out", "/nonexistent"]) == 2


def test_msaa_interpolation_is_exact_on_a_power_law():
    """On a Monte Carlo curve (error = c / sqrt(time)) the log-log interpolation and the
    extrapolation past the last count are exact; dominance and the paper's choices behave."""
    from benchmarks import _compare as cmp

    curve = [(t, 0.2 / math.sqrt(t)) for t in (1.0, 2.0, 4.0, 8.0, 16.0, 32.0)]
    for t in (1.5, 3.0, 20.0, 100.0):
        err, extrapolated = cmp.msaa_error_at(curve, t)
        assert err == pytest.approx(0.2 / math.sqrt(t), rel=1e-12) and extrapolated == (t > 32)
        back, _ = cmp.msaa_time_for(curve, err)
        assert back == pytest.approx(t, rel=1e-9)
    assert cmp.msaa_error_at(curve, 0.5) == (0.2, False)
    assert cmp.dominates([(1, 0.1), (3, 0.01)], [(2, 0.1), (3, 0.02)])
    assert not cmp.dominates([(1, 0.1)], [(0.5, 0.2)])
    assert cmp.dominates([(1.05, 0.1)], [(1.0, 0.1)], time_slack=1.1)
    assert not cmp.dominates([(1.0, 0.1004)], [(1.0, 0.1)], time_slack=1.1)
    assert cmp.dominates([(1.0, 0.1004)], [(1.0, 0.1)], error_slack=0.005)
    assert not cmp.dominates([(1.2, 0.1004)], [(1.0, 0.1)], time_slack=1.1, error_slack=0.005)
    points = [(1, 0.3), (4, 0.1), (9, 0.05)]
    assert cmp.choose_within(points, 5) == 1 and cmp.choose_within(points, 0.5) == 0
    close = [(2.24, 0.02153), (8.63, 0.02141), (11.0, 0.0214)]  # bricks' points, in effect
    assert cmp.choose_within(close, 20) == 2 and cmp.choose_within(close, 20, 0.01) == 0
    assert cmp.choose_within(close, 20, 0.0005) == 1  # within 0.05% of 0.0214: 0.02141 too
    assert cmp.closest_in_time(points, 5) == 1 and cmp.lowest_error(points) == 2
    assert cmp.pareto([(2, 0.1), (1, 0.2), (3, 0.15), (4, 0.05)]) == [1, 0, 3]


def test_a_uniform_genome_is_timed_as_its_preset():
    """The search's uniform guesses (one gene on every node) compute the same program as the
    benchmark's presets, so they share one timing; other genomes keep their own."""
    import numpy as np

    import smoothjax
    from benchmarks._scene import program_key
    from smoothjax.render import render
    from smoothjax.scenes import get_scene

    fn = get_scene("checkerboard", width=24, height=16).fn
    nodes = smoothjax.nodes(fn, 1.0, 1.0, 0.0, sigma=(0.5, 0.5), argnums=(0, 1))
    preset = smoothjax.Policy.preset("msaa4")
    genome = np.tile(np.asarray(preset.uniform_gene, np.int32), (len(nodes), 1))
    uniform = smoothjax.Policy.from_genome(nodes, genome, rho=np.full(len(nodes), 0.3, np.float32))
    assert program_key(uniform) == program_key(preset)
    images = [render(smoothjax.smooth(fn, (0.5, 0.5), argnums=(0, 1), policy=p,
                                      key=jax.random.PRNGKey(0)), 24, 16)
              for p in (preset, uniform)]
    np.testing.assert_array_equal(*images)
    mixed = genome.copy()
    mixed[0] = smoothjax.Policy.preset("gaussian").uniform_gene
    assert program_key(smoothjax.Policy.from_genome(nodes, mixed)) != program_key(preset)


def test_the_benchmark_renders_the_searchs_programs_without_compiling_them_again(tmp_path):
    """A frontier point the search timed is rendered with the timer's program object, whose
    compilation jax has cached; a variance-adjusted policy is a new program."""
    import numpy as np

    import smoothjax
    from benchmarks._budget import BUDGETS
    from benchmarks._scene import SceneBench
    from smoothjax.search._cost_model import KEPT_PROGRAMS, StaticTimer

    bench = SceneBench("checkerboard", 24, 16, BUDGETS["smoke"], tmp_path, print)
    x = np.linspace(0.0, 23.0, 8, dtype=np.float32)
    nodes = smoothjax.nodes(bench.fn, x, x, 0.0 * x, sigma=(0.5, 0.5), argnums=(0, 1))
    rho = np.zeros(len(nodes), np.float32)
    bench.timer = StaticTimer(bench.fn, (0.5, 0.5), (0, 1), (x, x, 0.0 * x), nodes, rho=rho,
                              frame=bench.frame)
    genomes = [np.tile(np.asarray(smoothjax.Policy.preset(p).uniform_gene, np.int32),
                       (len(nodes), 1))
               for p in ("gaussian", "box")]
    first = bench.timer.program(genomes[0])
    assert bench.smoothed(smoothjax.Policy.from_genome(nodes, genomes[0], rho=rho)) is first
    assert bench.timer.program(genomes[1]) is not first
    adjusted = smoothjax.Policy(genomes[0], rho, std_scale=np.ones(len(nodes), np.float32),
                                node_paths=[n.path for n in nodes])
    assert bench.smoothed(adjusted) is not first
    for i in range(KEPT_PROGRAMS):  # the oldest programs are let go
        g = genomes[1].copy()
        g[:, 2], g[1, 0], g[2, 0] = i % 5, (i // 5) % 8, i // 40
        bench.timer.program(g)
    assert bench.timer.program(genomes[0]) is not first


@pytest.mark.parametrize("noaa_ms, frame_ms, expected", [
    (10.0, 50.0, 1), (50.0, 50.0, 1), (51.0, 50.0, 5), (103.0, 50.0, 9), (108.0, 50.0, 9),
    (109.0, 50.0, 10), (1e5, 50.0, 40), (206.0, None, 1),
])
def test_a_slow_scenes_search_times_a_strided_frame(noaa_ms, frame_ms, expected):
    """A scene whose no AA takes over `search_frame_ms` has its search time programs on every
    k-th block of rows, k the smallest stride at which no AA takes at most `strided_frame_ms`
    (12 ms), and at most one block; faster scenes are timed whole."""
    import dataclasses

    from benchmarks._budget import BUDGETS
    from benchmarks._scene import search_stride

    budget = dataclasses.replace(BUDGETS["paper"], search_frame_ms=frame_ms)
    assert search_stride(noaa_ms, budget, 40) == expected


@pytest.mark.parametrize("choice, flags, expected", [
    ("auto", "", f"--xla_force_host_platform_device_count={os.cpu_count()}"),
    ("3", "--xla_cpu_foo", "--xla_cpu_foo --xla_force_host_platform_device_count=3"),
    ("1", "--xla_cpu_foo", "--xla_cpu_foo"),
    ("4", "--xla_force_host_platform_device_count=2", "--xla_force_host_platform_device_count=2"),
])
def test_host_devices_are_asked_of_xla_before_it_starts(monkeypatch, choice, flags, expected):
    """The benchmark splits the CPU into one XLA device per core (the search shards its
    populations over them) unless told otherwise or the XLA_FLAGS already say."""
    import smoothjax._xla

    monkeypatch.setattr(smoothjax._xla, "_backends_initialized", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", flags)
    if os.cpu_count() == 1 and choice == "auto":
        expected = ""
    bench._use_host_devices(choice)
    assert os.environ["XLA_FLAGS"] == expected


def test_host_devices_must_be_auto_or_a_count():
    with pytest.raises(SystemExit):
        bench._parser().parse_args(["--host-devices", "two"])
    assert bench._parser().parse_args(["--host-devices", "2"]).host_devices == "2"


def test_compare_runs_sums_search_with_and_without_validation(tmp_path, capsys):
    """`compare_runs` over the scenes both folders have; a record made before the search kept
    its phases counts its validation as search; the cost model's Spearman is averaged."""
    from benchmarks import compare_runs

    def record(phases, seconds, spearman=0.8, msaa8=9.0):
        search = {"prepare_s": 10.0, "ours_s": 50.0, "cost_model": {"spearman": spearman}}
        search |= {"phases_s": phases} if phases else {}
        front = [{"relative_time": 1.0, "error": 0.2}, {"relative_time": 3.0, "error": 0.1}]
        if spearman > 0.9:  # the new frontier: half the error at 3x, a point at 2x
            front = [front[0], {"relative_time": 2.0, "error": 0.1},
                     {"relative_time": 3.0, "error": 0.05}]
        return {"comparison": {"ours_over_msaa_error": 0.4, "best_ours_over_msaa_error": 0.3,
                               "msaa_time_over_ours": 4.0}, "search": search, "seconds": seconds,
                "no_aa": {"ms": 2.0}, "ours": front,
                "msaa": [{"label": "msaa2", "relative_time": 2.5},
                         {"label": "msaa8", "relative_time": msaa8}]}

    old, new = tmp_path / "old", tmp_path / "new"
    for folder, phases, spearman, msaa8 in ((old, None, 0.8, 9.0),
                                            (new, {"validation": 20.0}, 0.95, 6.0)):
        folder.mkdir()
        (folder / "a.json").write_text(json.dumps(record(phases, 100.0, spearman, msaa8)))
    (new / "b.json").write_text(json.dumps(record({"validation": 5.0}, 7.0)))  # in new only
    assert compare_runs.main([str(old), str(new)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "1 scenes in both: a"
    assert lines[3].endswith("| 0.40 | 0.30 | 4.00 | 1 | 0.80 | 0 | 60.00 | 60.00 | 100 |")
    assert lines[4].endswith("| 0.40 | 0.30 | 4.00 | 1 | 0.95 | 1 | 60.00 | 40.00 | 100 |")
    # Scene by scene: at times 1, 2, 3 the new frontier's errors are 1, 1/2 and 1/2 of the old's.
    assert lines[8] == ("| a | 2.00 -> 2.00 | 9.00 -> 6.00 | 0.40 -> 0.40 | 0.30 -> 0.30 "
                        f"| 0.80 -> 0.95 | 2 -> 3 | {0.25 ** (1 / 3):.2f} |")
    assert lines[9] == f"| geo-mean (1 scenes) | | | | | | | {0.25 ** (1 / 3):.2f} (lower on 1) |"
    assert lines[11] == ("per scene, new - old: Spearman mean +0.150, sd nan; log of the error "
                         f"ratio at equal time mean {math.log(0.25) / 3:+.3f}, sd nan")


@pytest.mark.parametrize("old, new, expected", [
    ([(1.0, 0.2)], [(1.0, 0.2)], 1.0),                  # the same frontier
    ([(1.0, 0.2), (2.0, 0.1)], [(1.0, 0.1)], 0.5 ** 0.5),  # lower at 1, level at 2
    ([(2.0, 0.1)], [(1.0, 0.4), (2.0, 0.2)], 2.0),      # time 1: old has nothing, not counted
    ([(2.0, 0.1)], [(1.0, 0.4)], 4.0),                  # new's 1x point is its best at 2x
])
def test_error_ratio_at_equal_time_compares_best_errors_within_each_time(old, new, expected):
    from benchmarks.compare_runs import error_ratio_at_equal_time

    assert error_ratio_at_equal_time(old, new) == pytest.approx(expected)


def test_msaa_counts_table_compares_our_best_error_within_each_counts_time():
    from benchmarks._report import _msaa_count_lines

    def variant(label, time, error):
        return {"label": label, "relative_time": time, "error": error}

    msaa = [variant("msaa2", 2.0, 0.1), variant("msaa4", 3.0, 0.05), variant("msaa8", 5.0, 0.03)]
    records = [
        # ours at 1x 0.2 and 3x 0.05: nothing as good within msaa2's 2x (0.2 / 0.1), msaa4
        # itself at 3x (level), 0.05 the best within msaa8's 5x (0.05 / 0.03)
        {"scene": "a", "msaa": msaa, "ours": [variant("x", 1.0, 0.2), variant("y", 3.0, 0.05)]},
        {"scene": "b", "msaa": msaa[:2], "ours": [variant("z", 1.5, 0.025)]},  # no msaa8 here
    ]
    records[0]["ours"].append(variant("w", 5.4, 0.03))  # 8% slower than msaa8: level in slack
    lines = _msaa_count_lines(records)
    assert lines[0] == "| scene | msaa2 | msaa4 | msaa8 |"
    assert lines[2:4] == ["| a | 2.00 | 1.00 | 1.67 |", "| b | 0.25 | 0.50 | - |"]
    assert lines[-1] == ("Of the 5 (scene, count) pairs our frontier is more accurate than MSAA "
                         "within MSAA's time on **2**, level (within 1%) on 1 and less accurate "
                         "on **2** (1 of them level within 10% more time, the dominance "
                         "column's time slack); more accurate at some count on **1/2** scenes.")


def test_cpu_steal_is_the_steal_columns_share_of_the_cpu_time_between_two_reads(monkeypatch):
    """/proc/stat's first line: user nice system idle iowait irq softirq steal (guest ...)."""
    reads = iter([[100, 0, 50, 800, 0, 0, 0, 50, 7], [160, 0, 70, 900, 10, 0, 0, 110, 9], None])
    monkeypatch.setattr(_provenance, "_cpu_jiffies", lambda: next(reads))
    steal = CpuSteal()
    assert steal.share() == pytest.approx(60 / 250)
    assert steal.share() is None  # no /proc/stat: unknown, not zero


def test_the_scenes_emitter_choice_is_recorded_and_a_resumed_run_keeps_it(smoke, tmp_path):
    from smoothjax._files import write_json_atomic
    import smoothjax
    from benchmarks._budget import BUDGETS
    from benchmarks._scene import LOOP_EMITTER_MARGIN, SceneBench

    out, _ = smoke
    emitters = json.loads((out / "scenes" / "checkerboard.json").read_text())["search"]["emitters"]
    ratios = emitters["gaussian_relative_time"]
    loop_known = smoothjax.compiler_options_supported(smoothjax.LOOP_EMITTERS)
    assert set(ratios) == ({"fusion", "loop"} if loop_known else {"fusion"})
    assert all(r > 0 for r in ratios.values())
    loop_wins = ratios["fusion"] > LOOP_EMITTER_MARGIN * ratios.get("loop", float("inf"))
    assert emitters["chosen"] == ("loop" if loop_wins else "fusion")
    bench = SceneBench("checkerboard", 24, 16, BUDGETS["smoke"], tmp_path, print)
    write_json_atomic(tmp_path / "checkerboard-24x16-stride1-emitters.json",
                      {"gaussian_relative_time": {"fusion": 9.0, "loop": 3.0}, "chosen": "loop",
                       "seconds": 1.0})
    assert bench.choose_emitters(1, tmp_path)["chosen"] == "loop"
    assert bench.search_options == smoothjax.LOOP_EMITTERS


def test_a_report_of_records_from_several_runs(smoke, tmp_path, capsys):
    """--records-from: each scene's record from the last run folder that has one, the report
    saying which were made by other code and showing that folder's images."""
    import shutil

    out, args = smoke
    other = tmp_path / "other"
    shutil.copytree(out / "scenes", other / "scenes")
    path = other / "scenes" / "checkerboard.json"
    record = json.loads(path.read_text())
    record["made"]["code"] = "1" * 16
    path.write_text(json.dumps(record))
    combined = tmp_path / "combined"
    flags = ["--budget", "smoke", "--scenes", "checkerboard", "--size", "48x32",
             "--out", str(combined), "--report-only"]
    assert bench.main(flags + ["--records-from", str(out), str(other)]) == 0
    report = (combined / "report.md").read_text()
    assert "made by code `1111111111111111`" in report and "**not this checkout's code**" in report
    assert "](../other/images/checkerboard.png)" in report
    assert not (combined / "scenes").exists()  # nothing copied, nothing remade
    assert bench.main(flags + ["--records-from", str(other), str(out)]) == 0
    assert "All 1 records are of one run" in (combined / "report.md").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        bench.main(args + ["--records-from", str(out)])  # only with --report-only
    assert "--records-from only goes with --report-only" in capsys.readouterr().err
