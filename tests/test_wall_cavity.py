"""Water that has separated from a wall: the lattice wall weight must not hand a cavity's
kernel deficit to a facet at the edge of the support (jaxfsi.fluid.walls.LatticeWallWeight,
``max_ratio``; docs/theory.md §1.12).

The configuration is the one where ``dam-break-elastic-wall`` at dx = 5 mm used to stop
(t = 0.2519 s, 26 steps before the blow-up): the obstacle bends away from the water at its
foot, a cavity opens between the water and the obstacle's face, and particle 0 of the file
sits 1.6 h from the face across it. ``tests/data/elastic_wall_cavity.npz`` holds every
particle within 4 h of it and every facet within 4 h (positions, velocities, volumes,
masses; facet centres, normals, lengths), taken from that run's state.
"""

import dataclasses
import functools
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi import fluid as fl
from jaxfsi.fluid import boundary, verlet
from jaxfsi.fluid.cells import make_grid
from jaxfsi.fluid.state import FluidState, WallFacets
from jaxfsi.scenes.dam_break_elastic_wall import WallFluidParams
from jaxfsi.scenes.tank_2d import fluid_model

DATA = Path(__file__).parent / "data" / "elastic_wall_cavity.npz"


def cavity(max_ratio):
    d = np.load(DATA)
    f = dataclasses.replace(WallFluidParams(), dx=float(d["dx"]))
    model = dataclasses.replace(fluid_model(f, jnp.float64), wall_weight=fl.LatticeWallWeight(max_ratio=max_ratio))
    facets = WallFacets(x=jnp.asarray(d["facet_x"]), n=jnp.asarray(d["facet_n"]), s=jnp.asarray(d["facet_s"]))
    walls = fl.FluidWalls(rigid=facets, pressure_n=jnp.zeros((0, 2)), pressure_s=jnp.zeros(0), pressure_p=jnp.zeros(0))
    x = jnp.asarray(d["x"])
    state = FluidState(
        x=x, v=jnp.asarray(d["v"]), omega=jnp.asarray(d["omega"]), mass=jnp.asarray(d["mass"]), wall_x=jnp.zeros((0, 2))
    )
    h = float(model.h)
    lo, hi = np.asarray(x).min(0) - 3 * h, np.asarray(x).max(0) + 3 * h
    cfg = verlet.SearchConfig(make_grid(lo, hi, 2 * h), 2 * h, 0.0, 48, 24, 32, 24, row_capacity=x.shape[0])
    lists = verlet.build(cfg, x, facets.x)
    assert not bool(lists.overflow)
    return model, walls, state, lists, float(d["dt"])


def self_block(model, walls, state, lists):
    """Jacobian (6, 6) of particle 0's rates (x, m v, omega, m) with respect to its own
    state, the other particles held: the particle's own mode, which RK2 must keep."""

    def rates(y):
        s = FluidState(
            x=state.x.at[0].set(y[0:2]),
            v=state.v.at[0].set(y[2:4] / y[5]),
            omega=state.omega.at[0].set(y[4]),
            mass=state.mass.at[0].set(y[5]),
            wall_x=state.wall_x,
        )
        r, _, _ = boundary.stage_rates(model, lists.pairs, walls, s, lists.facets)
        return jnp.concatenate([r.x[0], r.mv[0], r.omega[:1], r.mass[:1]])

    y0 = jnp.concatenate([state.x[0], state.mass[0] * state.v[0], state.omega[:1], state.mass[:1]])
    return np.asarray(jax.jit(jax.jacfwd(rates))(y0))


def rk2_growth(jac, dt):
    """Largest RK2 mid-point amplification ``|1 + z + z^2/2|`` over ``z = dt eig(jac)``."""
    z = dt * np.linalg.eigvals(jac)
    return float(np.max(np.abs(1.0 + z + 0.5 * z * z)))


