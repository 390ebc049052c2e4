"""2-D fluid scenes in a closed rigid tank: ``still-tank`` (water at rest, physics.md §6.4)
and ``dam-break`` (a water column collapsing on a dry bed, Martin & Moyce 1952).

Both share the fluid parameters, the tank and the builder; they differ in where the water
starts and in what they monitor. Runs are float32 unless ``precision=float64``.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..fluid import correction as fc
from ..fluid import flow, padding, verlet
from ..fluid.boundary import FluidWalls
from ..fluid.cells import make_grid
from ..fluid.eos import TaitEOS
from ..fluid.geometry import hydrostatic_state, lattice_block, polyline_facets, rectangle_outline
from ..fluid.kernel import WendlandC2, lattice_beta
from ..fluid.model import SPHALE
from ..fluid.reconstruction import MUSCL, FirstOrder
from ..fluid.wall_state import HydrostaticWallState, ParticleWallState
from ..fluid.walls import LatticeWallWeight
from .params import Precision, dtype_of, group, param, require_positive

#: largest allowed CFL number of the fluid step, in units of h/(c0 + v_max) (docs/theory.md §1.6)
FLUID_CFL_LIMIT = 1.0


class Reconstruction2D(enum.Enum):
    MUSCL = "muscl"
    FIRST_ORDER = "first-order"


class CorrectionKind(enum.Enum):
    WALL_TANGENT = "wall-tangent"
    NONE = "none"
    FULL = "full"


class SlopeKind(enum.Enum):
    """The gradients behind the MUSCL slopes (docs/theory.md §1.11)."""

    RENORMALISED = "renormalised"  # B_i^-1 grad: exact for linear fields next to walls and surfaces
    WALL_ROWS = "wall-rows"  # B_i^-1 grad on the wall rows only (raw at a free surface away from walls)
    RAW = "raw"  # the SPH gradients (with the near-wall correction), truncated next to walls


class WallStateKind(enum.Enum):
    """The particle's left state in the wall Riemann problem (jaxfsi/fluid/wall_state.py)."""

    HYDROSTATIC = "hydrostatic"  # the walls carry what the truncated pair forces miss
    PARTICLE = "particle"  # the seed's p_i


@dataclasses.dataclass(frozen=True)
class Fluid2DParams:
    dx: float = param(0.005, "m", "lattice spacing (particle size)")
    h_factor: float = param(1.5, "-", "smoothing length h / dx (support 2h)")
    rho0: float = param(1000.0, "kg/m^3", "reference density")
    c0: float = param(25.0, "m/s", "numerical sound speed (>= 10 x the fastest flow speed)")
    gamma: float = param(7.0, "-", "Tait exponent")
    g: float = param(9.81, "m/s^2", "gravity (along -y)")
    cfl: float = param(0.5, "-", "time step as a fraction of h/(c0 + v_max)")
    reconstruction: Reconstruction2D = param(Reconstruction2D.MUSCL, "-", "face reconstruction")
    correction: CorrectionKind = param(CorrectionKind.WALL_TANGENT, "-", "kernel-gradient correction near walls")
    min_eigenvalue: float = param(0.7, "-", "floor on the kernel tensor in the correction")
    slopes: SlopeKind = param(SlopeKind.WALL_ROWS, "-", "gradients behind the MUSCL slopes")
    wall_state: WallStateKind = param(WallStateKind.HYDROSTATIC, "-", "left state of the wall Riemann problem")
    gradient_floor: float = param(0.3, "-", "floor on the kernel tensor where slopes and wall states renormalise")
    wall_weight_cap: float = param(
        2.0, "-", "largest w_ik / W_ik of the lattice wall weight (docs/theory.md §1.12; 0: no cap, the seed's)"
    )
    wall_weight_fill: float = param(
        0.28,
        "-",
        "neighbours' kernel fill below which the wall weight goes over to the kernel's "
        "(a lone particle or a one-row film still feels the wall; docs/theory.md §1.12; 0: never)",
    )
    skin: float = param(0.3, "-", "Verlet skin / h (0 rebuilds the neighbour list every step)")


@dataclasses.dataclass(frozen=True)
class TankParams:
    width: float = param(0.584, "m", "tank width (closed rigid box)")
    height: float = param(0.584, "m", "tank height (a lid closes it)")


