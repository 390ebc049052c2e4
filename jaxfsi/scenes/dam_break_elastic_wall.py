"""Scene ``dam-break-elastic-wall`` (seed §4.3, physics.md §6.3; Walhorn et al. 2005).

A water column ``0.146 x 0.292`` m at the left wall of a closed rigid tank ``0.584`` m wide
collapses onto an elastic obstacle ``0.012 x 0.080`` m clamped on the tank bottom at
``x in [0.292, 0.304]``: the surge hits the obstacle at ~0.15 s, bends it downstream
(top-left corner ~4-5 cm at ~0.235 s), overtops it and falls beyond. Solid: Saint-Venant-
Kirchhoff (large deformation, total Lagrangian), ``rho_s = 2500``, ``E = 1e6`` Pa,
``nu = 0``, plane strain, Q9 ``nx x ny`` mesh (default 2 x 13, 135 nodes), self-weight.
Fluid: the 2-D SPH-ALE water of :mod:`jaxfsi.scenes.tank_2d` (Tait EOS, ``c0 = 25`` m/s,
MUSCL, wall-tangent renormalisation, lattice wall weight), starting at rest in hydrostatic
equilibrium.

Coupling: :class:`~jaxfsi.coupling.moving.MovingInterface` around the chosen scheme (GC by
default, physics.md §5: the impedance form, never injects energy), so that the neighbour lists
follow the flow and the interface facets (2 Gauss facets per wet Q9 edge on the obstacle's
left, top and right sides) follow the bending obstacle, normals and lengths from the current
configuration, frozen over each macro step.

Time steps: the fluid's ``cfl h/(c0 + v_max)`` and the obstacle's Lanczos limit are close
(1.12e-4 s and 1.17e-4 s at the defaults); ``m`` from both limits is then 2. The seed's
setting is GC with the solid 10x finer (``m = 10``; it ran ``dt_f = 2e-5`` s with a finer
fluid).

Monitored: ``top_left_ux`` (horizontal displacement of the obstacle's top-left corner node, m)
and ``top_left_uy``. Reference: the two published curves of
:mod:`jaxfsi.reference.elastic_wall`; :func:`errors` checks the band between them widened by
``envelope_widening`` x the larger peak, the peak time and value.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.path import Path as MplPath

from .. import fluid as fl
from .. import solid as so
from ..compilation import constant
from ..coupling import GC, MGC, CoupledModel, InterfaceMap, SameStep
from ..coupling.moving import MovingInterface
from ..fluid import verlet
from ..fluid.boundary import FluidWalls
from ..fluid.cells import make_grid
from ..fluid.geometry import hydrostatic_state, lattice_block, polyline_facets
from ..reference import elastic_wall
from . import hydrostatic_plate
from .params import (
    Precision,
    SchemeKind,
    check_run_options,
    checkpoint_param,
    devices_param,
    group,
    param,
    require_choice,
    require_positive,
    widest_float,
)
from .steps import solid_finer_steps
from .tank_2d import (
    FLUID_CFL_LIMIT,
    Fluid2DParams,
    SlopeKind,
    TankParams,
    WallStateKind,
    dtype_of,
    fluid_model,
    lattice_capacity,
    n_steps,
    validate_fluid,
)

NAME = "dam-break-elastic-wall"


#: the coupling schemes of this scene (solid finer or same-step)
SCHEMES = (SchemeKind.SAME_STEP, SchemeKind.GC, SchemeKind.MGC)


class MaterialKind(enum.Enum):
    SVK = "svk"
    SMALL_STRAIN = "small-strain"


@dataclasses.dataclass(frozen=True)
class ObstacleParams:
    x0: float = param(0.292, "m", "left side of the obstacle (its foot is clamped on the tank bottom)")
    width: float = param(0.012, "m", "obstacle width")
    height: float = param(0.080, "m", "obstacle height")
    rho: float = param(2500.0, "kg/m^3", "density")
    E: float = param(1.0e6, "Pa", "Young's modulus")
    nu: float = param(0.0, "-", "Poisson's ratio (plane strain)")
    material: MaterialKind = param(MaterialKind.SVK, "-", "svk (large deformation) or small-strain")
    nx: int = param(2, "-", "Q9 elements across the width")
    ny: int = param(13, "-", "Q9 elements along the height")
    facets_per_edge: int = param(2, "-", "interface facets (Gauss points) per wet Q9 edge")
    cfl: float = param(0.9, "-", "automatic dt_s as this fraction of 2/omega_max (Lanczos, at rest)")


@dataclasses.dataclass(frozen=True)
class WallFluidParams(Fluid2DParams):
    """The 2-D fluid of :class:`~jaxfsi.scenes.tank_2d.Fluid2DParams` with this scene's
    spacing and the seed's wall state and raw slopes: with the hydrostatic wall state and
    the wall rows' renormalised slopes (docs/theory.md §1.11) the run at dx = 5 mm stops at
    t = 0.39 s with a particle out of the box (0.136 s before the wall weight's cap of
    §1.12); with these options it runs to 0.6 s."""

    dx: float = param(0.004, "m", "lattice spacing (particle size)")
    slopes: SlopeKind = param(SlopeKind.RAW, "-", "gradients behind the MUSCL slopes")
    wall_state: WallStateKind = param(WallStateKind.PARTICLE, "-", "left state of the wall Riemann problem")


@dataclasses.dataclass(frozen=True)
class DamBreakElasticWallParams:
    fluid: WallFluidParams = group(WallFluidParams)
    tank: TankParams = group(TankParams)
    obstacle: ObstacleParams = group(ObstacleParams)
    column_width: float = param(0.146, "m", "initial water column width")
    column_height: float = param(0.292, "m", "initial water column height")
    t_end: float = param(0.4, "s", "end time (the published curves run to 0.6 s)")
    dt_f: float | None = param(None, "s", "fluid time step (auto: from the stability limits)")
    dt_s: float | None = param(None, "s", "solid time step (auto: from the stability limits)")
    scheme: SchemeKind = param(SchemeKind.GC, "-", "coupling scheme (wrapped to follow the motion)", choices=SCHEMES)
    m: int | None = param(
        None, "-", "step ratio dt_f/dt_s (gc, mgc); auto: the smallest both limits allow (the seed's is 10)"
    )
    envelope_widening: float = param(
        0.2, "-", "the check's band: the two published curves widened by this x their larger peak"
    )
    precision: Precision = param(Precision.FLOAT32, "-", "floating-point precision")
    snapshots: int = param(40, "-", "number of field snapshots written over the run (frames of the GIF)")
    checkpoint_every: int = checkpoint_param()
    devices: int = devices_param()


# --- validation and time steps --------------------------------------------------------------


def validate(p: DamBreakElasticWallParams) -> None:
    """Raise ``ValueError`` naming the parameter for any non-physical or unstable input."""
    f, s, tank = p.fluid, p.obstacle, p.tank
    validate_fluid(f, tank, p.t_end)
    for name in ("width", "height", "rho", "E", "cfl"):
        require_positive(f"obstacle.{name}", getattr(s, name))
    for name in ("column_width", "column_height"):
        if not getattr(p, name) >= 2 * f.dx:
            raise ValueError(f"{name} must be >= 2 fluid.dx = {2 * f.dx} m (got {getattr(p, name)})")
    if not -1.0 < s.nu < 0.5:
        raise ValueError(f"obstacle.nu must be in (-1, 0.5) (got {s.nu})")
    if s.cfl > 1.0:
        raise ValueError(f"obstacle.cfl must be in (0, 1] (got {s.cfl})")
    for name in ("nx", "ny", "facets_per_edge"):
        if getattr(s, name) < 1:
            raise ValueError(f"obstacle.{name} must be an integer >= 1 (got {getattr(s, name)})")
    if not (p.column_width + 2 * f.dx <= s.x0 and s.x0 + s.width + 2 * f.dx <= tank.width):
        raise ValueError(
            f"obstacle.x0 must leave at least 2 fluid.dx between the column ({p.column_width} m), the obstacle "
            f"[{s.x0}, {s.x0 + s.width}] m and the right wall ({tank.width} m)"
        )
    if p.column_height >= tank.height or s.height >= tank.height:
        raise ValueError(f"the column and the obstacle must be lower than tank.height = {tank.height} m")
    # particles on either side of the obstacle must not see each other through it
    if s.width <= 2.0 * f.h_factor * f.dx - f.dx:
        raise ValueError(
            f"obstacle.width must exceed the kernel support 2h - dx = {2 * f.h_factor * f.dx - f.dx:.4g} m "
            f"(got {s.width}): refine fluid.dx, or lower fluid.h_factor below {(s.width + f.dx) / (2.0 * f.dx):.4g}"
        )
    if f.c0 < 10.0 * v_max(p):
        raise ValueError(
            f"fluid.c0 must be >= 10 x the expected flow speed {v_max(p):.3g} m/s for weak compressibility (got {f.c0})"
        )
    if not p.envelope_widening >= 0.0:
        raise ValueError(f"envelope_widening must be >= 0 (got {p.envelope_widening})")
    require_choice("scheme", p.scheme, p)
    check_run_options(p)
    time_steps(p)


def v_max(p: DamBreakElasticWallParams) -> float:
    """The flow speed the fluid step allows for, m/s: ``sqrt(g H)``, half the shallow-water
    front speed (as the rigid dam break, :mod:`jaxfsi.scenes.dam_break`)."""
    return float(np.sqrt(p.fluid.g * p.column_height))


def fluid_limit(p: DamBreakElasticWallParams) -> float:
    """The fluid's stability limit ``FLUID_CFL_LIMIT h/(c0 + v_max)``, s."""
    f = p.fluid
    return FLUID_CFL_LIMIT * f.h_factor * f.dx / (f.c0 + v_max(p))