def test_a_cavity_between_a_particle_and_a_facet_keeps_the_step_stable():
    """With the cap, particle 0's fast mode decays under the run's time step (z = -0.34
    +- 0.32i, |z| = 0.47; the largest growth, 1.0028, is a slow mode with z = +0.003, the
    flow's own); without it, the wall weight puts the cavity's whole deficit on a facet
    1.6 h away and the fast mode grows by 7.6 % per step (z = -1.46 +- 1.65i, |z| = 2.21):
    the run's blow-up."""
    model, walls, state, lists, dt = cavity(max_ratio=2.0)
    capped = self_block(model, walls, state, lists)
    uncapped = self_block(*cavity(max_ratio=np.inf)[:4])
    assert rk2_growth(capped, dt) < 1.0 + 1e-2
    assert rk2_growth(uncapped, dt) > 1.05
    # the fast mode itself: |z| well inside RK2's region with the cap, at its edge without
    assert np.max(np.abs(dt * np.linalg.eigvals(capped))) < 1.0
    assert np.max(np.abs(dt * np.linalg.eigvals(uncapped))) > 2.0


def test_the_cap_changes_nothing_on_a_lattice_against_walls():
    """On a still tank's lattice (flat walls and corners) the ratio w_ik / W_ik stays below
    1.04, so the capped weights equal the uncapped ones and the wall identity holds as
    before (test_fluid_2d.test_wall_identity_2d_with_corners)."""
    from test_fluid_2d import tank

    model, walls, state, lists, _ = tank()
    rel = {}
    for ratio in (2.0, np.inf):
        m = dataclasses.replace(model, wall_weight=fl.LatticeWallWeight(max_ratio=ratio))
        rel[ratio] = eqx.filter_jit(boundary.stage)(m, lists.pairs, walls, state, lists.facets).relation
    np.testing.assert_array_equal(np.asarray(rel[2.0].w), np.asarray(rel[np.inf].w))
    assert float(jnp.max(rel[2.0].w)) > 0.0


def test_max_ratio_below_one_is_refused():
    with pytest.raises(ValueError, match="max_ratio"):
        fl.LatticeWallWeight(max_ratio=0.5)


def test_the_scenes_cap_is_a_checked_parameter():
    """``fluid.wall_weight_cap``: 2 in the tank scenes, 0 (no cap) in the hydrostatic plate,
    whose lid takes its surface row's deficit (docs/theory.md §1.12); 0 < cap < 1 is refused."""
    from jaxfsi.scenes.hydrostatic_plate import FluidParams as PlateFluid
    from jaxfsi.scenes.tank_2d import near_wall_options, validate_fluid_params

    assert near_wall_options(WallFluidParams())["wall_weight"].max_ratio == 2.0
    assert near_wall_options(PlateFluid())["wall_weight"].max_ratio == np.inf
    with pytest.raises(ValueError, match="fluid.wall_weight_cap"):
        validate_fluid_params(dataclasses.replace(WallFluidParams(), wall_weight_cap=0.5))


# --- a lone particle, and a one-row film, on a wall (``sparse_fill``) ---------------------------


def polyline_facets_tank(dx):
    """The facets (at most ``dx`` long) of a closed 0.6 m x 0.6 m tank."""
    from jaxfsi.fluid.geometry import polyline_facets, rectangle_outline

    return polyline_facets(rectangle_outline(0.6, 0.6), dx)


LONE = [[0.45, 0.003]]
FILM = [[0.2 + 0.006 * i, 0.003] for i in range(12)]  # one row, 12 particles at dx, 0.11 m from LONE


