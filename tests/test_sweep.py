"""Sweeps (jaxfsi.sweep): each member of a batched, vmapped run equals its serial run, on one
device and on four forced host devices; the files; the CLI through a tiny argparse;
structural parameters refused in one line (exit 2); a failing member named."""

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

import jaxfsi
from jaxfsi import cli_sweep
from jaxfsi.runner_coupled import energy_series
from jaxfsi.scenes import shock_1d as sc
from jaxfsi.simulate import CoupledProgram, simulate
from jaxfsi.sweep import BatchedProgram, Range
from jaxfsi.sweep.devices import batch_mesh

#: three bar moduli (Pa); the stiffest one's solid limit (2.13e-6 s) is below the fluid's
#: (2.5e-6 s), so the members share its step
E_VALUES = (2.0e10, 6.75e10, 1.2e12)
#: members against their serial runs, relative to each field's largest magnitude
TOL = 1e-10
#: end time (s): past the bar's first reflection (0.4 ms at E = 67.5 GPa)
T_END = 1e-3


def small() -> sc.Shock1DParams:
    """conftest's ``small_params`` (200 particles, 20 elements) to 1 ms; no snapshots."""
    p = sc.Shock1DParams(snapshots=0, t_end=T_END)
    return dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=200), solid=dataclasses.replace(p.solid, elements=20)
    )


def relative_difference(a: dict, b: dict) -> float:
    """The largest ``max|a - b| / max|b|`` over the fields of ``b`` (0 for all-zero fields)."""
    worst = 0.0
    for k, v in b.items():
        if np.size(v) == 0:
            continue
        scale = float(np.max(np.abs(v)))
        if scale > 0:
            worst = max(worst, float(np.max(np.abs(np.asarray(a[k]) - v))) / scale)
    return worst


FOUR_DEVICES = textwrap.dedent(
    """
    import argparse, os, sys
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import jax
    assert len(jax.devices()) == 4, jax.devices()
    from jaxfsi import cli_sweep
    ap = argparse.ArgumentParser()
    cli_sweep.add_parser(ap.add_subparsers(dest="command"))
    sys.exit(cli_sweep.main(ap.parse_args(sys.argv[1:])))
    """
)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """Started first, in a fresh process with 4 forced host devices: `jaxfsi sweep shock-1d
    --values solid.E=...` (``cli_sweep`` through a tiny argparse; 3 members padded to 4, one
    per device). Meanwhile, here on one device, ``jaxfsi.sweep`` of the same members with
    ``max_batch=2`` (two pieces, the second padded), then each member's serial run
    (:func:`jaxfsi.simulate.simulate` with the member's parameters)."""
    out = tmp_path_factory.mktemp("sweep")
    script = out / "sweep_cli.py"
    script.write_text(FOUR_DEVICES)
    sets = ["fluid.particles=200", "solid.elements=20", "snapshots=0", f"t_end={T_END!r}"]
    values = "solid.E=" + ",".join(repr(e) for e in E_VALUES)
    argv = ["sweep", "shock-1d", "--values", values, *sum((["--set", s] for s in sets), [])]
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    cmd = [sys.executable, str(script), *argv, "--out", str(out / "s4"), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        one = jaxfsi.sweep("shock-1d", small(), {"solid.E": E_VALUES}, max_batch=2, plots=False)
        serial = []
        for p in one.params:
            model, scheme, f0, s0 = sc.build(p)
            serial.append(simulate(model, scheme, f0, s0, one.steps, progress=False).records)
        stdout, stderr = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr[-3000:]
    return out / "s4", serial, stdout, one


def test_members_equal_their_serial_runs(swept):
    """One device, two pieces: every step-record field of every member within 1e-10 of its
    serial run (relative to each field's largest value). Four devices: every monitored
    series and energy within 1e-10. (Measured: 0 in both, bitwise equal.) The members share
    the stiffest member's step and differ from each other."""
    out, serial, _, one = swept
    assert one.pieces == 2 and one.padded_batch == 2 and len(one.devices) == 1
    assert one.dt_f == pytest.approx(0.9 * 0.05 / np.sqrt(1.2e12 / 2700.0), rel=1e-12)
    diffs_1 = [relative_difference({k: v[i] for k, v in one.records.items()}, serial[i]) for i in range(3)]
    assert max(diffs_1) <= TOL, diffs_1
    s = json.loads((out / "summary.json").read_text())
    assert s["device_count"] == 4 and s["pieces"] == 1 and s["padded_batch"] == 4 and s["batch"] == 3
    assert s["dt_f"] == one.dt_f
    with h5py.File(out / "sweep.h5", "r") as f:
        series = {k: f[f"series/{k}"][...] for k in f["series"] if k != "t"}
        energy = {k: f[f"energy/{k}"][...] for k in f["energy"] if k != "t"}
        t = f["series/t"][...]
    assert np.array_equal(t, serial[0]["t"])
    diffs_4 = []
    for i in range(3):
        mine = {**sc.monitors(serial[i]), **energy_series(serial[i])}
        mine.pop("t")
        diffs_4.append(relative_difference({k: v[i] for k, v in {**series, **energy}.items()}, mine))
    assert max(diffs_4) <= TOL, diffs_4
    u = series["interface_displacement"]
    assert np.max(np.abs(u[0] - u[2])) > 0.1 * np.max(np.abs(u[0]))  # the members differ


def test_files(swept):
    """sweep.h5: /parameters (B,), /series (B, T) and t (T,), /energy, /errors; the fixed
    parameters as attributes; summary.json with each member's errors and the timings; the
    figure; the CLI's brief on stdout."""
    out, serial, stdout, _ = swept
    T = serial[0]["t"].size
    with h5py.File(out / "sweep.h5", "r") as f:
        assert np.array_equal(f["parameters/solid.E"][...], np.array(E_VALUES))
        assert f["series/t"].shape == (T,)
        assert f["series/interface_pressure"].shape == (3, T)
        assert f["energy/total"].shape == (3, T)
        assert f["errors/displacement_l2"].shape == (3,)
        assert f.attrs["fluid.particles"] == 200 and "solid.E" not in f.attrs
    s = json.loads((out / "summary.json").read_text())
    assert s["compile_time_s"] > 0 and s["runs_per_s"] > 0 and len(s["devices"]) == 4
    assert len(s["members"]) == 3 and 0 < s["members"][1]["errors"]["displacement_l2"] < 0.2
    assert (out / "sweep.png").stat().st_size > 0
    assert '"batch": 3' in stdout and "wrote " in stdout


def _parse(*argv):
    ap = argparse.ArgumentParser()
    cli_sweep.add_parser(ap.add_subparsers(dest="command"))
    return ap.parse_args(["sweep", *argv])


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--vary", "fluid.particles=100:200:2"], "fluid.particles is structure (a count)"),
        (["--vary", "m=1:2:2"], "m cannot vary"),
        (["--values", "scheme=1,2"], "scheme is structure (an option)"),
        (["--vary", "fluid.h_factor=1.5:2.5:2"], "fluid.h_factor changes the run's structure"),
        (["--vary", "solid.E=1e9:2e9:0"], "solid.E must be an integer >= 1"),
        (["--vary", "solid.E=-1:2e9:2", "--log"], "a log range of solid.E needs lo > 0"),
        (["--vary", "solid.E=1e9:2e9"], "--vary expects NAME=LO:HI:N"),
    ],
)
def test_bad_axes_exit_2(argv, named, capsys, tmp_path):
    """A structural or malformed axis: one line on stderr naming the parameter, status 2,
    nothing compiled (0 members run)."""
    args = _parse("shock-1d", *argv, "--set", "fluid.particles=200", "--out", str(tmp_path / "x"))
    assert cli_sweep.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err, err
    assert not (tmp_path / "x").exists()


