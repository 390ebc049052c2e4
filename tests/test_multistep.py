"""Incompatible time steps: MGC, GC (impedance), the literal GC that fails, fluid
sub-cycling; interface energy of each as docs/theory.md derives it."""

import dataclasses

import numpy as np
import pytest
from conftest import run_records

from jaxfsi.runner import energy_series
from jaxfsi.scenes import shock_1d as sc
from jaxfsi.scenes.params import apply_overrides
from jaxfsi.simulate import SimulationError


def small(**kw):
    """200 particles; bar of `elements` (default 20) elements."""
    p = sc.Shock1DParams(snapshots=0)
    el = kw.pop("elements", 20)
    return dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=200), solid=dataclasses.replace(p.solid, elements=el), **kw
    )


def rel_diff(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("m", [1, 10, 100, 1000])
def test_mgc_interface_energy_is_zero_per_macro_step(m):
    """MGC: W_s = W_f to round-off (1e-12 of the largest step's work) for every m; the impulse too."""
    p = small(scheme=sc.SchemeKind.MGC, dt_f=2.5e-6, m=m, t_end=40 * 2.5e-6)
    r, _, scheme = run_records(p)
    assert scheme.m == m and len(r["t"]) == 41
    wf, ws = r["work_fluid"][1:], r["work_solid"][1:]
    assert np.max(np.abs(ws - wf)) <= 1e-12 * np.max(np.abs(wf))
    i_f, i_s = r["interface_impulse_fluid"][1:, 0], r["interface_impulse_solid"][1:, 0]
    assert np.max(np.abs(i_f - i_s)) <= 1e-12 * np.max(np.abs(i_f))


@pytest.fixture(scope="module")
def finer_bar_same_step():
    """Solid-finer variant: 200 particles, a 1000-element bar (limit 2e-7 s, 25x below the
    fluid's 5e-6 s), same-step at the bar's automatic step (1.8e-7 s)."""
    r, _, _ = run_records(small(elements=1000))
    return r


@pytest.mark.parametrize("m", [2, 5, 10])
def test_mgc_matches_same_step(finer_bar_same_step, m):
    """MGC within 1 % of same-step (interface displacement, relative L2)."""
    r, _, _ = run_records(small(elements=1000, scheme=sc.SchemeKind.MGC, dt_s=1.8e-7, m=m))
    ref = finer_bar_same_step
    u = np.interp(ref["t"], r["t"], r["u_interface"][:, 0])
    assert rel_diff(u, ref["u_interface"][:, 0]) < 0.01


@pytest.mark.parametrize("m", [1, 2, 5, 10, 50])
def test_gc_never_injects_energy(m):
    """Impedance GC: W_s+ - W_f <= 0 every macro step (round-off allowance 1e-12 of the step's
    work), exactly zero for m = 1; the impulse is exchanged exactly."""
    p = small(elements=1000, scheme=sc.SchemeKind.GC, dt_s=9e-8, m=m)
    r, _, _ = run_records(p)
    wf, ws = r["work_fluid"][1:], r["work_solid"][1:]
    scale = np.max(np.abs(wf))
    assert np.max(ws - wf) <= 1e-12 * scale
    if m == 1:
        assert np.max(np.abs(ws - wf)) <= 1e-12 * scale
    else:
        assert np.sum(ws - wf) < -1e-9 * scale  # dissipative over the run
    i_f, i_s = r["interface_impulse_fluid"][1:, 0], r["interface_impulse_solid"][1:, 0]
    assert np.max(np.abs(i_f - i_s)) <= 1e-12 * np.max(np.abs(i_f))
    # and the total energy, in GC's accounting, never rises
    e = energy_series(r)
    assert (e["total"].max() - e["total"][0]) / e["total"][0] < 1e-9


def test_gc_matches_same_step_at_m10(finer_bar_same_step):
    """GC within 2 % of same-step at m = 10 (interface displacement, relative L2)."""
    r, _, _ = run_records(small(elements=1000, scheme=sc.SchemeKind.GC, dt_s=1.8e-7, m=10))
    ref = finer_bar_same_step
    u = np.interp(ref["t"], r["t"], r["u_interface"][:, 0])
    assert rel_diff(u, ref["u_interface"][:, 0]) < 0.02


def test_literal_gc_reading_fails():
    """The seed's literal reading (fluid wall velocity extrapolated and imposed on the solid,
    the fluid given the last micro-step pressure) is an explicit Dirichlet-Neumann
    staggering: it blows up within the first 0.2 ms at m = 10 where impedance GC is stable."""
    p = small(elements=1000, scheme=sc.SchemeKind.GC_INTERPOLATED, dt_s=1.8e-7, m=10)
    with pytest.raises(SimulationError) as err:
        run_records(p)
    assert err.value.t < 2e-4


@pytest.mark.parametrize("wall", list(sc.WallPredictionKind))
def test_fluid_subcycle_accuracy_and_interface_energy(wall):
    """Fluid finer (dt_s = m dt_f): within 2 % of the exact displacement at 400/40 with
    m = 4, and the interface energy falls when the solid step is refined at fixed m
    (docs/theory.md §6)."""
    out = []
    for cfl in (0.8, 0.4):
        p = dataclasses.replace(
            small(scheme=sc.SchemeKind.FLUID_SUBCYCLE, m=4, subcycle_wall=wall),
            fluid=dataclasses.replace(small().fluid, particles=400),
            solid=dataclasses.replace(small().solid, elements=40, cfl=cfl),
        )
        r, _, scheme = run_records(p)
        assert scheme.m == 4 and scheme.dt_s == pytest.approx(4 * scheme.dt_f)
        e = energy_series(r)
        errs = sc.errors(p, sc.monitors(r), sc.reference_series(p, r["t"]))
        out.append((abs(e["interface_cumulative"][-1]) / e["total"][0], errs["displacement_l2"]))
    assert out[0][1] < 0.02 and out[1][1] < 0.02
    if wall is not sc.WallPredictionKind.IMPEDANCE:  # its lag term is first order in dt_s
        assert out[1][0] < 0.7 * out[0][0]
    assert out[1][0] < 1e-3


def test_cli_scheme_settings_go_to_the_file(tmp_path):
    from jaxfsi.runner import run_scene

    p = apply_overrides(small(), ["scheme=mgc", "m=5", "dt_f=2.5e-6", "t_end=5e-5"])
    s = run_scene(sc.NAME, p, tmp_path, progress=False, plots=False)
    assert (s["scheme"], s["m"]) == ("mgc", 5)
    assert s["dt_s"] == pytest.approx(5e-7)
    import h5py

    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["scheme"] == "mgc" and f.attrs["m"] == 5 and f.attrs["dt_s"] == pytest.approx(5e-7)


def test_fluid_subcycle_on_a_light_bar():
    """A soft bar (E = 1e8 Pa, Z_s/Z_f = 0.35, its limit 25x the fluid's) at m = 20 over
    1 ms: the seed's explicit staggering (held wall) injects > 10 % of the energy (measured
    24 %); the extrapolated wall 7 %; with the solid stepped first against the fluid's
    impedance < 5 % (measured 2.8 %) and the displacement error is 3.5x smaller."""
    res = {}
    for wall in sc.WallPredictionKind:
        p = small(scheme=sc.SchemeKind.FLUID_SUBCYCLE, m=20, t_end=1e-3, subcycle_wall=wall)
        p = dataclasses.replace(p, solid=dataclasses.replace(p.solid, E=1e8))
        r, _, _ = run_records(p)
        e = energy_series(r)
        err = sc.errors(p, sc.monitors(r), sc.reference_series(p, r["t"]))["displacement_l2"]
        res[wall] = ((e["total"].max() - e["total"][0]) / e["total"][0], err)
    assert res[sc.WallPredictionKind.HELD][0] > 0.1
    assert res[sc.WallPredictionKind.IMPEDANCE][0] < 0.05
    assert res[sc.WallPredictionKind.IMPEDANCE][1] < res[sc.WallPredictionKind.HELD][1] / 2


@pytest.mark.parametrize("m", [1, 2, 5, 20])
def test_fluid_gc_never_injects_energy(m):
    """Fluid-finer GC: W_s - W_f <= 0 every macro step (1e-12 of the step's work), zero for
    m = 1; the impulse is exchanged exactly; within 1.5 % of the exact displacement at 400/40."""
    p = dataclasses.replace(
        small(scheme=sc.SchemeKind.FLUID_GC, m=m),
        fluid=dataclasses.replace(small().fluid, particles=400),
        solid=dataclasses.replace(small().solid, elements=40, cfl=0.9),
    )
    r, _, scheme = run_records(p)
    assert scheme.m == m
    wf, ws = r["work_fluid"][1:], r["work_solid"][1:]
    scale = np.max(np.abs(wf))
    assert np.max(ws - wf) <= 1e-12 * scale
    if m == 1:
        assert np.max(np.abs(ws - wf)) <= 1e-12 * scale
    i_f, i_s = r["interface_impulse_fluid"][1:, 0], r["interface_impulse_solid"][1:, 0]
    assert np.max(np.abs(i_f - i_s)) <= 1e-12 * np.max(np.abs(i_f))
    e = energy_series(r)
    rise = e["total"] - e["total"][0] - np.cumsum(r["solid_rebase"])
    assert rise.max() < 1e-9 * e["total"][0]
    assert sc.errors(p, sc.monitors(r), sc.reference_series(p, r["t"]))["displacement_l2"] < 0.015


def test_fluid_gc_is_stable_where_sub_cycling_is_not():
    """A 5-element bar (its limit 8x the fluid's), m = 7, 40 fluid transits: the explicit
    sub-cycling grows (held wall: blow-up at 19.6 ms in the 200-transit benchmark); fluid-GC
    keeps the energy below its initial value plus its re-basing terms."""
    p = dataclasses.replace(
        small(scheme=sc.SchemeKind.FLUID_GC, m=7, t_end=40 / 1500.0),
        fluid=dataclasses.replace(small().fluid, particles=100),
        solid=dataclasses.replace(small().solid, elements=5),
    )
    r, _, _ = run_records(p)
    e = energy_series(r)
    rise = e["total"] - e["total"][0] - np.cumsum(r["solid_rebase"])
    assert rise.max() < 1e-9 * e["total"][0]
    assert e["total"][-1] < e["total"][0]
    with pytest.raises(SimulationError):
        run_records(dataclasses.replace(p, scheme=sc.SchemeKind.FLUID_SUBCYCLE))
