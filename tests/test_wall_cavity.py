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
from pathlib import Path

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
    return np.asarray(jax.jacfwd(rates)(y0))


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
        rel[ratio] = boundary.stage(m, lists.pairs, walls, state, lists.facets).relation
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
