"""The coupled model and state, and the fluid stage as the coupling sees it.

The fluid never imports the solid nor the reverse: this module joins them through the wall
facets (positions, normals, measures, normal velocities) and the facet relation of seed
eq. (3). Facets are ordered ``[interface | rigid | pressure]``.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from ..fluid import rates as fr
from ..fluid.boundary import FluidWalls, StageCache, assemble_facets
from ..fluid.boundary import facet_velocities as _fluid_facet_velocities
from ..fluid.model import SPHALE
from ..fluid.neighbours import Neighbours
from ..fluid.state import FluidState, WallFacets
from ..fluid.verlet import NeighbourLists
from ..fluid.walls import FacetSlots
from ..solid.newmark import SolidModel
from ..solid.state import SolidState
from .interface import InterfaceMap


class CoupledModel(eqx.Module):
    """Everything that defines a coupled problem except its state (a differentiable pytree).

    ``section`` converts the fluid's energies and momentum to the whole body (1-D: the
    column's cross-section, m^2; 2-D: the unit depth). ``facet_slots`` lists the facets
    (``[interface | rigid | pressure]`` indices) each particle sees; ``None`` means all of
    them (1-D). Like ``neighbours`` it is fixed: a scene whose particles move farther than
    the lists' skin must rebuild them (the 2-D fluid-only loop does, jaxfsi.fluid.flow).
    ``probes`` (P,) int32 names solid nodes whose displacement every step records
    (``StepRecord.u_probe``); ``None`` records none.
    """

    fluid: SPHALE
    neighbours: Neighbours
    walls: FluidWalls
    solid: SolidModel
    interface: InterfaceMap
    section: Array | float
    facet_slots: FacetSlots | None = None
    probes: Array | None = None

    @property
    def n_interface(self) -> int:
        return self.interface.count

    def slices(self) -> tuple[slice, slice, slice]:
        return self.walls.slices(self.interface.count)


class CoupledState(eqx.Module):
    """State carried by the time loop. ``cache`` holds the fluid relation at ``(fluid, solid.u)``;
    ``lam`` the interface pressure of the solid's last load (Pa, (K,)); ``lists`` the
    neighbour lists of a scheme that rebuilds them as the fluid and the solid move
    (:class:`jaxfsi.coupling.moving.MovingInterface`; ``None``: the model's fixed lists)."""

    fluid: FluidState
    solid: SolidState
    t: Array  # s
    n: Array  # step count (int)
    cache: StageCache
    lam: Array
    lists: NeighbourLists | None = None


class StepRecord(eqx.Module):
    """What one (macro) step reports; time series are stacks of these. Energies in J."""

    t: Array  # end time of the step, s
    p_interface: Array  # (K,) facet pressure at the end of the step, Pa
    v_interface: Array  # (K,) facet normal velocity B v at the end, m/s
    u_interface: Array  # (K,) facet normal displacement B u at the end, m
    lam: Array  # (K,) multiplier used by the fluid's corrector in this step, Pa
    fluid_kinetic: Array
    fluid_internal: Array
    fluid_potential: Array  # gravity: -section sum_i m_i g . x_i (0 without gravity)
    solid_kinetic: Array
    solid_strain: Array
    solid_algorithmic: (
        Array  # the scheme's correction to kinetic + strain: -dt_s^2/8 a'Ma (E_alg), + f.du/2 for GC (E+)
    )
    solid_potential: Array  # of the constant body load: -f_body . u (0 without one)
    solid_rebase: Array  # change of the algorithmic term when a^n is re-based on a new Lambda
    work_fluid: Array  # interface work given by the fluid in this step (its update's view)
    work_solid: Array  # interface work received by the solid (its update's view)
    work_walls: Array  # work of the fluid on its own moving (pressure) facets
    fluid_momentum: Array  # (d,) kg m/s
    wall_impulse: Array  # (d,) impulse of the fluid on all its facets in this step, N s
    interface_impulse_fluid: Array  # (d,) impulse of the fluid on the interface facets, N s
    interface_impulse_solid: Array  # (d,) impulse the solid's update received, N s
    u_probe: Array  # (P, d) displacement of the model's probe nodes at the end, m


def potentials(model: CoupledModel, fluid: FluidState, solid: SolidState) -> tuple[Array, Array]:
    """Potential energies (J) of the constant body loads: fluid ``-section sum_i m_i g . x_i``
    and solid ``-f_body . u``. With them, gravity's work is part of the energy balance
    (both are zero where there is no gravity, e.g. the 1-D scenes)."""
    g = model.fluid.gravity
    fluid_pot = -model.section * jnp.sum(fluid.mass * jnp.sum(fluid.x * g[None, :], axis=-1))
    return fluid_pot, -jnp.sum(model.solid.f_body * solid.u)


def probe_displacements(model: CoupledModel, solid: SolidState) -> Array:
    """Displacements (P, d), m, of the probe nodes (``(0, d)`` without probes)."""
    if model.probes is None:
        return solid.u[:0]
    return solid.u[model.probes]


def stage_cache(
    model: CoupledModel, fluid: FluidState, u: Array, fields: fr.ParticleFields | None = None
) -> StageCache:
    """Fluid fields and facet relation with the interface in the configuration ``X + u``
    (``fields``: the particle fields of ``fluid`` on ``model.neighbours`` where the caller
    already has them; they do not depend on the facets)."""
    facets = assemble_facets(model.interface.facets(model.solid.mesh.X, u), model.walls, fluid)
    if fields is None:
        fields = fr.particle_fields(model.fluid, fluid, model.neighbours)
    relation = fr.facet_relation(model.fluid, fluid, fields, facets, model.facet_slots, model.neighbours)
    return StageCache(facets=facets, fields=fields, relation=relation)


def facet_velocities(model: CoupledModel, cache: StageCache, v_interface: Array) -> Array:
    """All facet normal velocities (m/s): interface given, rigid zero, pressure from eq. (3)."""
    return _fluid_facet_velocities(model.walls, cache.relation, v_interface)


def interface_pressure(model: CoupledModel, cache: StageCache, v_interface: Array) -> Array:
    """The fluid's pressure (K,), Pa, on the interface facets moving at ``v_interface`` (K,)
    (seed eq. 3 on the interface rows only; any number of facets)."""
    itf, _, _ = model.slices()
    return cache.relation.g[itf] - cache.relation.K[itf] * v_interface


def fluid_rates(model: CoupledModel, fluid: FluidState, cache: StageCache, v_interface: Array):
    """Fluid rates with the interface facets moving at ``v_interface`` (K,). Returns
    ``(rates, p_k, v_fb)`` for all facets."""
    v_fb = facet_velocities(model, cache, v_interface)
    _, _, prs = model.slices()
    r, p_k = fr.stage_rates(model.fluid, fluid, model.neighbours, cache.fields, cache.facets, cache.relation, v_fb, prs)
    return r, p_k, v_fb


def wall_impulse(model: CoupledModel, facets: WallFacets, p_k: Array, dt, sl: slice | None = None) -> Array:
    """Impulse (d,), N s, of facet pressures ``p_k`` over ``dt``: ``dt sum_k section s_k p_k n_k``."""
    if sl is not None:
        facets = WallFacets(x=facets.x[sl], n=facets.n[sl], s=facets.s[sl])
        p_k = p_k[sl]
    return dt * model.section * jnp.sum((facets.s * p_k)[:, None] * facets.n, axis=0)


def newmark_operator(model: CoupledModel, tau) -> Array:
    """The solid's condensed interface operator of a Newmark stage of length ``tau``:
    ``C = B (tau/2) M^-1 L_p`` (K, K), so that ``B v = B v_free + C Lambda``."""
    solid = model.solid
    c = 0.5 * tau
    return model.interface.condensed(lambda f: c * solid.free * f / solid.mass(), solid.mesh.X.shape[0])


def walls_work(model: CoupledModel, facets: WallFacets, p_k: Array, v_fb: Array, dt) -> Array:
    """Work (J) of the fluid on its own facets over ``dt`` (non-zero only on pressure facets)."""
    _, rig, prs = model.slices()
    sl = slice(rig.start, prs.stop)
    return dt * model.section * jnp.sum(facets.s[sl] * p_k[sl] * v_fb[sl])


def energies(model: CoupledModel, fluid: FluidState | None, solid: SolidState | None, dt_s):
    """Fluid kinetic and internal, solid kinetic, strain and algorithmic energies (J); the
    side passed as ``None`` gives ``None``s."""
    fk, fi = (None, None) if fluid is None else fr.energy(model.fluid, fluid)
    sk, ss, sa = (None, None, None) if solid is None else model.solid.energy(solid, dt_s)
    if fluid is not None:
        fk, fi = model.section * fk, model.section * fi
    return fk, fi, sk, ss, sa


def initial_multiplier(model: CoupledModel, cache: StageCache, solid: SolidState) -> Array:
    """``Lambda^0`` from the fluid relation with the wall at its initial velocity (= g_f at rest)."""
    itf, _, _ = model.slices()
    return cache.relation.g[itf] - cache.relation.K[itf] * model.interface.B(solid.v)
