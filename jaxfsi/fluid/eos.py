"""Barotropic equations of state ``p(rho)``, their sound speed and internal energy.

Parameters are array leaves (differentiable). Pressure is compression-positive (Pa).
The specific internal energy ``e(rho)`` (J/kg) satisfies ``de/drho = p/rho^2`` and is zero
in the state of zero pressure, so the stored energy of a compressed fluid is positive.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jax import Array


class AbstractEOS(eqx.Module):
    """Barotropic EOS interface."""

    rho0: Array | float  # reference density, kg/m^3
    c0: Array | float  # reference sound speed, m/s

    @abc.abstractmethod
    def pressure(self, rho: Array) -> Array:
        """Pressure (Pa) at density ``rho`` (kg/m^3)."""

    @abc.abstractmethod
    def sound_speed(self, rho: Array) -> Array:
        """Sound speed (m/s) at density ``rho``."""

    @abc.abstractmethod
    def density(self, p: Array) -> Array:
        """Inverse of :meth:`pressure`."""

    @abc.abstractmethod
    def internal_energy(self, rho: Array) -> Array:
        """Specific internal energy (J/kg), zero at ``p = 0``."""

    @abc.abstractmethod
    def hydrostatic_pressure(self, g, depth: Array) -> Array:
        """Pressure (Pa) at ``depth`` (m) below a free surface (``p = 0``) of this fluid at
        rest under gravity ``g`` (m/s^2): the solution of ``dp/dz = rho(p) g``, i.e.
        ``int_0^p dp'/rho(p') = g z`` (not ``rho0 g z``, which is off by about
        ``g z/(2 c0^2)`` relative and sets a still fluid moving)."""


class LinearEOS(AbstractEOS):
    """``p = p_ref + c0^2 (rho - rho0)``: constant sound speed (exact-solution comparisons).

    ``p_ref`` is the pressure at the reference density ``rho0``; the zero-pressure density is
    ``rho* = rho0 - p_ref/c0^2`` and ``e = c0^2 [ln(rho/rho*) + rho*/rho - 1]``.
    """

    p_ref: Array | float = 0.0  # Pa

    def pressure(self, rho):
        return self.p_ref + self.c0**2 * (rho - self.rho0)

    def sound_speed(self, rho):
        return jnp.broadcast_to(jnp.asarray(self.c0, dtype=jnp.result_type(rho)), jnp.shape(rho))

    def density(self, p):
        return self.rho0 + (p - self.p_ref) / self.c0**2

    def internal_energy(self, rho):
        rho_star = self.rho0 - self.p_ref / self.c0**2
        x = (rho - rho_star) / rho  # = 1 - rho*/rho
        return self.c0**2 * (-jnp.log1p(-x) - x)

    def hydrostatic_pressure(self, g, depth):
        rho_star = self.rho0 - self.p_ref / self.c0**2
        return self.c0**2 * rho_star * jnp.expm1(g * depth / self.c0**2)


class TaitEOS(AbstractEOS):
    """Tait: ``p = B [(rho/rho0)^gamma - 1]``, ``B = rho0 c0^2/gamma``, ``c = c0 (rho/rho0)^((gamma-1)/2)``."""

    gamma: Array | float = 7.0

    def _b(self):
        return self.rho0 * self.c0**2 / self.gamma

    def pressure(self, rho):
        return self._b() * ((rho / self.rho0) ** self.gamma - 1.0)

    def sound_speed(self, rho):
        return self.c0 * (rho / self.rho0) ** (0.5 * (self.gamma - 1.0))

    def density(self, p):
        return self.rho0 * (1.0 + p / self._b()) ** (1.0 / self.gamma)

    def internal_energy(self, rho):
        b = self._b()
        return b / (self.rho0 * (self.gamma - 1.0)) * ((rho / self.rho0) ** (self.gamma - 1.0) - 1.0) + b * (
            1.0 / rho - 1.0 / self.rho0
        )

    def hydrostatic_pressure(self, g, depth):
        # int_0^p dp'/rho = (B/rho0) gamma/(gamma-1) [(1 + p/B)^((gamma-1)/gamma) - 1] = g z
        b, k = self._b(), (self.gamma - 1.0) / self.gamma
        return b * ((1.0 + k * self.rho0 * g * depth / b) ** (1.0 / k) - 1.0)
