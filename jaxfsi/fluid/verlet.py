"""Neighbour lists of a moving fluid, reused across steps with a Verlet skin.

The particle-particle and particle-facet lists are built (cell list, O(N)) with the radius
``2h + skin`` and reused while no particle has moved more than half the skin since the
build: a pair closer than ``2h`` now was then closer than ``2h + skin``, so it is in the
list (pairs in the list but beyond ``2h`` carry zero kernel weight). The check runs at the
start of every step with the margin of that step's own motion; a rebuild happens inside the
compiled step (``lax.cond``). Buffers have fixed capacities; ``overflow`` accumulates over
a chunk and the host re-runs the chunk with larger buffers (:mod:`jaxfsi.fluid.flow`).

``skin = 0`` rebuilds every step (the policy to compare against, benchmarks/fluid_2d.py).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from . import cells, padding
from .neighbours import Neighbours
from .walls import FacetSlots, compact_rows


class SearchConfig(eqx.Module):
    """Description of the neighbour search: everything but the grid origin is static
    (changing it recompiles).

    Attributes:
        grid: the cell grid (cells of side >= ``radius``), covering every particle and facet.
        support: kernel support ``2h``, m.
        skin: Verlet skin, m (0: rebuild every step).
        capacity: particle neighbour slots per particle.
        cell_capacity: particles per cell.
        facet_capacity: facet slots per particle.
        facet_cell_capacity: facet centres per cell.
        row_capacity: particles that may see a facet at once (the wall rows).
        pad_multiple: the particle-pair lists get ``padded_size(N, pad_multiple)`` columns,
            the extra ones inert (:mod:`jaxfsi.fluid.padding`; 1: no padding). The 2-D fluid
            scenes use :data:`~jaxfsi.fluid.padding.PAD_MULTIPLE`.
    """

    grid: cells.CellGrid
    support: float = eqx.field(static=True)
    skin: float = eqx.field(static=True)
    capacity: int = eqx.field(static=True)
    cell_capacity: int = eqx.field(static=True)
    facet_capacity: int = eqx.field(static=True)
    facet_cell_capacity: int = eqx.field(static=True)
    row_capacity: int = eqx.field(static=True, default=0)
    pad_multiple: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if self.row_capacity < 1:
            raise ValueError(f"row_capacity must be >= 1 (got {self.row_capacity})")
        if self.pad_multiple < 1:
            raise ValueError(f"pad_multiple must be >= 1 (got {self.pad_multiple})")

    @property
    def capacities(self) -> tuple[int, int, int, int, int]:
        return (self.capacity, self.cell_capacity, self.facet_capacity, self.facet_cell_capacity, self.row_capacity)

    @property
    def radius(self) -> float:
        return self.support + self.skin

    def grown(self, lists: NeighbourLists) -> SearchConfig:
        """Capacities large enough for what ``lists`` found (+10 % slots, doubled cells)."""

        def slots(cap, need):
            return cap if need <= cap else max(cap + 1, math.ceil(1.1 * need) + 2)

        def cell(cap, need):
            while cap < need:
                cap *= 2
            return cap

        return dataclasses.replace(
            self,
            capacity=slots(self.capacity, int(lists.max_count)),
            cell_capacity=cell(self.cell_capacity, int(lists.max_cell_count)),
            facet_capacity=slots(self.facet_capacity, int(lists.max_facet_count)),
            facet_cell_capacity=cell(self.facet_cell_capacity, int(lists.max_facet_cell_count)),
            row_capacity=slots(self.row_capacity, int(lists.max_rows)),
        )


class NeighbourLists(eqx.Module):
    """Both lists, the positions they were built at, and the status flags (read on the host)."""

    pairs: Neighbours  # (S, N_p): N_p = N padded to cfg.pad_multiple (jaxfsi.fluid.padding)
    facets: FacetSlots  # (S_w, R) on the R wall rows
    x_ref: Array  # (N, d) positions at the last build, m
    facet_ref: Array  # (K, d) facet centres at the last build, m (they move when a solid carries them)
    overflow: Array  # bool (): set if any build since the chunk start overflowed
    incomplete: Array  # bool (): the lists in use overflowed (may miss neighbours)
    outside: Array  # int32 (): particles outside the grid box at the worst build
    max_count: Array  # int32 (): largest neighbour count seen
    max_cell_count: Array
    max_facet_count: Array
    max_facet_cell_count: Array
    max_rows: Array  # int32 (): largest number of wall rows seen
    builds: Array  # int32 (): number of builds (for the rebuild statistics)


@jax.jit
def build(cfg: SearchConfig, x: Array, facet_x: Array, valid: Array | None = None) -> NeighbourLists:
    """Fresh lists for particles ``x`` (N, d) and facet centres ``facet_x`` (K, d); the pair
    lists have ``padded_size(N, cfg.pad_multiple)`` columns. ``valid`` (N,) bool, optional:
    the entries that are particles (the others, empty slots of a fixed-size buffer, list
    nothing and are listed by nobody: :func:`jaxfsi.fluid.cells.build`).

    Compiled (one program per configuration and shapes), so a call from the host costs one
    compilation instead of the op-by-op dispatch of the cell-list build (measured: 21.9 s
    eager against 4.8 s compiled for the dam-break-elastic-wall lists at dx = 5 mm); inside a
    traced step it is inlined."""
    pp = cells.build(x, cfg.grid, cfg.radius, cfg.capacity, cfg.cell_capacity, valid)
    pf = cells.build_cross(x, facet_x, cfg.grid, cfg.radius, cfg.facet_capacity, cfg.facet_cell_capacity, valid)
    slots, rows = compact_rows(pf.neighbours.idx, pf.neighbours.mask, cfg.row_capacity)
    bad = pp.overflow | pf.overflow | (rows > cfg.row_capacity)
    return NeighbourLists(
        pairs=padding.pad_neighbours(pp.neighbours, padding.padded_size(x.shape[0], cfg.pad_multiple)),
        facets=slots,
        x_ref=x,
        facet_ref=facet_x,
        overflow=bad,
        incomplete=bad,
        outside=pp.outside,
        max_count=pp.max_count,
        max_cell_count=pp.max_cell_count,
        max_facet_count=pf.max_count,
        max_facet_cell_count=pf.max_cell_count,
        max_rows=rows,
        builds=jnp.ones((), jnp.int32),
    )


def stale(cfg: SearchConfig, x: Array, facet_x: Array) -> NeighbourLists:
    """Lists of the right shapes that :func:`refresh` always rebuilds (their reference
    positions are infinitely far): the state a run starts from, so that the first step's
    rebuild is the one build, and a program that starts a run needs no list build of its own
    (the step already holds one). Empty, no flags set, no builds counted."""
    shapes = jax.eval_shape(build, cfg, x, facet_x)
    empty = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)
    far = jnp.full(x.shape, jnp.inf, x.dtype), jnp.full(facet_x.shape, jnp.inf, facet_x.dtype)
    return eqx.tree_at(lambda t: (t.x_ref, t.facet_ref), empty, far)


def _merge(old: NeighbourLists, new: NeighbourLists) -> NeighbourLists:
    """``new`` lists with the flags accumulated over ``old``'s."""
    return NeighbourLists(
        pairs=new.pairs,
        facets=new.facets,
        x_ref=new.x_ref,
        facet_ref=new.facet_ref,
        overflow=old.overflow | new.overflow,
        incomplete=new.incomplete,
        outside=jnp.maximum(old.outside, new.outside),
        max_count=jnp.maximum(old.max_count, new.max_count),
        max_cell_count=jnp.maximum(old.max_cell_count, new.max_cell_count),
        max_facet_count=jnp.maximum(old.max_facet_count, new.max_facet_count),
        max_facet_cell_count=jnp.maximum(old.max_facet_cell_count, new.max_facet_cell_count),
        max_rows=jnp.maximum(old.max_rows, new.max_rows),
        builds=old.builds + 1,
    )


