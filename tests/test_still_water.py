"""Still water stays still (docs/theory.md §1.11): the walls carry the hydrostatic load the
truncated pair forces miss, the slopes are exact for linear fields, the initial state is the
compressible hydrostatic profile. Compared with the seed's wall state, which lets the
Riemann mass flux drain the bottom row and the water sink into the bed."""

import dataclasses

import numpy as np
import pytest

from jaxfsi.fluid import boundary, padding, verlet
from jaxfsi.fluid.eos import LinearEOS, TaitEOS
from jaxfsi.scenes import still_tank
from jaxfsi.scenes.params import Precision
from jaxfsi.scenes.tank_2d import SlopeKind, WallStateKind
from jaxfsi.simulate import simulate_flow

pytestmark = pytest.mark.xdist_group("still_water")


def _params(dx, t_end, **fluid):
    base = still_tank.StillTankParams(precision=Precision.FLOAT64, t_end=t_end)
    return dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=dx, **fluid))


def _rows(x, dx):
    return np.round(np.asarray(x)[:, 1] / dx - 0.5).astype(int), np.round(np.asarray(x)[:, 0] / dx - 0.5).astype(int)


def test_hydrostatic_pressure_solves_dp_dz_rho_g():
    """The EOS's hydrostatic profile satisfies dp/dz = rho(p) g (central differences, 1e-9
    relative) and differs from rho0 g z by about g z/(2 c0^2) relative."""
    z = np.linspace(0.0, 2.0, 2001)
    for eos in (TaitEOS(rho0=1000.0, c0=20.0, gamma=7.0), LinearEOS(rho0=1000.0, c0=20.0, p_ref=500.0)):
        p = np.asarray(eos.hydrostatic_pressure(9.81, z))
        assert p[0] == 0.0
        dpdz = np.gradient(p, z)[1:-1]
        np.testing.assert_allclose(dpdz, 9.81 * np.asarray(eos.density(p[1:-1])), rtol=1e-9)
    tait = TaitEOS(rho0=1000.0, c0=20.0, gamma=7.0)
    rel = float(tait.hydrostatic_pressure(9.81, 0.3)) / (1000.0 * 9.81 * 0.3) - 1.0
    assert rel == pytest.approx(9.81 * 0.3 / (2 * 20.0**2), rel=0.05)  # measured 0.37 %


def _initial_acceleration(p):
    """Accelerations / g (N, 2) of the still tank's initial lattice, and its rows, columns."""
    model, cfg, f0 = still_tank.build(p)
    lists = verlet.build(cfg, f0.x, model.walls.rigid.x)
    y = padding.pad_state(f0, padding.width(lists.pairs))
    rates, _, _ = boundary.stage_rates(model.fluid, lists.pairs, model.walls, y, lists.facets)
    n = f0.x.shape[0]
    acc = np.asarray(rates.mv)[:n] / np.asarray(f0.mass)[:, None] / p.fluid.g
    return acc, *_rows(f0.x, p.fluid.dx)


def test_the_lattice_at_rest_is_an_equilibrium_of_the_wall_rows():
    """With the hydrostatic wall state the three bottom rows away from the side walls start
    at rest to 1e-3 g (measured 3e-4 g: the profile's curvature g/c0^2); with the seed's wall
    state the bottom row starts falling at more than 0.3 g (its pair forces see half the
    gradient, the wall's p_i part only cancels the kernel deficit)."""
    p = _params(0.025, 1.0)
    acc, rows, cols = _initial_acceleration(p)
    inner = (rows <= 2) & (cols >= 3) & (cols <= cols.max() - 3)
    assert np.max(np.abs(acc[inner])) < 1e-3
    seed = _params(0.025, 1.0, wall_state=WallStateKind.PARTICLE, slopes=SlopeKind.RAW)
    acc_s, rows_s, cols_s = _initial_acceleration(seed)
    bottom = (rows_s == 0) & (cols_s >= 3) & (cols_s <= cols_s.max() - 3)
    assert np.min(acc_s[bottom, 1]) < -0.3


def test_still_tank_stays_still_for_two_seconds():
    """dx = 2.5 cm (192 particles, 12 rows), 2 s, float64: the largest speed at 2 s is below
    2e-3 sqrt(g H) (measured 1.6e-3; the seed's wall state and raw slopes: 9.8e-3) and below
    2.5e-3 over the whole last second (measured 2.0e-3, at 1 s: it still decays), and the
    bottom row keeps its mass to 1 % (measured -0.22 %; the seed's form drains it, -23.6 %).
    What is left is at the free surface and the top corners (docs/theory.md §1.11)."""
    p = _params(0.025, 2.0)
    model, cfg, f0 = still_tank.build(p)
    out = simulate_flow(model, cfg, f0, still_tank.steps(p, model), chunk=400, progress=False)
    r = out.records
    speed = np.asarray(r["max_speed"])[np.asarray(r["t"]) > 1.0] / np.sqrt(p.fluid.g * p.depth)
    assert speed[-1] < 2e-3
    assert speed.max() < 2.5e-3
    rows, _ = _rows(f0.x, p.fluid.dx)
    m0, m = np.asarray(f0.mass), np.asarray(out.state.fluid.mass)
    assert abs(m[rows == 0].sum() / m0[rows == 0].sum() - 1.0) < 0.01
    assert still_tank.check(p, model, out.state.fluid)["particles_outside"] == 0
