"""The SPH-ALE fluid model: its physical parameters (array leaves) and its numerical options
(typed fields). Changing the *type* of an option recompiles; changing a leaf does not.
"""

from __future__ import annotations

import equinox as eqx
from jax import Array

from .correction import AbstractCorrection, NoCorrection
from .eos import AbstractEOS
from .kernel import WendlandC2
from .reconstruction import MUSCL, AbstractReconstruction
from .wall_state import AbstractWallState, ParticleWallState
from .walls import AbstractWallWeight, LatticeWallWeight


class SPHALE(eqx.Module):
    """Vila's SPH-ALE in the Lagrangian frame (``v0 = v``), inviscid, weakly compressible.

    Attributes:
        eos: equation of state (``rho0``, ``c0`` ... are differentiable leaves).
        kernel: smoothing kernel (its ``dim`` is the space dimension).
        h: smoothing length, m.
        beta: lattice gradient factor; every ``grad W`` is divided by it (1 disables).
        gravity: body acceleration, shape (d,), m/s^2.
        reconstruction: :class:`FirstOrder` or :class:`MUSCL`.
        wall_weight: :class:`LatticeWallWeight` (default) or :class:`KernelWallWeight`.
        mass_flux: keep the Riemann solver's mass flux ``rho_E (u_E - u_bar)`` (default True).
        correction: :class:`NoCorrection` (default, conservative) or
            :class:`KernelRenormalisation` (exact hydrostatics next to walls, 2-D scenes).
        wall_state: the particle's left state in the wall Riemann problem:
            :class:`ParticleWallState` (default, the seed's ``p_i``) or
            :class:`HydrostaticWallState` (2-D scenes: a still fluid rests on the walls).
    """

    eos: AbstractEOS
    kernel: WendlandC2
    h: Array | float
    beta: Array | float
    gravity: Array
    reconstruction: AbstractReconstruction = MUSCL()
    wall_weight: AbstractWallWeight = LatticeWallWeight()
    mass_flux: bool = eqx.field(static=True, default=True)
    correction: AbstractCorrection = NoCorrection()
    wall_state: AbstractWallState = ParticleWallState()

    @property
    def dim(self) -> int:
        return self.kernel.dim
