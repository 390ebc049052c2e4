"""Interface operators between FE nodes and wall facets (physics.md §1).

``B`` maps nodal vectors (velocities or displacements) to facet normal components,
``(B v)_k = n_k . sum_a N_a(x_k) v_{node(k, a)}`` with the facet's shape-function weights
``N_a``; the nodal force of the interface pressure is ``f_ext,f = L_p Lambda`` with
``L_p = B^T S``. This duality makes the interface power the same number on both sides,
``Lambda^T S B v``.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array
from jax.scipy.linalg import lu_factor, lu_solve

from ..fluid.state import WallFacets
from ..profiling import part


class InterfaceMap(eqx.Module):
    """Interface facets on the solid's wet boundary (``K`` facets, ``n_fn`` nodes each).

    ``normals`` point out of the fluid, into the solid. ``S`` is the facet area in m^2
    (1-D: the bar's section; 2-D: length x unit depth); ``s_fluid`` the measure the fluid
    sums use (1 in 1-D, where the fluid is per unit section).
    """

    nodes: Array  # (K, n_fn) int32
    weights: Array  # (K, n_fn) shape-function values at the facet centre
    normals: Array  # (K, d)
    S: Array  # (K,) m^2
    s_fluid: Array  # (K,)

    @property
    def count(self) -> int:
        return self.nodes.shape[0]

    def B(self, v: Array) -> Array:
        """Facet normal components (K,) of the nodal field ``v`` (n_nodes, d)."""
        at_centre = jnp.einsum("ka,kad->kd", self.weights, v[self.nodes])
        return jnp.sum(at_centre * self.normals, axis=-1)

    def Lp(self, lam: Array, n_nodes: int) -> Array:
        """Nodal forces (n_nodes, d), N, of the facet pressures ``lam`` (K,), Pa: ``B^T S lam``."""
        f = (self.S * lam)[:, None, None] * self.weights[:, :, None] * self.normals[:, None, :]
        d = self.normals.shape[1]
        return jnp.zeros((n_nodes, d), dtype=f.dtype).at[self.nodes].add(f)

    def load(self, free: Array, mass: Array) -> InterfaceLoad:
        """The :class:`InterfaceLoad` of these facets on a solid with the free-dof mask
        ``free`` (n_nodes, d) and the lumped mass ``mass`` (n_nodes, 1 or d), kg."""
        per_pa = (self.S[:, None, None] * self.weights[:, :, None]) * self.normals[:, None, :]  # (K, n_fn, d)
        phi = per_pa * (free / mass)[self.nodes]
        resultant = (self.S * jnp.sum(self.weights, axis=1))[:, None] * self.normals
        return InterfaceLoad(nodes=self.nodes, phi=phi, resultant=resultant)

    def facets(self, X: Array, u: Array) -> WallFacets:
        """Wall facets for the fluid in the configuration ``X + u`` (1-D: frozen normals)."""
        x = jnp.einsum("ka,kad->kd", self.weights, (X + u)[self.nodes])
        return WallFacets(x=x, n=self.normals, s=self.s_fluid)

    def condensed(self, response, n_nodes: int) -> Array:
        """Matrix ``C[k, l] = B(response(L_p e_l))_k`` (K, K) of a linear map ``response`` from
        nodal forces (n_nodes, d) to nodal velocities (the solid's condensed interface operator)."""

        def column(e_l):
            return self.B(response(self.Lp(e_l, n_nodes)))

        return jax.vmap(column, out_axes=1)(jnp.eye(self.count, dtype=self.S.dtype))


@part("multiplier")
def solve_multiplier(K: Array, g: Array, v_free: Array, C: Array) -> Array:
    """Interface pressure from fluid relation, solid relation and velocity continuity.

    Fluid ``K v_fb + Lambda = g`` (seed eq. 3), solid ``B v = v_free + C Lambda`` (eq. 9),
    continuity ``B v = v_fb`` (eq. 13) give ``(I + diag(K) C) Lambda = g - K v_free``, solved
    by LU (K x K; one facet: a division, no LAPACK call). Shapes: ``K, g, v_free`` (K,), ``C``
    (K, K). For many solves with the same ``K`` and ``C``, factorise once with
    :func:`multiplier_solve`.
    """
    return multiplier_solve(K, C)(g, v_free)


class MultiplierSolve(eqx.Module):
    """:func:`solve_multiplier` for a ``K`` and ``C`` that stay fixed over many solves (GC's
    micro-steps within one macro step): ``I + diag(K) C`` is LU-factorised once, and each
    solve is two triangular solves. ``K`` (K,), ``lu`` and ``piv`` from
    ``jax.scipy.linalg.lu_factor`` (one facet: ``lu`` is the 1 x 1 matrix itself)."""

    K: Array
    lu: Array
    piv: Array | None

    @part("multiplier")
    def __call__(self, g: Array, v_free: Array) -> Array:
        """``Lambda`` (K,), Pa, for the fluid relation's ``g`` (K,) and the solid's ``v_free`` (K,)."""
        rhs = g - self.K * v_free
        if self.piv is None:
            return rhs / self.lu[0]
        return lu_solve((self.lu, self.piv), rhs)


@part("multiplier")
def multiplier_solve(K: Array, C: Array) -> MultiplierSolve:
    """Factorise ``I + diag(K) C`` (K x K) once for repeated :func:`solve_multiplier` solves."""
    A = jnp.eye(K.shape[0], dtype=C.dtype) + K[:, None] * C
    if K.shape[0] == 1:
        return MultiplierSolve(K=K, lu=A, piv=None)
    lu, piv = lu_factor(A)
    return MultiplierSolve(K=K, lu=lu, piv=piv)


class InterfaceLoad(eqx.Module):
    """The interface pressure's action on the solid's accelerations, for a fixed interface:
    ``M^-1 L_p Lambda`` on the free dofs, kept at the facets' own nodes instead of as a nodal
    array (a micro-step then adds ``K x n_fn`` terms to ``a`` instead of building the load
    over every node, masking it and dividing by the mass).

    ``nodes`` (K, n_fn); ``phi`` (K, n_fn, d), m/s^2 per Pa: ``free M^-1 S_k N_a(x_k) n_k`` at
    node ``a`` of facet ``k``; ``resultant`` (K, d), N per Pa: the sum over the nodes of
    ``L_p e_k``, i.e. ``S_k (sum_a N_a(x_k)) n_k``.
    """

    nodes: Array
    phi: Array
    resultant: Array

    def accel(self, a: Array, lam: Array) -> Array:
        """``a + free M^-1 L_p lam`` (n_nodes, d) for the facet pressures ``lam`` (K,), Pa."""
        return a.at[self.nodes].add(lam[:, None, None] * self.phi)

    def force(self, lam: Array) -> Array:
        """The resultant ``sum_nodes L_p lam`` (d,), N (clamped nodes included)."""
        return lam @ self.resultant
