"""Scene ``hydrostatic-plate`` (seed §4.2, physics.md §6.2): a water column on an elastic plate.

Water ``width x depth`` (default 1.0 m x 2.0 m, ``rho_f = 1000``, ``g = 9.81``) in a rigid tank:
side walls at ``x = 0`` and ``x = width``, a lid at ``y = tank_height``; the tank's bottom is
an elastic plate of span ``width`` and thickness ``t`` (``[0, width] x [-t, 0]``), clamped at
both ends, plane strain, small strain, Q9 ``nx x ny`` mesh (default 40 x 2). At ``t = 0`` the
water is at rest in hydrostatic equilibrium (``p = rho g (H - y)``), the plate undeformed and
at rest: the plate then sags under ``rho g H`` plus its own weight and oscillates about its
static deflection (damped by the fluid's Riemann fluxes, which radiate and dissipate).

Built on the coupled machinery of shock-1d: a :class:`~jaxfsi.coupling.CoupledModel` with the
2-D SPH-ALE fluid of :mod:`jaxfsi.scenes.tank_2d` (Tait EOS, wall-tangent renormalisation,
lattice wall weight), **fixed** particle-particle and particle-facet lists built once at
``t = 0`` (the plate moves the water by ~1e-4 m; :func:`check` verifies at the end that no
particle moved more than half the lists' skin: near-wall particles creep at ~1.5 cm/s, a slow
spurious circulation of the 2-D fluid at dx = 0.05, so the default skin 0.3 h holds to ~0.75 s
and ``fluid.skin = 0.6`` to beyond 1 s), rigid facets (side walls + lid), and an
:class:`~jaxfsi.coupling.InterfaceMap` on the plate's top edge in the reference configuration
(frozen normals: small deformation). Facets are ordered ``[interface | rigid]`` as
:func:`jaxfsi.fluid.boundary.assemble_facets` orders them.

Fluid sound speed ``c0``: the fluid is weakly compressible, ``c0`` is numerical. It sets the
fluid's compressibility, hence the coupled plate + water column dynamics (the radiation damping
``rho c0`` of the plate's oscillation, the column's acoustic period ``4 H / c0`` and the
amplitude of the transient) and the fluid step ``dt_f ~ h / c0``; the static load ``rho g H``,
hence the time-mean deflection, does not depend on it (default 50 m/s = 11.3 sqrt(g H)).

Monitored series: ``midspan_deflection`` (vertical displacement of the mid-span node on the
plate's mid-surface, m; the physics.md §6.2 references are for it) and
``midspan_deflection_top`` (the same on the wet top surface). Reference: the static FE solution
of the same mesh under ``rho g H`` on the top edge plus self-weight (``solve_static``); the
continuum values of physics.md §6.2 (plate theory, Timoshenko) are reported beside it.

Differentiable (:mod:`jaxfsi.diff`, docs/gradients.md): :func:`assemble` accepts JAX tracers in
the fields of :data:`TRACEABLE` (``plate.E``, ``plate.rho``, ``plate.nu``, ``fluid.c0``,
``fluid.rho0``); the lists, mesh and facets are :func:`structure`, built on the host.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import fluid as fl
from .. import solid as so
from ..coupling import GC, MGC, CoupledModel, InterfaceMap, SameStep
from ..fluid import cells
from ..fluid import correction as fc
from ..fluid.boundary import FluidWalls
from ..fluid.eos import TaitEOS
from ..fluid.geometry import lattice_block, polyline_facets
from ..fluid.kernel import WendlandC2, lattice_beta
from ..fluid.model import SPHALE
from ..fluid.reconstruction import MUSCL, FirstOrder
from ..fluid.state import FluidState, WallFacets, concat_facets
from ..fluid.walls import FacetSlots
from ..io.mesh import solid_snapshot
from .params import Precision, check_run_options, group, param, require_positive
from .steps import solid_finer_steps
from .tank_2d import CorrectionKind, Reconstruction2D

NAME = "hydrostatic-plate"

#: fluid stability limit ``dt_f <= FLUID_CFL_LIMIT h / (c0 + v)`` (docs/theory.md §1.6)
FLUID_CFL_LIMIT = 1.0

#: physics.md §6.2: clamped strip, Euler-Bernoulli plate theory, water + self-weight (m)
PLATE_THEORY = -6.86e-5
#: physics.md §6.2 / docs/solid_2d.md: Timoshenko (shear adds ~3.6 %) (m)
TIMOSHENKO = -7.110e-5


class SchemeKind(enum.Enum):
    SAME_STEP = "same-step"
    MGC = "mgc"
    GC = "gc"


@dataclasses.dataclass(frozen=True)
class FluidParams:
    dx: float = param(0.05, "m", "lattice spacing (particle size)")
    h_factor: float = param(1.5, "-", "smoothing length h / dx (support 2h)")
    rho0: float = param(1000.0, "kg/m^3", "water density")
    c0: float = param(
        50.0,
        "m/s",
        "numerical sound speed (default 11.3 sqrt(g H)): sets the oscillation, not the static mean",
    )
    gamma: float = param(7.0, "-", "Tait exponent")
    g: float = param(9.81, "m/s^2", "gravity (along -y)")
    depth: float = param(2.0, "m", "water depth H")
    cfl: float = param(0.5, "-", "automatic dt_f as this fraction of h / c0")
    reconstruction: Reconstruction2D = param(Reconstruction2D.MUSCL, "-", "face reconstruction")
    correction: CorrectionKind = param(CorrectionKind.WALL_TANGENT, "-", "kernel-gradient correction near walls")
    min_eigenvalue: float = param(0.7, "-", "floor on the kernel tensor in the correction")
    skin: float = param(0.3, "-", "skin of the fixed neighbour lists / h (must exceed twice the motion)")


@dataclasses.dataclass(frozen=True)
class PlateParams:
    span: float = param(1.0, "m", "plate span = tank width")
    thickness: float = param(0.05, "m", "plate thickness")
    rho: float = param(2700.0, "kg/m^3", "plate density")
    E: float = param(67.5e9, "Pa", "Young's modulus")
    nu: float = param(0.34, "-", "Poisson's ratio (plane strain)")
    nx: int = param(40, "-", "Q9 elements along the span")
    ny: int = param(2, "-", "Q9 elements through the thickness")
    facets_per_edge: int = param(2, "-", "interface facets (Gauss points) per wet Q9 edge")
    cfl: float = param(0.9, "-", "automatic dt_s as this fraction of 2/omega_max (Lanczos)")


@dataclasses.dataclass(frozen=True)
class HydrostaticPlateParams:
    fluid: FluidParams = group(FluidParams)
    plate: PlateParams = group(PlateParams)
    tank_height: float = param(2.2, "m", "height of the tank's rigid lid (above the water)")
    t_end: float = param(0.05, "s", "end time (the plate's transient decays in ~20 ms)")
    mean_from: float = param(0.5, "-", "the time mean is taken over t >= mean_from x t_end")
    dt_f: float | None = param(None, "s", "fluid time step (auto: from the stability limits)")
    dt_s: float | None = param(None, "s", "solid time step (auto: from the stability limits)")
    scheme: SchemeKind = param(SchemeKind.MGC, "-", "coupling scheme")
    m: int | None = param(
        None,
        "-",
        "step ratio dt_f/dt_s (mgc, gc); auto: the smallest the two limits allow "
        "(the seed's setting is m = 20, optionally with dt_f = 5e-7)",
    )
    precision: Precision = param(Precision.FLOAT64, "-", "floating-point precision")
    snapshots: int = param(5, "-", "number of field snapshots written over the run")


# --- validation, limits and steps ---------------------------------------------------------


def validate(p: HydrostaticPlateParams) -> None:
    """Raise ``ValueError`` naming the parameter for any non-physical or unstable input."""
    f, s = p.fluid, p.plate
    for name in ("dx", "h_factor", "rho0", "c0", "gamma", "depth", "cfl"):
        require_positive(f"fluid.{name}", getattr(f, name))
    require_positive("fluid.g", f.g, allow_zero=True)
    require_positive("fluid.skin", f.skin)
    for name in ("span", "thickness", "rho", "E", "cfl"):
        require_positive(f"plate.{name}", getattr(s, name))
    require_positive("tank_height", p.tank_height)
    require_positive("t_end", p.t_end)
    if not 1.0 <= f.h_factor <= 2.5:
        raise ValueError(f"fluid.h_factor must be in [1, 2.5] (got {f.h_factor})")
    if f.cfl > FLUID_CFL_LIMIT or s.cfl > 1.0:
        raise ValueError(f"fluid.cfl must be in (0, {FLUID_CFL_LIMIT}] and plate.cfl in (0, 1] (got {f.cfl}, {s.cfl})")
    if not 0.0 < f.min_eigenvalue <= 1.0:
        raise ValueError(f"fluid.min_eigenvalue must be in (0, 1] (got {f.min_eigenvalue})")
    if f.gamma < 1.0:
        raise ValueError(f"fluid.gamma must be >= 1 (got {f.gamma})")
    if not -1.0 < s.nu < 0.5:
        raise ValueError(f"plate.nu must be in (-1, 0.5) (got {s.nu})")
    for name in ("nx", "ny", "facets_per_edge"):
        if getattr(s, name) < 1:
            raise ValueError(f"plate.{name} must be an integer >= 1 (got {getattr(s, name)})")
    if s.span < 4 * f.dx or f.depth < 4 * f.dx:
        raise ValueError(f"fluid.dx must be <= span/4 and depth/4 (got dx={f.dx}, span={s.span}, depth={f.depth})")
    if p.tank_height < f.depth + f.dx:
        raise ValueError(f"tank_height must be >= fluid.depth + fluid.dx = {f.depth + f.dx} m (got {p.tank_height})")
    if not 0.0 <= p.mean_from < 1.0:
        raise ValueError(f"mean_from must be in [0, 1) (got {p.mean_from})")
    check_run_options(p)
    time_steps(p)


def dtype_of(p: HydrostaticPlateParams):
    return jnp.float64 if p.precision is Precision.FLOAT64 else jnp.float32


def smoothing_length(p: HydrostaticPlateParams) -> float:
    return p.fluid.h_factor * p.fluid.dx


def fluid_limit(p: HydrostaticPlateParams) -> float:
    """Fluid stability limit (s) at t = 0: ``FLUID_CFL_LIMIT h / c0`` (the water is at rest)."""
    return FLUID_CFL_LIMIT * smoothing_length(p) / p.fluid.c0


def plate_mesh(s: PlateParams) -> so.Mesh2D:
    """The plate's Q9 mesh, ``[0, span] x [-thickness, 0]``."""
    return so.rectangle(origin=(0.0, -s.thickness), size=(s.span, s.thickness), divisions=(s.nx, s.ny))


