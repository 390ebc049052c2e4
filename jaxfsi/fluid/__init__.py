"""SPH-ALE fluid (Vila), Lagrangian frame, acoustic Riemann fluxes, RK2 mid-point."""

from .boundary import FluidWalls, StageCache, rk2_step
from .eos import AbstractEOS, LinearEOS, TaitEOS
from .kernel import WendlandC2, lattice_beta
from .model import SPHALE
from .neighbours import Neighbours, stencil_1d, stencil_half_width
from .rates import ParticleFields, Rates, advance, energy, facet_relation, momentum, particle_fields, stage_rates
from .reconstruction import MUSCL, FirstOrder, Minmod, VanLeer
from .state import FluidState, WallFacets, concat_facets
from .wall_state import HydrostaticWallState, ParticleWallState
from .walls import KernelWallWeight, LatticeWallWeight, WallRelation

__all__ = [
    "MUSCL",
    "SPHALE",
    "AbstractEOS",
    "FirstOrder",
    "FluidState",
    "FluidWalls",
    "HydrostaticWallState",
    "KernelWallWeight",
    "LatticeWallWeight",
    "LinearEOS",
    "Minmod",
    "Neighbours",
    "ParticleWallState",
    "ParticleFields",
    "Rates",
    "StageCache",
    "TaitEOS",
    "VanLeer",
    "WallFacets",
    "WallRelation",
    "WendlandC2",
    "advance",
    "concat_facets",
    "energy",
    "facet_relation",
    "lattice_beta",
    "momentum",
    "particle_fields",
    "rk2_step",
    "stage_rates",
    "stencil_1d",
    "stencil_half_width",
]
