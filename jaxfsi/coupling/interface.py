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

from ..fluid.state import WallFacets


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


def solve_multiplier(K: Array, g: Array, v_free: Array, C: Array) -> Array:
    """Interface pressure from fluid relation, solid relation and velocity continuity.

    Fluid ``K v_fb + Lambda = g`` (seed eq. 3), solid ``B v = v_free + C Lambda`` (eq. 9),
    continuity ``B v = v_fb`` (eq. 13) give ``(I + diag(K) C) Lambda = g - K v_free``,
    solved with ``jnp.linalg.solve`` (K x K). Shapes: ``K, g, v_free`` (K,), ``C`` (K, K).
    """
    A = jnp.eye(K.shape[0], dtype=C.dtype) + K[:, None] * C
    rhs = g - K * v_free
    if K.shape[0] == 1:  # one facet (1-D): the same solve without a LAPACK call per micro-step
        return rhs / A[0]
    return jnp.linalg.solve(A, rhs)
