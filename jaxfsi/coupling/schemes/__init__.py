"""Coupling schemes as types: same-step (seed), MGC, GC (impedance form and the literal
interpolated reading), fluid sub-cycling (seed) and fluid-finer GC."""

from .base import AbstractScheme
from .fluid_gc import FluidGC
from .gc import GC, GCInterpolated
from .mgc import MGC
from .same_step import SameStep
from .subcycle import ExtrapolatedWall, FluidSubcycle, HeldWall, ImpedanceWall

__all__ = [
    "GC",
    "FluidGC",
    "MGC",
    "AbstractScheme",
    "ExtrapolatedWall",
    "FluidSubcycle",
    "GCInterpolated",
    "HeldWall",
    "ImpedanceWall",
    "SameStep",
]
