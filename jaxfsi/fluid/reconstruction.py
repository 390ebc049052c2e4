"""Face reconstruction for the pair Riemann problems: first order or MUSCL with a limiter.

The face is the pair midpoint. ``slope_i = grad(phi)_i . (x_j - x_i)`` is the SPH-gradient
extrapolation over the pair, ``delta = phi_j - phi_i`` the pair difference; the limited
half-slope is added on each side.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .correction import AbstractCorrection, NoCorrection


class AbstractLimiter(eqx.Module):
    @abc.abstractmethod
    def __call__(self, a, b):
        """Limited slope from two slope estimates of the same sign convention."""


class Minmod(AbstractLimiter):
    """``minmod(a, b)``: zero if the signs differ, else the smaller magnitude (most diffusive TVD)."""

    def __call__(self, a, b):
        return jnp.where(a * b > 0.0, jnp.sign(a) * jnp.minimum(jnp.abs(a), jnp.abs(b)), 0.0)


class VanLeer(AbstractLimiter):
    """Van Leer's harmonic mean ``2ab/(a+b)`` for ``ab > 0``, else zero."""

    def __call__(self, a, b):
        ab = a * b
        safe = jnp.where(ab > 0.0, a + b, 1.0)
        return jnp.where(ab > 0.0, 2.0 * ab / safe, 0.0)


class AbstractReconstruction(eqx.Module):
    needs_gradients: eqx.AbstractClassVar[bool]

    def slope_correction(self) -> AbstractCorrection:
        """The correction applied to the SPH gradients that give the slopes."""
        return NoCorrection()

    @abc.abstractmethod
    def faces(self, phi_i, slope_i, phi_j, slope_j):
        """Left and right face values ``(phi_L, phi_R)`` at the pair midpoint."""


class FirstOrder(AbstractReconstruction):
    """Piecewise constant: the particle values themselves (robust, most diffusive)."""

    needs_gradients: ClassVar[bool] = False

    def faces(self, phi_i, slope_i, phi_j, slope_j):
        return phi_i, phi_j


class MUSCL(AbstractReconstruction):
    """Piecewise linear from SPH gradients, limited against the pair difference.

    ``gradient_correction`` acts on the gradients that give the slopes. With
    :class:`~jaxfsi.fluid.correction.NoCorrection` they are the raw SPH gradients, truncated
    to about half next to a wall or a free surface, so a hydrostatic pressure gives faces
    with ``p_L != p_R`` there and the Riemann mass flux drains the bottom row into the rows
    above (docs/theory.md §1.11). :class:`~jaxfsi.fluid.correction.KernelRenormalisation`
    (``B_i^{-1}``, eigenvalues floored) makes the slopes exact for linear fields;
    :class:`~jaxfsi.fluid.correction.WallRowsRenormalisation` does so on the wall rows only.
    """

    limiter: AbstractLimiter = Minmod()
    gradient_correction: AbstractCorrection = NoCorrection()
    needs_gradients: ClassVar[bool] = True

    def slope_correction(self) -> AbstractCorrection:
        return self.gradient_correction

    def faces(self, phi_i, slope_i, phi_j, slope_j):
        delta = phi_j - phi_i
        return (
            phi_i + 0.5 * self.limiter(slope_i, delta),
            phi_j - 0.5 * self.limiter(slope_j, delta),
        )
