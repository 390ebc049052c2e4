"""Hyperelastic materials in plane strain, written for one quadrature point.

Each material gives the stored-energy density ``psi(H)`` (J/m^3) of the displacement gradient
``H = du/dX`` (2, 2) at one point; the element, the mesh and ``f_int = dPsi/du`` follow by
``vmap`` and ``jax.grad`` (continuum.py). Plane strain: ``eps_zz = 0`` (``F_zz = 1``), so the
2-D formulas below with the 3-D Lame constants are exact (no ``E/(1-nu^2)`` substitution is
needed; it appears in beam theory only).

* :class:`SmallStrain` -- linear elastic, ``eps = sym(H)``,
  ``psi = lambda/2 tr(eps)^2 + mu eps:eps``.
* :class:`SaintVenantKirchhoff` -- total Lagrangian, Green strain ``E = (F^T F - I)/2``,
  ``psi = lambda/2 tr(E)^2 + mu E:E``, 2nd Piola-Kirchhoff ``S = lambda tr(E) I + 2 mu E``
  (physics.md §3). Frame invariant: a rigid rotation stores no energy.

``E`` (Pa), ``nu`` (-) and ``rho`` (kg/m^3) are array leaves (differentiable); concrete values
are checked at construction (``E > 0``, ``rho > 0``, ``-1 < nu < 0.5``).
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array


def check_range(name: str, value, low: float | None = None, high: float | None = None, *, open_low=True) -> None:
    """Raise ``ValueError`` naming ``name`` and its allowed range when a concrete ``value`` is
    outside it (tracers are not checked: the caller validated the concrete inputs)."""
    if isinstance(value, jax.core.Tracer):
        return
    v = jnp.asarray(value)
    if v.size != 1:
        raise ValueError(f"{name} must be a scalar (got shape {v.shape})")
    x = float(v)
    bad_low = low is not None and (x <= low if open_low else x < low)
    bad_high = high is not None and x >= high
    if not math.isfinite(x) or bad_low or bad_high:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ValueError(f"{name} must be in ({lo}, {hi}) (got {x:g})")


class Material(eqx.Module):
    """Isotropic elastic material: ``E`` Pa, ``nu`` (-), ``rho`` kg/m^3 (array leaves; a
    Python number becomes a weakly typed array, so the mesh's dtype decides the precision)."""

    E: Array = eqx.field(converter=jnp.asarray)
    nu: Array = eqx.field(converter=jnp.asarray)
    rho: Array = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        check_range("E", self.E, 0.0)
        check_range("nu", self.nu, -1.0, 0.5)
        check_range("rho", self.rho, 0.0)

    @property
    def lame(self) -> tuple[Array, Array]:
        """Lame constants ``(lambda, mu)``, Pa."""
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return lam, self.E / (2.0 * (1.0 + self.nu))

    @property
    def wave_speed(self) -> Array:
        """Plane-strain dilatational wave speed ``sqrt((lambda + 2 mu)/rho)``, m/s."""
        lam, mu = self.lame
        return jnp.sqrt((lam + 2.0 * mu) / self.rho)

    @abc.abstractmethod
    def energy_density(self, H: Array) -> Array:
        """Stored energy per unit reference volume ``psi(H)`` (J/m^3) at one point, ``H`` (2, 2)."""

    def first_piola(self, H: Array) -> Array:
        """First Piola-Kirchhoff stress ``P = dpsi/dH`` (2, 2), Pa, at one point."""
        return jax.grad(self.energy_density)(H)

    def first_piola_field(self, H: Array) -> Array:
        """``P = dpsi/dH`` (..., 2, 2), Pa, at every point of ``H`` (..., 2, 2) (the internal
        force's stress pass). By default :meth:`first_piola` mapped over the points; a
        material may give it in components (one fused elementwise pass, no 2 x 2 products)."""
        return jax.vmap(self.first_piola)(H.reshape(-1, 2, 2)).reshape(H.shape)

    @abc.abstractmethod
    def cauchy(self, H: Array) -> Array:
        """In-plane Cauchy stress (2, 2), Pa, at one point."""


def _isotropic(lam, mu, strain: Array) -> Array:
    tr = jnp.trace(strain)
    return 0.5 * lam * tr**2 + mu * jnp.sum(strain * strain)


class SmallStrain(Material):
    """Linear elastic, small strain: ``psi = lambda/2 tr(eps)^2 + mu eps:eps``, ``eps = sym(H)``."""

    def energy_density(self, H: Array) -> Array:
        lam, mu = self.lame
        return _isotropic(lam, mu, 0.5 * (H + H.T))

    def cauchy(self, H: Array) -> Array:
        """``sigma = lambda tr(eps) I + 2 mu eps`` (= ``dpsi/dH``)."""
        return self.first_piola(H)


class SaintVenantKirchhoff(Material):
    """Saint-Venant-Kirchhoff, total Lagrangian: ``psi = lambda/2 tr(E)^2 + mu E:E``."""

    def energy_density(self, H: Array) -> Array:
        lam, mu = self.lame
        return _isotropic(lam, mu, green_strain(H))

    def second_piola(self, H: Array) -> Array:
        """``S = lambda tr(E) I + 2 mu E`` (2, 2), Pa."""
        lam, mu = self.lame
        E = green_strain(H)
        return lam * jnp.trace(E) * jnp.eye(2, dtype=E.dtype) + 2.0 * mu * E

    def first_piola_field(self, H: Array) -> Array:
        """``P = F S`` (..., 2, 2) in components, ``F = I + H`` (equal to ``jax.grad`` of
        ``psi`` to rounding, tested; about 1.6-2.3x faster for the obstacle's force)."""
        lam, mu = self.lame
        f00, f01, f10, f11 = 1.0 + H[..., 0, 0], H[..., 0, 1], H[..., 1, 0], 1.0 + H[..., 1, 1]
        e00 = 0.5 * (f00 * f00 + f10 * f10 - 1.0)
        e11 = 0.5 * (f01 * f01 + f11 * f11 - 1.0)
        e01 = 0.5 * (f00 * f01 + f10 * f11)
        tr = e00 + e11
        s00, s11, s01 = lam * tr + 2.0 * mu * e00, lam * tr + 2.0 * mu * e11, 2.0 * mu * e01
        row0 = jnp.stack([f00 * s00 + f01 * s01, f00 * s01 + f01 * s11], axis=-1)
        row1 = jnp.stack([f10 * s00 + f11 * s01, f10 * s01 + f11 * s11], axis=-1)
        return jnp.stack([row0, row1], axis=-2)

    def cauchy(self, H: Array) -> Array:
        """``sigma = F S F^T / det F`` (in-plane part)."""
        F = jnp.eye(2, dtype=H.dtype) + H
        return F @ self.second_piola(H) @ F.T / jnp.linalg.det(F)


def green_strain(H: Array) -> Array:
    """Green-Lagrange strain ``(H + H^T + H^T H)/2`` (2, 2) of ``H = du/dX``."""
    return 0.5 * (H + H.T + H.T @ H)
