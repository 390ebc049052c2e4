"""Runs of the coupled system and of a fluid in its rigid tank, through the one host loop
(:func:`jaxfsi.hostloop.run_chunks`).

Compiled once per structure: the chunk, the start (``prepare`` + ``init`` + the initial
record, one program) and the coupled runs' list rebuild are module-level ``jax.jit`` functions whose
arguments are the model, the scheme (or search configuration) and the state. Their array
leaves (moduli, densities, sound speed, loads, time steps) are traced; their static fields
(list capacities, counts through the array shapes, dtype) and the chunk length make the
compiled signature. The step ratio ``m`` is traced too (:meth:`AbstractScheme.traced_ratio`:
the micro-step loops are while loops here, where nothing is differentiated). A second run in
the same process that changes only physical values or ``m`` therefore compiles nothing; one
that changes a count or a capacity compiles its own programs.
"""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import partition
from .compilation import CompileStats
from .coupling.schemes.base import AbstractScheme
from .coupling.system import CoupledModel, CoupledState, StepRecord
from .errors import SimulationError
from .fluid import flow, verlet
from .fluid.state import FluidState
from .hostloop import CHUNK_ROWS, ChunkProgram, Failure, Restart, run_chunks
from .scan import masked_scan

__all__ = ["RunOutput", "FlowOutput", "SimulationError", "simulate", "simulate_flow", "records_to_numpy"]

#: record fields that only the fluid side produces / only the solid side produces
FLUID_FIELDS = ("fluid_kinetic", "fluid_internal", "fluid_momentum", "work_fluid", "wall_impulse", "p_interface")
SOLID_FIELDS = ("solid_kinetic", "solid_strain", "solid_algorithmic", "u_interface", "v_interface", "work_solid")


# --- compiled programs (module level: one compile per structure) ----------------------


@functools.partial(jax.jit, static_argnames="length")
def _coupled_chunk(model, scheme, aux, state, n, length: int):
    """``length`` rows of ``scheme.step``, the first ``n`` of them steps."""
    return masked_scan(lambda c: scheme.step(model, aux, c), state, length, n)


@jax.jit
def _coupled_start(model, scheme, fluid0, solid0):
    """``prepare``, ``init`` and the initial record in one program."""
    aux = scheme.prepare(model)
    state = scheme.init(model, fluid0, solid0)
    return aux, state, scheme.initial_record(model, state)


@jax.jit
def _coupled_rebuilt(model, scheme, state):
    return scheme.rebuilt(model, state)


@functools.partial(jax.jit, static_argnames="length")
def _flow_chunk(model, cfg, monitor, state, n, length: int):
    def one(c):
        c = flow.step(model, cfg, c)
        return c, flow.record(model, c, monitor)

    return masked_scan(one, state, length, n)


@jax.jit
def _flow_start(model, cfg, monitor, fluid0):
    state = flow.init(model, cfg, fluid0)
    return state, flow.record(model, state, monitor)


def _status(lists: verlet.NeighbourLists) -> verlet.NeighbourLists:
    """The lists' status flags and counts on the host; the buffers themselves stay on the
    device (``None`` here)."""
    return jax.device_get(dataclasses.replace(lists, pairs=None, facets=None, x_ref=None, facet_ref=None))


def _clear(state):
    return eqx.tree_at(lambda s: s.lists, state, verlet.clear_flags(state.lists))


#: the list capacities of a search configuration (static fields: a resumed run must use the
#: ones its checkpoint was written with, grown or not)
CAPACITIES = ("capacity", "cell_capacity", "facet_capacity", "facet_cell_capacity", "row_capacity")


def capacities(cfg: verlet.SearchConfig | None) -> dict[str, int] | None:
    return None if cfg is None else {k: int(getattr(cfg, k)) for k in CAPACITIES}


def with_capacities(cfg: verlet.SearchConfig, caps: dict[str, int]) -> verlet.SearchConfig:
    return dataclasses.replace(cfg, **{k: int(caps[k]) for k in CAPACITIES})


# --- coupled runs ---------------------------------------------------------------------


def records_to_numpy(rec: StepRecord) -> dict[str, np.ndarray]:
    return {f.name: np.asarray(getattr(rec, f.name)) for f in dataclasses.fields(rec)}


def _first_bad(recs: dict[str, np.ndarray], names) -> int | None:
    bad = None
    for n in names:
        a = recs[n].reshape(recs[n].shape[0], -1)
        rows = np.nonzero(~np.all(np.isfinite(a), axis=1))[0]
        if rows.size and (bad is None or rows[0] < bad):
            bad = int(rows[0])
    return bad


