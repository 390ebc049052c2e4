"""2-D fluid scenes from the command line: the files a run writes (run.h5 with the parameters
as attributes, summary.json, series.png, energy.png, frame.png, run.gif), reproducibility
from the file alone, float32 / float64 arrays, and bad input refused before compiling.

Coarse and short (fluid.dx = 0.02, a few ms, step counts that split into equal chunks so
that each run compiles once)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from jaxfsi.cli import main
from jaxfsi.runner import run_scene
from jaxfsi.scenes import dam_break, still_tank
from jaxfsi.scenes.params import unflatten
from jaxfsi.simulate import SimulationError

COARSE = {
    # 6 steps of 0.744 ms -> 3 chunks of 2
    "still-tank": ["fluid.dx=0.02", "t_end=0.0044", "snapshots=3", "precision=float64"],
    # 9 steps of 0.562 ms -> 3 chunks of 3
    "dam-break": ["fluid.dx=0.02", "t_end=0.005", "snapshots=3", "precision=float32"],
}


def _cli_args(scene, out):
    sets = [a for s in COARSE[scene] for a in ("--set", s)]
    return [sys.executable, "-m", "jaxfsi.cli", "run", scene, *sets, "--out", str(out), "--no-progress"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both scenes run by the CLI (two processes side by side): ``{scene: (out dir, result)}``."""
    root = tmp_path_factory.mktemp("runs2d")
    procs = {
        scene: (
            root / scene,
            subprocess.Popen(_cli_args(scene, root / scene), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
        )
        for scene in COARSE
    }
    done = {}
    for scene, (out, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        done[scene] = (out, proc.returncode, stdout, stderr)
    return done


def _attrs(path):
    with h5py.File(path, "r") as f:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}


def _check_xdmf(out):
    """run.xdmf: one time grid per snapshot, every HDF reference names a dataset of run.h5
    whose shape matches the declared dimensions (what ParaView needs to open it)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(out / "run.xdmf").getroot()
    grids = root.findall(".//Grid[@CollectionType='Spatial']")
    with h5py.File(out / "run.h5", "r") as f:
        assert len(grids) == f["snapshots/t"].shape[0] >= 2
        times = [float(g.find("Time").get("Value")) for g in grids]
        np.testing.assert_allclose(times, f["snapshots/t"][:], rtol=1e-8)
        refs = [d for d in root.iter("DataItem") if d.get("Format") == "HDF"]
        assert refs
        for d in refs:
            fname, path = d.text.split(":")
            assert fname == "run.h5"
            assert tuple(int(n) for n in d.get("Dimensions").split()) == f[path].shape


def _check_common(out, rc, stdout, stderr, scene, precision, monitors, energy_falls=True):
    assert rc == 0, stderr
    assert "run.gif" in stdout
    for name in ("run.h5", "summary.json", "series.png", "energy.png", "frame.png", "run.gif"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "frame.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "run.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"] == scene and summary["precision"] == precision and summary["dtype"] == precision
    assert summary["particles"] > 0 and summary["steps"] > 0 and summary["dt"] > 0
    assert summary["wall_time_s"] > 0 and summary["compile_time_s"] > 0
    rate = summary["particles"] * summary["steps"] / summary["wall_time_s"]
    assert summary["particle_steps_per_s"] == pytest.approx(rate, rel=1e-9)
    # measured: one build (the Verlet skin covers these few steps), no reallocation (the
    # initial capacities hold)
    assert summary["neighbours"]["builds"] >= 1 and summary["neighbours"]["reallocations"] == 0
    assert summary["neighbours"]["capacity"] > 0
    en = summary["energy"]
    assert en["final_relative_change"] == pytest.approx((en["final_J"] - en["initial_J"]) / abs(en["initial_J"]))
    if energy_falls:
        assert en["final_J"] < en["initial_J"]  # the Riemann fluxes dissipate (measured -2.3e-4)
    # the still tank's hydrostatic wall state does work (docs/theory.md §1.11): measured
    # +6.5e-7 of the energy over its 6 steps (the seed's wall state: -4.0e-6); dam break 0
    assert en["max_relative_increase"] < 1e-6
    attrs = _attrs(out / "run.h5")
    assert attrs["scene"] == scene and attrs["precision"] == precision and attrs["fluid.dx"] == 0.02
    assert attrs["steps"] == summary["steps"] and attrs["dt"] == summary["dt"]
    assert attrs["fluid.correction"] == "wall-tangent" and "tank.width" in attrs and "command" in attrs
    assert "jax_version" in attrs and "jaxfsi_version" in attrs
    _check_xdmf(out)

    n, k, npart = summary["steps"] + 1, 4, summary["particles"]  # snapshots: initial + 3
    dtype = np.dtype(precision)
    with h5py.File(out / "run.h5", "r") as f:
        for name in ("t", "max_speed", *monitors):
            assert f["series"][name].shape == (n,), name
        for name in ("t", "kinetic", "internal", "potential", "total"):
            assert f["energy"][name].shape == (n,), name
        e = f["energy"]
        np.testing.assert_allclose(e["total"][:], e["kinetic"][:] + e["internal"][:] + e["potential"][:], rtol=1e-6)
        assert f["snapshots/t"].shape == (k,)
        assert f["snapshots/fluid/x"].shape == (k, npart, 2) and f["snapshots/fluid/v"].shape == (k, npart, 2)
        assert f["snapshots/fluid/p"].shape == (k, npart) and f["snapshots/fluid/rho"].shape == (k, npart)
        for field in ("x", "v", "p", "rho"):
            assert f[f"snapshots/fluid/{field}"].dtype == dtype, field
        assert f["series/t"].dtype == dtype
        np.testing.assert_allclose(f["snapshots/t"][-1], f["series/t"][-1], rtol=1e-6)
    return summary


def test_cli_still_tank_float64(runs):
    out, rc, stdout, stderr = runs["still-tank"]
    s = _check_common(
        out, rc, stdout, stderr, "still-tank", "float64", ("bottom_pressure", "surface_height"), energy_falls=False
    )
    assert s["errors"]["particles_outside"] == 0
    assert s["errors"]["pressure_error_max_away_from_walls"] < 0.01  # measured 0.0052 (seed's wall state 0.0060)
    assert s["errors"]["pressure_error_max"] < 0.012  # measured 0.0066 (seed's wall state 0.033)
    assert s["errors"]["max_speed_over_sqrt_gH"] < 0.005  # measured 0.0026 (seed's wall state 0.0049)


def test_cli_dam_break_float32(runs):
    out, rc, stdout, stderr = runs["dam-break"]
    s = _check_common(out, rc, stdout, stderr, "dam-break", "float32", ("front_position", "water_height_at_wall"))
    # 5 ms is before Martin & Moyce's first point (T = 0.83, 72 ms): nothing to compare, and
    # the errors say so (null, not a number)
    assert s["errors"]["front_points_compared"] == 0 and s["errors"]["front_error_max_T_le_3"] is None
    with h5py.File(out / "run.h5", "r") as f:
        front = f["series/front_position"][:]
        assert np.all(np.diff(front) >= -1e-6) and front[0] > 0.1  # the front only advances
        assert f["reference/data_T"].shape == f["reference/data_Z"].shape == (15,)
        assert f["reference/front_position"].shape == front.shape


def test_run_is_reproducible_from_its_file(runs, tmp_path):
    out, rc, _, stderr = runs["dam-break"]
    assert rc == 0, stderr
    names = {f.name for f in dataclasses.fields(dam_break.DamBreakParams)}
    flat = {k: v for k, v in _attrs(out / "run.h5").items() if k.split(".")[0] in names}
    p = unflatten(dam_break.DamBreakParams, flat)
    assert p.fluid.dx == 0.02 and p.t_end == 0.005 and p.snapshots == 3 and p.precision.value == "float32"
    s = run_scene(dam_break.NAME, p, tmp_path, progress=False, plots=False)
    assert s["steps"] == _attrs(out / "run.h5")["steps"]
    with h5py.File(out / "run.h5", "r") as a, h5py.File(tmp_path / "run.h5", "r") as b:
        assert set(a["series"]) == set(b["series"])
        for name in a["series"]:
            x, y = a["series"][name][:], b["series"][name][:]
            np.testing.assert_allclose(y, x, rtol=1e-6, atol=1e-6 * np.abs(x).max(), err_msg=name)
        np.testing.assert_allclose(b["snapshots/fluid/x"][-1], a["snapshots/fluid/x"][-1], rtol=1e-6)


def test_a_run_without_snapshots_writes_its_series_and_no_xdmf(tmp_path):
    """``snapshots = 0``: the run ends normally with its series, no /snapshots/ and no XDMF
    (the coarse dam break of the CLI runs: the same compiled programs)."""
    p = unflatten(dam_break.DamBreakParams, dict(s.split("=") for s in COARSE["dam-break"]))
    s = run_scene(dam_break.NAME, dataclasses.replace(p, snapshots=0), tmp_path, progress=False, plots=False)
    assert (tmp_path / "summary.json").is_file() and not list(tmp_path.glob("*.xdmf"))
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert "snapshots" not in f and f["series/t"].shape == (s["steps"] + 1,)


@pytest.mark.parametrize("scene", ["still-tank", "dam-break"])
@pytest.mark.parametrize(
    "setting, name",
    [
        ("fluid.dx=-1", "fluid.dx"),
        ("fluid.cfl=2", "fluid.cfl"),
        ("fluid.h_factor=5", "fluid.h_factor"),
        ("fluid.c0=0", "fluid.c0"),
        ("t_end=0", "t_end"),
        ("tank.width=0", "tank.width"),
        ("snapshots=-1", "snapshots"),
        ("precision=float16", "precision"),
    ],
)
def test_bad_input_exits_2_with_one_line(scene, setting, name, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", scene, "--set", setting, "--out", str(out)]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in lines[0]
    assert not out.exists()  # refused before anything was built or written


def test_list_and_show(capsys):
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "still-tank" in listed and "dam-break" in listed and "shock-1d" in listed
    for scene in ("still-tank", "dam-break"):
        assert main(["show", scene]) == 0
        shown = capsys.readouterr().out
        for name in ("fluid.dx", "fluid.c0", "fluid.h_factor", "fluid.cfl", "tank.width", "t_end", "snapshots"):
            assert name in shown
        assert "float32|float64" in shown or "float64|float32" in shown


def test_simulation_error_keeps_a_readable_file(tmp_path, monkeypatch):
    """The runner closes run.h5 on a SimulationError: what was written stays readable (no
    compile: the loop is replaced by one that reports an initial record, then fails). An
    earlier run's summary.json in the folder is removed: it would describe another run."""
    from jaxfsi import runner_fluid

    def failing(model, cfg, fluid0, steps, *, on_chunk=None, **kw):
        names = ("t", "kinetic", "internal", "potential", "max_speed", "momentum_x", "momentum_y", "bottom_pressure")
        on_chunk({k: np.zeros(1) for k in names}, SimpleNamespace(fluid=fluid0, t=np.float64(0.0)))
        raise SimulationError("non-finite values at step 3 in the fluid", 3, "fluid", 0.0)

    monkeypatch.setattr(runner_fluid, "simulate_flow", failing)
    p = unflatten(still_tank.StillTankParams, {"fluid.dx": 0.02, "t_end": 0.01, "precision": "float64"})
    (tmp_path / "summary.json").write_text('{"scene": "still-tank", "steps": 99}')  # an earlier run's
    with pytest.raises(SimulationError, match="step 3"):
        run_scene(still_tank.NAME, p, tmp_path, progress=False)
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f["series/t"].shape == (1,) and "bottom_pressure" in f["series"]
        assert f["snapshots/fluid/x"].shape[0] == 1 and f["snapshots/fluid/p"].dtype == np.float64
        assert f.attrs["scene"] == "still-tank"
    assert not (tmp_path / "summary.json").exists()
