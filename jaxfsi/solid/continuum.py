"""Plane-strain continuum: stored energy, lumped mass, stiffness and static solves.

``Psi(u) = sum_e sum_q dV_eq psi(H_eq)`` with ``H_eq = sum_a u_a (x) dN_a/dX (X_q)`` (per unit
depth: J/m, forces N/m, masses kg/m), ``psi`` the material's energy density at one
quadrature point (materials.py) lifted over points and elements with ``vmap``;
``f_int = dPsi/du`` is :meth:`Continuum2D.internal_force`: a product with the element
stiffnesses for small strain, the material's first Piola-Kirchhoff stress assembled with
``dN/dX`` otherwise (both equal to ``jax.grad`` of ``Psi`` to rounding). The lumped mass is the row
sum of the consistent mass, ``m_a = rho int N_a dV``, and the body load of gravity ``g`` is
exactly ``m_a g`` (consistent).

Geometry (``dN/dX``, ``dV``) is evaluated once, at construction, from the reference nodes.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .elements import ElementType
from .materials import Material, SmallStrain
from .mesh2d import Mesh2D


class Continuum2D(eqx.Module):
    """A plane-strain FE mesh with its material (the ``mesh`` of a ``SolidModel``).

    ``X`` (n, 2) m reference nodes, ``elements`` (n_el, n_en) int32, ``dNdX`` (n_el, n_q,
    n_en, 2) 1/m shape-function gradients at the Gauss points, ``dV`` (n_el, n_q) m^2 (per
    unit depth) Gauss weight times ``det J``, ``Nq`` (n_q, n_en) shape functions at the Gauss
    points. ``material`` carries the differentiable ``E, nu, rho``; ``element`` is static.

    ``K_lambda``, ``K_mu`` (n_el, 2 n_en, 2 n_en), dimensionless (m^2 times 1/m^2, per unit depth):
    the small-strain element stiffness per unit Lame constant, ``K_e = lambda K_lambda + mu
    K_mu`` (geometry only; built by :func:`continuum` for a :class:`SmallStrain` material,
    else ``None``). With them the internal force of a linear material is one batched
    product per element instead of the gradient of the stored energy (docs/solid_2d.md).
    """

    X: Array
    elements: Array
    dNdX: Array
    dV: Array
    Nq: Array
    material: Material
    element: ElementType = eqx.field(static=True)
    K_lambda: Array | None = None
    K_mu: Array | None = None

    @property
    def n_nodes(self) -> int:
        return self.X.shape[0]

    def gradients(self, u: Array) -> Array:
        """Displacement gradients ``H = du/dX`` (n_el, n_q, 2, 2) of ``u`` (n_nodes, 2)."""
        return jnp.einsum("eai,eqaj->eqij", u[self.elements], self.dNdX)

    def internal_force(self, u: Array) -> Array:
        """``f_int = dPsi/du`` (n_nodes, 2), N/m, of the displacement ``u`` (n_nodes, 2), m.

        Small strain with the unit stiffnesses: ``f_e = (lambda K_lambda + mu K_mu) u_e`` per
        element. Otherwise ``f_ea = sum_q dV_q P(H_q) dN_a/dX(X_q)`` with the material's
        :meth:`~jaxfsi.solid.materials.Material.first_piola_field`. Either way the element
        forces are summed into the nodes (one scatter-add); equal to ``jax.grad`` of
        :meth:`stored_energy` to rounding (tested), and cheaper (docs/solid_2d.md).
        """
        if not (isinstance(self.material, SmallStrain) and self.K_lambda is not None):
            H = self.gradients(u)
            P = self.material.first_piola_field(H) * self.dV[..., None, None]
            return jnp.zeros_like(u).at[self.elements].add(jnp.einsum("eqij,eqaj->eai", P, self.dNdX))
        ue = u[self.elements]  # (n_el, n_en, 2)
        # rigid motions are K_e's kernel: taking the element's mean translation and its
        # infinitesimal rotation about its centroid out of u_e leaves the product the same in
        # exact arithmetic, and keeps a large rigid motion (a bent plate's elements move and
        # turn far more than they strain) from rounding against K_e's entries (~E). Without
        # it the energy audit of a vibrating cantilever wanders by 1.6e-13 instead of 8e-15.
        ue = ue - jnp.mean(ue, axis=1, keepdims=True)
        xc = self.X[self.elements] - jnp.mean(self.X[self.elements], axis=1, keepdims=True)
        r = jnp.stack([-xc[..., 1], xc[..., 0]], axis=-1)
        theta = jnp.sum(r * ue, axis=(1, 2)) / jnp.sum(r * r, axis=(1, 2))
        ue = (ue - theta[:, None, None] * r).reshape(ue.shape[0], -1)
        lam, mu = self.material.lame
        fe = jnp.einsum("eab,eb->ea", lam * self.K_lambda + mu * self.K_mu, ue)
        return jnp.zeros_like(u).at[self.elements].add(fe.reshape(self.elements.shape + (2,)))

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

    @eqx.filter_jit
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
    K_lambda = K_mu = None
    if isinstance(material, SmallStrain):
        K_lambda, K_mu = (jnp.asarray(k, dtype) for k in unit_stiffnesses(dNdX, dV))
    return Continuum2D(
        X=jnp.asarray(mesh.X, dtype),
        elements=jnp.asarray(mesh.elements, jnp.int32),
        dNdX=jnp.asarray(dNdX, dtype),
        dV=jnp.asarray(dV, dtype),
        Nq=jnp.asarray(Nq, dtype),
        material=material,
        element=el,
        K_lambda=K_lambda,
        K_mu=K_mu,
    )


def unit_stiffnesses(dNdX: np.ndarray, dV: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Small-strain element stiffnesses per unit Lame constant (host side, float64).

    ``dNdX`` (n_el, n_q, n_en, 2), ``dV`` (n_el, n_q). With ``d_q = dtr(eps)/du_e`` and
    ``g_q,ij = deps_ij/du_e`` (vectors of the 2 n_en element dofs, node by node):
    ``K_lambda = sum_q dV_q d_q d_q^T`` and ``K_mu = 2 sum_q dV_q sum_ij g_q,ij g_q,ij^T``, the
    Hessians of ``tr(eps)^2/2`` and ``eps:eps`` integrated over the element. Returns both,
    (n_el, 2 n_en, 2 n_en).
    """
    n_el, n_q, n_en, _ = dNdX.shape
    eye = np.eye(2)
    # g[e, q, i, j, a, k] = d eps_ij / d u_ak = (delta_ki dN_aj + delta_kj dN_ai) / 2
    g = 0.5 * (np.einsum("ki,eqaj->eqijak", eye, dNdX) + np.einsum("kj,eqai->eqijak", eye, dNdX))
    g = g.reshape(n_el, n_q, 2, 2, 2 * n_en)
    d = g[:, :, 0, 0] + g[:, :, 1, 1]  # d tr(eps) / du, (n_el, n_q, 2 n_en)
    K_lambda = np.einsum("eq,eqa,eqb->eab", dV, d, d)
    K_mu = 2.0 * np.einsum("eq,eqija,eqijb->eab", dV, g, g)
    # symmetric in exact arithmetic; made exactly symmetric (einsum's rounding is not)
    return tuple(0.5 * (K + np.swapaxes(K, 1, 2)) for K in (K_lambda, K_mu))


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
