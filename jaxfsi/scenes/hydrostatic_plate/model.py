"""The coupled model of scene ``hydrostatic-plate`` at t = 0: the host-built structure
(fixed neighbour lists, facets, mesh, probes) and the physical leaves, which may be JAX
tracers (:data:`TRACEABLE`); the monitored series and the snapshots of a run."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ... import fluid as fl
from ... import solid as so
from ...compilation import constant
from ...coupling import CoupledModel, InterfaceMap
from ...fluid import cells
from ...fluid.boundary import FluidWalls
from ...fluid.eos import TaitEOS
from ...fluid.geometry import lattice_block, polyline_facets
from ...fluid.kernel import WendlandC2, lattice_beta
from ...fluid.model import SPHALE
from ...fluid.state import FluidState, WallFacets, concat_facets
from ...fluid.walls import FacetSlots
from ...io.mesh import solid_snapshot
from ..tank_2d import near_wall_options
from .params import FluidParams, HydrostaticPlateParams
from .plate import plate_mesh, solid_model
from .steps import dtype_of


@functools.partial(jax.jit, static_argnames=("capacity", "cell_capacity", "facet_capacity", "facet_cell_capacity"))
def _build(x, facet_x, grid, radius, capacity, cell_capacity, facet_capacity, facet_cell_capacity):
    """Both fixed lists (particle-particle, particle-facet) as one compiled program: run
    eagerly, op by op, they compile every operation apart (~10x slower); one program
    instead of one each saves a compile's fixed cost."""
    pairs = cells.build(x, grid, radius, capacity, cell_capacity)
    return pairs, cells.build_cross(x, facet_x, grid, radius, facet_capacity, facet_cell_capacity)


