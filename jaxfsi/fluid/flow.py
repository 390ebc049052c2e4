"""A fluid bounded by its own (rigid) walls, stepped in time: the 2-D fluid scenes' loop.

``step`` = refresh the neighbour lists (Verlet skin, :mod:`jaxfsi.fluid.verlet`) + one RK2
mid-point step. :func:`simulate` runs compiled chunks of ``lax.scan`` on the host, re-runs a
chunk with larger buffers when a list overflowed (a neighbour is never dropped), and stops
with :class:`~jaxfsi.errors.SimulationError` (subdomain ``fluid``) on NaN, blow-up or a
particle leaving the domain.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from ..errors import SimulationError
from ..io.progress import Progress
from ..scan import masked_scan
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


def _record(model: FlowModel, s: FlowState, monitor: Callable | None) -> FlowRecord:
    kin, internal = fr.energy(model.fluid, s.fluid)
    f = s.fluid
    pot = -jnp.sum(f.mass * sum(model.fluid.gravity[a] * f.x[:, a] for a in range(f.x.shape[1])))
    speed = jnp.sqrt(jnp.max(sum(f.v[:, a] ** 2 for a in range(f.x.shape[1]))))
    return FlowRecord(
        t=s.t,
        kinetic=kin,
        internal=internal,
        potential=pot,
        momentum=fr.momentum(f),
        max_speed=speed,
        monitors=monitor(model, f) if monitor else {},
    )


def init(model: FlowModel, cfg: verlet.SearchConfig, fluid: FluidState) -> FlowState:
    lists = verlet.build(cfg, fluid.x, model.walls.rigid.x)
    return FlowState(fluid=fluid, lists=lists, t=jnp.zeros((), fluid.x.dtype), n=jnp.zeros((), jnp.int32))


def step(model: FlowModel, cfg: verlet.SearchConfig, s: FlowState) -> FlowState:
    """Refresh the lists if needed, then one RK2 mid-point step."""
    f = s.fluid
    speed = jnp.sqrt(jnp.max(sum(f.v[:, a] ** 2 for a in range(f.x.shape[1]))))
    g = jnp.sqrt(sum(model.fluid.gravity[a] ** 2 for a in range(f.x.shape[1])))
    motion = model.dt * (1.5 * speed + g * model.dt)  # bound on one step's displacement
    lists = verlet.refresh(cfg, s.lists, f.x, model.walls.rigid.x, motion)
    fluid = rk2_step(model.fluid, lists.pairs, model.walls, f, model.dt, lists.facets)
    return FlowState(fluid=fluid, lists=lists, t=s.t + model.dt, n=s.n + 1)


@dataclasses.dataclass
class FlowOutput:
    records: dict[str, np.ndarray]  # flat series (initial state first): t, kinetic, ..., monitors
    state: FlowState
    cfg: verlet.SearchConfig  # the capacities finally used
    steps: int
    wall_time_s: float  # after compilation
    compile_time_s: float
    builds: int  # neighbour-list builds over the run
    reallocations: int


def _flatten(rec: FlowRecord) -> dict[str, np.ndarray]:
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


def _compile(model, cfg, state, length: int, monitor):
    """The compiled chunk ``(model, cfg, state, n) -> (state, records)`` of ``length`` rows,
    the first ``n`` of them steps (:func:`jaxfsi.scan.masked_scan`)."""

    def run(model, cfg, state, n):
        def one(c):
            c = step(model, cfg, c)
            return c, _record(model, c, monitor)

        return masked_scan(one, state, length, n)

    return jax.jit(run).lower(model, cfg, state, jnp.int32(length)).compile()


def simulate(
    model: FlowModel,
    cfg: verlet.SearchConfig,
    fluid0: FluidState,
    steps: int,
    *,
    chunk: int = 200,
    monitor: Callable | None = None,
    on_chunk: Callable[[dict[str, np.ndarray], FlowState], None] | None = None,
    progress: bool = True,
    label: str = "fluid",
    blow_up: float = 100.0,
) -> FlowOutput:
    """Run ``steps`` steps from ``fluid0``.

    ``monitor(model, fluid) -> {name: scalar}`` adds scene series to the records (traced).
    ``on_chunk(records, state)`` is called with the initial record, then with every chunk's
    valid records. A chunk whose lists overflowed is re-run from its start with the grown
    capacities (and recompiled). NaN, a kinetic + internal energy above ``blow_up`` times its
    scale, or a particle outside the grid box raises ``SimulationError`` naming the step.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1 (got {steps})")
    chunk = max(1, min(chunk, steps))
    t0 = time.perf_counter()
    state = jax.jit(init)(model, cfg, fluid0)
    rec0 = {k: v[None] for k, v in _flatten(jax.jit(_record, static_argnums=2)(model, state, monitor)).items()}
    compiled: dict[tuple, object] = {}
    compile_time = 0.0

    def fn(length):
        nonlocal compile_time
        key = (cfg.capacities, length)
        if key not in compiled:
            tc = time.perf_counter()
            compiled[key] = _compile(model, cfg, state, length, monitor)
            compile_time += time.perf_counter() - tc
        return compiled[key]

    fn(chunk)
    compile_time = time.perf_counter() - t0
    scale = abs(float(rec0["kinetic"][0] + rec0["internal"][0] + rec0["potential"][0])) + 1e-30
    grav_scale = abs(float(rec0["potential"][0]))
    if on_chunk:
        on_chunk(rec0, state)
    parts, done, builds, reallocs, run_time = [rec0], 0, 1, 0, 0.0
    bar = Progress(steps, label=label, enabled=progress)
    try:
        while done < steps:
            length = min(chunk, steps - done)
            start = eqx.tree_at(lambda s: s.lists, state, verlet.clear_flags(state.lists))
            f = fn(chunk)
            t_r = time.perf_counter()
            new, rec = f(model, cfg, start, jnp.int32(length))
            rec = jax.tree.map(lambda a, k=length: a[:k], rec)
            lists = jax.device_get(new.lists)
            if bool(lists.overflow):
                if int(lists.outside) > 0:
                    raise SimulationError(
                        f"{int(lists.outside)} particles left the domain box during steps {done + 1}.."
                        f"{done + length} in the fluid",
                        done + 1,
                        "fluid",
                        float(state.t),
                    )
                cfg = cfg.grown(lists)
                reallocs += 1
                fresh = jax.jit(verlet.build)(cfg, state.fluid.x, model.walls.rigid.x)
                state = eqx.tree_at(lambda s: s.lists, state, fresh)
                continue
            recs = _flatten(rec)
            run_time += time.perf_counter() - t_r
            energy = recs["kinetic"] + recs["internal"] + recs["potential"]
            bad = ~np.isfinite(energy) | ~np.isfinite(recs["max_speed"])
            bad |= np.abs(energy - (rec0["kinetic"][0] + rec0["internal"][0] + rec0["potential"][0])) > blow_up * (
                scale + grav_scale
            )
            if bad.any():
                row = int(np.flatnonzero(bad)[0])
                if on_chunk and row > 0:
                    on_chunk({k: v[:row] for k, v in recs.items()}, state)
                t_last = float(recs["t"][row - 1]) if row else float(state.t)
                raise SimulationError(
                    f"non-finite values or energy blow-up at step {done + row + 1} in the fluid "
                    f"(last good time t = {t_last:.6g} s)",
                    done + row + 1,
                    "fluid",
                    t_last,
                )
            builds += int(lists.builds)
            state = new
            done += length
            parts.append(recs)
            if on_chunk:
                on_chunk(recs, state)
            bar.update(done, f"t = {float(recs['t'][-1]):.4g} s")
    finally:
        bar.close()
    records = {k: np.concatenate([p[k] for p in parts]) for k in rec0}
    return FlowOutput(
        records=records,
        state=state,
        cfg=cfg,
        steps=steps,
        wall_time_s=run_time,
        compile_time_s=compile_time,
        builds=builds,
        reallocations=reallocs,
    )