def solid_model(p: HydrostaticPlateParams, dtype=jnp.float64) -> tuple[so.Mesh2D, so.SolidModel]:
    """The plate: mesh and :class:`~jaxfsi.solid.SolidModel` (clamped ends, self-weight)."""
    s = p.plate
    mesh = plate_mesh(s)
    mat = so.SmallStrain(E=jnp.asarray(s.E, dtype), nu=jnp.asarray(s.nu, dtype), rho=jnp.asarray(s.rho, dtype))
    c = so.continuum(mesh, mat, dtype)
    model = so.SolidModel(
        mesh=c, free=mesh.free("left", "right", dtype=dtype), f_body=c.gravity(jnp.asarray([0.0, -p.fluid.g], dtype))
    )
    return mesh, model


@functools.lru_cache(maxsize=16)
def _solid_limit(span, thickness, rho, E, nu, nx, ny) -> float:
    s = PlateParams(span=span, thickness=thickness, rho=rho, E=E, nu=nu, nx=nx, ny=ny)
    _, model = solid_model(HydrostaticPlateParams(plate=s))
    return float(so.critical_time_step(model))


def solid_limit(p: HydrostaticPlateParams) -> float:
    """The plate's stability limit ``2/omega_max`` (s), Lanczos on the assembled operator."""
    s = p.plate
    return _solid_limit(s.span, s.thickness, s.rho, s.E, s.nu, s.nx, s.ny)


