"""Coupling of the fluid and the solid through wall facets and an interface multiplier."""

from .interface import InterfaceMap, solve_multiplier
from .schemes import GC, MGC, AbstractScheme, ExtrapolatedWall, FluidSubcycle, GCInterpolated, HeldWall, SameStep
from .system import CoupledModel, CoupledState, StepRecord

__all__ = [
    "GC",
    "MGC",
    "ExtrapolatedWall",
    "FluidSubcycle",
    "GCInterpolated",
    "HeldWall",
    "AbstractScheme",
    "CoupledModel",
    "CoupledState",
    "InterfaceMap",
    "SameStep",
    "StepRecord",
    "solve_multiplier",
]