def coupled_failure(recs: dict[str, np.ndarray], energy_scale: float, blow_up: float) -> Failure | None:
    """The first row of coupled records with a non-finite fluid or solid field, or a total
    energy above ``blow_up`` x ``energy_scale`` (J)."""
    bf, bs = _first_bad(recs, FLUID_FIELDS), _first_bad(recs, SOLID_FIELDS)
    total = (
        recs["fluid_kinetic"]
        + recs["fluid_internal"]
        + recs["solid_kinetic"]
        + recs["solid_strain"]
        + recs["solid_algorithmic"]
    )
    big = np.nonzero(np.abs(total) > blow_up * energy_scale)[0]
    candidates = [(b, "fluid") for b in (bf,) if b is not None] + [(b, "solid") for b in (bs,) if b is not None]
    if big.size:
        candidates.append((int(big[0]), "energy"))
    if not candidates:
        return None
    row = min(c[0] for c in candidates)
    subs = sorted({c[1] for c in candidates if c[0] == row})
    where = " and ".join(s for s in subs if s != "energy") or "coupled system"
    kind = (
        "non-finite values"
        if any(s != "energy" for s in subs)
        else f"energy blow-up (|E| > {blow_up:g} x {energy_scale:.4g} J)"
    )
    return Failure(row, kind, where)


def energy_scale(rec0: dict[str, np.ndarray]) -> float:
    """A coupled run's initial blow-up scale (J) from its initial record (one row): the
    initial energy plus gravity's potential energies (they can turn into kinetic energy)."""
    e0 = sum(float(rec0[k][0]) for k in ("fluid_kinetic", "fluid_internal", "solid_kinetic", "solid_strain"))
    gravity = abs(float(rec0["fluid_potential"][0])) + abs(float(rec0["solid_potential"][0]))
    return max(abs(e0) + gravity, 1e-30)


class CoupledProgram(ChunkProgram):
    """A coupled run: ``scheme`` stepping ``model`` from ``fluid0``, ``solid0``.

    The blow-up scale is the initial energy plus gravity's potential (it can turn into
    kinetic energy) plus the work done so far on the fluid's moving walls."""

    def __init__(self, model: CoupledModel, scheme: AbstractScheme, fluid0, solid0, blow_up: float, devices: int = 1):
        self.model, self.scheme, self.fluid0, self.solid0, self.blow_up = model, scheme, fluid0, solid0, blow_up
        self.aux = None
        self.scale = 1e-30
        self.mesh = partition.particle_mesh(devices)

    def _placed(self, state):
        """``state`` on the program's device mesh (:mod:`jaxfsi.partition`; one device: as is).
        Done where a chunk starts, whatever the state came from (the start, the previous chunk,
        a regrowth, a checkpoint), so that every call sees the same placement: one program."""
        if self.mesh is None or state.lists is None:
            return state
        return partition.place(state, self.mesh, self.fluid0.x.shape[0], state.lists.pairs.idx.shape[1])

    @property
    def _traced(self) -> AbstractScheme:
        """The scheme as the compiled programs take it: its step ratio traced (one program for
        every ``m``; the host loop only runs forward)."""
        return self.scheme.traced_ratio()

    def start(self):
        self.aux, state, rec = _coupled_start(self.model, self._traced, self.fluid0, self.solid0)
        rec0 = {k: v[None] for k, v in records_to_numpy(jax.device_get(rec)).items()}
        self.scale = energy_scale(rec0)
        return state, rec0

    def chunk(self, state, n, length):
        return _coupled_chunk(self.model, self._traced, self.aux, self._placed(state), jnp.int32(n), length=length)

    def flatten(self, records):
        return records_to_numpy(jax.device_get(records))

    def first_failure(self, recs):
        # the call's own wall work counts (a run that starts at rest is driven by its walls)
        return coupled_failure(recs, self.scale + float(np.nansum(np.abs(recs["work_walls"]))), self.blow_up)

    def accepted(self, recs):
        self.scale += float(np.nansum(np.abs(recs["work_walls"])))

    def lists(self, state):
        return None if state.lists is None else _status(state.lists)

    def cleared(self, state):
        return state if state.lists is None else _clear(state)

    def grow(self, lists):
        self.scheme = self.scheme.grown(lists)

    def regrow(self, state, lists):
        self.grow(lists)
        return _coupled_rebuilt(self.model, self._traced, state)

    def host_values(self) -> dict:
        return {"scale": self.scale, "capacities": capacities(getattr(self.scheme, "search", None))}

    def restore(self, state, host):
        self.scale = float(host["scale"])
        caps = host.get("capacities")
        if caps is not None and caps != capacities(self.scheme.search):
            self.scheme = dataclasses.replace(self.scheme, search=with_capacities(self.scheme.search, caps))
            state = _coupled_rebuilt(self.model, self._traced, state)
        return state


