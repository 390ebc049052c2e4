"""Scene ``shock-1d`` (seed §4.1, physics.md §6.1): a water column and an elastic bar.

Fluid on ``[-L_f, 0]`` (rigid closed end at ``-L_f``), truss bar on ``[0, L_s]`` clamped at
``L_s``, both of section ``A``. Load ``uniform``: the fluid starts at rest at ``p0``;
``held``: the fluid starts at zero pressure and ``p0`` is held at ``x = -L_f`` (a shock
crosses the column first). Exact reference: :mod:`jaxfsi.reference.acoustic_1d`.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import fluid as fl
from .. import solid as so
from ..compilation import constant
from ..coupling import (
    GC,
    MGC,
    CoupledModel,
    ExtrapolatedWall,
    FluidGC,
    FluidSubcycle,
    GCInterpolated,
    HeldWall,
    ImpedanceWall,
    InterfaceMap,
    SameStep,
)
from ..fluid.boundary import FluidWalls
from ..reference.acoustic_1d import Acoustic1D, LoadKind
from .params import Precision, SchemeKind, checkpoint_param, group, param, require_positive, require_x64

NAME = "shock-1d"

#: Fluid stability limit ``dt_f <= FLUID_CFL_LIMIT * h / max_i(c_i + |v_i|)`` of RK2 with the
#: acoustic Riemann fluxes (measured: docs/theory.md §1.6).
FLUID_CFL_LIMIT = 1.0


class EOSKind(enum.Enum):
    LINEAR = "linear"
    TAIT = "tait"


class ReconstructionKind(enum.Enum):
    MUSCL = "muscl"
    FIRST = "first"


class WallWeightKind(enum.Enum):
    LATTICE = "lattice"
    KERNEL = "kernel"


#: schemes whose solid is the finer side (dt_f = m dt_s)
SOLID_FINER = (SchemeKind.MGC, SchemeKind.GC, SchemeKind.GC_INTERPOLATED)


class WallPredictionKind(enum.Enum):
    HELD = "held"
    EXTRAPOLATED = "extrapolated"
    IMPEDANCE = "impedance"


@dataclasses.dataclass(frozen=True)
class FluidParams:
    rho0: float = param(1000.0, "kg/m^3", "reference density (density at t = 0)")
    c0: float = param(1500.0, "m/s", "sound speed")
    length: float = param(1.0, "m", "column length L_f")
    particles: int = param(1000, "-", "number of SPH particles")
    eos: EOSKind = param(EOSKind.LINEAR, "-", "equation of state")
    h_factor: float = param(1.5, "-", "smoothing length h / dx (kernel support 2h)")
    reconstruction: ReconstructionKind = param(
        ReconstructionKind.MUSCL, "-", "face reconstruction (minmod MUSCL or first order)"
    )
    wall_weight: WallWeightKind = param(
        WallWeightKind.LATTICE, "-", "wall weight: lattice-consistent or the seed's W_ik"
    )
    beta_correction: bool = param(True, "-", "divide grad W by the lattice factor beta")
    mass_flux: bool = param(True, "-", "keep the Riemann solver's mass flux")
    cfl: float = param(0.5, "-", "automatic dt_f as this fraction of the fluid stability limit")


@dataclasses.dataclass(frozen=True)
class SolidParams:
    rho: float = param(2700.0, "kg/m^3", "bar density")
    E: float = param(67.5e9, "Pa", "Young's modulus")
    area: float = param(0.01, "m^2", "cross-section of bar and column")
    length: float = param(1.0, "m", "bar length L_s")
    elements: int = param(100, "-", "number of truss elements")
    cfl: float = param(0.9, "-", "automatic dt_s as this fraction of l_e / c_s")


@dataclasses.dataclass(frozen=True)
class LoadParams:
    p0: float = param(20e6, "Pa", "initial fluid pressure (uniform) or pressure held at x = -L_f (held)")
    kind: LoadKind = param(LoadKind.UNIFORM, "-", "load kind")


@dataclasses.dataclass(frozen=True)
class Shock1DParams:
    fluid: FluidParams = group(FluidParams)
    solid: SolidParams = group(SolidParams)
    load: LoadParams = group(LoadParams)
    t_end: float = param(2e-3, "s", "end time")
    dt_f: float | None = param(None, "s", "fluid time step (auto: from the stability limits)")
    dt_s: float | None = param(None, "s", "solid time step (auto: from the stability limits)")
    scheme: SchemeKind = param(SchemeKind.SAME_STEP, "-", "coupling scheme")
    m: int | None = param(
        None, "-", "step ratio: dt_f/dt_s (mgc, gc) or dt_s/dt_f (fluid-subcycle); auto: from the limits"
    )
    subcycle_wall: WallPredictionKind = param(
        WallPredictionKind.HELD,
        "-",
        "fluid-subcycle wall: the macro step's start, extrapolated (seed eq. 21), "
        "or solid first against the fluid impedance",
    )
    precision: Precision = param(Precision.FLOAT64, "-", "floating-point precision")
    snapshots: int = param(20, "-", "number of field snapshots written over the run")
    checkpoint_every: int = checkpoint_param()


def smoothing_length(p: Shock1DParams) -> float:
    return p.fluid.h_factor * p.fluid.length / p.fluid.particles


def fluid_limit(p: Shock1DParams) -> float:
    """Fluid stability limit (s) at t = 0: ``FLUID_CFL_LIMIT h / c0`` (the fluid starts at rest)."""
    return FLUID_CFL_LIMIT * smoothing_length(p) / p.fluid.c0


def solid_limit(p: Shock1DParams) -> float:
    """Solid stability limit (s): ``l_e / c_s`` for lumped-mass truss elements."""
    return p.solid.length / p.solid.elements / math.sqrt(p.solid.E / p.solid.rho)


def time_steps(p: Shock1DParams) -> tuple[float, float, int]:
    """``(dt_f, dt_s, m)`` after validation of the step sizes against the scheme and limits.

    Same-step: ``dt_f = dt_s``, ``m = 1``, by default the smaller of both sides'
    ``cfl x limit``. Solid finer (mgc, gc): ``dt_f = m dt_s``; fluid finer (fluid-subcycle):
    ``dt_s = m dt_f``. Whatever of ``dt_f``, ``dt_s``, ``m`` is not set is derived from the
    others and the limits; a ratio that is not an integer is an error, never a rounding.
    """
    lf, ls = fluid_limit(p), solid_limit(p)
    for name, v in (("dt_f", p.dt_f), ("dt_s", p.dt_s)):
        if v is not None:
            require_positive(name, v)
    if p.m is not None and p.m < 1:
        raise ValueError(f"m must be an integer >= 1 (got {p.m})")
    auto_f, auto_s = p.fluid.cfl * lf, p.solid.cfl * ls
    if p.scheme is SchemeKind.SAME_STEP:
        if p.m not in (None, 1):
            raise ValueError(f"m must be 1 for scheme=same-step (got {p.m})")
        if p.dt_f is not None and p.dt_s is not None and not math.isclose(p.dt_f, p.dt_s, rel_tol=1e-12):
            raise ValueError(
                f"scheme=same-step needs dt_f == dt_s (got {p.dt_f} and {p.dt_s}); use scheme=mgc, gc or fluid-subcycle"
            )
        dt = p.dt_f if p.dt_f is not None else p.dt_s
        dt_f = dt_s = dt if dt is not None else min(auto_f, auto_s)
        m = 1
    elif p.scheme in SOLID_FINER:
        dt_f, dt_s, m = _ratio_steps(p.dt_f, p.dt_s, p.m, auto_f, auto_s, "dt_f/dt_s", p.scheme.value)
    else:
        dt_s, dt_f, m = _ratio_steps(p.dt_s, p.dt_f, p.m, auto_s, auto_f, "dt_s/dt_f", p.scheme.value)
    if dt_f > lf * (1 + 1e-12):
        raise ValueError(
            f"dt_f = {dt_f:.6g} s is above the fluid stability limit {lf:.6g} s (allowed: 0 < dt_f <= {lf:.6g})"
        )
    if dt_s > ls * (1 + 1e-12):
        raise ValueError(
            f"dt_s = {dt_s:.6g} s is above the solid stability limit {ls:.6g} s (allowed: 0 < dt_s <= {ls:.6g})"
        )
    return dt_f, dt_s, m


def _ratio_steps(coarse, fine, m, auto_coarse: float, auto_fine: float, ratio: str, scheme: str):
    """``(coarse, fine, m)`` with ``coarse = m fine`` from whichever of them are set."""
    if coarse is not None and fine is not None:
        r = coarse / fine
        k = round(r)
        if k < 1 or abs(r - k) > 1e-9 * r:
            raise ValueError(f"{ratio} must be an integer >= 1 for scheme={scheme} (got {r:.12g})")
        if m is not None and m != k:
            raise ValueError(f"m = {m} contradicts {ratio} = {k}")
        return coarse, coarse / k, k
    if m is not None:
        if coarse is not None:
            return coarse, coarse / m, m
        if fine is not None:
            return m * fine, fine, m
        c = min(auto_coarse, m * auto_fine)
        return c, c / m, m
    if fine is not None:
        k = max(1, int(math.floor(auto_coarse / fine * (1 + 1e-12))))
        return k * fine, fine, k
    c = coarse if coarse is not None else auto_coarse
    k = max(1, int(math.ceil(c / auto_fine - 1e-12)))
    return c, c / k, k


def validate(p: Shock1DParams) -> None:
    """Raise ``ValueError`` naming the parameter for any non-physical or unstable input."""
    f, s, ld = p.fluid, p.solid, p.load
    for name, v in (
        ("fluid.rho0", f.rho0),
        ("fluid.c0", f.c0),
        ("fluid.length", f.length),
        ("fluid.h_factor", f.h_factor),
        ("fluid.cfl", f.cfl),
        ("solid.rho", s.rho),
        ("solid.E", s.E),
        ("solid.area", s.area),
        ("solid.length", s.length),
        ("solid.cfl", s.cfl),
        ("t_end", p.t_end),
    ):
        require_positive(name, v)
    if f.cfl > 1 or s.cfl > 1:
        raise ValueError(f"fluid.cfl and solid.cfl must be in (0, 1] (got {f.cfl}, {s.cfl})")
    if not math.isfinite(ld.p0):
        raise ValueError(f"load.p0 must be finite (got {ld.p0})")
    if f.h_factor < 1.0 or f.h_factor > 3.0:
        raise ValueError(f"fluid.h_factor must be in [1, 3] (got {f.h_factor})")
    need = 2 * (fl.stencil_half_width(f.h_factor)) + 1
    if f.particles < need:
        raise ValueError(
            f"fluid.particles must be >= {need} for h = {f.h_factor} dx "
            f"(the kernel support spans {need} particles); got {f.particles}"
        )
    if s.elements < 1:
        raise ValueError(f"solid.elements must be >= 1 (got {s.elements})")
    if p.snapshots < 0:
        raise ValueError(f"snapshots must be >= 0 (got {p.snapshots})")
    if ld.kind is LoadKind.UNIFORM and f.eos is EOSKind.TAIT and ld.p0 < 0:
        raise ValueError("load.p0 must be >= 0 with the Tait EOS")
    require_x64(p.precision)
    time_steps(p)


def dtype_of(p: Shock1DParams):
    return jnp.float64 if p.precision is Precision.FLOAT64 else jnp.float32


def reference(p: Shock1DParams) -> Acoustic1D:
    """The exact linear-acoustic problem with the same parameters."""
    return Acoustic1D(
        rho_f=p.fluid.rho0,
        c_f=p.fluid.c0,
        L_f=p.fluid.length,
        rho_s=p.solid.rho,
        E=p.solid.E,
        L_s=p.solid.length,
        area=p.solid.area,
        p0=p.load.p0,
        load=p.load.kind,
    )


def scheme(p: Shock1DParams):
    """The coupling scheme object (a type per scheme, its steps as leaves, ``m`` static)."""
    dt_f, dt_s, m = time_steps(p)
    kind = p.scheme
    if kind is SchemeKind.SAME_STEP:
        return SameStep(dt=dt_f)
    if kind is SchemeKind.MGC:
        return MGC(dt=dt_f, m_ratio=m)
    if kind is SchemeKind.GC:
        return GC(dt=dt_f, m_ratio=m)
    if kind is SchemeKind.GC_INTERPOLATED:
        return GCInterpolated(dt=dt_f, m_ratio=m)
    if kind is SchemeKind.FLUID_GC:
        return FluidGC(dt=dt_s, m_ratio=m)
    wall = {
        WallPredictionKind.HELD: HeldWall(),
        WallPredictionKind.EXTRAPOLATED: ExtrapolatedWall(),
        WallPredictionKind.IMPEDANCE: ImpedanceWall(),
    }[p.subcycle_wall]
    return FluidSubcycle(dt=dt_s, m_ratio=m, wall=wall)


def build(p: Shock1DParams):
    """Validate and build ``(model, scheme, fluid_state, solid_state)``."""
    validate(p)
    model, fluid0, solid0 = assemble(p)
    return model, scheme(p), fluid0, solid0


#: float parameters that :func:`assemble` accepts as JAX tracers (``jaxfsi.diff``
#: differentiates through it); every other field is structure (sizes, options, steps).
TRACEABLE = ("fluid.rho0", "fluid.c0", "load.p0", "solid.E", "solid.rho", "solid.area")


def assemble(p: Shock1DParams):
    """The arrays of :func:`build` without validation and time steps: ``(model, fluid_state,
    solid_state)``. The fields named in :data:`TRACEABLE` may hold JAX tracers here."""
    dt = dtype_of(p)
    f, s, ld = p.fluid, p.solid, p.load
    n = f.particles
    dx = f.length / n
    h = f.h_factor * dx
    kernel = fl.WendlandC2(dim=1)
    with jax.ensure_compile_time_eval():  # host-side constant, also when traced
        beta = fl.lattice_beta(kernel, f.h_factor) if f.beta_correction else 1.0
    held = ld.kind is LoadKind.HELD
    p_init = 0.0 if held else ld.p0
    if f.eos is EOSKind.LINEAR:
        eos = fl.LinearEOS(rho0=jnp.asarray(f.rho0, dt), c0=jnp.asarray(f.c0, dt), p_ref=jnp.asarray(p_init, dt))
        rho_init = f.rho0
    else:
        eos = fl.TaitEOS(rho0=jnp.asarray(f.rho0, dt), c0=jnp.asarray(f.c0, dt), gamma=constant(7.0, dt))
        rho_init = fl.TaitEOS(rho0=f.rho0, c0=f.c0, gamma=7.0).density(p_init)  # a float, or a tracer
    fluid_model = fl.SPHALE(
        eos=eos,
        kernel=kernel,
        h=constant(h, dt),
        beta=constant(beta, dt),
        gravity=constant(np.zeros(1), dt),
        reconstruction=fl.MUSCL() if f.reconstruction is ReconstructionKind.MUSCL else fl.FirstOrder(),
        wall_weight=fl.LatticeWallWeight() if f.wall_weight is WallWeightKind.LATTICE else fl.KernelWallWeight(),
        mass_flux=f.mass_flux,
    )
    x = -f.length + (np.arange(n) + 0.5) * dx
    end = fl.WallFacets(x=constant([[-f.length]], dt), n=constant([[-1.0]], dt), s=constant(np.ones(1), dt))
    empty = fl.WallFacets(
        x=constant(np.zeros((0, 1)), dt), n=constant(np.zeros((0, 1)), dt), s=constant(np.zeros(0), dt)
    )
    walls = FluidWalls(
        rigid=empty if held else end,
        pressure_n=end.n if held else empty.n,
        pressure_s=end.s if held else empty.s,
        pressure_p=jnp.asarray([ld.p0] if held else [], dt),
    )
    fluid0 = fl.FluidState(
        x=constant(x[:, None], dt),
        v=constant(np.zeros((n, 1)), dt),
        omega=constant(np.full(n, dx), dt),
        mass=jnp.full(n, rho_init * dx, dt),
        wall_x=end.x if held else empty.x,
    )
    material = so.LinearElastic(E=jnp.asarray(s.E, dt), rho=jnp.asarray(s.rho, dt))
    bar = so.uniform_bar(s.length, s.elements, jnp.asarray(s.area, dt), material, dt)
    free = np.ones((s.elements + 1, 1))
    free[-1] = 0.0  # the far end clamped
    nodes0 = constant(np.zeros((s.elements + 1, 1)), dt)
    solid_model = so.SolidModel(mesh=bar, free=constant(free, dt), f_body=nodes0)
    interface = InterfaceMap(
        nodes=constant(np.zeros((1, 1)), np.int32),
        weights=constant(np.ones((1, 1)), dt),
        normals=constant(np.ones((1, 1)), dt),
        S=jnp.asarray([s.area], dt),
        s_fluid=constant(np.ones(1), dt),
    )
    model = CoupledModel(
        fluid=fluid_model,
        neighbours=fl.stencil_1d(n, fl.stencil_half_width(f.h_factor)),
        walls=walls,
        solid=solid_model,
        interface=interface,
        section=jnp.asarray(s.area, dt),
    )
    solid0 = so.SolidState(u=nodes0, v=nodes0, a=nodes0)
    return model, fluid0, solid0


# --- what a run of this scene reports -------------------------------------------------


def monitors(records: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Monitored series (/series/): interface pressure (Pa), velocity (m/s), displacement (m)."""
    return {
        "interface_pressure": records["p_interface"][:, 0],
        "interface_velocity": records["v_interface"][:, 0],
        "interface_displacement": records["u_interface"][:, 0],
    }


