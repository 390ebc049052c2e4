"""Linear truss elements (1-D bar): mesh, stored energy and lumped mass.

``f_int = dPsi/du`` with ``Psi(u) = sum_e E A / (2 l_e) (u_b - u_a)^2``; the lumped (row-sum)
mass puts ``rho A l_e / 2`` on each end node of an element.
"""

from __future__ import annotations

import equinox as eqx
import jax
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

    ``chain`` (static): element ``e`` joins nodes ``e`` and ``e + 1`` (a bar numbered along
    its length, as :func:`uniform_bar` builds it). The element passes are then differences
    of shifted slices and the nodal sums two shifted adds, instead of gathers and
    scatter-adds: the same numbers, and an explicit micro-step of a 1000-element bar about
    6x cheaper on CPU (docs/performance.md §4). Construction checks the numbering.
    """

    X: Array
    elements: Array
    area: Array | float
    material: LinearElastic
    chain: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        if self.chain and not isinstance(self.elements, jax.core.Tracer):
            e = np.asarray(self.elements)
            n_el = e.shape[0]
            if (
                e.shape != (n_el, 2)
                or self.X.shape[0] != n_el + 1
                or not (np.array_equal(e[:, 0], np.arange(n_el)) and np.array_equal(e[:, 1], np.arange(1, n_el + 1)))
            ):
                raise ValueError("chain: elements must be (e, e + 1) for e = 0 .. n_el - 1, on n_el + 1 nodes")

    def _ends(self, q: Array) -> tuple[Array, Array]:
        """``q`` at each element's first and second node, ``(n_el,)`` each (``q`` (n_nodes,))."""
        if self.chain:
            return q[:-1], q[1:]
        return q[self.elements[:, 0]], q[self.elements[:, 1]]

    def _to_nodes(self, at_a: Array, at_b: Array) -> Array:
        """Nodal sums ``(n_nodes,)`` of per-element values put on the first / second node."""
        if self.chain:
            z = jnp.zeros((1,), at_a.dtype)
            return jnp.concatenate([at_a, z]) + jnp.concatenate([z, at_b])
        f = jnp.zeros(self.X.shape[0], dtype=at_a.dtype).at[self.elements[:, 0]].add(at_a)
        return f.at[self.elements[:, 1]].add(at_b)

    def _extension(self, u: Array) -> Array:
        """``u_b - u_a`` per element (n_el,), m."""
        ua, ub = self._ends(u[:, 0])
        return ub - ua

    @property
    def lengths(self) -> Array:
        """Element lengths ``l_e`` (n_el,), m."""
        xa, xb = self._ends(self.X[:, 0])
        return jnp.abs(xb - xa)

    def stored_energy(self, u: Array) -> Array:
        """Strain energy ``Psi(u)`` (J) of the displacement ``u`` (n_nodes, 1)."""
        return 0.5 * jnp.sum(self.material.E * self.area / self.lengths * self._extension(u) ** 2)

    def internal_force(self, u: Array) -> Array:
        """``f_int = dPsi/du`` (n_nodes, 1) in closed form: ``k_e (u_b - u_a)`` put on the
        element's nodes with opposite signs (equals ``jax.grad(stored_energy)``, tested;
        about 5x cheaper on CPU than the generic gradient)."""
        k = self.material.E * self.area / self.lengths
        if self.chain:
            # node i gets t_{i-1} - t_i = k_{i-1} (u_i - u_{i-1}) - k_i (u_{i+1} - u_i) (the end
            # nodes one term each): the same numbers as differencing the padded tensions t,
            # but every term is an elementwise expression of shifted slices of u, which XLA
            # fuses with the micro-step's update (a leapfrog micro-step of a 1000-element
            # bar: 3 kernels instead of 4, about 1.6 -> 0.8 us on 2 CPU cores;
            # docs/performance.md §4)
            x = u[:, 0]
            inner = k[:-1] * (x[1:-1] - x[:-2]) - k[1:] * (x[2:] - x[1:-1])
            first = -k[:1] * (x[1:2] - x[:1])
            last = k[-1:] * (x[-1:] - x[-2:-1])
            return jnp.concatenate([first, inner, last])[:, None]
        t = k * self._extension(u)
        return self._to_nodes(-t, t)[:, None]

    def element_stress(self, u: Array) -> Array:
        """Axial stress ``E du/l_e`` per element (n_el,), Pa, tension positive."""
        return self.material.E * self._extension(u) / self.lengths

    def lumped_mass(self) -> Array:
        """Row-sum lumped nodal mass (n_nodes, 1), kg."""
        me = (0.5 * self.material.rho * self.area * self.lengths).astype(jnp.result_type(self.X))
        return self._to_nodes(me, me)[:, None]

    def critical_time_step(self) -> Array:
        """Stability limit of explicit Newmark with lumped mass: ``min_e l_e / c_s`` (s)."""
        return jnp.min(self.lengths) / self.material.wave_speed


def uniform_bar(length: float, elements: int, area, material: LinearElastic, dtype) -> Truss1D:
    """Bar on ``[0, length]`` with ``elements`` equal truss elements."""
    X = jnp.asarray(np.linspace(0.0, length, elements + 1)[:, None], dtype=dtype)
    conn = jnp.asarray(np.stack([np.arange(elements), np.arange(1, elements + 1)], axis=1), dtype=jnp.int32)
    return Truss1D(X=X, elements=conn, area=area, material=material, chain=True)
