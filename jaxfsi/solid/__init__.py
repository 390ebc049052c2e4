"""Explicit finite-element solid: meshes, stored energies, lumped mass, explicit Newmark.

1-D: linear truss (truss.py). 2-D: plane-strain Q9 (or Q4) continuum (elements.py,
mesh2d.py, materials.py, continuum.py), stability limit (stability.py); docs/solid_2d.md.
"""

from .continuum import Continuum2D, continuum, solve_static
from .elements import Q4, Q9, ElementType
from .materials import Material, SaintVenantKirchhoff, SmallStrain
from .mesh2d import GaussFacets, Mesh2D, MidpointFacets, WetSurface, rectangle, wet_geometry, wet_surface
from .newmark import SolidModel, Stage, correct, predict, step
from .stability import ElementBound, Lanczos, check_time_step, critical_time_step, max_frequency
from .state import SolidState
from .truss import LinearElastic, Truss1D, uniform_bar

__all__ = [
    "Continuum2D",
    "ElementBound",
    "ElementType",
    "GaussFacets",
    "Lanczos",
    "LinearElastic",
    "Material",
    "Mesh2D",
    "MidpointFacets",
    "Q4",
    "Q9",
    "SaintVenantKirchhoff",
    "SmallStrain",
    "SolidModel",
    "SolidState",
    "Stage",
    "Truss1D",
    "WetSurface",
    "check_time_step",
    "continuum",
    "correct",
    "critical_time_step",
    "max_frequency",
    "predict",
    "rectangle",
    "solve_static",
    "step",
    "uniform_bar",
    "wet_geometry",
    "wet_surface",
]