@functools.cache
def fall(sparse_fill, steps=250):
    """A lone particle and a one-row film (``LONE + FILM``, far apart) falling at 0.26 m/s
    onto the bottom of a 0.6 m tank with their density 998.2 kg/m^3 (p = -1.1 kPa): the
    state in which particle 92 of the 6 mm elastic wall crossed the bottom (docs/theory.md
    §1.12). ``dx = 6 mm``, ``h = 1.4 dx`` (that run's), its time step. Returns the heights
    (m) and vertical velocities (m/s) after each of ``steps`` RK2 steps, (steps, 13), and
    the step (s)."""
    from jaxfsi.fluid import flow

    dx = 0.006
    f = dataclasses.replace(WallFluidParams(), dx=dx, h_factor=1.4, wall_weight_fill=sparse_fill)
    model = fluid_model(f, jnp.float64)
    facets = polyline_facets_tank(dx)
    walls = fl.FluidWalls(rigid=facets, pressure_n=jnp.zeros((0, 2)), pressure_s=jnp.zeros(0), pressure_p=jnp.zeros(0))
    x = LONE + FILM
    n, rho = len(x), 998.2
    state = FluidState(
        x=jnp.asarray(x, jnp.float64),
        v=jnp.tile(jnp.asarray([[0.0, -0.26]]), (n, 1)),
        omega=jnp.full(n, dx * dx),
        mass=jnp.full(n, rho * dx * dx),
        wall_x=jnp.zeros((0, 2)),
    )
    h = float(model.h)
    grid = make_grid([-0.1, -0.1], [0.7, 0.7], 2.6 * h)
    cfg = verlet.SearchConfig(grid, 2 * h, 0.6 * h, 24, 8, 16, 16, row_capacity=n)
    dt = 1.57e-4  # the 6 mm run's fluid step
    fm = flow.FlowModel(fluid=model, walls=walls, dt=jnp.asarray(dt))

    def body(s, _):
        s = flow.step(fm, cfg, s)
        return s, (s.fluid.x[:, 1], s.fluid.v[:, 1])

    _, (y, vy) = jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps))(flow.init(fm, cfg, state))
    return np.asarray(y), np.asarray(vy), dt


def test_a_lone_particle_does_not_fall_through_the_wall():
    """The lattice weight alone gives a lone particle no wall (``d_i = 0``, so every facet
    weight is 0): it falls freely, exactly ``y0 + v0 t - g t^2 / 2``, and is 15 mm below the
    bottom after the 39 ms (it crosses at step 62). With the weight going over to the
    kernel's (``sparse_fill = 0.28``, the 2-D scenes' value) the wall stops it: its approach
    speed raises the wall's Riemann pressure, it turns within 2 steps having moved 0.04 mm
    and comes to rest at 2.99 mm (measured: |v_y| 3e-15 m/s at the end)."""
    y, vy, dt = fall(0.0)
    t = dt * np.arange(1, y.shape[0] + 1)
    np.testing.assert_allclose(y[:, 0], 0.003 - 0.26 * t - 0.5 * 9.81 * t * t, rtol=0, atol=1e-12)
    assert y[-1, 0] < -0.01

    y, vy, _ = fall(0.28)
    assert y[:, 0].min() > 0.0025  # stopped within 0.5 mm
    assert vy[:5, 0].max() >= 0.0  # turned within 5 steps
    assert abs(vy[-1, 0]) < 1e-6 and y[-1, 0] > 0.0025  # at rest on the wall


def test_a_one_row_film_does_not_fall_through_the_wall():
    """A one-row film: its neighbours all lie in its row, so its deficit has no normal part
    and the lattice weights vanish as for a lone particle; the film falls through (measured:
    its lowest particle 14.8 mm below the bottom after 39 ms). Its neighbours' fill is 0.25
    (0.125 at the ends), so ``phi = 1 - 0.25 / 0.28 = 0.11``: the wall holds it (lowest
    1.86 mm; 1.84 mm at h = 1.5 dx; a two-row film, which the lattice weight alone holds,
    stays above 2.73 mm)."""
    y, _, _ = fall(0.0)
    assert y[:, 1:].min() < -0.005
    y, _, _ = fall(0.28)
    assert y[:, 1:].min() > 0.0015


