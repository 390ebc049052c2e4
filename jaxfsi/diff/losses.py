"""Misfit of a predicted series against noisy observations: typed loss options.

Residuals are normalised by the noise level ``sigma`` (same units as the series),
``r_i = (y_pred(t_i) - y_obs,i) / sigma``, and a loss is ``mean_i rho(r_i)``. With the right
``sigma`` and a model that explains the data, least squares ends near ``1/2`` (each
``r_i^2`` is ``chi^2_1``-distributed): a final misfit far above it means the model does not
reach the data; far below, that ``sigma`` was overestimated.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import Array


class AbstractLoss(eqx.Module):
    """``rho(r)`` of a normalised residual and its IRLS weight ``rho'(r)/r``."""

    @abc.abstractmethod
    def rho(self, r: Array) -> Array:
        """Loss per residual (dimensionless), same shape as ``r``."""

    @abc.abstractmethod
    def weights(self, r: Array) -> Array:
        """``rho'(r)/r`` (Gauss-Newton with iteratively re-weighted least squares)."""

    def __call__(self, r: Array) -> Array:
        return jnp.mean(self.rho(r))


class LeastSquares(AbstractLoss):
    """``rho = r^2/2``: maximum likelihood for Gaussian noise of standard deviation sigma."""

    def rho(self, r):
        return 0.5 * r**2

    def weights(self, r):
        return jnp.ones_like(r)


class Huber(AbstractLoss):
    """Huber: quadratic for ``|r| <= delta``, linear beyond (outliers count less).
    ``delta`` in units of sigma; 1.345 keeps 95 % efficiency for Gaussian noise."""

    delta: float = 1.345

    def __check_init__(self):
        if not (self.delta > 0 and np.isfinite(self.delta)):
            raise ValueError(f"Huber delta must be finite and > 0 (got {self.delta!r})")

    def rho(self, r):
        a = jnp.abs(r)
        return jnp.where(a <= self.delta, 0.5 * r**2, self.delta * (a - 0.5 * self.delta))

    def weights(self, r):
        a = jnp.abs(r)
        return jnp.where(a <= self.delta, 1.0, self.delta / jnp.where(a > 0, a, 1.0))


def estimate_noise(y: np.ndarray) -> float:
    """Noise standard deviation of a finely sampled series, from its second differences.

    For white noise of deviation ``sigma``, ``y[i+1] - 2 y[i] + y[i-1]`` has deviation
    ``sqrt(6) sigma``; a smooth signal contributes little to it, and the median absolute
    value (x 1.4826, the Gaussian MAD factor) ignores the few samples at kinks.
    Needs at least 5 samples; returns 0 for noise-free data.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 1 or y.size < 5:
        raise ValueError(f"noise estimate needs a 1-D series of >= 5 samples (got shape {y.shape})")
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    return float(1.4826 * np.median(np.abs(d2)) / np.sqrt(6.0))
