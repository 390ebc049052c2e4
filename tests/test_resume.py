"""Resume (``jaxfsi run SCENE --resume DIR``): a run saves its full state into run.h5 every
``checkpoint_every`` chunks; a run stopped after a checkpoint and resumed writes what the
uninterrupted run writes. Checked on shock-1d (200 particles, 20 elements, the conftest
size) and on dam-break-elastic-wall (dx = 5 mm: the size of test_compile_once and
test_dam_break_elastic_wall, so the compiled programs are shared), stopped by an exception
after a chunk written past its checkpoint, by a checkpoint written but not named, and by
SIGKILL; then the refusals (another scene, another layout, a damaged file, a setting other
than t_end), one line and exit 2.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from jaxfsi import cli
from jaxfsi.compilation import CompileMeter
from jaxfsi.io import checkpoint
from jaxfsi.runner import resume_scene, run_scene
from jaxfsi.runner_coupled import CoupledRun
from jaxfsi.scenes import dam_break_elastic_wall as dbw
from jaxfsi.scenes import registry, still_tank
from jaxfsi.scenes import shock_1d as sc
from jaxfsi.scenes.params import Precision, unflatten
from jaxfsi.simulate import FlowProgram

#: largest relative difference allowed between a resumed and an uninterrupted run's series
#: (float64; measured: 0, the same compiled chunks from the same state)
RTOL = 1e-12
#: the groups of run.h5 that a run appends to
APPENDED = ("series", "energy", "momentum", "snapshots")
#: shock-1d's chunks (one per snapshot): 16 chunks of its 2 ms
SNAPSHOTS_1D = 16
#: the 2-D size of test_compile_once and test_dam_break_elastic_wall (dx = 5 mm, float64),
#: 2.5 ms: 18 GC macro steps in 2 chunks
WALL = dbw.DamBreakElasticWallParams(
    fluid=dbw.WallFluidParams(dx=0.005), precision=Precision.FLOAT64, t_end=0.0025, snapshots=2, checkpoint_every=1
)


#: still-tank as test_scenes_2d_io runs it (float64, 3 chunks), a checkpoint after each
STILL = {"fluid.dx": 0.02, "t_end": 0.0044, "snapshots": 3, "precision": "float64", "checkpoint_every": 1}


class Stop(Exception):
    """Stands for an interrupted run."""


def _appended(path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as f:
        for g in APPENDED:
            f[g].visititems(lambda name, obj, g=g: _keep(out, f"{g}/{name}", obj))
    return out


def _keep(out: dict, name: str, obj) -> None:
    if isinstance(obj, h5py.Dataset):
        out[name] = obj[()]


def _largest_difference(a: dict, b: dict) -> float:
    """The largest relative difference over every appended dataset (same names, same shapes)."""
    assert set(a) == set(b)
    worst = 0.0
    for name in a:
        assert a[name].shape == b[name].shape, name
        x, y = np.asarray(a[name], np.float64), np.asarray(b[name], np.float64)
        scale = max(float(np.max(np.abs(x), initial=0.0)), 1e-300)
        worst = max(worst, float(np.max(np.abs(x - y), initial=0.0)) / scale)
    return worst


def _stopped(monkeypatch, after: int):
    """Make the next run stop right after writing its ``after``-th chunk (the initial record
    counts as one), past its last checkpoint: those rows must be dropped on resume."""
    calls = {"n": 0}
    write = CoupledRun.write_chunk

    def stopping(self, writer, recs, state):
        write(self, writer, recs, state)
        calls["n"] += 1
        if calls["n"] == after:
            raise Stop

    monkeypatch.setattr(CoupledRun, "write_chunk", stopping)


@pytest.fixture(scope="module")
def shock(tmp_path_factory):
    """The uninterrupted shock-1d run (conftest's size, 16 chunks, a checkpoint every 3rd):
    (params, its directory, its summary)."""
    p = sc.Shock1DParams()
    p = dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=200),
        solid=dataclasses.replace(p.solid, elements=20),
        snapshots=SNAPSHOTS_1D,
        checkpoint_every=3,
    )
    out = tmp_path_factory.mktemp("shock") / "whole"
    summary = run_scene(sc.NAME, p, out, progress=False, plots=False)
    return p, out, summary


def test_a_run_saves_its_state_every_checkpoint_every_chunks(shock):
    p, out, summary = shock
    # 16 chunks, every 3rd saved, and the last: 6 checkpoints; the last one is the end state
    assert summary["checkpoints"] == 6
    with h5py.File(out / "run.h5", "r") as f:
        saved = checkpoint.read(f, sc.NAME, "run.h5")
        n, t_last = f["series/t"].shape[0], f["series/t"][-1]
    assert saved.steps == summary["steps"] == n - 1
    assert saved.t == t_last == pytest.approx(p.t_end, rel=1e-9)
    for name in ("fluid.x", "fluid.v", "solid.u", "solid.v", "solid.a", "t", "n", "lam"):
        assert name in saved.leaves, name
    assert saved.rows["series/t"] == n and saved.rows["snapshots/t"] == SNAPSHOTS_1D + 1


def test_resumed_1d_run_equals_the_uninterrupted_one(shock, tmp_path, monkeypatch):
    """Stopped after chunk 7 (last checkpoint after chunk 6), resumed: every series equal."""
    p, whole, _ = shock
    out = tmp_path / "resumed"
    _stopped(monkeypatch, after=8)
    with pytest.raises(Stop):
        run_scene(sc.NAME, p, out, progress=False, plots=False)
    monkeypatch.undo()
    with h5py.File(out / "run.h5", "r") as f:
        assert checkpoint.read(f, sc.NAME, "run.h5").steps < f["series/t"].shape[0] - 1  # rows past it
    with CompileMeter() as meter:
        summary = resume_scene(sc.NAME, out, progress=False, plots=False)
    assert not [n for n in meter.stats.names if "_coupled" in n]  # the first run's start and chunk
    assert summary["resumed_from"]["step"] > 0 and summary["checkpoints"] >= 1
    assert _largest_difference(_appended(whole / "run.h5"), _appended(out / "run.h5")) <= RTOL


def test_resume_to_a_later_t_end_equals_the_longer_run(shock, tmp_path):
    """Half of the run, then resumed to the whole t_end: the run of the whole t_end with twice
    the snapshots (the same chunks of steps)."""
    p, whole, _ = shock
    half = dataclasses.replace(p, t_end=p.t_end / 2, snapshots=SNAPSHOTS_1D // 2)
    run_scene(sc.NAME, half, tmp_path / "half", progress=False, plots=False)
    resume_scene(sc.NAME, tmp_path / "half", [f"t_end={p.t_end!r}"], progress=False, plots=False)
    a, b = _appended(whole / "run.h5"), _appended(tmp_path / "half" / "run.h5")
    assert _largest_difference(a, b) <= RTOL
    with h5py.File(tmp_path / "half" / "run.h5", "r") as f:
        assert f.attrs["t_end"] == p.t_end


def test_resumed_2d_run_equals_the_uninterrupted_one(tmp_path):
    """dam-break-elastic-wall (lists that follow the flow, an interface that follows the
    obstacle), 2 chunks, a checkpoint after each. The copy's pointer is moved back to the
    first: the file of a run killed after writing the second chunk's rows and checkpoint,
    before naming it. Resumed from the first, it ends as the uninterrupted run. The run's
    leak check (particles inside the deformed obstacle) is made at every chunk end."""
    whole = run_scene(dbw.NAME, WALL, tmp_path / "whole", progress=False, plots=False)
    leak = whole["checks_over_chunks"]["particles_inside_obstacle"]
    assert leak["max"] == 0 and whole["checks"]["particles_inside_obstacle"] == 0
    shutil.copytree(tmp_path / "whole", tmp_path / "resumed")
    with h5py.File(tmp_path / "resumed" / "run.h5", "r+") as f:
        top = f["checkpoint"]
        top.attrs["current"] = "1" if top.attrs["current"] == "0" else "0"
        saved = checkpoint.read(f, dbw.NAME, "run.h5")
        assert 0 < saved.steps < f["series/t"].shape[0] - 1 and "lists.pairs.idx" in saved.leaves
    summary = resume_scene(dbw.NAME, tmp_path / "resumed", progress=False, plots=False)
    assert 0 < summary["resumed_from"]["step"] < summary["steps"]
    a, b = _appended(tmp_path / "whole" / "run.h5"), _appended(tmp_path / "resumed" / "run.h5")
    assert _largest_difference(a, b) <= RTOL


def test_resumed_fluid_run_equals_the_uninterrupted_one(tmp_path):
    """The 2-D fluid kind (still-tank at the size of test_scenes_2d_io, float64, 3 chunks):
    the last checkpoint unnamed, as above; resumed from the one before. Then lists grown
    before a checkpoint (static capacities): the resumed program takes the saved ones and
    rebuilds the template's lists with them, so that the saved leaves fit."""
    p = unflatten(still_tank.StillTankParams, STILL)
    run_scene(still_tank.NAME, p, tmp_path / "whole", progress=False, plots=False)
    shutil.copytree(tmp_path / "whole", tmp_path / "resumed")
    with h5py.File(tmp_path / "resumed" / "run.h5", "r+") as f:
        top = f["checkpoint"]
        top.attrs["current"] = "1" if top.attrs["current"] == "0" else "0"
    summary = resume_scene(still_tank.NAME, tmp_path / "resumed", progress=False, plots=False)
    assert 0 < summary["resumed_from"]["step"] < summary["steps"]
    a, b = _appended(tmp_path / "whole" / "run.h5"), _appended(tmp_path / "resumed" / "run.h5")
    assert _largest_difference(a, b) <= RTOL

    model, cfg, fluid0 = registry.get(still_tank.NAME).build(p)
    program = FlowProgram(model, cfg, fluid0, still_tank.monitor_fn(p), 100.0)
    state, _ = program.start()  # the run's compiled start
    host = program.host_values()
    host["capacities"] = {**host["capacities"], "capacity": cfg.capacity + 8}
    template = program.restore(state, host)
    assert program.cfg.capacity == cfg.capacity + 8 and program.host_values() == host
    assert template.lists.pairs.idx.shape[0] == cfg.capacity + 8
    with pytest.raises(checkpoint.CheckpointError, match="lists.pairs.idx"):
        checkpoint.restored(template, checkpoint.state_leaves(state))


def _first_checkpoint(path, proc, timeout=120.0) -> None:
    """Wait until run.h5 names a checkpoint (read without the writer's lock)."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        assert proc.poll() is None, proc.stderr.read()
        try:
            with h5py.File(path, "r", locking=False) as f:
                if "checkpoint" in f and "current" in f["checkpoint"].attrs:
                    return
        except (OSError, KeyError, RuntimeError):  # not there yet, or caught mid-write
            pass
        time.sleep(0.002)
    raise AssertionError("no checkpoint appeared")


def test_a_killed_run_resumes_from_its_last_complete_checkpoint(shock, tmp_path):
    """SIGKILL once the first checkpoint is in the file (every chunk saved: the kill falls
    in a chunk, a write or a checkpoint); the file opens and resumes to the whole run."""
    p, whole, _ = shock
    out = tmp_path / "killed"
    sets = {"fluid.particles": 200, "solid.elements": 20, "snapshots": SNAPSHOTS_1D, "checkpoint_every": 1}
    cmd = [sys.executable, "-m", "jaxfsi.cli", "run", sc.NAME, "--out", str(out), "--no-plots", "--no-progress"]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _first_checkpoint(out / "run.h5", proc)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    with h5py.File(out / "run.h5", "r") as f:
        saved = checkpoint.read(f, sc.NAME, "run.h5")
    assert 0 < saved.steps
    summary = resume_scene(sc.NAME, out, progress=False, plots=False)
    assert summary["resumed_from"]["step"] == saved.steps
    assert _largest_difference(_appended(whole / "run.h5"), _appended(out / "run.h5")) <= RTOL


def _refused(capsys, *argv) -> str:
    """One line on stderr and exit 2."""
    assert cli.main(["run", *argv, "--no-progress", "--no-plots"]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("jaxfsi: error:"), lines
    return lines[0]


def test_refusals_are_one_line_and_exit_2(shock, tmp_path, capsys):
    _, whole, _ = shock
    run = tmp_path / "copy"
    shutil.copytree(whole, run)
    assert "not of 'dam-break-elastic-wall'" in _refused(capsys, dbw.NAME, "--resume", str(run))
    assert "solid.E" in _refused(capsys, sc.NAME, "--resume", str(run), "--set", "solid.E=1e11")
    assert "nothing to run" in _refused(capsys, sc.NAME, "--resume", str(run))
    assert "nothing to run" in _refused(capsys, sc.NAME, "--resume", str(run), "--set", "t_end=1e-3")
    with h5py.File(run / "run.h5", "r+") as f:
        f["checkpoint"].attrs["layout"] = checkpoint.LAYOUT + 1
    assert "layout" in _refused(capsys, sc.NAME, "--resume", str(run), "--set", "t_end=3e-3")
    data = (whole / "run.h5").read_bytes()
    (run / "run.h5").write_bytes(data[: len(data) // 2])
    assert "run.h5" in _refused(capsys, sc.NAME, "--resume", str(run), "--set", "t_end=3e-3")
    (run / "run.h5").write_bytes(b"not a run file" * 100)
    assert "damaged" in _refused(capsys, sc.NAME, "--resume", str(run), "--set", "t_end=3e-3")
    os.remove(run / "run.h5")
    assert "no run file" in _refused(capsys, sc.NAME, "--resume", str(run))