def snapshot(model: CoupledModel, state) -> dict[str, dict[str, np.ndarray]]:
    """Particle and node fields: fluid x, v, p, rho; solid X, u, v and element stress."""
    f = state.fluid
    rho = f.mass / f.omega
    bar = model.solid.mesh
    return {
        "fluid": {
            "x": np.asarray(f.x[:, 0]),
            "v": np.asarray(f.v[:, 0]),
            "p": np.asarray(model.fluid.eos.pressure(rho)),
            "rho": np.asarray(rho),
        },
        "solid": {
            "X": np.asarray(bar.X[:, 0]),
            "u": np.asarray(state.solid.u[:, 0]),
            "v": np.asarray(state.solid.v[:, 0]),
            "stress": np.asarray(bar.element_stress(state.solid.u)),
        },
    }


def reference_series(p: Shock1DParams, t: np.ndarray) -> dict[str, np.ndarray]:
    """The exact solution of the same monitored quantities at times ``t``."""
    from ..reference.acoustic_1d import interface_history

    pe, ve, ue = interface_history(reference(p), t)
    return {"interface_pressure": pe, "interface_velocity": ve, "interface_displacement": ue}


def errors(p: Shock1DParams, series: dict, ref: dict) -> dict[str, float]:
    """Errors against the exact solution (t > 0 samples).

    ``displacement_l2``: ``||u - u_ex|| / ||u_ex||``; ``pressure_l1``: ``sum|p - p_ex| / sum|p_ex|``
    (relative to the level); ``pressure_l1_perturbation``: ``sum|p - p_ex| / sum|p_ex - p_init|``
    (relative to the perturbation, ~10x larger, the honest one); ``velocity_l1``:
    ``sum|v - v_ex| / sum|v_ex|``.
    """
    s = slice(1, None)
    u, ue = series["interface_displacement"][s], ref["interface_displacement"][s]
    pr, pe = series["interface_pressure"][s], ref["interface_pressure"][s]
    v, ve = series["interface_velocity"][s], ref["interface_velocity"][s]
    p_init = 0.0 if p.load.kind is LoadKind.HELD else p.load.p0
    return {
        "displacement_l2": float(np.linalg.norm(u - ue) / np.linalg.norm(ue)),
        "pressure_l1": float(np.sum(np.abs(pr - pe)) / np.sum(np.abs(pe))),
        "pressure_l1_perturbation": float(np.sum(np.abs(pr - pe)) / np.sum(np.abs(pe - p_init))),
        "velocity_l1": float(np.sum(np.abs(v - ve)) / np.sum(np.abs(ve))),
    }