def obstacle_mesh(p: DamBreakElasticWallParams) -> so.Mesh2D:
    s = p.obstacle
    return so.rectangle(origin=(s.x0, 0.0), size=(s.width, s.height), divisions=(s.nx, s.ny))


def solid_model(p: DamBreakElasticWallParams, dtype=None) -> tuple[so.Mesh2D, so.SolidModel]:
    """The obstacle: mesh and :class:`~jaxfsi.solid.SolidModel` (clamped foot, self-weight);
    ``dtype`` None: the widest float (:func:`~jaxfsi.scenes.params.widest_float`)."""
    dtype = widest_float() if dtype is None else dtype
    s = p.obstacle
    mesh = obstacle_mesh(p)
    kind = so.SaintVenantKirchhoff if s.material is MaterialKind.SVK else so.SmallStrain
    mat = kind(E=jnp.asarray(s.E, dtype), nu=jnp.asarray(s.nu, dtype), rho=jnp.asarray(s.rho, dtype))
    c = so.continuum(mesh, mat, dtype)
    model = so.SolidModel(
        mesh=c, free=mesh.free("bottom", dtype=dtype), f_body=c.gravity(jnp.asarray([0.0, -p.fluid.g], dtype))
    )
    return mesh, model


@functools.lru_cache(maxsize=16)
def _solid_limit(obstacle: ObstacleParams, dtype) -> float:
    _, model = solid_model(DamBreakElasticWallParams(obstacle=obstacle), dtype)
    return float(so.critical_time_step(model))