def _trimmed(search: cells.NeighbourSearch, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Slots cut to the largest count found, on the host (NumPy: slicing the device arrays
    compiled a program per slice); ``RuntimeError`` if the search overflowed."""
    if bool(search.overflow):
        raise RuntimeError(f"the {what} search overflowed (max count {int(search.max_count)}): raise its capacity")
    k = max(1, int(search.max_count))
    return np.asarray(search.neighbours.idx)[:k], np.asarray(search.neighbours.mask)[:k]


def _wall_rows(idx, mask) -> FacetSlots:
    """The facet slots (S_w, N) cut to the particles that see a facet (the wall rows, R of
    them, fixed for the run as the lists are): every wall pass, the facet relation and the
    hydrostatic wall state's ``B_i`` among them, then runs over R columns instead of N.
    The host-side counterpart of :func:`~jaxfsi.fluid.walls.compact_rows` for lists built
    once, whose row count is known: no capacity, no padded rows, no compiled programs (the
    slots ``idx, mask`` NumPy arrays, cut on the host and put on the device as they are)."""
    rows = np.nonzero(mask.any(axis=0))[0].astype(np.int32)
    return FacetSlots(
        idx=constant(idx[:, rows], np.int32),
        mask=constant(mask[:, rows], bool),
        rows=constant(rows, np.int32),
        row_mask=constant(np.ones(rows.shape[0]), bool),
    )


#: the physical parameters :func:`assemble` accepts as JAX tracers (the differentiable ones:
#: :mod:`jaxfsi.diff`); every other field is structure, read on the host
TRACEABLE = ("plate.E", "plate.rho", "plate.nu", "fluid.c0", "fluid.rho0")


@dataclasses.dataclass(frozen=True)
class Structure:
    """The host-built, parameter-independent part of the model (fixed for a run).

    ``x`` (N, 2) m the particles' lattice positions at t = 0; ``mesh`` the plate's Q9 mesh;
    ``walls`` the rigid facets (side walls + lid); ``interface`` the
    :class:`~jaxfsi.coupling.InterfaceMap` of the plate's top edge (reference geometry);
    ``neighbours`` (fixed particle-particle lists, radius ``2h + skin``), ``facet_slots``
    (particle-facet lists, facets ordered ``[interface | rigid]``), ``probes`` (2,) the
    mid-span nodes (mid-surface, top) and ``beta`` (-) the lattice wall-weight factor of
    ``h/dx``. Depends on resolution, geometry and options only, so it
    is built from concrete values even when the physical fields are tracers.
    """

    x: np.ndarray
    mesh: so.Mesh2D
    walls: FluidWalls
    interface: InterfaceMap
    neighbours: fl.Neighbours
    facet_slots: FacetSlots
    probes: jax.Array
    beta: float


def structure(p: HydrostaticPlateParams) -> Structure:
    """The :class:`Structure` of ``p``: built on the host from concrete values even inside a
    ``jax.jit`` or ``jax.grad`` trace, and cached on the structural fields (the fields of
    :data:`TRACEABLE` are blanked out of the key, so the builder cannot read them)."""
    key = p
    for name in TRACEABLE:
        group_name, field = name.split(".")
        key = dataclasses.replace(key, **{group_name: dataclasses.replace(getattr(key, group_name), **{field: None})})
    # nor do the scheme, its steps, the run length and the output options enter it
    key = dataclasses.replace(
        key,
        dt_f=None,
        dt_s=None,
        m=None,
        scheme=None,
        t_end=None,
        mean_from=None,
        snapshots=None,
        checkpoint_every=None,
    )
    return _structure(key)


@functools.lru_cache(maxsize=8)
def _structure(p: HydrostaticPlateParams) -> Structure:
    return _build_structure(p, _tracing())


def _tracing() -> bool:
    """Whether a ``jax.jit``/``jax.grad`` trace is under way (True where JAX does not say)."""
    try:
        from jax._src.core import trace_state_clean
    except ImportError:  # pragma: no cover - another JAX: keep the evaluation context
        return True
    return not trace_state_clean()


def _build_structure(p: HydrostaticPlateParams, tracing: bool) -> Structure:
    """The structure from concrete values. Inside a trace (``tracing``) the scene's few array
    operations run in JAX's evaluation context (evaluated on the spot, not staged into the
    trace), and the list build runs as its compiled program, lowered outside that context:
    lowered inside it, every constant of the build (iotas, zeros, masks) was evaluated as a
    program of its own (about 45 compiles, 1.5-3 s of the 6-10 s trace of the plate's
    differentiated run on 2 cores). Outside a trace nothing needs the context, and the
    jitted build is called as it is."""
    context = jax.ensure_compile_time_eval if tracing else contextlib.nullcontext
    with context():
        args, caps, scene = _lists_input(p)
    build = _build.lower(*args, **caps).compile() if tracing else functools.partial(_build, **caps)
    pairs, cross = build(*args)
    with context():
        return _finish_structure(p, scene, pairs, cross)


def _lists_input(p: HydrostaticPlateParams):
    """What the fixed lists are built from: ``(args, capacities, scene)``, the arguments
    ``(x, facet_x, grid, radius)`` and the static capacities of :func:`_build`, and the
    scene's ``(x, mesh, walls, interface)`` that the structure keeps."""
    dt = dtype_of(p)
    f, s = p.fluid, p.plate
    h = f.h_factor * f.dx
    # rigid walls: right side, lid, left side (counter-clockwise: the fluid on the left)
    w, top = s.span, p.tank_height
    rigid = polyline_facets(np.array([[w, 0.0], [w, top], [0.0, top], [0.0, 0.0]]), f.dx, dtype=dt)
    walls = FluidWalls(
        rigid=rigid, pressure_n=jnp.zeros((0, 2), dt), pressure_s=jnp.zeros(0, dt), pressure_p=jnp.zeros(0, dt)
    )
    x = lattice_block([0.0, 0.0], [w, f.depth], f.dx)
    x_dev = jnp.asarray(x, dt)

    mesh = plate_mesh(s)
    wet = so.wet_surface(mesh, mesh.edges("top"), so.GaussFacets(s.facets_per_edge), dtype=dt)
    centres, n_out, length = so.wet_geometry(wet, jnp.asarray(mesh.X, dt))
    interface = InterfaceMap(nodes=wet.nodes, weights=wet.N, normals=-n_out, S=length * 1.0, s_fluid=length)

    # fixed lists at t = 0, radius 2h + skin; facet centres ordered [interface | rigid]
    skin = f.skin * h
    radius = 2.0 * h + skin
    margin = 2.0 * radius
    grid = cells.make_grid([-margin, -s.thickness - margin], [w + margin, top + margin], radius)
    area = math.pi * (radius / f.dx) ** 2
    per_cell = int(2.0 * (grid.cell_size / f.dx) ** 2) + 4
    facet_x = concat_facets(WallFacets(x=centres, n=-n_out, s=length), rigid).x
    n_facets = facet_x.shape[0]
    dense = max(s.facets_per_edge / (s.span / s.nx), 1.0 / f.dx)  # facets per metre
    fcap = min(n_facets, int(6.0 * radius * dense) + 8)
    fcell = min(n_facets, int(4.0 * grid.cell_size * dense) + 8)
    caps = {"capacity": int(2.0 * area) + 8, "cell_capacity": per_cell, "facet_capacity": fcap}
    caps["facet_cell_capacity"] = fcell
    return (x_dev, facet_x, grid, radius), caps, (x, mesh, walls, interface)


