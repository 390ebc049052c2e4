"""Exact and published reference solutions, independent of the solvers (NumPy only)."""

from jaxfsi.reference.acoustic_1d import (
    Acoustic1D,
    LoadKind,
    event_times,
    fluid_field,
    interface_history,
    solid_field,
    total_energy,
)

__all__ = [
    "Acoustic1D",
    "LoadKind",
    "event_times",
    "fluid_field",
    "interface_history",
    "solid_field",
    "total_energy",
]
