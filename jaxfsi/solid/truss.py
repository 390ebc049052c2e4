"""Linear truss elements (1-D bar): mesh, stored energy and lumped mass.

``f_int = dPsi/du`` with ``Psi(u) = sum_e E A / (2 l_e) (u_b - u_a)^2``; the lumped (row-sum)
mass puts ``rho A l_e / 2`` on each end node of an element.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import Array


class LinearElastic(eqx.Module):
    """Linear elastic material: Young's modulus ``E`` (Pa) and density ``rho`` (kg/m^3)."""

    E: Array | float
    rho: Array | float

    @property
    def wave_speed(self):
        """Bar wave speed ``sqrt(E/rho)``, m/s."""
        return jnp.sqrt(self.E / self.rho)


class Truss1D(eqx.Module):
    """A bar of linear truss elements along x.

    ``X`` (n_nodes, 1) reference positions (m), ``elements`` (n_el, 2) node indices,
    ``area`` cross-section (m^2).
    """

    X: Array
    elements: Array
    area: Array | float
    material: LinearElastic

    @property
    def lengths(self) -> Array:
        """Element lengths ``l_e`` (n_el,), m."""
        return jnp.abs(self.X[self.elements[:, 1], 0] - self.X[self.elements[:, 0], 0])

    def stored_energy(self, u: Array) -> Array:
        """Strain energy ``Psi(u)`` (J) of the displacement ``u`` (n_nodes, 1)."""
        du = u[self.elements[:, 1], 0] - u[self.elements[:, 0], 0]
        return 0.5 * jnp.sum(self.material.E * self.area / self.lengths * du**2)

    def internal_force(self, u: Array) -> Array:
        """``f_int = dPsi/du`` (n_nodes, 1) in closed form: ``k_e (u_b - u_a)`` scattered to
        the element's nodes with opposite signs (equals ``jax.grad(stored_energy)``, tested;
        about 5x cheaper on CPU than the generic gradient)."""
        k = self.material.E * self.area / self.lengths
        t = k * (u[self.elements[:, 1], 0] - u[self.elements[:, 0], 0])
        f = jnp.zeros(u.shape[0], dtype=t.dtype).at[self.elements[:, 0]].add(-t).at[self.elements[:, 1]].add(t)
        return f[:, None]

    def element_stress(self, u: Array) -> Array:
        """Axial stress ``E du/l_e`` per element (n_el,), Pa, tension positive."""
        du = u[self.elements[:, 1], 0] - u[self.elements[:, 0], 0]
        return self.material.E * du / self.lengths

    def lumped_mass(self) -> Array:
        """Row-sum lumped nodal mass (n_nodes, 1), kg."""
        me = 0.5 * self.material.rho * self.area * self.lengths
        m = jnp.zeros(self.X.shape[0], dtype=jnp.result_type(self.X)).at[self.elements[:, 0]].add(me)
        return m.at[self.elements[:, 1]].add(me)[:, None]

    def critical_time_step(self) -> Array:
        """Stability limit of explicit Newmark with lumped mass: ``min_e l_e / c_s`` (s)."""
        return jnp.min(self.lengths) / self.material.wave_speed


def uniform_bar(length: float, elements: int, area, material: LinearElastic, dtype) -> Truss1D:
    """Bar on ``[0, length]`` with ``elements`` equal truss elements."""
    X = jnp.asarray(np.linspace(0.0, length, elements + 1)[:, None], dtype=dtype)
    conn = jnp.asarray(np.stack([np.arange(elements), np.arange(1, elements + 1)], axis=1), dtype=jnp.int32)
    return Truss1D(X=X, elements=conn, area=area, material=material)
