"""Compiled once per structure: a second run in the same process that changes only physical
values (moduli, densities, sound speed, end time) or the step ratio ``m`` compiles nothing;
one that changes the structure (a mesh size) compiles its own chunk and start. Counted with
the backend-compile events of :mod:`jax.monitoring` (:class:`jaxfsi.compilation.CompileMeter`).
And the persistent compilation cache: on by default, off on request, never an error."""

import json
import os
import subprocess
import sys

import pytest

from jaxfsi.compilation import CompileMeter
from jaxfsi.runner import run_scene
from jaxfsi.scenes.params import unflatten
from jaxfsi.scenes.registry import get

#: per scene: a small configuration and a second one that differs in physical values and in
#: its end time only
PAIRS = {
    "shock-1d": (
        {"fluid.particles": 100, "solid.elements": 10, "t_end": 2e-4},
        {"fluid.particles": 100, "solid.elements": 10, "t_end": 2.1e-4, "solid.E": 3e10, "fluid.rho0": 990.0},
    ),
    # the 2-D sizes are those of the scenes' I/O tests (test_scenes_2d_io, test_coupled_2d_io,
    # test_dam_break_elastic_wall), whose programs the session's persistent cache may hold
    "still-tank": (
        {"fluid.dx": 0.02, "t_end": 0.0044, "precision": "float64"},
        {"fluid.dx": 0.02, "t_end": 0.006, "precision": "float64", "fluid.c0": 25.0, "fluid.rho0": 1010.0},
    ),
    "dam-break": (
        {"fluid.dx": 0.02, "t_end": 0.005, "precision": "float32"},
        {"fluid.dx": 0.02, "t_end": 0.006, "precision": "float32", "fluid.rho0": 1010.0, "fluid.g": 9.7},
    ),
    "hydrostatic-plate": (
        {"fluid.dx": 0.1, "t_end": 0.006},
        {"fluid.dx": 0.1, "t_end": 0.007, "fluid.rho0": 1010.0, "fluid.g": 9.7},
    ),
    "dam-break-elastic-wall": (
        {"fluid.dx": 0.005, "t_end": 0.01, "precision": "float64"},
        {"fluid.dx": 0.005, "t_end": 0.012, "precision": "float64", "fluid.rho0": 1010.0, "fluid.g": 9.7},
    ),
}


def _run(name, values):
    scene = get(name)
    with CompileMeter() as meter:
        summary = run_scene(name, unflatten(scene.params, values), None, progress=False, plots=False)
    return summary, meter.stats


@pytest.mark.parametrize("name", list(PAIRS))
def test_second_run_with_other_physical_values_compiles_nothing(name):
    first, second = PAIRS[name]
    s1, c1 = _run(name, first)
    s2, c2 = _run(name, second)
    assert s2.get("m") == s1.get("m")  # the structure is the same (m from the limits included)
    assert s2["steps"] != s1["steps"]  # another end time and step: the same programs
    # (the first run may compile nothing: earlier tests of this process built the same structure)
    assert c2.backend_compiles == 0, f"recompiled: {c2.names}"
    assert s2["backend_compiles"] == 0


def test_the_meter_counts_compiles():
    """The counter itself: a program never seen before is one backend compile, its second
    call none."""
    import jax
    import jax.numpy as jnp

    f = jax.jit(lambda x: jnp.sin(x) * 3.25 + 0.125)  # a new function object: a new program
    x = jnp.arange(7.0)
    y = (x + 1).block_until_ready()
    with CompileMeter() as first:
        f(x).block_until_ready()
    with CompileMeter() as second:
        f(y).block_until_ready()
    assert first.stats.backend_compiles == 1 and first.stats.seconds > 0, first.stats
    assert second.stats.backend_compiles == 0, second.stats


def test_overlapping_compile_events_count_once():
    """Compile seconds are wall time: a nested event (a jitted function traced inside another's
    trace) adds nothing; disjoint ones add up. A sum of durations once made a short run's
    stepping time (its elapsed time less its compile time) come out below zero."""
    from jaxfsi.compilation import CompileStats

    s = CompileStats()
    s.cover(1.0, 1.5)  # inner trace
    s.cover(0.8, 2.0)  # the outer trace that holds it
    assert s.seconds == pytest.approx(1.2, abs=1e-12)
    s.cover(1.9, 2.5)  # overlaps the end of the last one
    assert s.seconds == pytest.approx(1.7, abs=1e-12)
    s.cover(3.0, 3.25)  # disjoint
    assert s.seconds == pytest.approx(1.95, abs=1e-12)
    assert s.spans == [(0.8, 2.5), (3.0, 3.25)]

    # the meter's seconds never exceed the elapsed time of what it measured
    import time

    import jax
    import jax.numpy as jnp

    inner = jax.jit(lambda x: jnp.cos(x) * 1.375)
    outer = jax.jit(lambda x: jax.lax.fori_loop(0, 3, lambda i, y: inner(y) + 0.5, x))
    t0 = time.perf_counter()
    with CompileMeter() as m:
        outer(jnp.arange(5.0)).block_until_ready()
    assert 0 < m.stats.seconds <= time.perf_counter() - t0


