"""Solid state: nodal displacement, velocity and acceleration."""

from __future__ import annotations

import equinox as eqx
from jax import Array


class SolidState(eqx.Module):
    """Explicit-Newmark state of an FE mesh, shapes (n_nodes, d)."""

    u: Array  # displacement, m
    v: Array  # velocity, m/s
    a: Array  # acceleration, m/s^2