def time_steps(p: HydrostaticPlateParams) -> tuple[float, float, int]:
    """``(dt_f, dt_s, m)`` from the scheme, the given steps and both stability limits.

    Same-step: ``dt_f = dt_s`` (default the smaller of ``fluid.cfl h/c0`` and ``plate.cfl x
    2/omega_max``). MGC, GC: ``dt_f = m dt_s``; whatever of ``dt_f``, ``dt_s``, ``m`` is not
    set is derived from the others and the limits (``m`` alone: ``dt_f = min(fluid limit,
    m x solid limit)``). A ratio that is not an integer is a ``ValueError``, never a rounding;
    ``dt_s`` is checked against :func:`jaxfsi.solid.critical_time_step`.
    """
    return solid_finer_steps(
        p.scheme is SchemeKind.SAME_STEP,
        p.scheme.value,
        p.dt_f,
        p.dt_s,
        p.m,
        fluid_limit(p),
        solid_limit(p),
        p.fluid.cfl,
        p.plate.cfl,
    )


def scheme(p: HydrostaticPlateParams):
    dt_f, _, m = time_steps(p)
    if p.scheme is SchemeKind.SAME_STEP:
        return SameStep(dt=dt_f)
    if p.scheme is SchemeKind.MGC:
        return MGC(dt=dt_f, m_ratio=m)
    return GC(dt=dt_f, m_ratio=m)


