"""Scene ``still-tank``: water at rest in a closed rigid tank (physics.md §6.4).

Checks that the 2-D fluid keeps a hydrostatic state: pressure ``rho0 g (H - y)`` below the
surface layer, no drift, no particle leaving the tank. Monitored: ``max_speed`` (m/s),
``bottom_pressure`` (Pa, mean over the particles of the bottom row) and ``surface_height`` (m).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..fluid.flow import ReducedMonitor
from ..partition import Decomposition
from .params import Precision, checkpoint_param, decomposition_param, devices_param, param
from .tank_2d import (
    Fluid2DParams,
    TankParams,
    build_flow,
    n_steps,
    pressure_field,
    validate_fluid,
)

NAME = "still-tank"


def _default_fluid():
    return Fluid2DParams(dx=0.01, c0=20.0)  # c0 >= 10 sqrt(g H) = 17.2 m/s


def _default_tank():
    return TankParams(width=0.4, height=0.4)


@dataclasses.dataclass(frozen=True)
class StillTankParams:
    fluid: Fluid2DParams = dataclasses.field(default_factory=_default_fluid, metadata={"group": True})
    tank: TankParams = dataclasses.field(default_factory=_default_tank, metadata={"group": True})
    depth: float = param(0.3, "m", "water depth H")
    t_end: float = param(1.0, "s", "physical time")
    snapshots: int = param(10, "-", "number of particle snapshots written")
    checkpoint_every: int = checkpoint_param()
    devices: int = devices_param()
    decomposition: Decomposition = decomposition_param()
    precision: Precision = param(Precision.FLOAT32, "-", "floating-point precision of the run")


def validate(p: StillTankParams) -> None:
    validate_fluid(p.fluid, p.tank, p.t_end)
    if not 2 * p.fluid.dx <= p.depth < p.tank.height:
        raise ValueError(f"depth must be in [2 dx, tank.height) (got {p.depth})")


def build(p: StillTankParams):
    validate(p)
    v_max = 0.1 * float(np.sqrt(p.fluid.g * p.depth))  # nothing should move
    return build_flow(p.fluid, p.tank, [0.0, 0.0], [p.tank.width, p.depth], p.precision, v_max)


def steps(p: StillTankParams, model) -> int:
    return n_steps(p.t_end, float(model.dt))


class BottomMonitor(ReducedMonitor):
    """The mean pressure of the bottom row (Pa, particles within ``dx`` of the bed) and the
    surface height (m). ``dx`` (m) is a traced leaf: another spacing does not recompile."""

    dx: float | jax.Array

    def parts(self, model, fluid, mask):
        y = fluid.x[:, 1]
        bottom = mask & (y < self.dx)
        pr = model.fluid.eos.pressure(fluid.rho)
        return {
            "bottom_sum": ("sum", jnp.sum(jnp.where(bottom, pr, 0.0))),
            "bottom_count": ("sum", jnp.sum(bottom)),
            "top": ("max", jnp.max(jnp.where(mask, y, -jnp.inf))),
        }

    def combine(self, parts):
        return {
            "bottom_pressure": parts["bottom_sum"] / jnp.maximum(parts["bottom_count"], 1),
            "surface_height": parts["top"] + 0.5 * self.dx,
        }


def monitor_fn(p: StillTankParams) -> BottomMonitor:
    return BottomMonitor(dx=p.fluid.dx)


def check(p: StillTankParams, model, fluid) -> dict:
    """The scene's acceptance numbers for a final state (relative to ``rho0 g H`` and ``sqrt(g H)``)."""
    x = np.asarray(fluid.x, np.float64)
    v = np.asarray(fluid.v, np.float64)
    pr = pressure_field(model, fluid)
    rho_g_h = p.fluid.rho0 * p.fluid.g * p.depth
    exact = p.fluid.rho0 * p.fluid.g * (p.depth - x[:, 1])
    h = p.fluid.h_factor * p.fluid.dx
    below = x[:, 1] < p.depth - 3.0 * p.fluid.dx  # below the surface layer
    err = np.abs(pr - exact)[below] / rho_g_h
    bulk = below & (x[:, 0] > 2 * h) & (x[:, 0] < p.tank.width - 2 * h) & (x[:, 1] > 2 * h)
    away = np.abs(pr - exact)[bulk] / rho_g_h
    inside = (x[:, 0] > 0) & (x[:, 0] < p.tank.width) & (x[:, 1] > 0) & (x[:, 1] < p.tank.height)
    return {
        "pressure_error_max": float(err.max()),
        "pressure_error_p99": float(np.percentile(err, 99)),
        "pressure_error_rms": float(np.sqrt(np.mean(err**2))),
        # NaN for a tank too coarse to have particles 2h away from every wall
        "pressure_error_max_away_from_walls": float(away.max()) if away.size else float("nan"),
        "max_speed_over_sqrt_gH": float(np.hypot(v[:, 0], v[:, 1]).max() / np.sqrt(p.fluid.g * p.depth)),
        "particles_outside": int((~inside).sum()),
    }