def validate_fluid_params(f: Fluid2DParams, skin_may_be_zero: bool = True) -> None:
    """The checks of the ``fluid`` group alone (``ValueError`` naming the parameter); a
    scene with fixed neighbour lists needs a skin (``skin_may_be_zero=False``)."""
    for name in ("dx", "h_factor", "rho0", "c0", "gamma", "cfl"):
        require_positive(f"fluid.{name}", getattr(f, name))
    require_positive("fluid.g", f.g, allow_zero=True)
    require_positive("fluid.skin", f.skin, allow_zero=skin_may_be_zero)
    if not 1.0 <= f.h_factor <= 2.5:
        raise ValueError(f"fluid.h_factor must be in [1, 2.5] (got {f.h_factor})")
    if f.cfl > FLUID_CFL_LIMIT:
        raise ValueError(f"fluid.cfl must be <= {FLUID_CFL_LIMIT} (the stability limit; got {f.cfl})")
    if not 0.0 < f.min_eigenvalue <= 1.0:
        raise ValueError(f"fluid.min_eigenvalue must be in (0, 1] (got {f.min_eigenvalue})")
    if not 0.0 < f.gradient_floor <= 1.0:
        raise ValueError(f"fluid.gradient_floor must be in (0, 1] (got {f.gradient_floor})")
    if not (f.wall_weight_cap == 0.0 or f.wall_weight_cap >= 1.0):
        raise ValueError(f"fluid.wall_weight_cap must be 0 (no cap) or >= 1 (got {f.wall_weight_cap})")
    if not 0.0 <= f.wall_weight_fill < 1.0:
        raise ValueError(f"fluid.wall_weight_fill must be in [0, 1) (0: off; got {f.wall_weight_fill})")
    if f.gamma < 1.0:
        raise ValueError(f"fluid.gamma must be >= 1 (got {f.gamma})")


def validate_fluid(f: Fluid2DParams, tank: TankParams, t_end: float) -> None:
    """The fluid group, the tank and the end time of a 2-D fluid scene."""
    validate_fluid_params(f)
    require_positive("tank.width", tank.width)
    require_positive("tank.height", tank.height)
    require_positive("t_end", t_end)
    if tank.width < 4 * f.dx or tank.height < 4 * f.dx:
        raise ValueError(f"the tank must be at least 4 dx wide and high (got {tank.width} x {tank.height}, dx={f.dx})")


def time_step(f: Fluid2DParams, v_max: float) -> float:
    """``cfl h / (c0 + v_max)`` (s)."""
    return f.cfl * f.h_factor * f.dx / (f.c0 + v_max)


def near_wall_options(f: Fluid2DParams) -> dict:
    """The numerical options of ``f`` that act next to walls and free surfaces, as
    :class:`~jaxfsi.fluid.model.SPHALE` fields: ``reconstruction``, ``correction``,
    ``wall_state``, ``wall_weight`` (docs/theory.md §1.8, §1.11, §1.12)."""
    corr = {
        CorrectionKind.WALL_TANGENT: fc.WallTangentRenormalisation(min_eigenvalue=f.min_eigenvalue),
        CorrectionKind.NONE: fc.NoCorrection(),
        CorrectionKind.FULL: fc.KernelRenormalisation(min_eigenvalue=f.min_eigenvalue),
    }[f.correction]
    if f.reconstruction is Reconstruction2D.FIRST_ORDER:
        rec = FirstOrder()
    elif f.slopes is SlopeKind.RENORMALISED:
        rec = MUSCL(gradient_correction=fc.KernelRenormalisation(min_eigenvalue=f.gradient_floor))
    elif f.slopes is SlopeKind.WALL_ROWS:
        rec = MUSCL(gradient_correction=fc.WallRowsRenormalisation(min_eigenvalue=f.gradient_floor))
    else:
        rec = MUSCL()
    if f.wall_state is WallStateKind.HYDROSTATIC:
        state = HydrostaticWallState(min_eigenvalue=f.gradient_floor)
    else:
        state = ParticleWallState()
    cap = f.wall_weight_cap if f.wall_weight_cap > 0.0 else math.inf
    return {
        "reconstruction": rec,
        "correction": corr,
        "wall_state": state,
        "wall_weight": LatticeWallWeight(cap, f.wall_weight_fill),
    }


def fluid_model(f: Fluid2DParams, dtype) -> SPHALE:
    """The 2-D SPH-ALE water of ``f``: Tait EOS, Wendland C2, gravity along -y, and the
    options of :func:`near_wall_options`."""
    kernel = WendlandC2(2)
    return SPHALE(
        eos=TaitEOS(rho0=jnp.asarray(f.rho0, dtype), c0=jnp.asarray(f.c0, dtype), gamma=jnp.asarray(f.gamma, dtype)),
        kernel=kernel,
        h=jnp.asarray(f.h_factor * f.dx, dtype),
        beta=jnp.asarray(lattice_beta(kernel, f.h_factor), dtype),
        gravity=jnp.asarray([0.0, -f.g], dtype),
        **near_wall_options(f),
    )


