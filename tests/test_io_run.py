"""Run files: what is written, reproducibility from the file alone, NaN handling, precision,
jit == no-jit, and the import direction between the packages."""

import ast
import dataclasses
import json
from pathlib import Path

import h5py
import jax
import numpy as np
import pytest

from jaxfsi.runner import run_scene
from jaxfsi.scenes import shock_1d as sc
from jaxfsi.scenes.params import unflatten
from jaxfsi.simulate import SimulationError


def test_run_writes_hdf5_summary_and_plots(small_params, tmp_path):
    s = run_scene(sc.NAME, small_params, tmp_path, progress=False)
    for f in ("run.h5", "summary.json", "interface.png", "energy.png"):
        assert (tmp_path / f).stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "scene",
        "scheme",
        "m",
        "dt_f",
        "dt_s",
        "steps",
        "precision",
        "wall_time_s",
        "compile_time_s",
        "parameters",
        "errors",
    ):
        assert key in summary
    assert summary["precision"] == "float64" and summary["scheme"] == "same-step"
    assert summary["errors"]["displacement_l2"] < 0.015
    with h5py.File(tmp_path / "run.h5", "r") as f:
        n = s["steps"] + 1
        for name in ("t", "interface_pressure", "interface_velocity", "interface_displacement"):
            assert f["series"][name].shape == (n,)
        for name in ("t", "total", "fluid", "solid", "interface", "work_fluid", "work_solid"):
            assert f["energy"][name].shape == (n,)
        assert f["snapshots/t"].shape[0] == 5  # initial + 4
        assert f["snapshots/fluid/p"].shape == (5, 200) and f["snapshots/solid/u"].shape == (5, 21)
        assert f.attrs["solid.E"] == 67.5e9 and f.attrs["load.kind"] == "uniform" and f.attrs["m"] == 1
        np.testing.assert_allclose(
            f["energy/interface_cumulative"][:], np.cumsum(f["energy/interface"][:]), rtol=1e-12, atol=1e-15
        )


def test_run_is_reproducible_from_its_file(small_params, tmp_path):
    p = dataclasses.replace(small_params, solid=dataclasses.replace(small_params.solid, E=2e11), t_end=5e-4)
    run_scene(sc.NAME, p, tmp_path / "a", progress=False, plots=False)
    with h5py.File(tmp_path / "a" / "run.h5", "r") as f:
        names = {f.name for f in dataclasses.fields(sc.Shock1DParams)}
        flat = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items() if k.split(".")[0] in names}
        u_a = f["series/interface_displacement"][:]
    q = unflatten(sc.Shock1DParams, flat)
    assert q.solid == p.solid and q.fluid == p.fluid and q.load == p.load and q.t_end == p.t_end
    assert sc.time_steps(q) == sc.time_steps(p)  # the file holds the resolved steps
    run_scene(sc.NAME, q, tmp_path / "b", progress=False, plots=False)
    with h5py.File(tmp_path / "b" / "run.h5", "r") as f:
        np.testing.assert_array_equal(f["series/interface_displacement"][:], u_a)


def test_blow_up_stops_with_step_and_subdomain_and_keeps_file(small_params, tmp_path, monkeypatch):
    """An unstable step (first order at 1.8 h/c, above its measured limit of ~1.15 h/c) blows
    up: the error names the step and the subdomain, and the HDF5 written so far stays readable."""
    monkeypatch.setattr(sc, "FLUID_CFL_LIMIT", 100.0)
    h = sc.smoothing_length(small_params)
    p = dataclasses.replace(
        small_params,
        dt_f=1.8 * h / small_params.fluid.c0,
        snapshots=40,
        fluid=dataclasses.replace(small_params.fluid, reconstruction=sc.ReconstructionKind.FIRST),
    )
    with pytest.raises(SimulationError) as err:
        run_scene(sc.NAME, p, tmp_path, progress=False)
    e = err.value
    assert e.subdomain in ("fluid", "solid", "fluid and solid", "coupled system") and e.step > 1
    assert f"step {e.step}" in str(e)
    with h5py.File(tmp_path / "run.h5", "r") as f:
        t = f["series/t"][:]
        assert 1 <= t.size <= e.step
        assert np.all(np.isfinite(f["series/interface_pressure"][:]))


def test_float32_run(small_params, tmp_path):
    p = dataclasses.replace(small_params, precision=sc.Precision.FLOAT32)
    s = run_scene(sc.NAME, p, tmp_path, progress=False, plots=False)
    assert s["precision"] == "float32"
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f["series/interface_pressure"].dtype == np.float32
    assert s["errors"]["displacement_l2"] < 0.015  # float64 gives 0.996 % at this size


def test_jit_equals_no_jit(small_params):
    model, scheme, f0, s0 = sc.build(small_params)
    aux = scheme.prepare(model)
    st = scheme.init(model, f0, s0)
    a, ra = scheme.step(model, aux, st)
    b, rb = jax.jit(scheme.step)(model, aux, st)
    for x, y in zip(jax.tree.leaves((a, ra)), jax.tree.leaves((b, rb))):
        if np.size(x) == 0:
            continue
        np.testing.assert_allclose(
            np.asarray(x), np.asarray(y), rtol=1e-12, atol=1e-12 * (np.abs(np.asarray(x)).max() + 1e-300)
        )


def _imports(package: str) -> set[str]:
    root = Path(__file__).resolve().parents[1] / "jaxfsi" / package
    found = set()
    for f in root.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                found.add(("." * node.level) + node.module)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
    return found


@pytest.mark.parametrize(
    "package, forbidden",
    [
        ("fluid", ("solid", "coupling", "scenes")),
        ("solid", ("fluid", "coupling", "scenes")),
        ("reference", ("jax", "fluid", "solid", "coupling")),
    ],
)
def test_import_direction(package, forbidden):
    for mod in _imports(package):
        parts = mod.lstrip(".").split(".")
        assert not any(p in forbidden for p in parts), f"jaxfsi.{package} imports {mod}"


def test_ci_runs_the_readme_test_command():
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    blocks = [b.split("```")[0].strip() for b in readme.split("```bash\n")[1:3]]
    assert len(blocks) == 2 and "jaxfsi run shock-1d" in blocks[0]
    assert blocks[1] in (root / ".ci" / "run").read_text()
