"""The XLA setting smoothed programs are compiled with: multi-output fusion on the CPU."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import pytest

import smoothjax
from smoothjax._xla import MULTI_OUTPUT_FUSION, with_multi_output_fusion

OPTION = "--xla_backend_extra_options=" + MULTI_OUTPUT_FUSION


@pytest.mark.parametrize(
    "flags, expected",
    [
        ("", OPTION),
        ("--xla_force_host_platform_device_count=4",
         "--xla_force_host_platform_device_count=4 " + OPTION),
        ("--xla_backend_extra_options=other_option",
         "--xla_backend_extra_options=other_option," + MULTI_OUTPUT_FUSION),
        (OPTION + " --xla_backend_optimization_level=0",
         OPTION + " --xla_backend_optimization_level=0"),
    ],
)
def test_the_option_joins_existing_flags_once(flags, expected):
    assert with_multi_output_fusion(flags) == expected


_PROGRAM = textwrap.dedent("""
    import sys
    import smoothjax
    if sys.argv[1] == "on":
        assert smoothjax.enable_multi_output_fusion()
    import jax, jax.numpy as jnp
    f = lambda x, y: jnp.maximum(x * y, 0.0) ** 10 / (1.0 + y * y) + jnp.sin(x) * y
    s = smoothjax.smooth(f, 0.5, argnums=(0, 1), policy=smoothjax.Policy.preset("gaussian"))
    x = jnp.linspace(0.0, 1.0, 64)
    print(jax.jit(s).lower(x, x).compile().as_text().count(" fusion("))
""")


def _fusions(mode: str) -> int:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", _PROGRAM, mode], env=env, check=True,
                         capture_output=True, text=True, timeout=300)
    return int(out.stdout.split()[-1])


def test_enabling_it_before_jax_starts_fuses_the_program_into_one_loop():
    assert _fusions("on") == 1


@pytest.mark.skipif(tuple(int(p) for p in jax.__version__.split(".")[:2]) >= (0, 11),
                    reason="the XLA of jax 0.11+ fuses this small program into one loop without "
                           "the option too (it still splits whole scenes: see smoothjax/_xla.py)")
def test_without_it_xla_splits_a_nodes_mean_and_variance_into_several_loops():
    """Without the option XLA:CPU splits this smoothed program into several loops (and computes
    the sub-expressions they share in each); the option is what makes it one."""
    assert _fusions("off") > 1


def test_enabling_it_too_late_warns_and_changes_nothing(monkeypatch):
    jnp.ones(2).block_until_ready()  # JAX's backends exist from here on
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_optimization_level=2")
    with pytest.warns(RuntimeWarning, match="before the first JAX computation"):
        assert smoothjax.enable_multi_output_fusion() is False
    assert os.environ["XLA_FLAGS"] == "--xla_backend_optimization_level=2"


def test_timings_are_cached_per_xla_code_flags(monkeypatch):
    """A time measured under other XLA flags is not reused, except for the count of simulated host
    devices, which does not change a program's code."""
    from smoothjax.search import StaticTimer

    f = lambda x: jnp.sin(x) * x  # noqa: E731
    x = jnp.linspace(0.0, 1.0, 8)
    nodes = smoothjax.nodes(f, x, sigma=0.5)

    def context(flags):
        monkeypatch.setenv("XLA_FLAGS", flags)
        return StaticTimer(f, 0.5, 0, (x,), nodes).context

    assert context(OPTION) != context("")
    assert context(OPTION) == context(OPTION + " --xla_force_host_platform_device_count=4")


@pytest.mark.parametrize("choice", ["on", "off", "auto"])
def test_the_benchmark_turns_the_option_on_where_it_helps_msaa_too(choice):
    from benchmarks.run import _wants_multi_output_fusion

    newer = tuple(int(p) for p in jax.__version__.split(".")[:2]) >= (0, 11)
    expected = {"on": True, "off": False, "auto": not newer}[choice]
    assert _wants_multi_output_fusion(choice) is expected


