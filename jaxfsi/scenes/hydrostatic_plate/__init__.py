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
particle moved more than half the lists' skin: with the tanks' near-wall options the largest
displacement after 1 s is 4.4 mm at dx = 0.1 and 6.8 mm at dx = 0.05, a tenth and a third of
that, docs/theory.md §1.13), rigid facets (side walls + lid), and an
:class:`~jaxfsi.coupling.InterfaceMap` on the plate's top edge in the reference configuration
(frozen normals: small deformation). Facets are ordered ``[interface | rigid]`` as
:func:`jaxfsi.fluid.boundary.assemble_facets` orders them.

Fluid sound speed ``c0``: the fluid is weakly compressible, ``c0`` is numerical. It sets the
fluid's compressibility, hence the coupled plate + water column dynamics (the radiation damping
``rho c0`` of the plate's oscillation, the column's acoustic period ``4 H / c0`` and the
amplitude of the transient) and the fluid step ``dt_f ~ h / c0``. The static load depends on
it only through the column's compression: the particles' masses ``rho(p) dx^2`` make the
modelled column weigh ``rho0 g H (1 + ~g H/(2 c0^2))`` (+0.39 % at the default 50 m/s =
11.3 sqrt(g H); :func:`column_pressure`).

Monitored series: ``midspan_deflection`` (vertical displacement of the mid-span node on the
plate's mid-surface, m; the physics.md §6.2 references are for it) and
``midspan_deflection_top`` (the same on the wet top surface). Reference: the static FE solution
of the same mesh under the column's weight on the top edge plus self-weight (``solve_static``;
the one under the nominal ``rho g H`` is reported beside it); the continuum values of
physics.md §6.2 (plate theory, Timoshenko, nominal load) too. A time mean needs a window of
several acoustic periods ``4 H / c0`` (0.16 s): run to 1 s.

Differentiable (:mod:`jaxfsi.diff`, docs/gradients.md): :func:`assemble` accepts JAX tracers in
the fields of :data:`TRACEABLE` (``plate.E``, ``plate.rho``, ``plate.nu``, ``fluid.c0``,
``fluid.rho0``); the lists, mesh and facets are :func:`structure`, built on the host.

The scene's parts: :mod:`.params` (parameters), :mod:`.plate` (the plate's mesh, model and
stability limit), :mod:`.steps` (validation, time steps, scheme), :mod:`.model` (the coupled
model at t = 0, monitors, snapshots), :mod:`.reference` (static FE solution, plate theory,
errors, the lists' check).
"""

from __future__ import annotations

from ..params import SchemeKind
from ..tank_2d import FLUID_CFL_LIMIT, CorrectionKind, Reconstruction2D
from .model import TRACEABLE, Structure, assemble, monitors, snapshot, structure
from .params import SCHEMES, FluidParams, HydrostaticPlateParams, PlateParams
from .plate import plate_mesh, solid_limit, solid_model
from .reference import (
    PLATE_THEORY,
    TIMOSHENKO,
    check,
    column_pressure,
    errors,
    plate_theory,
    reference_series,
    static_deflection,
    static_strain_energy,
    time_mean,
)
from .steps import dtype_of, fluid_limit, scheme, smoothing_length, time_steps, validate

NAME = "hydrostatic-plate"


def build(p: HydrostaticPlateParams):
    """Validate and build ``(model, scheme, fluid_state, solid_state)``."""
    validate(p)
    model, fluid0, solid0 = assemble(p)
    return model, scheme(p), fluid0, solid0


__all__ = [
    "FLUID_CFL_LIMIT",
    "NAME",
    "PLATE_THEORY",
    "SCHEMES",
    "TIMOSHENKO",
    "TRACEABLE",
    "CorrectionKind",
    "FluidParams",
    "HydrostaticPlateParams",
    "PlateParams",
    "Reconstruction2D",
    "SchemeKind",
    "Structure",
    "assemble",
    "build",
    "check",
    "column_pressure",
    "dtype_of",
    "errors",
    "fluid_limit",
    "monitors",
    "plate_mesh",
    "plate_theory",
    "reference_series",
    "scheme",
    "smoothing_length",
    "snapshot",
    "solid_limit",
    "solid_model",
    "static_deflection",
    "static_strain_energy",
    "structure",
    "time_mean",
    "time_steps",
    "validate",
]
