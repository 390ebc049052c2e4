"""Coupling under large motion: neighbour lists and interface geometry that follow the flow
and the deforming solid.

The coupled schemes take the particle-particle and particle-facet lists and the interface
normals from the :class:`~jaxfsi.coupling.CoupledModel`, fixed for a whole run: right for
the hydrostatic plate (the water moves by 1e-4 m, the plate deflects by 7e-5 m), wrong for a
breaking dam on a wall that bends by centimetres. :class:`MovingInterface` wraps any scheme
and, for every macro step (at the end of the step before it, or at the start of a run),

1. refreshes the lists (Verlet skin, :mod:`jaxfsi.fluid.verlet`) with the interface facets
   where the solid's wet surface now is, rebuilding them inside the compiled step when a
   particle or a facet may have moved across the skin;
2. recomputes the interface normals and measures from the current configuration
   ``x = X + u`` (held over the macro step: physics.md §5, "in 2-D freeze S and the normals
   over the macro step"); the interpolation weights (edge shape functions) do not change;
3. recomputes the inner scheme's operators (``prepare``: e.g. GC's ``B (dt_s/2) M^-1 L_p``,
   which depends on the normals) and the fluid's stage cache with them;

then takes the inner scheme's step. The refresh at the end of a step uses the state that the
next step starts from, so the numbers are those of a refresh at its start; its stage cache
gives the record's end-of-step interface pressure too. The interface work and impulse of a
macro step are those of the inner scheme with the normals of that step (docs/theory.md §6).

The lists live in :attr:`CoupledState.lists`. Their buffers have fixed capacities (the
``search`` config's static fields); a build that overflows sets a flag that the host loop
(:func:`jaxfsi.simulate.simulate`) reads after each chunk: it then re-runs the chunk with
:meth:`MovingInterface.grown` capacities, so a neighbour is never dropped.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from ..fluid import rates as fr
from ..fluid import verlet
from ..fluid.state import FluidState, concat_facets
from ..fluid.state import WallFacets as _Facets
from ..profiling import part
from ..solid.mesh2d import WetSurface
from ..solid.state import SolidState
from .schemes.base import AbstractScheme
from .system import CoupledModel, CoupledState, StageCache, StepRecord, interface_pressure, stage_cache

#: a bound on one step's motion: ``dt (MOTION_SPEED_FACTOR |v|_max + |a|_max dt)``
#: (the RK2 mid-point stage moves a particle by at most ~|v| dt + |a| dt^2/2; the factor
#: covers the velocity's change within the step)
MOTION_SPEED_FACTOR = 1.5


class MovingInterface(AbstractScheme):
    """``inner`` scheme with lists and interface geometry refreshed every macro step.

    Attributes:
        inner: the coupling scheme (same-step, MGC, GC, ...); its time steps are this one's.
        search: the neighbour search (grid, support ``2h``, skin, capacities).
        wet: the solid's wet surface that the interface facets lie on (its ``nodes`` and
            weights ``N`` are the :class:`~jaxfsi.coupling.InterfaceMap`'s).
    """

    inner: AbstractScheme
    search: verlet.SearchConfig
    wet: WetSurface

    #: the inner scheme's name (a property: the wrapper only adds the refresh)
    name: ClassVar[property] = property(lambda self: self.inner.name)

    @property
    def dt_f(self):
        return self.inner.dt_f

    @property
    def dt_s(self):
        return self.inner.dt_s

    @property
    def m(self) -> int:
        return self.inner.m

    @property
    def dt_macro(self):
        return self.inner.dt_macro

    def traced_ratio(self) -> MovingInterface:
        return dataclasses.replace(self, inner=self.inner.traced_ratio())

    def solid_energy(self, model: CoupledModel, solid: SolidState):
        return self.inner.solid_energy(model, solid)

    # --- geometry and lists -------------------------------------------------------------

    def facet_centres(self, model: CoupledModel, fluid: FluidState, u: Array) -> Array:
        """All facet centres (K_all, d), m, ordered ``[interface | rigid | pressure]``, with the
        interface where the solid's displacement ``u`` puts it."""
        X = model.solid.mesh.X
        given = _Facets(x=self.wet.interpolate(X + u), n=model.interface.normals, s=model.interface.s_fluid)
        walls = model.walls
        pressure = _Facets(x=fluid.wall_x, n=walls.pressure_n, s=walls.pressure_s)
        return concat_facets(given, walls.rigid, pressure).x

    @part("geometry")
    def current(self, model: CoupledModel, u: Array, lists: verlet.NeighbourLists) -> CoupledModel:
        """The model with ``lists`` and the interface normals and measures of ``X + u``."""
        _, n_out, length = self.wet.geometry(model.solid.mesh.X + u)
        depth = model.section  # 2-D: the facet area is its length times the unit depth
        return eqx.tree_at(
            lambda m: (m.neighbours, m.facet_slots, m.interface.normals, m.interface.S, m.interface.s_fluid),
            model,
            (lists.pairs, lists.facets, -n_out, depth * length, length),
        )

    def build_lists(self, model: CoupledModel, fluid: FluidState, u: Array) -> verlet.NeighbourLists:
        """Fresh lists at the particles' and the interface's current positions."""
        return verlet.build(self.search, fluid.x, self.facet_centres(model, fluid, u))

    @part("list_refresh")
    def refreshed(self, model: CoupledModel, st: CoupledState) -> verlet.NeighbourLists:
        """The lists for the coming macro step (rebuilt in the compiled step if needed)."""
        dt = self.dt_macro
        g = jnp.sqrt(jnp.sum(model.fluid.gravity**2))
        motion = dt * (MOTION_SPEED_FACTOR * verlet.max_norm(st.fluid.v) + g * dt)
        facet_motion = dt * (MOTION_SPEED_FACTOR * verlet.max_norm(st.solid.v) + verlet.max_norm(st.solid.a) * dt)
        facet_x = self.facet_centres(model, st.fluid, st.solid.u)
        return verlet.refresh(self.search, st.lists, st.fluid.x, facet_x, motion, facet_motion)

    # --- the scheme ---------------------------------------------------------------------

    def init(self, model: CoupledModel, fluid, solid: SolidState, t0=0.0) -> CoupledState:
        lists = self.build_lists(model, fluid, solid.u)
        st = self.inner.init(self.current(model, solid.u, lists), fluid, solid, t0)
        return dataclasses.replace(st, lists=lists)

    def initial_record(self, model: CoupledModel, st: CoupledState) -> StepRecord:
        return self.inner.initial_record(self.current(model, st.solid.u, st.lists), st)

    def step(self, model: CoupledModel, aux, st: CoupledState) -> tuple[CoupledState, StepRecord]:
        """The inner step with the lists and geometry of ``st`` (made for it at the end of the
        step before, or by :meth:`init`), then the refresh for the step after: its lists, its
        interface geometry and its stage cache, whose relation also gives the record's
        end-of-step interface pressure. The inner scheme's own end-of-step relation (with
        this step's normals) is then unused and the compiler drops it: a macro step evaluates
        the facet relation twice, as a fluid step does, not three times."""
        now = self.current(model, st.solid.u, st.lists)
        new, rec = self.inner.step(now, part("prepare")(self.inner.prepare)(now), st)
        new = dataclasses.replace(new, lists=st.lists)
        lists = self.refreshed(model, new)
        after = self.current(model, new.solid.u, lists)
        cache = self.start_cache(after, new, lists)
        rec = dataclasses.replace(rec, p_interface=interface_pressure(after, cache, after.interface.B(new.solid.v)))
        return dataclasses.replace(new, cache=cache, lists=lists), rec

    def start_cache(self, now: CoupledModel, st: CoupledState, lists: verlet.NeighbourLists) -> StageCache:
        """The stage cache at the start of a macro step, with its lists and interface geometry
        ``now``, from the state ``st`` that the step before ended in (``st.lists`` its lists).
        The facet part depends on the new normals and is always recomputed; the particle
        fields depend only on the particles and the pair lists, so where the lists were kept
        (no rebuild in this refresh) they are those of the inner scheme's end-of-step cache
        in ``st.cache`` (the same numbers: the same function of the same arguments), and only
        a rebuild recomputes them."""
        kept = lists.builds == st.lists.builds
        fields = jax.lax.cond(
            kept,
            lambda: st.cache.fields,
            lambda: fr.particle_fields(now.fluid, st.fluid, now.neighbours),
        )
        return stage_cache(now, st.fluid, st.solid.u, fields)

    # --- host side: buffers -------------------------------------------------------------

    def grown(self, lists: verlet.NeighbourLists) -> MovingInterface:
        """The same scheme with capacities large enough for what ``lists`` found."""
        return dataclasses.replace(self, search=self.search.grown(lists))

    def rebuilt(self, model: CoupledModel, st: CoupledState) -> CoupledState:
        """``st`` with fresh lists (this scheme's capacities) and the stage cache of them."""
        lists = self.build_lists(model, st.fluid, st.solid.u)
        now = self.current(model, st.solid.u, lists)
        return dataclasses.replace(st, lists=lists, cache=stage_cache(now, st.fluid, st.solid.u))

    def model_at(self, model: CoupledModel, st: CoupledState) -> CoupledModel:
        """The model as the state's step sees it (lists and interface geometry of ``st``)."""
        return self.current(model, st.solid.u, st.lists)