# --- the model ------------------------------------------------------------------------------


#: the list builders compiled as one program each (run eagerly, op by op, they compile every
#: operation apart: ~10x slower)
_build = jax.jit(cells.build, static_argnames=("capacity", "cell_capacity"))
_build_cross = jax.jit(cells.build_cross, static_argnames=("capacity", "cell_capacity"))


def _trimmed(search: cells.NeighbourSearch, what: str):
    """Slots cut to the largest count found; ``RuntimeError`` if the search overflowed."""
    if bool(search.overflow):
        raise RuntimeError(f"the {what} search overflowed (max count {int(search.max_count)}): raise its capacity")
    k = max(1, int(search.max_count))
    return search.neighbours.idx[:k], search.neighbours.mask[:k]


def build(p: HydrostaticPlateParams):
    """Validate and build ``(model, scheme, fluid_state, solid_state)``."""
    validate(p)
    model, fluid0, solid0 = assemble(p)
    return model, scheme(p), fluid0, solid0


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
        key, dt_f=None, dt_s=None, m=None, scheme=None, t_end=None, mean_from=None, snapshots=None
    )
    return _structure(key)


@functools.lru_cache(maxsize=8)
def _structure(p: HydrostaticPlateParams) -> Structure:
    with jax.ensure_compile_time_eval():
        return _build_structure(p)