def _finish_structure(p: HydrostaticPlateParams, scene, pairs, cross) -> Structure:
    """The :class:`Structure` from :func:`_lists_input`'s ``scene`` and the built lists."""
    f = p.fluid
    x, mesh, walls, interface = scene
    idx, mask = _trimmed(pairs, "particle neighbour")
    fidx, fmask = _trimmed(cross, "particle-facet")
    return Structure(
        x=x,
        mesh=mesh,
        walls=walls,
        interface=interface,
        neighbours=fl.Neighbours(idx=constant(idx, np.int32), mask=constant(mask, bool)),
        facet_slots=_wall_rows(fidx, fmask),
        probes=jnp.asarray([_midspan_node(mesh, "centre"), _midspan_node(mesh, "top")], jnp.int32),
        beta=float(lattice_beta(WendlandC2(2), f.h_factor)),
    )


def assemble(p: HydrostaticPlateParams):
    """``(model, fluid_state, solid_state)`` at t = 0 (no validation, no time steps).

    The fields named in :data:`TRACEABLE` may hold JAX tracers: the structure (lists, mesh,
    facets) is built on the host from the other fields (:func:`structure`), the physical
    leaves (EOS, initial masses, material, lumped mass and weight) from all of them.
    """
    dt = dtype_of(p)
    f = p.fluid
    st = structure(p)
    kernel = WendlandC2(2)
    fluid_model = SPHALE(
        eos=TaitEOS(rho0=jnp.asarray(f.rho0, dt), c0=jnp.asarray(f.c0, dt), gamma=jnp.asarray(f.gamma, dt)),
        kernel=kernel,
        h=jnp.asarray(f.h_factor * f.dx, dt),
        beta=jnp.asarray(st.beta, dt),
        gravity=jnp.asarray([0.0, -f.g], dt),
        **near_wall_options(f),
    )
    fluid0 = _hydrostatic(st.x, f, fluid_model.eos, dt)
    _, solid = solid_model(p, dt)
    model = CoupledModel(
        fluid=fluid_model,
        neighbours=st.neighbours,
        walls=st.walls,
        solid=solid,
        interface=st.interface,
        section=jnp.asarray(1.0, dt),
        facet_slots=st.facet_slots,
        probes=st.probes,
    )
    zeros = jnp.zeros_like(solid.mesh.X)
    solid0 = so.SolidState(u=zeros, v=zeros, a=zeros)
    return model, fluid0, solid0


def _hydrostatic(x: np.ndarray, f: FluidParams, eos: TaitEOS, dtype) -> FluidState:
    """Particles at rest at ``x`` (N, 2) m, volume ``dx^2`` each, pressure ``p = rho0 g (H - y)``
    and the EOS's density for it (written with ``jnp`` so that ``rho0`` and ``c0`` may be
    tracers). Not the compressible profile of the tank scenes
    (:meth:`~jaxfsi.fluid.eos.AbstractEOS.hydrostatic_pressure`): this scene's figures (the
    time mean and ringing of the deflection, docs/theory.md §1.13) were measured from this
    state. The column weighs :func:`~.reference.column_pressure` per unit span."""
    depth_below = jnp.asarray(f.depth - x[:, 1], dtype)
    p = eos.rho0 * f.g * depth_below
    omega = jnp.full(x.shape[0], f.dx * f.dx, dtype)
    return FluidState(
        x=jnp.asarray(x, dtype),
        v=jnp.zeros(x.shape, dtype),
        omega=omega,
        mass=eos.density(p) * omega,
        wall_x=jnp.zeros((0, 2), dtype),
    )


def _midspan_node(mesh: so.Mesh2D, where: str) -> int:
    """The mid-span node on the mid-surface (``centre``) or the wet top surface (``top``)."""
    if where == "centre":
        return int(mesh.nodes("centre")[0]) if "centre" in mesh.node_sets else int(_closest(mesh, "mid_span", "y"))
    return int(np.intersect1d(mesh.nodes("mid_span"), mesh.nodes("top"))[0])


def _closest(mesh, name, axis):
    nodes = mesh.nodes(name)
    y = mesh.X[nodes, 1]
    return nodes[np.argmin(np.abs(y - y.mean()))]


# --- what a run reports ---------------------------------------------------------------------


def monitors(records: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``midspan_deflection`` (mid-surface) and ``midspan_deflection_top`` (wet surface), m."""
    return {
        "midspan_deflection": records["u_probe"][:, 0, 1],
        "midspan_deflection_top": records["u_probe"][:, 1, 1],
    }


def snapshot(model: CoupledModel, state) -> dict[str, dict[str, np.ndarray]]:
    """Fluid x, v, p, rho (N, 2 / N); plate X, u, v (n_nodes, 2) and the per-cell stress
    measures (n_c,) Pa of :func:`jaxfsi.io.mesh.solid_snapshot` (each Q9 drawn as 4 cells)."""
    f = state.fluid
    rho = f.mass / f.omega
    return {
        "fluid": {
            "x": np.asarray(f.x),
            "v": np.asarray(f.v),
            "p": np.asarray(model.fluid.eos.pressure(rho)),
            "rho": np.asarray(rho),
        },
        "solid": solid_snapshot(model.solid.mesh, state.solid.u, state.solid.v),
    }
