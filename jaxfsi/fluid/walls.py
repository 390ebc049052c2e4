"""Wall facets in the fluid: wall weights, the fluid's facet relation (seed eqs. 1-3).

For particle ``i`` and facet ``k`` with wall weight ``w_ik`` (``W_ik`` in the seed):

    p_E,ik = p_i - rho_i c_i (v_fb,k - v_i . n_k)                    (seed eq. 2)
    p_k    = sum_i 2 omega_i w_ik p_E,ik                              (seed eq. 1)
    K_fc,k v_fb,k + p_k = g_f,k,  K_fc,k = sum_i 2 omega_i rho_i c_i w_ik,
                                  g_f,k  = sum_i 2 omega_i (p_i + rho_i c_i v_i . n_k) w_ik   (eq. 3)

Wall weights (a typed option of the model):

- :class:`KernelWallWeight`: the seed's ``w_ik = W(|x_i - x_k|)``. The wall identity
  ``sum_j omega_j grad_i W_ij + sum_k s_k w_ik n_k = 0`` then holds only to ~2 % on a
  lattice and ``2p`` times the residual accelerates a still fluid.
- :class:`LatticeWallWeight` (default): ``w_ik = max(0, -n_k . d_i) W_ik / sum_k' s_k' W_ik'``
  with the particle's kernel deficit ``d_i = sum_j omega_j grad_i W_ij``. For a particle that
  sees one wall (or several parallel facets) the identity is exact, so a still fluid stays
  still; the deficit is shared among a particle's facets in proportion to ``s_k W_ik``.
  ``docs/theory.md`` derives it.

The facet arrays are dense ``(N, K)``: right for the few facets of 1-D scenes.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from .kernel import WendlandC2
from .state import WallFacets
from .vec import dot, norm


def facet_distance(x: Array, facets: WallFacets) -> Array:
    """Distance (m) of each particle to each facet centre, shape (N, K), NaN-safe."""
    return norm(x[:, None, :] - facets.x[None, :, :])


class AbstractWallWeight(eqx.Module):
    @abc.abstractmethod
    def __call__(self, kernel: WendlandC2, h, r: Array, facets: WallFacets, deficit: Array) -> Array:
        """Wall weights ``w_ik`` (m^-d), shape (N, K)."""


class KernelWallWeight(AbstractWallWeight):
    """The seed's wall weight ``W(|x_i - x_k|, h)``."""

    def __call__(self, kernel, h, r, facets, deficit):
        return kernel.w(r, h)


class LatticeWallWeight(AbstractWallWeight):
    """Lattice-consistent wall weight built from the particle's kernel deficit."""

    def __call__(self, kernel, h, r, facets, deficit):
        wk = kernel.w(r, h)  # (N, K)
        total = jnp.sum(wk * facets.s[None, :], axis=1, keepdims=True)
        share = wk / jnp.where(total > 0.0, total, 1.0)
        normal_deficit = -dot(deficit[:, None, :], facets.n[None, :, :])
        return jnp.maximum(normal_deficit, 0.0) * share


class WallRelation(eqx.Module):
    """The fluid's facet relation ``K v_fb + p = g`` (seed eq. 3) and the weights behind it."""

    w: Array  # (N, K) wall weights
    K: Array  # (K,) Pa s/m
    g: Array  # (K,) Pa

    def pressure(self, v_fb: Array) -> Array:
        """Facet pressure (Pa) for facet normal velocities ``v_fb`` (m/s), shape (K,)."""
        return self.g - self.K * v_fb

    def velocity(self, p: Array) -> Array:
        """Facet normal velocity (m/s) at which the facet pressure is ``p`` (Pa)."""
        return (self.g - p) / self.K


def wall_relation(w: Array, omega: Array, p: Array, z: Array, v: Array, facets: WallFacets) -> WallRelation:
    """Assemble ``K_fc`` and ``g_f`` (seed eq. 3) from the particle fields.

    Shapes: ``w`` (N, K), ``omega, p, z`` (N,), ``v`` (N, d).
    """
    u_n = dot(v[:, None, :], facets.n[None, :, :])  # (N, K): v_i . n_k
    two_w = 2.0 * omega[:, None] * w
    k_fc = jnp.sum(two_w * z[:, None], axis=0)
    g_f = jnp.sum(two_w * (p[:, None] + z[:, None] * u_n), axis=0)
    return WallRelation(w=w, K=k_fc, g=g_f)
