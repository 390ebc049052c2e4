"""Coupling of the fluid and the solid through wall facets and an interface multiplier."""

from .interface import InterfaceMap, solve_multiplier
from .schemes import MGC, AbstractScheme, SameStep
from .system import CoupledModel, CoupledState, StepRecord

__all__ = [
    "MGC",
    "AbstractScheme",
    "CoupledModel",
    "CoupledState",
    "InterfaceMap",
    "SameStep",
    "StepRecord",
    "solve_multiplier",
]
