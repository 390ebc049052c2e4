"""Errors of the host loops (shared by the coupled and the fluid-only runs)."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """A run stopped: NaN or blow-up at ``step`` (1-based macro step) in ``subdomain``."""

    def __init__(self, message: str, step: int, subdomain: str, t: float):
        super().__init__(message)
        self.step, self.subdomain, self.t = step, subdomain, t
