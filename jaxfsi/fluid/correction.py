"""Kernel-gradient renormalisation near boundaries (a typed option of the model).

The pair sums estimate a gradient through the tensor
``B_i = sum_j omega_j grad_i W_ij (x) (x_j - x_i)`` (d x d, symmetric since
``grad_i W_ij = G_ij (x_j - x_i)``), which is ``I`` on a full lattice (``grad W`` divided by
``beta``) but about ``1/2`` in the directions a wall or a free surface truncates. Walls
supply only *normal* forces, so next to a side wall the hydrostatic gradient *along* the wall
is halved and a still fluid slides down it (measured: 0.1 m/s in a 0.3 m tank).

- :class:`NoCorrection` (default): the conservative pair forces of physics.md §2 (exact
  momentum and energy exchange between particles; right for 1-D, where walls have no
  tangent).
- :class:`WallTangentRenormalisation` (2-D scenes) and :class:`KernelRenormalisation`
  (every direction, for comparison): a matrix ``C_i`` multiplies the gradient part of the
  momentum rate, ``sum_j omega_j 2 (p_E - p_i) grad W`` (with the mass-flux part), and the
  MUSCL gradients; the ``2 p_i d_i`` part, which carries the zero-pressure free surface and
  cancels against the walls, is kept as it is. The price: pair forces are not antisymmetric
  where ``C_i != I`` (particles within ``2h`` of a wall), so momentum and energy are
  exchanged only approximately there (docs/theory.md §1.8).
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from .walls import RANK_TOLERANCE


class AbstractCorrection(eqx.Module):
    needs_tensor: eqx.AbstractClassVar[bool]  # needs B_i
    everywhere: eqx.AbstractClassVar[bool]  # acts away from walls too (else on the wall rows only)

    @abc.abstractmethod
    def matrix(self, b: Array, wall_m: Array | None) -> Array | None:
        """``C_i`` (M, d, d) from ``B_i`` (M, d, d) and the wall tensor
        ``M_i = sum_k s_k W_ik n_k n_k^T`` (M, d, d) of the same particles (the wall rows),
        or ``None`` for the identity."""


class NoCorrection(AbstractCorrection):
    needs_tensor: ClassVar[bool] = False
    everywhere: ClassVar[bool] = False

    def matrix(self, b, wall_m):
        return None


def _eigen_2x2(a, b, c):
    """Eigenvalues ``mu1 >= mu2`` of the symmetric ``[[a, b], [b, c]]`` and the projector
    ``(p00, p01, p11)`` on the leading direction (half the identity if isotropic)."""
    mean, dif = 0.5 * (a + c), 0.5 * (a - c)
    rad2 = dif * dif + b * b
    rad = jnp.sqrt(jnp.where(rad2 > 0.0, rad2, 1.0)) * (rad2 > 0.0)
    mu1, mu2 = mean + rad, mean - rad
    iso = rad <= 1e-6 * jnp.abs(mean)
    sg = jnp.where(iso, 1.0, 2.0 * rad)
    p00 = jnp.where(iso, 0.5, (a - mu2) / sg)
    p01 = jnp.where(iso, 0.0, b / sg)
    p11 = jnp.where(iso, 0.5, (c - mu2) / sg)
    return mu1, mu2, (p00, p01, p11), iso


def _stack2(m00, m01, m11):
    return jnp.stack([jnp.stack([m00, m01], -1), jnp.stack([m01, m11], -1)], -2)


class _FlooredInverse(AbstractCorrection):
    """``C_i = B_i^{-1}`` with the eigenvalues of ``B_i`` clipped below at ``min_eigenvalue``
    (where it acts: the concrete class's ``everywhere``)."""

    min_eigenvalue: float = 0.3
    needs_tensor: ClassVar[bool] = True

    def __check_init__(self):
        if not 0.0 < self.min_eigenvalue <= 1.0:
            raise ValueError(f"min_eigenvalue must be in (0, 1] (got {self.min_eigenvalue})")

    def matrix(self, b, wall_m):
        return renormalisation(b, self.min_eigenvalue)


class KernelRenormalisation(_FlooredInverse):
    """``C_i = B_i^{-1}`` in every direction, eigenvalues of ``B_i`` clipped below at
    ``min_eigenvalue`` (walls *and* free surface; kept for comparison: it also shifts the
    free surface's pressure by about ``rho g dx/2`` and lets the fluid hang on side walls)."""

    everywhere: ClassVar[bool] = True


class WallRowsRenormalisation(_FlooredInverse):
    """``C_i = B_i^{-1}`` (eigenvalues floored at ``min_eigenvalue``) next to walls, the
    identity away from them (for the MUSCL slopes: exact for linear fields next to walls,
    the raw SPH gradients at a free surface away from them). The rates blend it in by how
    much wall a particle sees (:func:`jaxfsi.fluid.rates.wall_presence`)."""

    everywhere: ClassVar[bool] = False


def renormalisation(b: Array, min_eigenvalue) -> Array:
    """``B_i^{-1}`` (M, d, d) of ``B_i`` (M, d, d) with the eigenvalues floored at ``min_eigenvalue``."""
    if b.shape[-1] == 1:
        return 1.0 / jnp.maximum(b, min_eigenvalue)
    mu1, mu2, (p00, p01, p11), iso = _eigen_2x2(b[:, 0, 0], 0.5 * (b[:, 0, 1] + b[:, 1, 0]), b[:, 1, 1])
    f1, f2 = 1.0 / jnp.maximum(mu1, min_eigenvalue), 1.0 / jnp.maximum(mu2, min_eigenvalue)
    f2 = jnp.where(iso, f1, f2)
    return _stack2(f1 * p00 + f2 * (1.0 - p00), (f1 - f2) * p01, f1 * p11 + f2 * (1.0 - p11))


class WallTangentRenormalisation(AbstractCorrection):
    """Renormalise only *along* the walls a particle sees (default of the 2-D scenes).

    With ``t`` the direction the wall tensor ``M_i`` lacks (the wall's tangent; none at a
    corner, where ``M_i`` is regular, nor away from walls, where ``M_i = 0``),
    ``C_i = I + (1/max(t.B_i.t, min_eigenvalue) - 1) t t^T``. Normal to a wall the wall's
    own pressure acts, and at a free surface nothing changes, so the hydrostatic force next
    to a side wall is exact while the fluid still rests on the bottom (not on the sides).
    """

    min_eigenvalue: float = 0.3
    needs_tensor: ClassVar[bool] = True
    everywhere: ClassVar[bool] = False

    def __check_init__(self):
        if not 0.0 < self.min_eigenvalue <= 1.0:
            raise ValueError(f"min_eigenvalue must be in (0, 1] (got {self.min_eigenvalue})")

    def matrix(self, b, wall_m):
        if b.shape[-1] == 1:
            return None  # a 1-D wall has no tangent
        mu1, mu2, (p00, p01, p11), _ = _eigen_2x2(wall_m[:, 0, 0], wall_m[:, 0, 1], wall_m[:, 1, 1])
        # weight of the tangent direction: 1 next to one flat wall, -> 0 at a corner, 0 if no wall
        tol = RANK_TOLERANCE * mu1
        den = mu2 * mu2 + tol * tol  # may underflow to 0 (a wall at the edge of the support)
        absent = jnp.where(den > 0.0, (tol * tol) / jnp.where(den > 0.0, den, 1.0), 0.0)
        t00, t01, t11 = 1.0 - p00, -p01, 1.0 - p11  # projector on the tangent
        bt = t00 * b[:, 0, 0] + 2.0 * t01 * 0.5 * (b[:, 0, 1] + b[:, 1, 0]) + t11 * b[:, 1, 1]
        k = absent * (1.0 / jnp.maximum(bt, self.min_eigenvalue) - 1.0)
        return _stack2(1.0 + k * t00, k * t01, 1.0 + k * t11)


def apply(c: Array | None, v: Array) -> Array:
    """``C_i v_i`` for ``v`` (N, d) (identity if ``c`` is None)."""
    if c is None:
        return v
    d = v.shape[1]
    return jnp.stack([sum(c[:, a, b] * v[:, b] for b in range(d)) for a in range(d)], axis=1)