_VMAPPED_NELDER_MEAD = textwrap.dedent("""
    import sys
    import smoothjax
    if sys.argv[1] == "on":
        assert smoothjax.enable_multi_output_fusion()
    import jax, jax.numpy as jnp, optimistix as optx
    def one(c):
        f = lambda y, _: (y[0] - c[0]) ** 2 + (y[1] - c[1]) ** 2 + (y[2] - c[2]) ** 2
        sol = optx.minimise(f, optx.NelderMead(rtol=1e-4, atol=1e-6), (jnp.float32(0.0),) * 3,
                            max_steps=1000, throw=False)
        return sol.value[0]
    print(float(jax.jit(jax.vmap(one))(jnp.ones((4, 3)))[0]))
""")


@pytest.mark.skipif(tuple(int(p) for p in jax.__version__.split(".")[:2]) >= (0, 11),
                    reason="jax 0.12.1's XLA compiles this program with the option on")
def test_the_option_aborts_xla_on_a_vmapped_nelder_mead_with_jax_0_10():
    """A hazard of the option, which XLA:CPU leaves off by default: jax 0.10.2's XLA fails a
    CHECK in its loop-fusion emitter (symbolic_map.cc) and aborts the process compiling a vmapped
    optimistix Nelder-Mead. Without the option the same program runs. smoothjax never vmaps its
    Nelder-Mead (the variance adjustment runs one solve per policy)."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    run = lambda mode: subprocess.run([sys.executable, "-c", _VMAPPED_NELDER_MEAD, mode],
                                      env=env, capture_output=True, text=True, timeout=300)
    off = run("off")
    assert off.returncode == 0 and abs(float(off.stdout.split()[-1]) - 1.0) < 0.05, off.stderr
    on = run("on")
    assert on.returncode != 0 and "Check failed" in on.stderr, on.stdout


_OLD_XLA = tuple(int(p) for p in jax.__version__.split(".")[:2]) < (0, 11)
needs_loop_emitters = pytest.mark.skipif(
    not smoothjax.compiler_options_supported(smoothjax.LOOP_EMITTERS),
    reason="this XLA has no loop emitters option (jax 0.12.1's has not)")


def test_the_loop_emitters_option_is_known_to_jax_0_10s_xla_and_a_made_up_one_to_none():
    assert smoothjax.compiler_options_supported(smoothjax.LOOP_EMITTERS) == _OLD_XLA
    assert not smoothjax.compiler_options_supported({"xla_cpu_no_such_option": True})


@needs_loop_emitters
def test_a_frame_compiled_with_the_loop_emitters_renders_the_same_image():
    from smoothjax.render import SIGMA_PX, render_planar
    from smoothjax.scenes import get_scene

    scene = get_scene("checkerboard_bumps", width=48, height=32)
    fn = smoothjax.smooth(scene.fn, SIGMA_PX, argnums=(0, 1), policy="gaussian")
    fusion = render_planar(fn, 48, 32)
    loop = render_planar(fn, 48, 32, compiler_options=smoothjax.LOOP_EMITTERS)
    for a, b in zip(fusion, loop):
        assert jnp.allclose(a, b, rtol=1e-5, atol=1e-6)


def test_a_frame_with_an_option_xla_does_not_know_names_it():
    from smoothjax.render import render_planar

    with pytest.raises(Exception, match="xla_cpu_no_such_option"):
        render_planar(lambda x, y, t: x + y, 8, 4, compiler_options={"xla_cpu_no_such_option": 1})


@pytest.mark.parametrize("ratios, chosen", [
    ({"fusion": 17.9, "loop": 6.2}, "loop"),    # checkerboard_bumps (probe_emitters, stride 10)
    ({"fusion": 5.0, "loop": 3.7}, "fusion"),   # faster, but not by the margin
    ({"fusion": 2.7, "loop": 4.7}, "fusion"),
    ({"fusion": 2.7}, "fusion"),                # an XLA without the option
])
def test_the_benchmark_takes_the_loop_emitters_only_where_they_win_by_the_margin(ratios, chosen):
    from benchmarks._scene import chosen_emitters

    assert chosen_emitters(ratios) == chosen
