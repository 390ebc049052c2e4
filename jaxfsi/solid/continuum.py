"""Plane-strain continuum: stored energy, lumped mass, stiffness and static solves.

``Psi(u) = sum_e sum_q dV_eq psi(H_eq)`` with ``H_eq = sum_a u_a (x) dN_a/dX (X_q)`` (per unit
depth: J/m, forces N/m, masses kg/m), ``psi`` the material's energy density at one
quadrature point (materials.py) lifted over points and elements with ``vmap``;
``f_int = dPsi/du`` is its ``jax.grad`` (the :class:`~jaxfsi.solid.newmark.SolidModel`
default). The lumped mass is the row sum of the consistent mass, ``m_a = rho int N_a dV``,
and the body load of gravity ``g`` is exactly ``m_a g`` (consistent).

Geometry (``dN/dX``, ``dV``) is evaluated once, at construction, from the reference nodes.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .elements import ElementType
from .materials import Material
from .mesh2d import Mesh2D


class Continuum2D(eqx.Module):
    """A plane-strain FE mesh with its material (the ``mesh`` of a ``SolidModel``).

    ``X`` (n, 2) m reference nodes, ``elements`` (n_el, n_en) int32, ``dNdX`` (n_el, n_q,
    n_en, 2) 1/m shape-function gradients at the Gauss points, ``dV`` (n_el, n_q) m^2 (per
    unit depth) Gauss weight times ``det J``, ``Nq`` (n_q, n_en) shape functions at the Gauss
    points. ``material`` carries the differentiable ``E, nu, rho``; ``element`` is static.
    """

    X: Array
    elements: Array
    dNdX: Array
    dV: Array
    Nq: Array
    material: Material
    element: ElementType = eqx.field(static=True)

    @property
    def n_nodes(self) -> int:
        return self.X.shape[0]

    def gradients(self, u: Array) -> Array:
        """Displacement gradients ``H = du/dX`` (n_el, n_q, 2, 2) of ``u`` (n_nodes, 2)."""
        return jnp.einsum("eai,eqaj->eqij", u[self.elements], self.dNdX)

    def element_energy(self, ue: Array, dNdX: Array, dV: Array) -> Array:
        """Stored energy (J/m) of one element: nodal ``ue`` (n_en, 2), ``dNdX`` (n_q, n_en, 2)."""
        H = jnp.einsum("ai,qaj->qij", ue, dNdX)
        return jnp.sum(dV * jax.vmap(self.material.energy_density)(H))

    def stored_energy(self, u: Array) -> Array:
        """``Psi(u)`` (J per m of depth) of the displacement ``u`` (n_nodes, 2), m."""
        psi = jax.vmap(jax.vmap(self.material.energy_density))(self.gradients(u))
        return jnp.sum(self.dV * psi)

    @eqx.filter_jit
    def cauchy_stress(self, u: Array) -> Array:
        """In-plane Cauchy stress (n_el, n_q, 2, 2), Pa, at the Gauss points."""
        return jax.vmap(jax.vmap(self.material.cauchy))(self.gradients(u))

    def gauss_points(self, u: Array | None = None) -> Array:
        """Gauss-point positions (n_el, n_q, 2), m, in the configuration ``X + u``."""
        x = self.X if u is None else self.X + u
        return jnp.einsum("qa,ead->eqd", self.Nq, x[self.elements])

    def element_masses(self) -> Array:
        """Row-sum lumped mass of each element's nodes (n_el, n_en), kg/m."""
        return self.material.rho * jnp.einsum("eq,qa->ea", self.dV, self.Nq)

    def lumped_mass(self) -> Array:
        """Row-sum lumped nodal mass (n_nodes, 2), kg per m of depth (same in x and y)."""
        me = self.element_masses()
        m = jnp.zeros(self.n_nodes, dtype=me.dtype).at[self.elements].add(me)
        return jnp.stack([m, m], axis=-1)

    def gravity(self, g) -> Array:
        """Body load of the gravity vector ``g`` (2,) m/s^2: ``m_a g`` (n_nodes, 2), N/m."""
        return self.lumped_mass() * jnp.asarray(g, dtype=self.X.dtype)

    def element_stiffness(self, u: Array | None = None) -> Array:
        """Tangent element stiffness ``d^2 Psi_e/du_e^2`` (n_el, 2 n_en, 2 n_en), N/m per m, at
        ``u`` (zero: the small-strain stiffness); dofs ordered node by node, ``(x, y)``."""
        u = jnp.zeros_like(self.X) if u is None else u
        n_en = self.elements.shape[1]

        def hess(ue, dNdX, dV):
            flat = lambda q: self.element_energy(q.reshape(n_en, 2), dNdX, dV)  # noqa: E731
            return jax.hessian(flat)(ue.reshape(-1))

        return jax.vmap(hess)(u[self.elements], self.dNdX, self.dV)

    @eqx.filter_jit
    def stiffness(self, u: Array | None = None) -> Array:
        """Assembled tangent stiffness (2n, 2n) at ``u``; dof ``2 a + i`` is component ``i`` of node ``a``."""
        Ke = self.element_stiffness(u)
        dofs = (2 * self.elements[:, :, None] + jnp.arange(2)).reshape(self.elements.shape[0], -1)
        K = jnp.zeros((2 * self.n_nodes, 2 * self.n_nodes), dtype=Ke.dtype)
        return K.at[dofs[:, :, None], dofs[:, None, :]].add(Ke)


