"""The probes in `benchmarks/` are developer tools run by hand: each explains its command line,
and a wrong scene name is a usage error before any work starts (not a traceback minutes later)."""

import importlib
from pathlib import Path

import pytest

import benchmarks

PROBES = sorted(p.stem for p in Path(benchmarks.__file__).parent.glob("probe_*.py"))
SCENE_PROBES = ["probe_affine_fusion", "probe_block_stride", "probe_compile", "probe_emitters",
                "probe_compile_threads", "probe_dce", "probe_frontier_timing", "probe_population",
                "probe_search_time", "probe_timing_noise", "probe_timing_repeat",
                "probe_variant_timing",
                "probe_validation_retime"]


def test_the_probes_are_found():
    assert set(SCENE_PROBES) < set(PROBES)


@pytest.mark.parametrize("probe", PROBES)
def test_every_probe_explains_its_command_line(probe, capsys):
    module = importlib.import_module(f"benchmarks.{probe}")
    with pytest.raises(SystemExit) as stopped:
        module.main(["--help"])
    assert stopped.value.code == 0
    shown = capsys.readouterr().out
    assert shown.startswith(f"usage: python -m benchmarks.{probe}")
    assert module.__doc__.strip().splitlines()[0] in shown  # the docstring's summary line


@pytest.mark.parametrize("probe", SCENE_PROBES)
def test_a_probe_refuses_an_unknown_scene_by_name(probe, capsys):
    module = importlib.import_module(f"benchmarks.{probe}")
    with pytest.raises(SystemExit) as stopped:
        module.main(["no_such_scene", "1", "2"])
    assert stopped.value.code == 2
    error = capsys.readouterr().err
    assert "invalid choice: 'no_such_scene'" in error and "bricks_ripples" in error
