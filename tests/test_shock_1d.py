"""Coupled shock-1d against the exact linear-acoustic solution, conservation and the
interface energy of each same-step scheme."""

import dataclasses

import numpy as np
import pytest
from conftest import run_records

from jaxfsi.reference import interface_history
from jaxfsi.runner import energy_series
from jaxfsi.scenes import shock_1d as sc


def exact_errors(params, r):
    series = sc.monitors(r)
    return sc.errors(params, series, sc.reference_series(params, r["t"]))


@pytest.fixture(scope="module")
def paper_run():
    """The paper's resolution: 1000 particles, 100 elements, to 2 ms, same-step (default)."""
    p = sc.Shock1DParams()
    r, model, scheme = run_records(p)
    return p, r, scheme


def test_paper_resolution_accuracy(paper_run):
    """Errors against the exact solution at 1.5x what is measured: interface displacement
    0.327 % (relative L2), pressure 0.826 % (relative L1 of p); the pressure's departure from
    p0 (relative L1 of p - p0, 8.56 %: the honest figure, the ringing of the lumped bar about
    each plateau) and the interface velocity (relative L1, 9.03 %)."""
    p, r, _ = paper_run
    e = exact_errors(p, r)
    assert e["displacement_l2"] < 0.005  # measured 0.00327
    assert e["pressure_l1"] < 0.0125  # measured 0.00826
    assert e["pressure_l1_perturbation"] < 0.13  # measured 0.0856
    assert e["velocity_l1"] < 0.135  # measured 0.0903
    # the first plateau (0.1-0.35 ms; the lumped bar rings about it): 18 MPa and 4/3 m/s
    t = r["t"]
    plateau = (t > 0.1e-3) & (t < 0.35e-3)
    assert r["p_interface"][plateau, 0].mean() == pytest.approx(18e6, rel=6e-4)  # measured +2.2e-4
    assert r["v_interface"][plateau, 0].mean() == pytest.approx(4.0 / 3.0, rel=1e-3)  # measured +3.4e-4


def test_paper_resolution_energy_never_rises(paper_run):
    """The total energy (fluid + explicit Newmark's algorithmic energy) never exceeds its
    initial value by more than 1e-6 relative over the run."""
    _, r, _ = paper_run
    e = energy_series(r)
    e0 = e["total"][0]
    assert (e["total"].max() - e0) / e0 < 1e-6
    assert e["total"][-1] < e0  # the Riemann fluxes dissipate


def test_fluid_momentum_change_is_the_wall_impulse(paper_run):
    """Per step, the fluid's momentum changes by minus the impulse of all its facet pressures
    (rigid end and interface) to round-off."""
    _, r, _ = paper_run
    dP = np.diff(r["fluid_momentum"][:, 0])
    imp = r["wall_impulse"][1:, 0]
    scale = np.abs(r["interface_impulse_fluid"][1:, 0]).max()
    assert np.max(np.abs(dP + imp)) < 1e-11 * scale * len(dP) ** 0.5


def test_same_step_interface_energy_is_second_order(small_params):
    """The seed's same-step scheme gives the fluid Lambda^{n+1/2} and the solid the mean of
    Lambda^n and Lambda^{n+1}: its interface energy is not zero (docs/theory.md §3). Over a run
    it is an injection that falls like dt^2 (measured ratio 4.0 per halving at 200/20)."""
    cums = []
    for cfl in (0.5, 0.25):
        p = dataclasses.replace(small_params, fluid=dataclasses.replace(small_params.fluid, cfl=cfl))
        r, _, _ = run_records(p)
        e = energy_series(r)
        cums.append(e["interface_cumulative"][-1] / e["total"][0])
    assert 0 < cums[0] < 1e-4
    assert cums[1] < cums[0] / 3.5


@pytest.mark.parametrize("cfl", [0.5, 0.9])
def test_mgc_m1_is_exactly_neutral(small_params, cfl):
    """MGC with m = 1: the interface work of both sides is the same number every step (to
    round-off), and so is the impulse."""
    p = dataclasses.replace(
        small_params, scheme=sc.SchemeKind.MGC, m=1, fluid=dataclasses.replace(small_params.fluid, cfl=cfl)
    )
    r, _, scheme = run_records(p)
    wf, ws = r["work_fluid"][1:], r["work_solid"][1:]
    assert np.max(np.abs(ws - wf)) < 1e-12 * np.max(np.abs(wf))
    i_f, i_s = r["interface_impulse_fluid"][1:, 0], r["interface_impulse_solid"][1:, 0]
    assert np.max(np.abs(i_f - i_s)) < 1e-12 * np.max(np.abs(i_f))
    # with the re-basing of a^n on each new Lambda counted (docs/theory.md §4) the energy
    # never rises: the interface injects nothing
    e = energy_series(r)
    rise = e["total"] - e["total"][0] - np.cumsum(r["solid_rebase"])
    assert rise.max() < 1e-10 * e["total"][0]


def test_mgc_m1_matches_same_step(small_params):
    """Both same-step schemes converge to the same solution: within 0.5 % at 200/20."""
    a, _, _ = run_records(small_params)
    b, _, _ = run_records(dataclasses.replace(small_params, scheme=sc.SchemeKind.MGC, m=1))
    ua, ub = a["u_interface"][:, 0], b["u_interface"][:, 0]
    assert np.linalg.norm(ua - ub) / np.linalg.norm(ua) < 5e-3


def test_convergence_in_the_linear_regime(small_params):
    """At p0 = 0.2 MPa (linear regime, where the acoustic solution is exact to 1e-5) the
    interface displacement error falls with the fitted order > 0.8 over 100/200/400 particles."""
    errs, dxs = [], []
    for n in (100, 200, 400):
        p = dataclasses.replace(
            small_params,
            fluid=dataclasses.replace(small_params.fluid, particles=n),
            solid=dataclasses.replace(small_params.solid, elements=n // 10),
            load=dataclasses.replace(small_params.load, p0=0.2e6),
        )
        r, _, _ = run_records(p)
        errs.append(exact_errors(p, r)["displacement_l2"])
        dxs.append(1.0 / n)
    order = np.polyfit(np.log(dxs), np.log(errs), 1)[0]
    assert errs[0] > errs[1] > errs[2]
    assert order > 0.8


def test_held_load_against_exact(small_params):
    """Pressure held at the closed end: the shock crosses the column, reaches the interface at
    L/c0 = 0.667 ms with 2 Z_s/(Z_s + Z_f) p0 = 36 MPa."""
    p = dataclasses.replace(
        small_params,
        load=dataclasses.replace(small_params.load, kind=sc.LoadKind.HELD),
        fluid=dataclasses.replace(small_params.fluid, particles=400),
        solid=dataclasses.replace(small_params.solid, elements=40),
    )
    r, _, _ = run_records(p)
    t = r["t"]
    pe, _, ue = interface_history(sc.reference(p), t)
    assert np.abs(r["p_interface"][t < 0.6e-3, 0]).max() < 0.02 * 36e6
    late = (t > 0.75e-3) & (t < 1.0e-3)
    assert np.median(r["p_interface"][late, 0]) == pytest.approx(36e6, rel=0.01)
    e = exact_errors(p, r)
    assert e["displacement_l2"] < 0.03
    # the held end does work on the fluid; fluid + solid + that work never rises
    en = energy_series(r)
    scale = np.abs(en["walls_work_cumulative"]).max()
    assert (en["total_closed"] - en["total_closed"][0]).max() < 1e-6 * scale