def solid_limit(p: DamBreakElasticWallParams) -> float:
    """The obstacle's stability limit ``2/omega_max`` at rest (Lanczos, in the widest float), s."""
    return _solid_limit(p.obstacle, widest_float())


def time_steps(p: DamBreakElasticWallParams) -> tuple[float, float, int]:
    """``(dt_f, dt_s, m)`` as :func:`jaxfsi.scenes.hydrostatic_plate.time_steps` derives them:
    same-step takes the smaller automatic step, GC and MGC ``dt_f = m dt_s`` from whichever of
    ``dt_f``, ``dt_s``, ``m`` are set and both limits; a non-integer ratio or a step above a
    limit is a ``ValueError``."""
    return solid_finer_steps(
        p.scheme is SchemeKind.SAME_STEP,
        p.scheme.value,
        p.dt_f,
        p.dt_s,
        p.m,
        fluid_limit(p),
        solid_limit(p),
        p.fluid.cfl,
        p.obstacle.cfl,
    )


def steps(p: DamBreakElasticWallParams, scheme) -> int:
    return n_steps(p.t_end, float(scheme.dt_macro))


# --- the model ------------------------------------------------------------------------------


def tank_walls(p: DamBreakElasticWallParams, dtype) -> FluidWalls:
    """The rigid tank: bottom (without the obstacle's foot), right wall, lid, left wall; the
    fluid on the left of the polyline."""
    w, top, s = p.tank.width, p.tank.height, p.obstacle
    outline = np.array([[s.x0 + s.width, 0.0], [w, 0.0], [w, top], [0.0, top], [0.0, 0.0], [s.x0, 0.0]])
    rigid = polyline_facets(outline, p.fluid.dx, dtype=dtype)
    return FluidWalls(
        rigid=rigid, pressure_n=jnp.zeros((0, 2), dtype), pressure_s=jnp.zeros(0, dtype), pressure_p=jnp.zeros(0, dtype)
    )


