"""Coupling schemes as types: same-step (seed), MGC."""

from .base import AbstractScheme
from .mgc import MGC
from .same_step import SameStep

__all__ = ["MGC", "AbstractScheme", "SameStep"]
