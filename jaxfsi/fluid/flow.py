"""A fluid bounded by its own (rigid) walls, stepped in time: the 2-D fluid scenes' loop.

``step`` = refresh the neighbour lists (Verlet skin, :mod:`jaxfsi.fluid.verlet`) + one RK2
mid-point step; ``record`` what a step reports. The host loop that runs them in compiled
chunks (list overflow re-runs, NaN and blow-up checks, progress) is
:func:`jaxfsi.simulate.simulate_flow`.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from . import rates as fr
from . import verlet
from .boundary import FluidWalls, rk2_step
from .model import SPHALE
from .state import FluidState


class FlowModel(eqx.Module):
    """The fluid, its walls and its time step (s)."""

    fluid: SPHALE
    walls: FluidWalls
    dt: Array | float


class FlowState(eqx.Module):
    fluid: FluidState
    lists: verlet.NeighbourLists
    t: Array  # s
    n: Array  # step count


class FlowRecord(eqx.Module):
    """What one step reports (energies in J per unit depth in 2-D)."""

    t: Array
    kinetic: Array
    internal: Array
    potential: Array  # -sum m g . x
    momentum: Array  # (d,)
    max_speed: Array  # m/s
    monitors: dict  # scene series, name -> scalar


class ReducedMonitor(eqx.Module):
    """A scene monitor made of reductions over the particles (largest values and sums), so
    that a run split over devices (:mod:`jaxfsi.fluid.slabs`) evaluates it on each device's
    own particles and combines the parts (``lax.pmax``, ``lax.psum``) instead of gathering
    the whole fluid every step.

    A subclass defines :meth:`parts` and :meth:`combine`; calling it on a whole fluid is
    ``combine`` of the parts over every particle (a one-device run)."""

    def parts(self, model: FlowModel, fluid: FluidState, mask: Array) -> dict[str, tuple[str, Array]]:
        """``{part: (op, value)}`` over the particles that ``mask`` (N,) selects, ``op``
        ``"max"`` or ``"sum"`` (a part over no particle: the reduction's neutral value)."""
        raise NotImplementedError

    def combine(self, parts: dict[str, Array]) -> dict[str, Array]:
        """The monitored series ``{name: scalar}`` from the parts reduced over all particles."""
        raise NotImplementedError

    def __call__(self, model: FlowModel, fluid: FluidState) -> dict[str, Array]:
        mask = jnp.ones(fluid.x.shape[0], bool)
        return self.combine({k: v for k, (_, v) in self.parts(model, fluid, mask).items()})


def potential(model: FlowModel, f: FluidState) -> Array:
    """Gravity potential ``-sum m g . x`` (J; per unit depth in 2-D)."""
    return -jnp.sum(f.mass * sum(model.fluid.gravity[a] * f.x[:, a] for a in range(f.x.shape[1])))


def step_motion(model: FlowModel, speed: Array) -> Array:
    """Bound on any particle's displacement in one step (m) from the largest speed (m/s):
    the margin of the list-rebuild test (:func:`jaxfsi.fluid.verlet.needs_rebuild`)."""
    g = jnp.sqrt(sum(model.fluid.gravity[a] ** 2 for a in range(model.fluid.gravity.shape[0])))
    return model.dt * (1.5 * speed + g * model.dt)


def record(model: FlowModel, s: FlowState, monitor: Callable | None = None) -> FlowRecord:
    """The record of a state; ``monitor(model, fluid) -> {name: scalar}`` adds scene series."""
    kin, internal = fr.energy(model.fluid, s.fluid)
    f = s.fluid
    pot = potential(model, f)
    speed = jnp.sqrt(jnp.max(sum(f.v[:, a] ** 2 for a in range(f.x.shape[1]))))
    return FlowRecord(
        t=s.t,
        kinetic=kin,
        internal=internal,
        potential=pot,
        momentum=fr.momentum(f),
        max_speed=speed,
        monitors={} if monitor is None else monitor(model, f),
    )


def init(model: FlowModel, cfg: verlet.SearchConfig, fluid: FluidState) -> FlowState:
    """The state at t = 0 with :func:`~jaxfsi.fluid.verlet.stale` lists: the first
    :func:`step` builds them."""
    lists = verlet.stale(cfg, fluid.x, model.walls.rigid.x)
    return FlowState(fluid=fluid, lists=lists, t=jnp.zeros((), fluid.x.dtype), n=jnp.zeros((), jnp.int32))


def step(model: FlowModel, cfg: verlet.SearchConfig, s: FlowState) -> FlowState:
    """Refresh the lists if needed, then one RK2 mid-point step."""
    f = s.fluid
    speed = jnp.sqrt(jnp.max(sum(f.v[:, a] ** 2 for a in range(f.x.shape[1]))))
    lists = verlet.refresh(cfg, s.lists, f.x, model.walls.rigid.x, step_motion(model, speed))
    fluid = rk2_step(model.fluid, lists.pairs, model.walls, f, model.dt, lists.facets)
    return FlowState(fluid=fluid, lists=lists, t=s.t + model.dt, n=s.n + 1)


def flatten_record(rec: FlowRecord) -> dict[str, np.ndarray]:
    """A record (or a stack of them) as flat NumPy series: t, kinetic, internal, potential,
    max_speed, momentum_x, momentum_y (, momentum_z) and the monitors."""
    r = jax.device_get(rec)
    out = {
        "t": np.asarray(r.t),
        "kinetic": np.asarray(r.kinetic),
        "internal": np.asarray(r.internal),
        "potential": np.asarray(r.potential),
        "max_speed": np.asarray(r.max_speed),
    }
    mom = np.asarray(r.momentum)
    for a in range(mom.shape[-1]):
        out[f"momentum_{'xyz'[a]}"] = mom[..., a]
    for k, v in r.monitors.items():
        out[k] = np.asarray(v)
    return out