def search_config(p: DamBreakElasticWallParams, x: np.ndarray, n_facets: int) -> verlet.SearchConfig:
    """Cell grid over the tank and the initial capacities (the host grows them on overflow).

    Sized for the whole run, so that the default run compiles its chunk once: a capacity
    that overflows costs a re-run of the chunk and a compile of a new one (40-50 s at
    dx = 4 mm), while a spare slot costs every step of every pass over it. Measured at
    dx = 4 mm to 0.6 s (GC, float32), need against capacity:

    - pair slots: 36 on the starting lattice, 41 after the impact (t = 0.23 s): 1.2 x the
      lattice's count + 4 = 48;
    - facets per wall row: 10 at the start, 12-14 where the water meets the obstacle's foot
      (two walls of facets closer than ``dx``): ``3 radius`` of the densest wall's facets
      + 4 = 17;
    - wall rows: 318 at the start (the water against the left wall and the bottom), about
      610 once the surge wets the bottom, the obstacle and the right wall: 2.2 x the
      starting ones + 64 = 763.

    The previous sizes (30 facet slots, 1134 rows) left 93 % of the facet slots empty."""
    f, tank, s = p.fluid, p.tank, p.obstacle
    h = f.h_factor * f.dx
    skin = f.skin * h
    radius = 2.0 * h + skin
    margin = 2.0 * radius
    grid = make_grid([-margin, -margin], [tank.width + margin, tank.height + margin], radius)
    dense = max(1.0 / f.dx, s.facets_per_edge * s.ny / s.height)  # facets per metre of wall
    near = (x[:, 0] < radius) | (x[:, 1] < radius)
    return verlet.SearchConfig(
        grid=grid,
        support=2.0 * h,
        skin=skin,
        capacity=math.ceil(1.2 * lattice_capacity(f.dx, radius)) + 4,
        cell_capacity=int(2.0 * (grid.cell_size / f.dx) ** 2) + 4,
        facet_capacity=min(n_facets, int(3.0 * radius * dense) + 4),
        facet_cell_capacity=min(n_facets, int(4.0 * grid.cell_size * dense) + 4),
        row_capacity=min(x.shape[0], int(2.2 * near.sum()) + 64),
    )


def scheme_of(p: DamBreakElasticWallParams):
    """The inner coupling scheme (time steps from :func:`time_steps`)."""
    dt_f, _, m = time_steps(p)
    if p.scheme is SchemeKind.SAME_STEP:
        return SameStep(dt=dt_f)
    if p.scheme is SchemeKind.MGC:
        return MGC(dt=dt_f, m_ratio=m, reuse_response=p.obstacle.material is MaterialKind.SMALL_STRAIN)
    return GC(dt=dt_f, m_ratio=m)


