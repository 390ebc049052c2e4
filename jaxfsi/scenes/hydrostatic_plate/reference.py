"""References of scene ``hydrostatic-plate``: the static FE solution of the plate's mesh,
plate theory and Timoshenko; the time mean, the errors against them, and the end-of-run check
of the fixed neighbour lists."""

from __future__ import annotations

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from ... import solid as so
from ...coupling import CoupledModel, InterfaceMap
from ...fluid.eos import TaitEOS
from ...fluid.geometry import lattice_block
from ..params import widest_float
from .model import _midspan_node
from .params import FluidParams, HydrostaticPlateParams, PlateParams
from .plate import solid_model
from .steps import smoothing_length

#: physics.md §6.2: clamped strip, Euler-Bernoulli plate theory, water + self-weight (m)
PLATE_THEORY = -6.86e-5
#: physics.md §6.2 / docs/solid_2d.md: Timoshenko (shear adds ~3.6 %) (m)
TIMOSHENKO = -7.110e-5


@functools.lru_cache(maxsize=16)
def _static(pressure, span, thickness, rho, E, nu, nx, ny, facets_per_edge, g, dtype) -> tuple[float, float, float]:
    p = HydrostaticPlateParams(
        fluid=FluidParams(g=g),
        plate=PlateParams(
            span=span, thickness=thickness, rho=rho, E=E, nu=nu, nx=nx, ny=ny, facets_per_edge=facets_per_edge
        ),
    )
    mesh, model = solid_model(p, dtype)
    wet = so.wet_surface(mesh, mesh.edges("top"), so.GaussFacets(facets_per_edge))
    f_ext = _load(wet, model.mesh.X, model.f_body, pressure)
    u = so.solve_static(model.mesh, model.free, f_ext)
    u = np.asarray(u)
    mid, top = float(u[_midspan_node(mesh, "centre"), 1]), float(u[_midspan_node(mesh, "top"), 1])
    return mid, top, float(_stored_energy(model.mesh, u))


@jax.jit
def _stored_energy(mesh, u):
    """The mesh's strain energy (J per m of depth) at ``u``: one compiled program (op by op,
    about 20 compiles: 1 s of a cold run)."""
    return mesh.stored_energy(u)


def column_pressure(p: HydrostaticPlateParams) -> float:
    """The water column's weight per unit span as it is modelled (Pa): ``g sum_i m_i / L``
    with the starting masses ``m_i = rho(rho0 g (H - y_i)) dx^2``. Each particle carries the
    density of its depth on a lattice of spacing ``dx``, so the column weighs
    ``rho0 g H (1 + ~g H / (2 c0^2))``: 0.39 % more than ``rho0 g H`` at the default
    ``c0 = 50 m/s``, and the plate's long-time mean carries that load (docs/theory.md §1.13)."""
    f = p.fluid
    x = lattice_block([0.0, 0.0], [p.plate.span, f.depth], f.dx)
    rho = TaitEOS(rho0=f.rho0, c0=f.c0, gamma=f.gamma).density(f.rho0 * f.g * (f.depth - x[:, 1]))  # NumPy
    return float(f.g * np.sum(rho * f.dx**2) / p.plate.span)


@jax.jit
def _load(wet, X, f_body, pressure):
    """The static load (n_nodes, 2), N/m: the pressure ``pressure`` (Pa) on the wet edge
    through the interface's consistent ``L_p``, plus the self-weight ``f_body``. One compiled
    program (op by op, its 28 operations compiled apart: about 1.3 s of a cold run)."""
    _, n_out, length = so.wet_geometry(wet, X)
    itf = InterfaceMap(nodes=wet.nodes, weights=wet.N, normals=-n_out, S=length, s_fluid=length)
    return itf.Lp(jnp.full(itf.count, pressure, X.dtype), X.shape[0]) + f_body


def static_deflection(p: HydrostaticPlateParams, pressure: float | None = None) -> tuple[float, float]:
    """The static FE mid-span deflection (m) of the same mesh under the uniform pressure
    ``pressure`` (Pa; default the nominal ``rho0 g H``) on the wet edge (the interface's
    consistent load ``L_p``) plus self-weight: (mid-surface, top)."""
    return _static_of(p, pressure)[:2]


def static_strain_energy(p: HydrostaticPlateParams) -> float:
    """The plate's strain energy (J per m of depth) in the static FE solution under
    ``rho0 g H``: the scale of the energy the plate and the water exchange."""
    return _static_of(p, None)[2]


def _static_of(p: HydrostaticPlateParams, pressure: float | None) -> tuple[float, float, float]:
    f, s = p.fluid, p.plate
    q = f.rho0 * f.g * f.depth if pressure is None else pressure
    return _static(float(q), s.span, s.thickness, s.rho, s.E, s.nu, s.nx, s.ny, s.facets_per_edge, f.g, widest_float())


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
    """The static FE deflections under the column's weight (:func:`column_pressure`) as
    constant series (the time mean's reference), with the sample times ``t`` (s) that
    :func:`errors` needs for the time mean."""
    mid, top = static_deflection(p, column_pressure(p))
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
    under the column's modelled weight (``mean_error_fe``, the reference), under the nominal
    ``rho0 g H`` (``mean_error_fe_nominal``), plate theory and Timoshenko (both nominal); the
    oscillation's rms about the mean. ``ref`` is :func:`reference_series`'s output (it carries
    the sample times)."""
    w, t = series["midspan_deflection"], ref["t"]
    mean = time_mean(p, t, w)
    fe = float(ref["midspan_deflection"][0])
    nominal, _ = static_deflection(p)
    eb, timo = plate_theory(p)
    sel = t >= p.mean_from * t[-1] - 1e-15
    return {
        "midspan_mean_m": mean,
        "static_fe_m": fe,
        "static_fe_nominal_m": nominal,
        "plate_theory_m": eb,
        "timoshenko_m": timo,
        "mean_error_fe": (mean - fe) / fe,
        "mean_error_fe_nominal": (mean - nominal) / nominal,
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
