"""The fluid's boundary: its own walls (rigid and pressure-prescribed facets), facets given
by someone else (the coupling's interface, first in the order), and the RK2 mid-point stepper
of a fluid whose walls are all its own.

Facets are ordered ``[given | rigid | pressure]``.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from . import padding
from . import rates as fr
from .model import SPHALE
from .neighbours import Neighbours
from .state import FluidState, WallFacets, concat_facets
from .walls import FacetSlots, WallRelation


class FluidWalls(eqx.Module):
    """Walls owned by the fluid: rigid facets (``v_fb = 0``) and pressure facets.

    A pressure facet holds the pressure ``p`` (Pa) on the fluid; its normal velocity follows
    from the facet relation, ``v_fb = (g - p)/K``, and its position (``FluidState.wall_x``)
    moves with it (a massless piston).
    """

    rigid: WallFacets
    pressure_n: Array  # (P, d)
    pressure_s: Array  # (P,)
    pressure_p: Array  # (P,) Pa

    @property
    def n_pressure(self) -> int:
        return self.pressure_n.shape[0]

    def slices(self, n_given: int = 0) -> tuple[slice, slice, slice]:
        """Index ranges of the given, rigid and pressure facets."""
        nr, npr = self.rigid.count, self.n_pressure
        return slice(0, n_given), slice(n_given, n_given + nr), slice(n_given + nr, n_given + nr + npr)


class StageCache(eqx.Module):
    """Fluid quantities of one stage that do not depend on the wall velocity."""

    facets: WallFacets
    fields: fr.ParticleFields
    relation: WallRelation


def assemble_facets(given: WallFacets, walls: FluidWalls, state: FluidState) -> WallFacets:
    """All facets the fluid sees, ``[given | rigid | pressure]``."""
    return concat_facets(given, walls.rigid, WallFacets(x=state.wall_x, n=walls.pressure_n, s=walls.pressure_s))


def facet_velocities(walls: FluidWalls, relation: WallRelation, v_given: Array) -> Array:
    """All facet normal velocities (m/s): given ones, rigid zero, pressure from eq. (3)."""
    _, rig, prs = walls.slices(v_given.shape[0])
    v_p = relation.velocity(walls.pressure_p)[prs] if walls.n_pressure else v_given[:0]
    zeros = jnp.zeros(rig.stop - rig.start, dtype=v_given.dtype)
    return jnp.concatenate([v_given, zeros, jnp.reshape(v_p, (-1,))])


def no_facets(d: int, dtype) -> WallFacets:
    """An empty facet group in ``d`` dimensions."""
    return WallFacets(x=jnp.zeros((0, d), dtype), n=jnp.zeros((0, d), dtype), s=jnp.zeros(0, dtype))


def stage(
    model: SPHALE, nbr: Neighbours, walls: FluidWalls, state: FluidState, slots: FacetSlots | None = None
) -> StageCache:
    """Fields and facet relation of a fluid bounded by its own walls only (``slots``: the
    facets each particle sees, ``None`` for all)."""
    facets = assemble_facets(no_facets(state.x.shape[1], state.x.dtype), walls, state)
    fields = fr.particle_fields(model, state, nbr)
    relation = fr.facet_relation(model, state, fields, facets, slots, nbr)
    return StageCache(facets=facets, fields=fields, relation=relation)


def stage_rates(
    model: SPHALE, nbr: Neighbours, walls: FluidWalls, state: FluidState, slots: FacetSlots | None = None
) -> tuple[fr.Rates, StageCache, Array]:
    """Rates of a fluid bounded by its own walls, its stage cache and the facet pressures."""
    _, _, prs = walls.slices(0)
    c = stage(model, nbr, walls, state, slots)
    v_fb = facet_velocities(walls, c.relation, jnp.zeros(0, state.x.dtype))
    rates, p_k = fr.stage_rates(model, state, nbr, c.fields, c.facets, c.relation, v_fb, prs)
    return rates, c, p_k


def rk2_step(
    model: SPHALE, nbr: Neighbours, walls: FluidWalls, state: FluidState, dt, slots: FacetSlots | None = None
) -> FluidState:
    """One RK2 mid-point step ``Y^{n+1} = Y^n + dt F(Y^n + dt/2 F(Y^n))`` with own walls only.

    Lists built with padding (``nbr`` wider than ``state``) run the step on the padded state
    and return the real particles only (:mod:`jaxfsi.fluid.padding`)."""
    n = state.x.shape[0]
    y0 = padding.pad_state(state, padding.width(nbr))

    def stage_k(k, y):  # k = 0: y = Y^n, returns the mid-point; k = 1: y = mid-point, returns Y^{n+1}
        return fr.advance(y0, stage_rates(model, nbr, walls, y, slots)[0], jnp.where(k == 0, 0.5, 1.0) * dt)

    # one traced copy of the stage (a loop of two) instead of two: half the program to compile;
    # rematerialised in reverse mode (the loop saves each stage's input, not its intermediates)
    return padding.trim_state(jax.lax.fori_loop(0, 2, jax.checkpoint(stage_k), y0), n)