def test_the_sparse_fill_changes_nothing_on_a_lattice_against_walls():
    """Every wall row of a still tank's lattice (flat walls and corners) has a neighbours'
    fill above 0.28 (0.31 in the corners, 0.50 along a flat wall), so with the tank scenes'
    near-wall options (hydrostatic wall state, wall-tangent correction) the weights and the
    wall states' offsets with ``sparse_fill`` equal those without it bit for bit."""
    from test_fluid_2d import tank

    from jaxfsi.scenes.tank_2d import Fluid2DParams, near_wall_options

    model, walls, state, lists, _ = tank()
    options = near_wall_options(Fluid2DParams(dx=0.02))
    rel = {}
    for fill in (0.28, 0.0):
        opts = dict(options, wall_weight=fl.LatticeWallWeight(max_ratio=2.0, sparse_fill=fill))
        m = dataclasses.replace(model, **opts)
        rel[fill] = eqx.filter_jit(boundary.stage)(m, lists.pairs, walls, state, lists.facets).relation
    np.testing.assert_array_equal(np.asarray(rel[0.28].w), np.asarray(rel[0.0].w))
    np.testing.assert_array_equal(np.asarray(rel[0.28].q), np.asarray(rel[0.0].q))
    assert float(jnp.max(rel[0.28].w)) > 0.0 and float(jnp.max(jnp.abs(rel[0.28].q))) > 0.0


def test_a_lone_row_takes_its_own_pressure_in_the_hydrostatic_wall_state():
    """The hydrostatic wall state's offset makes a linear pressure an equilibrium of a
    lattice's wall rows; a lone particle has no pressure gradient to speak of: with
    ``sparse_fill`` its facets get the kernel weight and its offset is exactly 0 (its own
    pressure, ``phi = 1``), while a pair of particles above the bottom (``phi = 0.58``)
    keeps part of its offset."""
    from jaxfsi.scenes.tank_2d import Fluid2DParams

    dx = 0.006
    model = fluid_model(Fluid2DParams(dx=dx, h_factor=1.4, wall_weight_fill=0.28), jnp.float64)
    facets = polyline_facets_tank(dx)
    walls = fl.FluidWalls(rigid=facets, pressure_n=jnp.zeros((0, 2)), pressure_s=jnp.zeros(0), pressure_p=jnp.zeros(0))
    x = jnp.asarray([[0.3, 0.003], [0.3, 0.009], [0.1, 0.003]])  # a pair above the bottom, one alone
    rho = jnp.asarray([1000.5, 999.8, 998.2])
    state = FluidState(
        x=x, v=jnp.zeros((3, 2)), omega=jnp.full(3, dx * dx), mass=rho * dx * dx, wall_x=jnp.zeros((0, 2))
    )
    h = float(model.h)
    cfg = verlet.SearchConfig(make_grid([-0.1, -0.1], [0.7, 0.7], 2 * h), 2 * h, 0.0, 8, 8, 16, 16, row_capacity=3)
    lists = verlet.build(cfg, x, facets.x)
    rel = eqx.filter_jit(boundary.stage)(model, lists.pairs, walls, state, lists.facets).relation
    rows = np.asarray(lists.facets.rows)
    mask = np.asarray(lists.facets.mask)
    q, w = np.asarray(rel.q), np.asarray(rel.w)
    lone = int(np.flatnonzero(rows == 2)[0])
    assert w[mask[:, lone], lone].max() > 0.0
    np.testing.assert_array_equal(q[mask[:, lone], lone], 0.0)
    pair = int(np.flatnonzero(rows == 0)[0])
    assert np.abs(q[mask[:, pair], pair]).max() > 0.0


def test_the_sparse_fill_is_a_checked_parameter():
    from jaxfsi.scenes.tank_2d import near_wall_options, validate_fluid_params

    assert near_wall_options(WallFluidParams())["wall_weight"].sparse_fill == 0.28
    with pytest.raises(ValueError, match="fluid.wall_weight_fill"):
        validate_fluid_params(dataclasses.replace(WallFluidParams(), wall_weight_fill=1.0))
    with pytest.raises(ValueError, match="sparse_fill"):
        fl.LatticeWallWeight(sparse_fill=-0.1)
