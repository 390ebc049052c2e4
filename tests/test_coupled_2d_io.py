"""2-D output of coupled runs (hydrostatic-plate through :func:`jaxfsi.runner.run_scene`):
run.h5 with the plate's snapshots (displacement, velocity, per-cell stress measures) and its
mesh, run.xdmf referencing existing datasets, frame.png and run.gif, the scene's figures hook;
and the stress measures of :mod:`jaxfsi.io.mesh` against closed-form homogeneous states.

One coarse run (fluid.dx = 0.1: 200 particles; plate Q9 40 x 2: 405 nodes, 80 elements,
320 drawn cells), 6 ms = 4 MGC macro steps in 2 chunks, snapshots at t = 0, 3, 6 ms. Its cost
is the build (neighbour-list and solid-limit compiles), not the 4 steps.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from jaxfsi import solid as so
from jaxfsi.io import mesh as iom
from jaxfsi.io.frames import MAGNIFIED_DISPLACEMENT, SMALL_DEFORMATION, display_magnification
from jaxfsi.runner import run_scene
from jaxfsi.scenes import hydrostatic_plate as hp
from jaxfsi.scenes import registry

COARSE = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=0.1), t_end=0.006, snapshots=2)
#: snapshots (initial + 2), particles, plate nodes ((2 nx + 1)(2 ny + 1)), elements, cells (4 per Q9)
K, N, NODES, ELEMENTS, CELLS = 3, 200, 81 * 5, 80, 320
#: round-off tolerance of the closed-form stress checks (relative to the stress scale)
RTOL = 1e-10


@pytest.fixture(scope="module")
def plate_run(tmp_path_factory):
    """One coarse run with a figures hook recording its arguments: (out, summary, calls)."""
    out = tmp_path_factory.mktemp("plate2d")
    calls = []
    scene = registry.get(hp.NAME)
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(registry.SCENES, hp.NAME, dataclasses.replace(scene, figures=lambda *a: calls.append(a)))
        summary = run_scene(hp.NAME, COARSE, out, progress=False)
    return out, summary, calls


def test_run_h5_holds_the_plate_snapshots_and_mesh(plate_run):
    out, summary, _ = plate_run
    with h5py.File(out / "run.h5", "r") as f:
        assert f["snapshots/t"].shape == (K,)
        for name, shape in (("x", (K, N, 2)), ("v", (K, N, 2)), ("p", (K, N)), ("rho", (K, N))):
            assert f[f"snapshots/fluid/{name}"].shape == shape, name
        for name in ("X", "u", "v"):
            assert f[f"snapshots/solid/{name}"].shape == (K, NODES, 2), name
        for name in iom.STRESS_FIELDS:
            assert f[f"snapshots/solid/{name}"].shape == (K, CELLS), name
            assert f[f"snapshots/solid/{name}"].dtype == np.float64, name
        m = f["mesh/solid"]
        assert m["X"].shape == (NODES, 2) and m["elements"].shape == (ELEMENTS, 9)
        assert m["cells"].shape == (CELLS, 4) and m["cell_element"].shape == (CELLS,)
        X, cells = m["X"][:], m["cells"][:]
        u = f["snapshots/solid/u"][-1]
        mid = int(np.argmin(np.sum((X - [0.5, -0.025]) ** 2, axis=1)))  # mid-span, mid-surface
        w = f["series/midspan_deflection"][-1]
        vm = f["snapshots/solid/von_mises"][-1]
        sxx, syy, sxy, szz = (f[f"snapshots/solid/sigma_{c}"][-1] for c in ("xx", "yy", "xy", "zz"))
    # the cells tile the plate (1 m x 0.05 m), counter-clockwise: shoelace areas > 0 summing to
    # the plate's area (round-off)
    x, y = X[cells, 0], X[cells, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    assert np.all(area > 0.0)
    assert area.sum() == pytest.approx(1.0 * 0.05, rel=1e-12)
    # the snapshot is the state the monitors saw: the mid-span node's deflection, exactly
    assert u[mid, 1] == w and w < 0.0 and summary["steps"] == 4
    # von Mises of the stored components (round-off)
    ref = np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy**2)
    np.testing.assert_allclose(vm, ref, rtol=RTOL, atol=RTOL * vm.max())


def test_xdmf_references_existing_datasets(plate_run):
    """run.xdmf parses; one time grid per snapshot (times equal to /snapshots/t); each holds
    the particles (Polyvertex) and the plate (Quadrilateral on /mesh/solid) with u at the
    nodes and the stresses on the cells; every HDF reference names a dataset of run.h5 whose
    shape matches the declared dimensions."""
    out, _, _ = plate_run
    root = ET.parse(out / "run.xdmf").getroot()
    grids = root.findall(".//Grid[@CollectionType='Spatial']")
    with h5py.File(out / "run.h5", "r") as f:
        assert len(grids) == K
        np.testing.assert_allclose([float(g.find("Time").get("Value")) for g in grids], f["snapshots/t"][:], rtol=1e-8)
        for g in grids:
            fluid, solid = g.find("Grid[@Name='fluid']"), g.find("Grid[@Name='solid']")
            assert fluid.find("Topology").get("TopologyType") == "Polyvertex"
            top = solid.find("Topology")
            assert top.get("TopologyType") == "Quadrilateral" and int(top.get("NumberOfElements")) == CELLS
            centres = {a.get("Name"): a.get("Center") for a in solid.findall("Attribute")}
            assert centres["u"] == centres["v"] == "Node" and "X" not in centres
            assert all(centres[name] == "Cell" for name in iom.STRESS_FIELDS)
            assert {a.get("Name") for a in fluid.findall("Attribute")} == {"p", "v", "rho"}
        refs = [d for d in root.iter("DataItem") if d.get("Format") == "HDF"]
        assert refs
        for d in refs:
            fname, path = d.text.split(":")
            assert fname == "run.h5"
            assert tuple(int(n) for n in d.get("Dimensions").split()) == f[path].shape, path


def test_frame_and_gif(plate_run):
    out, _, _ = plate_run
    for name in ("frame.png", "run.gif", "interface.png", "energy.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "frame.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "run.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    with Image.open(out / "run.gif") as gif:
        assert gif.n_frames == K


def test_figures_hook_gets_the_run(plate_run):
    out, _, calls = plate_run
    assert len(calls) == 1
    params, out_dir, t, series, reference = calls[0]
    assert params == COARSE and Path(out_dir) == out
    assert t.shape == (5,) and series["midspan_deflection"].shape == t.shape  # initial + 4 steps
    assert reference is not None and "midspan_deflection" in reference


@pytest.fixture(scope="module")
def plate_mesh():
    return hp.plate_mesh(hp.PlateParams())


def _stress(mesh, material, u):
    return iom.stress_measures(so.continuum(mesh, material), jnp.asarray(u))


@pytest.mark.parametrize("nu", [0.0, 0.34])
def test_uniform_stretch_stress(plate_mesh, nu):
    """``u = (eps x, 0)``, small strain, plane strain: sigma_xx = (lambda + 2 mu) eps,
    sigma_yy = sigma_zz = lambda eps, von Mises = 2 mu eps (nu = 0: all of it E eps), in every
    cell to round-off (RTOL)."""
    E, eps = 67.5e9, 1e-4
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    u = np.stack([eps * plate_mesh.X[:, 0], np.zeros(plate_mesh.n_nodes)], axis=1)
    s = _stress(plate_mesh, so.SmallStrain(E=E, nu=nu, rho=2700.0), u)
    scale = E * eps
    expect = {"sigma_xx": (lam + 2 * mu) * eps, "sigma_yy": lam * eps, "sigma_zz": lam * eps, "sigma_xy": 0.0}
    expect["von_mises"] = 2 * mu * eps
    for name, value in expect.items():
        assert s[name].shape == (CELLS,)
        np.testing.assert_allclose(s[name], value, rtol=RTOL, atol=RTOL * scale, err_msg=name)
    if nu == 0.0:
        np.testing.assert_allclose(s["von_mises"], E * eps, rtol=RTOL)


def test_simple_shear_and_finite_stretch_stress(plate_mesh):
    """Simple shear ``u = (gamma y, 0)``, small strain: sigma_xy = mu gamma, von Mises =
    sqrt(3) mu gamma. Saint-Venant-Kirchhoff stretch ``u = (e x, 0)``: with ``E_xx = e + e^2/2``,
    ``sigma_xx = (1 + e) (lambda + 2 mu) E_xx``, ``sigma_yy = sigma_zz = lambda E_xx / (1 + e)``
    (F = diag(1 + e, 1, 1)). Round-off (RTOL)."""
    E, nu, gamma = 1e6, 0.3, 1e-3
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    X = plate_mesh.X
    u = np.stack([gamma * X[:, 1], np.zeros(len(X))], axis=1)
    s = _stress(plate_mesh, so.SmallStrain(E=E, nu=nu, rho=1000.0), u)
    np.testing.assert_allclose(s["sigma_xy"], mu * gamma, rtol=RTOL)
    np.testing.assert_allclose(s["von_mises"], np.sqrt(3.0) * mu * gamma, rtol=RTOL)
    for name in ("sigma_xx", "sigma_yy", "sigma_zz"):
        np.testing.assert_allclose(s[name], 0.0, atol=RTOL * mu * gamma, err_msg=name)

    e = 0.2
    Exx = e + 0.5 * e**2
    u = np.stack([e * X[:, 0], np.zeros(len(X))], axis=1)
    s = _stress(plate_mesh, so.SaintVenantKirchhoff(E=E, nu=nu, rho=1000.0), u)
    np.testing.assert_allclose(s["sigma_xx"], (1 + e) * (lam + 2 * mu) * Exx, rtol=RTOL)
    np.testing.assert_allclose(s["sigma_yy"], lam * Exx / (1 + e), rtol=RTOL)
    np.testing.assert_allclose(s["sigma_zz"], lam * Exx / (1 + e), rtol=RTOL)


def test_cells_and_their_stress_points_agree(plate_mesh):
    """Cell ``c``'s stress point (the element's shape functions at the sub-square centre) is
    the centre of cell ``c``'s corners (the rectangle's elements are affine: exact), and a
    linear field ``sigma_xx(x)`` of ``u = (a x^2 / 2, 0)`` is sampled there (``sigma_xx = E a x``,
    nu = 0: Q9 represents the quadratic ``u`` exactly)."""
    c = so.continuum(plate_mesh, so.SmallStrain(E=1.0, nu=0.0, rho=1.0))
    arrays = iom.mesh_arrays(c)
    N, _ = plate_mesh.element.shape(iom.cell_centres_reference(plate_mesh.element))
    points = np.einsum("ca,ead->ecd", N, plate_mesh.X[plate_mesh.elements]).reshape(-1, 2)
    centres = plate_mesh.X[arrays["cells"]].mean(axis=1)
    np.testing.assert_allclose(points, centres, rtol=0, atol=1e-14)
    assert np.array_equal(arrays["cell_element"], np.repeat(np.arange(ELEMENTS), 4))
    a = 1e-3
    u = np.stack([0.5 * a * plate_mesh.X[:, 0] ** 2, np.zeros(plate_mesh.n_nodes)], axis=1)
    s = iom.stress_measures(c, jnp.asarray(u))
    np.testing.assert_allclose(s["sigma_xx"], a * centres[:, 0], rtol=RTOL, atol=RTOL * a)


def test_display_magnification():
    """1 for a visible deformation; a tiny one is drawn at about MAGNIFIED_DISPLACEMENT of the
    mesh's extent, the factor rounded down to 1, 2 or 5 x 10^k (the plate: 7e-5 m on 1 m)."""
    X = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.05], [0.0, 0.05]])
    u = np.zeros_like(X)
    assert display_magnification(X, [u]) == 1.0
    u[1, 1] = 2.0 * SMALL_DEFORMATION
    assert display_magnification(X, [u]) == 1.0
    u[1, 1] = -7e-5
    assert MAGNIFIED_DISPLACEMENT / 7e-5 == pytest.approx(1428.6, rel=1e-4)
    assert display_magnification(X, [np.zeros_like(X), u]) == 1000.0