@dataclasses.dataclass
class RunOutput:
    records: dict[str, np.ndarray]  # every StepRecord field, initial state first (steps + 1 rows; resumed: new rows)
    state: CoupledState
    steps: int  # steps run by this call
    wall_time_s: float  # stepping of the kept chunks (no compile, no re-runs)
    compile_time_s: float  # compiling only
    rerun_time_s: float = 0.0  # stepping of chunks re-run after a list overflow
    builds: int = 0  # neighbour-list builds (schemes that rebuild them, jaxfsi.coupling.moving)
    reallocations: int = 0  # chunks re-run with grown list buffers
    scheme: AbstractScheme | None = None  # the scheme finally used (grown capacities)
    compile: CompileStats | None = None  # backend compiles and persistent-cache hits of the run


def simulate(
    model: CoupledModel,
    scheme: AbstractScheme,
    fluid0,
    solid0,
    steps: int,
    *,
    chunk: int | None = None,
    rows: int = CHUNK_ROWS,
    on_chunk=None,
    progress: bool = True,
    label: str = "run",
    blow_up: float = 100.0,
    restart: Restart | None = None,
    checkpoint=None,
    checkpoint_every: int = 1,
    devices: int = 1,
) -> RunOutput:
    """Run ``steps`` macro steps of ``scheme`` from the initial fluid and solid states, in
    chunks of ``chunk`` steps (each call of the compiled program: up to ``rows`` steps).

    ``on_chunk(records, state)`` is called with the initial record first, then after every
    chunk with that chunk's valid records (before any error is raised), e.g. to write them.
    A NaN, or a total energy above ``blow_up`` x its initial scale, raises
    :class:`SimulationError` naming the step and the subdomain. ``restart``, ``checkpoint``
    and ``checkpoint_every``: continue from a saved state, save it
    (:func:`jaxfsi.hostloop.run_chunks`); ``steps`` is then the run's last step.
    ``devices``: a 2-D run's particle axis split over the first that many devices
    (:mod:`jaxfsi.partition`; the solid replicated).
    """
    program = CoupledProgram(model, scheme, fluid0, solid0, blow_up, devices)
    kw = {"restart": restart, "checkpoint": checkpoint, "checkpoint_every": checkpoint_every}
    out = run_chunks(program, steps, chunk=chunk, rows=rows, on_chunk=on_chunk, progress=progress, label=label, **kw)
    return RunOutput(
        records=out.records,
        state=out.state,
        steps=out.steps,
        wall_time_s=out.wall_time_s,
        compile_time_s=out.compile_time_s,
        rerun_time_s=out.rerun_time_s,
        builds=out.builds,
        reallocations=out.reallocations,
        scheme=program.scheme,
        compile=out.compile,
    )


# --- a fluid in its rigid tank ----------------------------------------------------------


class FlowProgram(ChunkProgram):
    """A 2-D fluid in its rigid walls (:mod:`jaxfsi.fluid.flow`); ``monitor`` a pytree
    callable ``monitor(model, fluid) -> {name: scalar}`` (its leaves traced) or ``None``.

    A row fails when its energy or largest speed is not finite, or its energy departs from
    the initial one by more than ``blow_up`` x (|E0| + |gravity potential|)."""

    def __init__(
        self, model: flow.FlowModel, cfg: verlet.SearchConfig, fluid0: FluidState, monitor, blow_up, devices: int = 1
    ):
        self.model, self.cfg, self.fluid0, self.monitor, self.blow_up = model, cfg, fluid0, monitor, blow_up
        self.mesh = partition.particle_mesh(devices)

    def _placed(self, state):
        """``state`` on the program's device mesh where a chunk starts (as
        :meth:`CoupledProgram._placed`)."""
        return partition.place(state, self.mesh, self.fluid0.x.shape[0], state.lists.pairs.idx.shape[1])

    def start(self):
        state, rec = _flow_start(self.model, self.cfg, self.monitor, self.fluid0)
        rec0 = {k: v[None] for k, v in flow.flatten_record(rec).items()}
        self.e0 = float(rec0["kinetic"][0] + rec0["internal"][0] + rec0["potential"][0])
        self.scale = abs(self.e0) + 1e-30 + abs(float(rec0["potential"][0]))
        return state, rec0

    def chunk(self, state, n, length):
        return _flow_chunk(self.model, self.cfg, self.monitor, self._placed(state), jnp.int32(n), length=length)

    def flatten(self, records):
        return flow.flatten_record(records)

    def first_failure(self, recs):
        energy = recs["kinetic"] + recs["internal"] + recs["potential"]
        bad = ~np.isfinite(energy) | ~np.isfinite(recs["max_speed"])
        bad |= np.abs(energy - self.e0) > self.blow_up * self.scale
        if not bad.any():
            return None
        return Failure(int(np.flatnonzero(bad)[0]), "non-finite values or energy blow-up", "fluid")

    def lists(self, state):
        return _status(state.lists)

    def cleared(self, state):
        return _clear(state)

    def grow(self, lists):
        self.cfg = self.cfg.grown(lists)

    def _stale(self, state):
        """``state`` with :func:`~jaxfsi.fluid.verlet.stale` lists of the current capacities:
        the chunk's first step builds them (no list-build program of its own to compile)."""
        return eqx.tree_at(lambda s: s.lists, state, verlet.stale(self.cfg, state.fluid.x, self.model.walls.rigid.x))

    def regrow(self, state, lists):
        self.grow(lists)
        return self._stale(state)

    def host_values(self) -> dict:
        return {"e0": self.e0, "scale": self.scale, "capacities": capacities(self.cfg)}

    def restore(self, state, host):
        self.e0, self.scale = float(host["e0"]), float(host["scale"])
        if host["capacities"] != capacities(self.cfg):
            self.cfg = with_capacities(self.cfg, host["capacities"])
            state = self._stale(state)
        return state