def _build_structure(p: HydrostaticPlateParams) -> Structure:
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
    centres, n_out, length = wet.geometry(jnp.asarray(mesh.X, dt))
    interface = InterfaceMap(nodes=wet.nodes, weights=wet.N, normals=-n_out, S=length * 1.0, s_fluid=length)

    # fixed lists at t = 0, radius 2h + skin; facet centres ordered [interface | rigid]
    skin = f.skin * h
    radius = 2.0 * h + skin
    margin = 2.0 * radius
    grid = cells.make_grid([-margin, -s.thickness - margin], [w + margin, top + margin], radius)
    area = math.pi * (radius / f.dx) ** 2
    per_cell = int(2.0 * (grid.cell_size / f.dx) ** 2) + 4
    pairs = _build(x_dev, grid, radius, int(2.0 * area) + 8, per_cell)
    idx, mask = _trimmed(pairs, "particle neighbour")
    facet_x = concat_facets(WallFacets(x=centres, n=-n_out, s=length), rigid).x
    n_facets = facet_x.shape[0]
    dense = max(s.facets_per_edge / (s.span / s.nx), 1.0 / f.dx)  # facets per metre
    fcap = min(n_facets, int(6.0 * radius * dense) + 8)
    fcell = min(n_facets, int(4.0 * grid.cell_size * dense) + 8)
    cross = _build_cross(x_dev, facet_x, grid, radius, fcap, fcell)
    fidx, fmask = _trimmed(cross, "particle-facet")
    return Structure(
        x=x,
        mesh=mesh,
        walls=walls,
        interface=interface,
        neighbours=fl.Neighbours(idx=idx, mask=mask),
        facet_slots=FacetSlots(idx=fidx, mask=fmask),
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
    corr = {
        CorrectionKind.WALL_TANGENT: fc.WallTangentRenormalisation(min_eigenvalue=f.min_eigenvalue),
        CorrectionKind.NONE: fc.NoCorrection(),
        CorrectionKind.FULL: fc.KernelRenormalisation(min_eigenvalue=f.min_eigenvalue),
    }[f.correction]
    fluid_model = SPHALE(
        eos=TaitEOS(rho0=jnp.asarray(f.rho0, dt), c0=jnp.asarray(f.c0, dt), gamma=jnp.asarray(f.gamma, dt)),
        kernel=kernel,
        h=jnp.asarray(f.h_factor * f.dx, dt),
        beta=jnp.asarray(st.beta, dt),
        gravity=jnp.asarray([0.0, -f.g], dt),
        reconstruction=MUSCL() if f.reconstruction is Reconstruction2D.MUSCL else FirstOrder(),
        correction=corr,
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
    and the EOS's density for it (:func:`jaxfsi.fluid.geometry.hydrostatic_state`, written
    with ``jnp`` so that ``rho0`` and ``c0`` may be tracers)."""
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


@functools.lru_cache(maxsize=16)
def _static(depth, rho0, g, span, thickness, rho, E, nu, nx, ny, facets_per_edge) -> tuple[float, float, float]:
    p = HydrostaticPlateParams(
        fluid=FluidParams(depth=depth, rho0=rho0, g=g),
        plate=PlateParams(
            span=span, thickness=thickness, rho=rho, E=E, nu=nu, nx=nx, ny=ny, facets_per_edge=facets_per_edge
        ),
    )
    mesh, model = solid_model(p)
    wet = so.wet_surface(mesh, mesh.edges("top"), so.GaussFacets(facets_per_edge))
    _, n_out, length = wet.geometry(model.mesh.X)
    itf = InterfaceMap(nodes=wet.nodes, weights=wet.N, normals=-n_out, S=length, s_fluid=length)
    q = jnp.full(itf.count, rho0 * g * depth)
    f_ext = itf.Lp(q, mesh.n_nodes) + model.f_body
    u = so.solve_static(model.mesh, model.free, f_ext)
    mid, top = float(u[_midspan_node(mesh, "centre"), 1]), float(u[_midspan_node(mesh, "top"), 1])
    return mid, top, float(model.mesh.stored_energy(u))


def static_deflection(p: HydrostaticPlateParams) -> tuple[float, float]:
    """The static FE mid-span deflection (m) of the same mesh under ``rho g H`` on the wet
    edge (the interface's consistent load ``L_p``) plus self-weight: (mid-surface, top)."""
    return _static_of(p)[:2]


def static_strain_energy(p: HydrostaticPlateParams) -> float:
    """The plate's strain energy (J per m of depth) in the static FE solution: the scale of
    the energy the plate and the water exchange."""
    return _static_of(p)[2]


def _static_of(p: HydrostaticPlateParams) -> tuple[float, float, float]:
    f, s = p.fluid, p.plate
    return _static(f.depth, f.rho0, f.g, s.span, s.thickness, s.rho, s.E, s.nu, s.nx, s.ny, s.facets_per_edge)


def plate_theory(p: HydrostaticPlateParams) -> tuple[float, float]:
    """Clamped strip, uniform load ``q = g (rho_f H + rho_s t)``: Euler-Bernoulli
    ``-q L^4/(384 D)``, ``D = E t^3/(12 (1 - nu^2))``, and Timoshenko (plus the shear term
    ``-q L^2/(8 kappa G t)``, ``kappa = 5/6``), m."""
    f, s = p.fluid, p.plate
    q = f.g * (f.rho0 * f.depth + s.rho * s.thickness)
    D = s.E * s.thickness**3 / (12.0 * (1.0 - s.nu**2))
    eb = -q * s.span**4 / (384.0 * D)
    shear = -q * s.span**2 / (8.0 * (5.0 / 6.0) * s.E / (2.0 * (1.0 + s.nu)) * s.thickness)
    return eb, eb + shear


def reference_series(p: HydrostaticPlateParams, t: np.ndarray) -> dict[str, np.ndarray]:
    """The static FE deflections as constant series (the time mean's reference), with the
    sample times ``t`` (s) that :func:`errors` needs for the time mean."""
    mid, top = static_deflection(p)
    return {
        "t": np.asarray(t),
        "midspan_deflection": np.full(t.shape, mid),
        "midspan_deflection_top": np.full(t.shape, top),
    }


def time_mean(p: HydrostaticPlateParams, t: np.ndarray, series: np.ndarray) -> float:
    """Trapezoidal time mean of ``series`` over ``t >= mean_from t_end``."""
    sel = t >= p.mean_from * t[-1] - 1e-15
    ts, ys = t[sel], series[sel]
    if ts.size < 2:
        return float(ys.mean())
    return float(np.trapezoid(ys, ts) / (ts[-1] - ts[0]))


def errors(p: HydrostaticPlateParams, series: dict, ref: dict) -> dict[str, float]:
    """Time-mean mid-span deflection and its relative error against the static FE solution
    (``mean_error_fe``), plate theory and Timoshenko; the oscillation's rms about the mean.
    ``ref`` is :func:`reference_series`'s output (it carries the sample times)."""
    w, t = series["midspan_deflection"], ref["t"]
    mean = time_mean(p, t, w)
    fe, _ = static_deflection(p)
    eb, timo = plate_theory(p)
    sel = t >= p.mean_from * t[-1] - 1e-15
    return {
        "midspan_mean_m": mean,
        "static_fe_m": fe,
        "plate_theory_m": eb,
        "timoshenko_m": timo,
        "mean_error_fe": (mean - fe) / fe,
        "mean_error_plate_theory": (mean - eb) / eb,
        "mean_error_timoshenko": (mean - timo) / timo,
        "oscillation_rms_m": float(np.sqrt(np.mean((w[sel] - mean) ** 2))),
        "min_m": float(w.min()),
    }


def check(p: HydrostaticPlateParams, model: CoupledModel, state) -> dict:
    """The fixed neighbour lists are valid only while every particle moved less than half
    their skin: the largest displacement (m), the skin, and whether the run is valid (a
    ``RuntimeWarning`` otherwise)."""
    x0 = lattice_block([0.0, 0.0], [p.plate.span, p.fluid.depth], p.fluid.dx)
    moved = float(np.sqrt(np.max(np.sum((np.asarray(state.fluid.x, np.float64) - x0) ** 2, axis=1))))
    skin = p.fluid.skin * smoothing_length(p)
    ok = moved < 0.5 * skin
    if not ok:
        warnings.warn(
            f"hydrostatic-plate: a particle moved {moved:.3g} m, more than half the lists' skin {skin:.3g} m: "
            "the fixed neighbour lists may miss pairs (raise fluid.skin or shorten t_end)",
            RuntimeWarning,
            stacklevel=2,
        )
    return {"max_particle_displacement_m": moved, "skin_m": skin, "neighbour_lists_valid": bool(ok)}