def max_norm(dx: Array) -> Array:
    """``max_i |dx_i|`` (m) of a (N, d) array (0 for N = 0), unrolled over the d components."""
    return jnp.sqrt(jnp.max(sum(dx[:, a] ** 2 for a in range(dx.shape[1])), initial=0.0))


def needs_rebuild(
    cfg: SearchConfig, lists: NeighbourLists, x: Array, step_motion, facet_x: Array | None = None, facet_motion=0.0
) -> Array:
    """True if the lists may miss a pair during the coming step.

    A particle pair's distance changes by at most twice the largest particle displacement, a
    particle-facet distance by the largest particle plus the largest facet displacement: the
    lists are rebuilt when ``2 (max|x - x_ref| + step_motion) >= skin`` or, for facets that
    move (``facet_x`` (K, d) given, e.g. a solid's wet surface), when ``max|x - x_ref| +
    step_motion + max|facet_x - facet_ref| + facet_motion >= skin``. ``step_motion`` and
    ``facet_motion`` (m) bound any particle's and any facet's motion in the coming step.
    """
    moved = max_norm(x - lists.x_ref) + step_motion
    rebuild = 2.0 * moved >= cfg.skin
    if facet_x is not None:
        rebuild = rebuild | (moved + max_norm(facet_x - lists.facet_ref) + facet_motion >= cfg.skin)
    return rebuild


def refresh(
    cfg: SearchConfig, lists: NeighbourLists, x: Array, facet_x: Array, step_motion, facet_motion=None
) -> NeighbourLists:
    """The lists to use for the coming step: rebuilt if :func:`needs_rebuild`, else reused.
    ``facet_motion`` (m): bound on the facets' motion in the step when they move (``None``:
    the facets are fixed, e.g. a rigid tank)."""
    moving = facet_motion is not None
    return jax.lax.cond(
        needs_rebuild(cfg, lists, x, step_motion, facet_x if moving else None, facet_motion if moving else 0.0),
        lambda: _merge(lists, build(cfg, x, facet_x)),
        lambda: lists,
    )


def clear_flags(lists: NeighbourLists) -> NeighbourLists:
    """The same lists with the accumulated flags reset (at a chunk start); ``overflow``
    restarts from the status of the lists in use, so reusing incomplete lists is flagged."""
    zero = jnp.zeros((), jnp.int32)
    return eqx.tree_at(lambda t: (t.overflow, t.outside, t.builds), lists, (lists.incomplete, zero, zero))