def continuum(mesh: Mesh2D, material: Material, dtype=jnp.float64) -> Continuum2D:
    """Build the plane-strain :class:`Continuum2D` of ``mesh`` with ``material``.

    Raises ``ValueError`` for a degenerate or inverted element (``det J <= 0`` at a Gauss
    point) or a non-positive row-sum lumped mass (a badly distorted Q9).
    """
    el = mesh.element
    pts, wts = el.quadrature()
    Nq, dNq = el.shape(pts)  # (n_q, n_en), (n_q, n_en, 2)
    Xe = mesh.X[mesh.elements]  # (n_el, n_en, 2)
    J = np.einsum("eai,qaj->eqij", Xe, dNq)  # dX_i/dxi_j
    detJ = np.linalg.det(J)
    if not np.all(detJ > 0.0):
        e = int(np.argmin(np.min(detJ, axis=1)))
        raise ValueError(
            f"mesh element {e} is degenerate or inverted (det J = {detJ[e].min():.3g} <= 0): nodes must be "
            "counter-clockwise in the local order of jaxfsi.solid.elements"
        )
    dNdX = np.einsum("qaj,eqji->eqai", dNq, np.linalg.inv(J))
    dV = detJ * wts[None, :]
    row_sum = np.zeros(mesh.n_nodes)
    np.add.at(row_sum, mesh.elements, dV @ Nq)
    if not np.all(row_sum > 0.0):
        a = int(np.argmin(row_sum))
        raise ValueError(f"row-sum lumped mass of node {a} is {row_sum[a]:.3g} <= 0: the mesh is too distorted")
    return Continuum2D(
        X=jnp.asarray(mesh.X, dtype),
        elements=jnp.asarray(mesh.elements, jnp.int32),
        dNdX=jnp.asarray(dNdX, dtype),
        dV=jnp.asarray(dV, dtype),
        Nq=jnp.asarray(Nq, dtype),
        material=material,
        element=el,
    )


def solve_static(
    mesh: Continuum2D, free: Array, f_ext: Array, load_steps: int = 1, tol: float = 1e-9, max_iter: int = 30
) -> Array:
    """Static equilibrium ``f_int(u) = f_ext`` on the free dofs by Newton's method on the
    assembled tangent (``jnp.linalg.solve``), the load applied in ``load_steps`` equal
    increments. ``free`` and ``f_ext`` (n_nodes, 2); returns ``u`` (n_nodes, 2), m.

    Converged when a Newton increment is below ``tol`` times the displacement (a linear
    material: after one iteration). Raises ``RuntimeError`` if it does not converge.
    """
    free_dofs = jnp.asarray(np.flatnonzero(np.asarray(free).reshape(-1) > 0))
    u = jnp.zeros_like(mesh.X)
    for i in range(1, load_steps + 1):
        f = f_ext * (i / load_steps)
        for _ in range(max_iter):
            u, du, size = _newton(mesh, free_dofs, u, f)
            if float(du) <= tol * float(size):
                break
        else:
            raise RuntimeError(f"solve_static: no convergence at load step {i}/{load_steps} (increment {du:.3g} m)")
    return u


@jax.jit
def _newton(mesh: Continuum2D, free_dofs: Array, u: Array, f: Array):
    """One Newton iteration on the free dofs: returns the new ``u``, ``|du|`` and ``|u|``."""
    r = (f - jax.grad(mesh.stored_energy)(u)).reshape(-1)[free_dofs]
    K = mesh.stiffness(u)[free_dofs[:, None], free_dofs[None, :]]
    du = jnp.zeros(u.size, u.dtype).at[free_dofs].set(jnp.linalg.solve(K, r)).reshape(u.shape)
    return u + du, jnp.linalg.norm(du), jnp.linalg.norm(u + du)
