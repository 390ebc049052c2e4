"""The particle's state in the wall Riemann problem (a typed option of the model).

The wall Riemann problem of particle ``i`` and facet ``k`` (seed eq. 2) takes the
particle's pressure as its left state: ``p_E,ik = p_i - Z_i (v_fb,k - v_i . n_k)``. The
wall identity cancels the ``p_i`` part of the wall force against the pair sums' ``2 p_i d_i``
exactly, so a wall at rest gives a wall row *no* support beyond its pair forces, and those
see only the truncated gradient ``B_i grad p`` (about half of it across the first row). A
still fluid then finds its discrete equilibrium with a pressure kink at the bottom row of
about ``rho g dx``; the Riemann mass flux of that kink drains the bottom row into the rows
above and the water sinks into the bed (docs/theory.md §1.11).

- :class:`ParticleWallState` (seed, default): the left state is ``p_i``.
- :class:`HydrostaticWallState` (2-D scenes): the left state is ``p_i + q_ik`` with
  ``q_ik = mu_i . n_k`` and ``mu_i`` chosen so that the walls supply exactly the part of
  ``-omega_i grad p_i`` that the pair forces miss in the walls' normal directions:

      2 Wbar_i mu_i = (I - C_i B_i) grad~p_i,   Wbar_i = sum_k s_k w_ik n_k n_k^T,

  solved with the filtered pseudo-inverse of the wall weights (so a wall carries nothing
  along its tangent, which the near-wall correction ``C_i`` covers), and
  ``grad~p_i = B_i^{-1} grad p_i`` (eigenvalues floored at ``min_eigenvalue``) the
  renormalised pressure gradient. A linear pressure is then an exact discrete equilibrium
  of every wall row. The same ``p_E,ik`` gives the facet pressure ``p_k``, so the force on
  the wall equals the force on the fluid: momentum is exchanged exactly.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from .correction import apply, renormalisation
from .vec import computed_once, slot_sum
from .walls import SlotGeometry, filtered_solve

#: relative eigenvalue of the wall weights' tensor below which a direction gets no support:
#: far below the correction's filter (``RANK_TOLERANCE``), since the tangent share the
#: correction leaves (``1 - a_i``) must be carried in full by the wall that is fading in
WALL_STATE_TOLERANCE = 1e-6


class AbstractWallState(eqx.Module):
    needs_tensor: eqx.AbstractClassVar[bool]  # needs B_i of the wall rows

    @abc.abstractmethod
    def offset(self, b: Array | None, c: Array | None, grad_p: Array, geom: SlotGeometry, w: Array) -> Array | None:
        """The pressure ``q_ik`` (S_w, R), Pa, added to the left state of each slot's wall
        Riemann problem, or ``None`` for none. ``b``, ``c``: ``B_i`` and the near-wall
        correction ``C_i`` of the wall rows (R, d, d) (``c`` None: identity); ``grad_p``:
        the raw SPH pressure gradient of the wall rows (R, d), Pa/m; ``w``: wall weights
        (S_w, R), m^-d."""


class ParticleWallState(AbstractWallState):
    """The seed's left state: the particle's own pressure."""

    needs_tensor: ClassVar[bool] = False

    def offset(self, b, c, grad_p, geom, w):
        return None


class HydrostaticWallState(AbstractWallState):
    """The left state that makes a linear pressure an exact equilibrium of the wall rows
    (module doc). ``min_eigenvalue`` floors ``B_i`` where the gradient is renormalised."""

    min_eigenvalue: float = 0.3
    needs_tensor: ClassVar[bool] = True

    def __check_init__(self):
        if not 0.0 < self.min_eigenvalue <= 1.0:
            raise ValueError(f"min_eigenvalue must be in (0, 1] (got {self.min_eigenvalue})")

    def offset(self, b, c, grad_p, geom, w):
        d = grad_p.shape[1]
        grad_true = apply(renormalisation(b, self.min_eigenvalue), grad_p)  # B^-1 grad p (R, d)
        cb = b if c is None else jnp.einsum("rab,rbc->rac", c, b)
        missing = grad_true - jnp.einsum("rab,rb->ra", cb, grad_true)  # (I - C B) grad~p
        sw = geom.s * w
        wbar = computed_once([[slot_sum(sw * geom.n[a] * geom.n[e]) for e in range(d)] for a in range(d)], geom.one)
        missing = computed_once(missing, geom.one)
        mu = computed_once(
            filtered_solve(wbar, [0.5 * missing[:, a] for a in range(d)], WALL_STATE_TOLERANCE), geom.one
        )
        return computed_once(sum(mu[a][None, :] * geom.n[a] for a in range(d)), geom.one)