def lattice_capacity(dx: float, radius: float) -> int:
    """Neighbours of a particle of a square lattice of spacing ``dx`` within ``radius`` (m)."""
    k = np.arange(-math.ceil(radius / dx), math.ceil(radius / dx) + 1)
    return int(np.sum(np.hypot(*np.meshgrid(k, k)) * dx < radius)) - 1


def build_flow(
    f: Fluid2DParams, tank: TankParams, block_lower, block_upper, precision: Precision, v_max: float
) -> tuple[flow.FlowModel, verlet.SearchConfig, object]:
    """The fluid model in its tank, the neighbour search and the initial state: a lattice
    block ``[block_lower, block_upper]`` (m) at rest in hydrostatic equilibrium under its own
    free surface. ``v_max`` (m/s) is the flow speed the time step allows for."""
    dtype = dtype_of(precision)
    h = f.h_factor * f.dx
    if f.c0 < 10.0 * v_max:
        raise ValueError(
            f"fluid.c0 must be >= 10 x the expected flow speed {v_max:.3g} m/s for weak compressibility (got {f.c0})"
        )
    model = fluid_model(f, dtype)
    facets = polyline_facets(rectangle_outline(tank.width, tank.height), f.dx, dtype=dtype)
    walls = FluidWalls(
        rigid=facets,
        pressure_n=jnp.zeros((0, 2), dtype),
        pressure_s=jnp.zeros(0, dtype),
        pressure_p=jnp.zeros(0, dtype),
    )
    x = lattice_block(block_lower, block_upper, f.dx)
    if x.shape[0] < 16:
        raise ValueError(f"only {x.shape[0]} particles: fluid.dx={f.dx} is too coarse for the water block")
    fluid0 = hydrostatic_state(x, f.dx, model.eos, f.g, float(block_upper[1]), dtype)
    skin = f.skin * h
    radius = 2.0 * h + skin
    margin = 2.0 * radius
    grid = make_grid([-margin, -margin], [tank.width + margin, tank.height + margin], radius)
    # capacities: what the initial lattice needs + a small margin; the pair passes loop over
    # every slot, so spare slots cost time (the host grows them on overflow)
    cfg = verlet.SearchConfig(
        grid=grid,
        support=2.0 * h,
        skin=skin,
        capacity=lattice_capacity(f.dx, radius) + 4,
        cell_capacity=int(2.0 * (grid.cell_size / f.dx) ** 2) + 4,
        facet_capacity=int(4.0 * radius / f.dx) + 4,
        facet_cell_capacity=int(4.0 * grid.cell_size / f.dx) + 4,
        row_capacity=wall_rows(x, tank, radius),
        pad_multiple=padding.PAD_MULTIPLE,  # no slow odd-size loops (jaxfsi/fluid/padding.py)
    )
    fm = flow.FlowModel(fluid=model, walls=walls, dt=jnp.asarray(time_step(f, v_max), dtype))
    return fm, cfg, fluid0


def wall_rows(x: np.ndarray, tank: TankParams, radius: float) -> int:
    """Room for the particles within ``radius`` of a tank wall: 1.5 x those at the start
    + 64 (the host grows it when the wetted walls grow, e.g. the dam-break front)."""
    near = (x[:, 0] < radius) | (x[:, 0] > tank.width - radius) | (x[:, 1] < radius) | (x[:, 1] > tank.height - radius)
    return min(x.shape[0], int(1.5 * near.sum()) + 64)


def pressure_field(model: flow.FlowModel, fluid) -> np.ndarray:
    """Particle pressures (Pa), (N,)."""
    return np.asarray(_pressures(model.fluid.eos, fluid))


@jax.jit
def _pressures(eos, fluid):
    # one compiled program (as eager ops: a dozen compiles, 0.4 s of a cold still-tank run)
    return eos.pressure(fluid.rho)


def n_steps(t_end: float, dt: float) -> int:
    n = t_end / dt
    return max(1, int(round(n)) if abs(n - round(n)) < 1e-6 * n else int(n) + 1)


def tank_group():
    return group(TankParams)


def fluid_group():
    return group(Fluid2DParams)


__all__ = [
    "FLUID_CFL_LIMIT",
    "CorrectionKind",
    "Fluid2DParams",
    "Reconstruction2D",
    "SlopeKind",
    "WallStateKind",
    "TankParams",
    "build_flow",
    "dtype_of",
    "fluid_group",
    "fluid_model",
    "lattice_capacity",
    "near_wall_options",
    "n_steps",
    "pressure_field",
    "tank_group",
    "time_step",
    "validate_fluid",
    "validate_fluid_params",
]