def build(p: DamBreakElasticWallParams):
    """Validate and build ``(model, scheme, fluid_state, solid_state)``."""
    validate(p)
    dt = dtype_of(p.precision)
    f = p.fluid
    sph = fluid_model(f, dt)
    walls = tank_walls(p, dt)
    x = lattice_block([0.0, 0.0], [p.column_width, p.column_height], f.dx)
    fluid0 = hydrostatic_state(x, f.dx, sph.eos, f.g, p.column_height, dt)

    mesh, solid = solid_model(p, dt)
    wet = so.wet_surface(mesh, mesh.edges("left", "top", "right"), so.GaussFacets(p.obstacle.facets_per_edge), dt)
    _, n_out, length = so.wet_geometry(wet, solid.mesh.X)
    interface = InterfaceMap(nodes=wet.nodes, weights=wet.N, normals=-n_out, S=length, s_fluid=length)
    cfg = search_config(p, x, interface.count + walls.rigid.count)
    scheme = MovingInterface(inner=scheme_of(p), search=cfg, wet=wet)
    zeros = jnp.zeros_like(solid.mesh.X)
    solid0 = so.SolidState(u=zeros, v=zeros, a=zeros)
    # placeholder lists (build_lists reads only the walls and the interface), replaced below
    model = CoupledModel(
        fluid=sph,
        neighbours=fl.Neighbours(idx=jnp.zeros((1, x.shape[0]), jnp.int32), mask=jnp.zeros((1, x.shape[0]), bool)),
        walls=walls,
        solid=solid,
        interface=interface,
        section=jnp.asarray(1.0, dt),
        facet_slots=None,
        probes=jnp.asarray([int(mesh.nodes("top_left")[0])], jnp.int32),
    )
    lists = _placeholder_lists(scheme, model, fluid0, zeros)
    model = dataclasses.replace(model, neighbours=lists.pairs, facet_slots=lists.facets)
    return model, scheme, fluid0, solid0


def _placeholder_lists(scheme: MovingInterface, model: CoupledModel, fluid0, u) -> verlet.NeighbourLists:
    """Zero lists of the shapes and dtypes that :meth:`MovingInterface.build_lists` gives
    (traced for their shapes, not compiled): the model's lists are placeholders, since the
    start builds the lists (``MovingInterface.init``) and every step takes them, with the
    interface geometry, from the state (``MovingInterface.current``). Building them here as
    well was a program of its own: 1.4 s of a cold run's compile (2-core CPU). The host-side
    sibling of :func:`~jaxfsi.fluid.verlet.stale` (whose ``jnp.zeros``, made inside the
    traced start, cost nothing there; here, eagerly, they would compile one program each)."""
    shapes = jax.eval_shape(scheme.build_lists, model, fluid0, u)
    return jax.tree.map(lambda a: constant(np.zeros(a.shape), a.dtype), shapes)


# --- what a run reports ---------------------------------------------------------------------