def test_a_new_step_ratio_compiles_nothing_a_new_mesh_compiles_the_chunk_and_start():
    """The step ratio ``m`` is traced in the host loop's programs (the micro-step loops are
    while loops there): a run at another ``m`` compiles nothing. A bar of another element
    count is another structure: its chunk and its start are compiled anew (and the build's
    few eager operations on arrays of the new size), no other program of the run."""
    base = {"fluid.particles": 100, "solid.elements": 10, "t_end": 2e-4, "scheme": "mgc"}
    s2, _ = _run("shock-1d", {**base, "m": 2})
    s4, c = _run("shock-1d", {**base, "m": 4, "solid.E": 3e10})
    assert (s2["m"], s4["m"]) == (2, 4)
    assert c.backend_compiles == 0, c.names
    _, c = _run("shock-1d", {**base, "m": 4, "solid.elements": 12})
    programs = sorted(n for n in c.names if n.startswith("jit(_"))
    assert programs == ["jit(_coupled_chunk)", "jit(_coupled_start)"], c.names


@pytest.mark.parametrize("kind", ["gc", "fluid-gc"])
def test_the_traced_ratio_runs_the_static_ratio_steps(kind):
    """The host loop's programs (``m`` traced, while loops, sums in the loop's carry) give the
    records of the differentiable rollout (``m`` static, scans) to 1e-12 relative."""
    import dataclasses

    import jax
    import numpy as np

    from jaxfsi.diff import NoCheckpoint, rollout
    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.simulate import simulate

    p = sc.Shock1DParams(snapshots=0, scheme=sc.SchemeKind(kind), m=3)
    p = dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=100), solid=dataclasses.replace(p.solid, elements=10)
    )
    model, scheme, f0, s0 = sc.build(p)
    assert scheme.m_ratio == 3 and scheme.traced_ratio().m_ratio is None
    ref = simulate(model, scheme, f0, s0, 20, progress=False).records
    _, rec = jax.jit(lambda mo: rollout(mo, scheme, f0, s0, 20, NoCheckpoint()))(model)
    for name in ("u_interface", "p_interface", "work_fluid", "work_solid", "interface_impulse_fluid"):
        a, b = np.asarray(getattr(rec, name)), ref[name]
        assert a.shape == b.shape and a.shape[0] == 21
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), name


def _cli(tmp_path, cache, *extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["JAXFSI_CACHE_DIR"] = str(cache)
    out = tmp_path / f"run{len(list(tmp_path.iterdir()))}"
    cmd = [sys.executable, "-m", "jaxfsi.cli", "run", "shock-1d", "--no-progress", "--no-plots", "--out", str(out)]
    cmd += ["--set", "fluid.particles=100", "--set", "solid.elements=10", "--set", "t_end=2e-4", *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads((out / "summary.json").read_text()), p.stderr


def test_persistent_cache_second_process_hits_and_the_off_switches(tmp_path):
    """A second process hits the cache; off by the environment (checked in a bare process:
    the switch is read before anything compiles), off by the flag, and a directory that
    cannot be written: one warning line, the run goes on. The results never depend on it."""
    cache = tmp_path / "xla"
    runs = tmp_path / "runs"
    runs.mkdir()
    a, _ = _cli(runs, cache)
    b, _ = _cli(runs, cache)
    assert a["compile_cache"] == "miss" and any(cache.iterdir())
    assert b["compile_cache"] == "hit"
    # measured: 6-9 s cold, 0.3-0.6 s from the cache on a 2-core CPU
    assert b["compile_time_s"] < 0.5 * a["compile_time_s"]
    assert b["errors"] == a["errors"]

    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["JAXFSI_CACHE_DIR"] = "off"
    probe = "from jaxfsi.compilation import cache_enabled, enable_cache; print(enable_cache(), cache_enabled())"
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
    assert p.returncode == 0 and p.stdout.split() == ["off", "False"], p.stderr

    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    bad, err = _cli(runs, blocker / "xla")
    assert bad["compile_cache"] == "off"
    assert err.count("compilation cache off") == 1 and str(blocker) in err
    assert bad["errors"] == a["errors"]
    flag, _ = _cli(runs, tmp_path / "unused", "--no-cache")
    assert flag["compile_cache"] == "off" and not (tmp_path / "unused").exists()
