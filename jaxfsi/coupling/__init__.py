"""Coupling of the fluid and the solid through wall facets and an interface multiplier."""

from .interface import InterfaceMap, solve_multiplier
from .schemes import (
    GC,
    MGC,
    AbstractScheme,
    ExtrapolatedWall,
    FluidGC,
    FluidSubcycle,
    GCInterpolated,
    HeldWall,
    ImpedanceWall,
    SameStep,
)
from .system import CoupledModel, CoupledState, StepRecord

__all__ = [
    "GC",
    "FluidGC",
    "MGC",
    "ExtrapolatedWall",
    "FluidSubcycle",
    "GCInterpolated",
    "HeldWall",
    "ImpedanceWall",
    "AbstractScheme",
    "CoupledModel",
    "CoupledState",
    "InterfaceMap",
    "SameStep",
    "StepRecord",
    "solve_multiplier",
]
