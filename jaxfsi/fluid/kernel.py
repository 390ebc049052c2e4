"""Smoothing kernels (Wendland C2) and the lattice gradient factor.

The kernel is written for one distance ``r`` (any shape, broadcast) and one smoothing
length ``h``; the support is ``2h`` (``q = r/h`` in ``[0, 2]``).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array


class WendlandC2(eqx.Module):
    """Wendland C2 kernel in ``dim`` = 1 or 2 dimensions, support ``2h``.

    1-D: ``W = 5/(8h) (1 - q/2)^3 (1.5 q + 1)``; 2-D: ``W = 7/(4 pi h^2) (1 - q/2)^4 (2q + 1)``.
    Units: ``W`` in m^-dim, ``dW/dr`` in m^-(dim+1).
    """

    dim: int = eqx.field(static=True)

    def __check_init__(self):
        if self.dim not in (1, 2):
            raise ValueError(f"kernel dim must be 1 or 2 (got {self.dim})")

    @property
    def support(self) -> float:
        """Support radius in units of ``h``."""
        return 2.0

    def _sigma(self, h):
        return 5.0 / (8.0 * h) if self.dim == 1 else 7.0 / (4.0 * math.pi * h * h)

    def w(self, r: Array, h) -> Array:
        """Kernel value ``W(r, h)``."""
        q = r * (1.0 / h)  # one scalar division, not one per element
        t = jnp.maximum(1.0 - 0.5 * q, 0.0)
        if self.dim == 1:
            return self._sigma(h) * t**3 * (1.5 * q + 1.0)
        return self._sigma(h) * t**4 * (2.0 * q + 1.0)

    def dw(self, r: Array, h) -> Array:
        """Radial derivative ``dW/dr`` (<= 0), finite and zero at ``r = 0``."""
        q = r * (1.0 / h)
        t = jnp.maximum(1.0 - 0.5 * q, 0.0)
        if self.dim == 1:
            return self._sigma(h) / h * (-3.0 * q * t**2)
        return self._sigma(h) / h * (-5.0 * q * t**3)

    def g(self, r: Array, h) -> Array:
        """``G(r) = -(dW/dr)/r >= 0`` (m^-(dim+2)), finite at ``r = 0``, zero beyond ``2h``.

        ``grad_i W_ij = G(r_ij) (x_j - x_i)``: the pair passes need no division by ``r``.
        """
        t = jnp.maximum(1.0 - r * (0.5 / h), 0.0)
        if self.dim == 1:
            return self._sigma(h) / (h * h) * (3.0 * t**2)
        return self._sigma(h) / (h * h) * (5.0 * t**3)


def lattice_beta(kernel: WendlandC2, h_over_dx: float) -> float:
    """Lattice gradient factor ``beta`` of a full, regular lattice of spacing ``dx``.

    ``beta I = sum_j omega_j (x_j - x_i) (x) grad_i W_ij`` (-> I in the continuum limit), with
    ``grad_i W_ij = dW/dr (x_i - x_j)/r``. On a lattice it is not 1 (0.9877 at ``h = 1.5 dx``
    in 1-D): waves then run at ``beta c0``. Dividing every ``grad W`` by ``beta`` (a constant,
    so antisymmetry and conservation are kept) removes that error. Summed on the host
    (NumPy) from the kernel's derivative evaluated by JAX, which is float64 only where
    ``jax_enable_x64`` is on: cached per kernel, ratio and precision (a kernel is hashable:
    its dimension), so a value computed while float64 was off is not reused once it is on.
    """
    return _lattice_beta(kernel, float(h_over_dx), bool(jax.config.jax_enable_x64))


@functools.lru_cache(maxsize=64)
def _lattice_beta(kernel: WendlandC2, h_over_dx: float, x64: bool) -> float:
    dx = 1.0
    h = h_over_dx * dx
    n = int(math.ceil(2.0 * h_over_dx)) + 1
    k = np.arange(-n, n + 1, dtype=np.float64)
    if kernel.dim == 1:
        rel = k[:, None] * dx  # x_j - x_i
    else:
        kx, ky = np.meshgrid(k, k, indexing="ij")
        rel = np.stack([kx.ravel(), ky.ravel()], axis=1) * dx
    r = np.linalg.norm(rel, axis=1)
    keep = r > 0
    rel, r = rel[keep], r[keep]
    # one compiled program, not a dozen eager ops (each its own compile: 0.3 s of a cold run)
    dwdr = np.asarray(jax.jit(kernel.dw)(jnp.asarray(r), h), dtype=np.float64)
    grad_i = dwdr[:, None] * (-rel) / r[:, None]  # grad_i W_ij, (x_i - x_j) = -rel
    omega = dx**kernel.dim
    tensor = omega * np.einsum("pa,pb->ab", rel, grad_i)
    return float(np.trace(tensor) / kernel.dim)
