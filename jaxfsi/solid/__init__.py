"""Explicit finite-element solid: meshes, stored energies, lumped mass, explicit Newmark."""

from .newmark import SolidModel, Stage, correct, predict, step
from .state import SolidState
from .truss import LinearElastic, Truss1D, uniform_bar

__all__ = [
    "LinearElastic",
    "SolidModel",
    "SolidState",
    "Stage",
    "Truss1D",
    "correct",
    "predict",
    "step",
    "uniform_bar",
]