@dataclasses.dataclass
class FlowOutput:
    records: dict[str, np.ndarray]  # flat series (initial state first): t, kinetic, ..., monitors
    state: flow.FlowState
    cfg: verlet.SearchConfig  # the capacities finally used
    steps: int  # steps run by this call
    wall_time_s: float  # stepping of the kept chunks (no compile, no re-runs)
    compile_time_s: float  # compiling only
    builds: int  # neighbour-list builds over the run
    reallocations: int
    rerun_time_s: float = 0.0
    compile: CompileStats | None = None


def simulate_flow(
    model: flow.FlowModel,
    cfg: verlet.SearchConfig,
    fluid0: FluidState,
    steps: int,
    *,
    chunk: int = 200,
    rows: int = CHUNK_ROWS,
    monitor=None,
    on_chunk=None,
    progress: bool = True,
    label: str = "fluid",
    blow_up: float = 100.0,
    restart: Restart | None = None,
    checkpoint=None,
    checkpoint_every: int = 1,
    devices: int = 1,
    decomposition: partition.Decomposition = partition.Decomposition.SLABS,
) -> FlowOutput:
    """Run ``steps`` steps of the fluid in its rigid tank from ``fluid0``, in chunks of
    ``chunk`` steps (each call of the compiled program: up to ``rows`` steps).

    ``monitor(model, fluid) -> {name: scalar}`` adds scene series to the records (a pytree:
    an equinox module whose fields are traced, so a scene's monitor with other values does
    not recompile). A chunk whose lists overflowed is re-run from its start with the grown
    capacities. NaN, a blow-up, or a particle outside the grid box raises
    :class:`SimulationError` naming the step. ``restart``, ``checkpoint``, ``checkpoint_every``:
    as for :func:`simulate`. ``devices``: the run split over the first that many devices,
    by ``decomposition`` (:class:`jaxfsi.partition.Decomposition`): XLA's partitioner
    (:mod:`jaxfsi.partition`) or slabs with halo exchange (:mod:`jaxfsi.fluid.slabs`; the
    returned state is then the whole fluid gathered on the host, NumPy arrays, its lists
    zeros but for ``x_ref``).
    """
    decomposition = partition.Decomposition(decomposition)
    if devices > 1 and decomposition is partition.Decomposition.SLABS:
        from .simulate_slabs import SlabFlowProgram

        program = SlabFlowProgram(model, cfg, fluid0, monitor, blow_up, devices)
    else:
        program = FlowProgram(model, cfg, fluid0, monitor, blow_up, devices)
    kw = {"restart": restart, "checkpoint": checkpoint, "checkpoint_every": checkpoint_every}
    out = run_chunks(program, steps, chunk=chunk, rows=rows, on_chunk=on_chunk, progress=progress, label=label, **kw)
    return FlowOutput(
        records=out.records,
        state=out.state,
        cfg=program.cfg,
        steps=out.steps,
        wall_time_s=out.wall_time_s,
        compile_time_s=out.compile_time_s,
        builds=out.builds,
        reallocations=out.reallocations,
        rerun_time_s=out.rerun_time_s,
        compile=out.compile,
    )
