"""Fluid state and the facets the fluid sees."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jax import Array


class FluidState(eqx.Module):
    """SPH-ALE particles (Lagrangian: they move with the flow) and the fluid-owned moving walls.

    Shapes: ``N`` particles, ``d`` dimensions, ``P`` pressure-prescribed facets.
    In 1-D the fluid is per unit cross-section: ``omega`` is a length and ``mass`` kg/m^2.
    """

    x: Array  # (N, d) position, m
    v: Array  # (N, d) velocity, m/s
    omega: Array  # (N,) volume, m^d
    mass: Array  # (N,) mass, kg (per unit section in 1-D)
    wall_x: Array  # (P, d) centres of the pressure-prescribed facets, m

    @property
    def rho(self) -> Array:
        """Density ``m/omega`` (kg/m^3), shape (N,); 0 for a zero-volume entry (the inert
        padding of :mod:`jaxfsi.fluid.padding`), so that it stays finite."""
        return self.mass / jnp.where(self.omega > 0.0, self.omega, 1.0)


class WallFacets(eqx.Module):
    """Wall facets seen by the fluid (seed §2.1): a point in 1-D, a segment in 2-D.

    ``n`` points out of the fluid, into the wall. ``s`` is the facet measure used in the
    fluid sums (1 in 1-D, where the fluid is per unit section; the length in 2-D).
    """

    x: Array  # (K, d) centre, m
    n: Array  # (K, d) unit normal, out of the fluid
    s: Array  # (K,) measure

    @property
    def count(self) -> int:
        return self.x.shape[0]


def concat_facets(*groups: WallFacets) -> WallFacets:
    """Concatenate facet groups in order (the order fixes the index of each facet)."""
    return WallFacets(
        x=jnp.concatenate([g.x for g in groups], axis=0),
        n=jnp.concatenate([g.n for g in groups], axis=0),
        s=jnp.concatenate([g.s for g in groups], axis=0),
    )