def monitors(records: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``top_left_ux`` and ``top_left_uy``: the obstacle's top-left corner displacement, m."""
    return {"top_left_ux": records["u_probe"][:, 0, 0], "top_left_uy": records["u_probe"][:, 0, 1]}


def snapshot(model: CoupledModel, state) -> dict[str, dict[str, np.ndarray]]:
    """Fluid x, v, p, rho; obstacle X, u, v and per-cell stresses: the fields of
    :func:`jaxfsi.scenes.hydrostatic_plate.snapshot`."""
    return hydrostatic_plate.snapshot(model, state)


def reference_series(p: DamBreakElasticWallParams, t: np.ndarray) -> dict[str, np.ndarray]:
    """The two published curves at the run's times ``t`` (s), linearly interpolated (NaN
    outside their span), and the widened envelope's bounds."""
    tr, med, ryz = elastic_wall.data()
    te, lo, hi = elastic_wall.envelope(p.envelope_widening)
    t = np.asarray(t, np.float64)

    def at(y, x=tr):
        return np.interp(t, x, y, left=np.nan, right=np.nan)

    return {"t": t, "meduri": at(med), "ryzhakov": at(ryz), "envelope_lower": at(lo, te), "envelope_upper": at(hi, te)}


def errors(p: DamBreakElasticWallParams, series: dict, ref: dict) -> dict[str, float]:
    """Against the published curves, over ``t <= min(t_end, 0.4 s)`` where they exist.

    ``fraction_inside_envelope``: share of the samples inside the widened band;
    ``max_outside_m``: the largest distance outside it (0 if inside), and its time;
    the run's peak of ``top_left_ux`` and its time, against the curves' (0.049 / 0.041 m at
    0.235 s); the rms distance to each curve."""
    t, ux = ref["t"], np.asarray(series["top_left_ux"], np.float64)
    sel = (t <= min(p.t_end, 0.4) + 1e-12) & np.isfinite(ref["envelope_lower"])
    if not sel.any():
        return {}
    ts, us, lo, hi = t[sel], ux[sel], ref["envelope_lower"][sel], ref["envelope_upper"][sel]
    outside = np.maximum(lo - us, 0.0) + np.maximum(us - hi, 0.0)
    k = int(np.argmax(us))
    pk = elastic_wall.peak()
    worst = int(np.argmax(outside))
    return {
        "fraction_inside_envelope": float(np.mean(outside == 0.0)),
        "max_outside_m": float(outside[worst]),
        "max_outside_time_s": float(ts[worst]),
        "peak_m": float(us[k]),
        "peak_time_s": float(ts[k]),
        "peak_time_error_s": float(ts[k] - pk["meduri_peak_time_s"]),
        "peak_error_meduri": float(us[k] / pk["meduri_peak_m"] - 1.0),
        "peak_error_ryzhakov": float(us[k] / pk["ryzhakov_peak_m"] - 1.0),
        "rms_to_meduri_m": float(np.sqrt(np.nanmean((us - ref["meduri"][sel]) ** 2))),
        "rms_to_ryzhakov_m": float(np.sqrt(np.nanmean((us - ref["ryzhakov"][sel]) ** 2))),
    }


def outline_nodes(mesh: so.Mesh2D) -> np.ndarray:
    """The rectangle mesh's boundary nodes in counter-clockwise order (closed polygon)."""
    X = np.asarray(mesh.X)

    def along(name, axis, reverse=False):
        n = mesh.nodes(name)
        n = n[np.argsort(X[n, axis])]
        return n[::-1] if reverse else n

    return np.concatenate(
        [along("bottom", 0), along("right", 1)[1:], along("top", 0, True)[1:], along("left", 1, True)[1:]]
    )


def check(p: DamBreakElasticWallParams, model: CoupledModel, state) -> dict:
    """Whether any particle ended inside the obstacle's deformed outline (a leak through the
    interface) and the obstacle's largest displacement (m)."""
    x = np.asarray(state.fluid.x, np.float64)
    u = np.asarray(state.solid.u, np.float64)
    X = np.asarray(model.solid.mesh.X, np.float64)
    outline = (X + u)[outline_nodes(obstacle_mesh(p))]
    inside = MplPath(outline).contains_points(x)
    return {
        "particles_inside_obstacle": int(inside.sum()),
        "max_obstacle_displacement_m": float(np.sqrt((u**2).sum(axis=1)).max()),
    }


def figures(p: DamBreakElasticWallParams, out: Path, t: np.ndarray, series: dict, ref: dict | None) -> None:
    """``top_left_ux.png``: the run against the two published curves and the widened band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr, med, ryz = elastic_wall.data()
    te, lo, hi = elastic_wall.envelope(p.envelope_widening)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.fill_between(te, lo, hi, color="0.88", label=f"band: curves $\\pm$ {p.envelope_widening:g} x peak")
    ax.plot(tr, med, "k--", lw=1.2, label="Meduri et al. 2017")
    ax.plot(tr, ryz, "k:", lw=1.4, label="Ryzhakov et al. 2010")
    ax.plot(t, series["top_left_ux"], "C0", lw=1.6, label=f"jaxfsi ({p.scheme.value}, dx = {p.fluid.dx * 1e3:g} mm)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("top-left corner $u_x$ (m)")
    ax.set_xlim(0.0, max(float(t[-1]), 0.4))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("dam break on an elastic wall")
    fig.tight_layout()
    fig.savefig(Path(out) / "top_left_ux.png", dpi=120)
    plt.close(fig)
