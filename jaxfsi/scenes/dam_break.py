"""Scene ``dam-break``: a water column ``a x 2a`` collapses on the dry bed of a closed rigid
tank (physics.md §6.3/§6.4; Martin & Moyce 1952, ``n^2 = H/a = 2``).

Monitored: ``front_position`` (m), the largest ``x`` of a particle within ``2 dx`` of the bed;
the reference is Martin & Moyce's surge front in ``T = t sqrt(2 g / a)``, ``Z = z / a``
(``../shared/design/reference/martin_moyce_1952_dam_break_front.tsv``, embedded in
:mod:`jaxfsi.reference.martin_moyce`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..fluid.flow import ReducedMonitor
from ..partition import Decomposition
from ..reference import martin_moyce
from .params import Precision, checkpoint_param, decomposition_param, devices_param, param
from .tank_2d import Fluid2DParams, TankParams, build_flow, fluid_group, n_steps, tank_group, validate_fluid

NAME = "dam-break"


@dataclasses.dataclass(frozen=True)
class DamBreakParams:
    fluid: Fluid2DParams = fluid_group()
    tank: TankParams = tank_group()
    column_width: float = param(0.146, "m", "initial column width a")
    column_height: float = param(0.292, "m", "initial column height (2a for Martin & Moyce)")
    t_end: float = param(0.3, "s", "physical time (T = 3 at 0.259 s for a = 0.146 m)")
    snapshots: int = param(20, "-", "number of particle snapshots written (frames of the GIF)")
    checkpoint_every: int = checkpoint_param()
    devices: int = devices_param()
    decomposition: Decomposition = decomposition_param()
    precision: Precision = param(Precision.FLOAT32, "-", "floating-point precision of the run")


def validate(p: DamBreakParams) -> None:
    validate_fluid(p.fluid, p.tank, p.t_end)
    for name in ("column_width", "column_height"):
        v = getattr(p, name)
        if not 2 * p.fluid.dx <= v:
            raise ValueError(f"{name} must be >= 2 fluid.dx (got {v})")
    if p.column_width >= p.tank.width or p.column_height >= p.tank.height:
        raise ValueError(
            f"the column ({p.column_width} x {p.column_height}) must fit inside the tank "
            f"({p.tank.width} x {p.tank.height})"
        )


def v_max(p: DamBreakParams) -> float:
    """Shallow-water front speed ``2 sqrt(g H)`` (m/s): the fastest flow of the collapse."""
    return 2.0 * float(np.sqrt(p.fluid.g * p.column_height))


def build(p: DamBreakParams):
    validate(p)
    return build_flow(p.fluid, p.tank, [0.0, 0.0], [p.column_width, p.column_height], p.precision, 0.5 * v_max(p))


def steps(p: DamBreakParams, model) -> int:
    return n_steps(p.t_end, float(model.dt))


class FrontMonitor(ReducedMonitor):
    """The surge front (the largest ``x`` within ``2 dx`` of the bed) and the water height at
    the left wall, m. ``dx`` (m) is a traced leaf: another spacing does not recompile."""

    dx: float | jax.Array

    def parts(self, model, fluid, mask):
        dx = self.dx
        near_bed = mask & (fluid.x[:, 1] < 2.0 * dx)
        near_wall = mask & (fluid.x[:, 0] < 2.0 * dx)
        return {
            "front": ("max", jnp.max(jnp.where(near_bed, fluid.x[:, 0], 0.0))),
            "at_wall": ("max", jnp.max(jnp.where(near_wall, fluid.x[:, 1], 0.0))),
        }

    def combine(self, parts):
        return {
            "front_position": parts["front"] + 0.5 * self.dx,
            "water_height_at_wall": parts["at_wall"] + 0.5 * self.dx,
        }


def monitor_fn(p: DamBreakParams) -> FrontMonitor:
    return FrontMonitor(dx=p.fluid.dx)


def reference_series(p: DamBreakParams, t: np.ndarray) -> dict[str, np.ndarray]:
    """Martin & Moyce's front position at the times ``t`` (NaN outside their data)."""
    return {"front_position": martin_moyce.front_position(t, p.column_width, p.fluid.g)}


def errors(p: DamBreakParams, series: dict, ref: dict, t: np.ndarray, t_max_T: float = 3.0) -> dict:
    """Front error against Martin & Moyce for ``T <= t_max_T`` (at their points): the
    largest and mean relative error, and — a diagnostic of a start-up delay — the time
    shift ``dT`` (in ``T``, searched in [0, 0.5]) that minimises the largest error, with
    that error."""
    tt, z = martin_moyce.data()
    keep = tt <= t_max_T
    scale = np.sqrt(2.0 * p.fluid.g / p.column_width)
    T_sim = np.asarray(t) * scale
    Z_sim = np.asarray(series["front_position"]) / p.column_width

    def err(shift):
        T_data = tt[keep] - shift
        valid = (T_data >= T_sim[0]) & (T_data <= T_sim[-1])
        rel = np.abs(np.interp(T_data[valid], T_sim, Z_sim) - z[keep][valid]) / z[keep][valid]
        return rel, int(valid.sum())

    rel, count = err(0.0)
    nan = float("nan")
    shifts = np.linspace(0.0, 0.5, 51)
    worst = [err(s)[0].max() if err(s)[1] == count and count else np.inf for s in shifts]
    best = int(np.argmin(worst)) if count else 0
    return {
        "front_error_max_T_le_3": float(rel.max()) if count else nan,
        "front_error_mean_T_le_3": float(rel.mean()) if count else nan,
        "front_points_compared": count,
        "best_shift_T": float(shifts[best]) if count else nan,
        "front_error_max_shifted": float(worst[best]) if count else nan,
    }
