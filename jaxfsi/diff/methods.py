"""Optimisers for identification: typed options (no strings).

- :class:`GaussNewton`: Levenberg-Marquardt on the normalised residuals, the Jacobian by
  forward mode (one tangent per fitted parameter: memory independent of the run's length),
  iteratively re-weighted for robust losses. Few iterations; the default.
- :class:`LBFGS`: ``optax.lbfgs`` with its zoom line search on the loss, gradients by
  checkpointed reverse mode.
- :class:`Adam`: ``optax.adam`` on the loss (reverse mode); many cheap iterations.

All work on the unconstrained coordinates ``z`` of :class:`jaxfsi.diff.identify.FitParameter`
(log of the ratio to the first guess by default) and project onto the bounds after each step.
"""

from __future__ import annotations

import equinox as eqx


class AbstractMethod(eqx.Module):
    max_iterations: eqx.AbstractVar[int]

    def __check_init__(self):
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1 (got {self.max_iterations!r})")


class GaussNewton(AbstractMethod):
    """Levenberg-Marquardt. Stops when a step changes every ``z`` by less than ``xtol``
    or the loss by less than ``ftol`` (relative), or when no damped step lowers the loss.

    ``damping``: initial Marquardt parameter (relative to ``diag(J'J)``), divided by 10
    after an accepted step and multiplied by 10 after a rejected one.
    """

    max_iterations: int = 30
    damping: float = 1e-3
    xtol: float = 1e-6
    ftol: float = 1e-10
    max_rejections: int = 8

    def __check_init__(self):
        for name in ("damping", "xtol", "ftol"):
            v = getattr(self, name)
            if not (v >= 0 and v < float("inf")):
                raise ValueError(f"GaussNewton {name} must be finite and >= 0 (got {v!r})")


class LBFGS(AbstractMethod):
    """``optax.lbfgs`` (memory ``memory_size``); stops when ``|grad| < gtol``."""

    max_iterations: int = 30
    memory_size: int = 10
    gtol: float = 1e-9


class Adam(AbstractMethod):
    """``optax.adam`` with step ``learning_rate`` in ``z`` (log units by default)."""

    max_iterations: int = 200
    learning_rate: float = 0.05
    gtol: float = 1e-9

    def __check_init__(self):
        if not (self.learning_rate > 0):
            raise ValueError(f"Adam learning_rate must be > 0 (got {self.learning_rate!r})")