def test_structure_from_python():
    """``jaxfsi.sweep(...)`` (the module called) refuses a count before building anything."""
    with pytest.raises(ValueError, match="fluid.particles is structure"):
        jaxfsi.sweep("shock-1d", small(), {"fluid.particles": [100, 200]})
    with pytest.raises(ValueError, match="max_batch must be an integer >= 1"):
        jaxfsi.sweep("shock-1d", small(), {"solid.E": [1e10]}, max_batch=0)


def test_log_range_and_grid():
    """--log spaces its --vary geometrically (1e9, 1e10, 1e11 to 1e-12); two axes make a
    grid, the last fastest."""
    axes = cli_sweep.parse_axes(
        _parse("shock-1d", "--vary", "solid.E=1e9:1e11:3", "--log", "--values", "load.p0=1,2").axes
    )
    assert isinstance(axes[0], Range) and axes[0].log
    assert np.allclose(axes[0].values(), [1e9, 1e10, 1e11], rtol=1e-12, atol=0)
    from jaxfsi.sweep.grid import grid

    g = grid(axes)
    assert np.array_equal(g["load.p0"], [1, 2, 1, 2, 1, 2]) and g["solid.E"][2] == pytest.approx(1e10, rel=1e-12)


def test_failure_names_the_member():
    """A NaN in member 1's fluid at row 3 of a chunk: the failure names member 1 and its
    value, at row 3 (no compile: the host rules on made-up records)."""
    p = small()
    members = [CoupledProgram(*sc.build(dataclasses.replace(p, dt_f=2e-6, dt_s=2e-6)), 100.0) for _ in range(2)]
    program = BatchedProgram(members, batch_mesh(1), ["member 0 (solid.E = 1)", "member 1 (solid.E = 2)"])
    names = ("fluid_kinetic", "fluid_internal", "fluid_potential", "solid_kinetic", "solid_strain")
    names += ("solid_algorithmic", "solid_potential", "work_walls", "fluid_momentum", "work_fluid", "wall_impulse")
    names += ("p_interface", "u_interface", "v_interface", "work_solid")
    recs = {k: np.zeros((5, 2)) for k in names} | {"t": np.arange(5.0)}
    for m in members:
        m.scale = 1.0
    recs["p_interface"][3, 1] = np.nan
    f = program.first_failure(recs)
    assert f.row == 3 and f.where == "fluid of member 1 (solid.E = 2)"


def test_the_jaxfsi_command_has_sweep_and_starts(capsys):
    """``jaxfsi sweep`` and ``jaxfsi identify --starts`` are wired into the one command: a
    structural parameter is refused in one line with exit status 2 (nothing compiled)."""
    from jaxfsi import cli

    assert cli.main(["sweep", "shock-1d", "--vary", "solid.elements=10:20:2", "--out", "unused"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "solid.elements" in err[0]
    identify = cli._parser()._subparsers._group_actions[0].choices["identify"]  # noqa: SLF001
    assert "--starts" in identify.format_help()
