"""A fluid run in slabs over several devices (:mod:`jaxfsi.fluid.slabs`) through the one
host loop: :func:`jaxfsi.simulate.simulate_flow` with ``decomposition=Decomposition.SLABS``.

The program's state is the slab layout (every leaf with a leading device axis, split over
the mesh); what the caller sees (``on_chunk``, checkpoints, the result) is the single-device
:class:`~jaxfsi.fluid.flow.FlowState`, gathered on the host (:meth:`SlabFlowProgram.exported`).
A checkpoint carries the positions of the last list build (``lists.x_ref``), so a resumed
run groups its particles and builds its lists as the uninterrupted run did.

Both programs (the start and the chunk) are module-level ``jax.jit`` functions: compiled
once per structure (the slab buffers' capacities, the search configuration's, the chunk
length, the particle count).
"""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from .errors import SimulationError
from .fluid import flow, slabs, verlet
from .fluid.state import FluidState
from .scan import masked_scan
from .simulate import FlowProgram


@functools.partial(jax.jit, static_argnames=("length", "particles"))
def _slab_chunk(model, cfg, scfg, monitor, state, n, length: int, particles: int):
    """``length`` rows of :func:`jaxfsi.fluid.slabs.step`, the first ``n`` of them steps,
    from ``state`` with its flags cleared."""

    def device(model, cfg, monitor, s, n):
        s = _cleared(s)

        def one(c):
            c = slabs.step(model, cfg, scfg, c, particles)
            return c, slabs.record(model, c, particles, monitor)

        return masked_scan(one, s, length, n)

    run = slabs.mesh_map(device, scfg.devices, (False, False, False, True, False), (True, False))
    return run(model, cfg, monitor, state, n)


@jax.jit
def _slab_init(model, cfg, scfg, monitor, fluid, t, n_step, x_ref):
    """The slab layout of the whole ``fluid`` (see :func:`jaxfsi.fluid.slabs.init`) and its
    record."""
    particles = fluid.x.shape[0]

    def device(model, cfg, monitor, fluid, t, n_step, x_ref):
        s = slabs.init(scfg, cfg, model.walls, fluid, t, n_step, x_ref)
        return s, slabs.record(model, s, particles, monitor)

    run = slabs.mesh_map(device, scfg.devices, (False,) * 7, (True, False))
    return run(model, cfg, monitor, fluid, t, n_step, x_ref)


def _cleared(s: slabs.SlabState) -> slabs.SlabState:
    """One device's state with the lists' flags (:func:`verlet.clear_flags`) and the slab
    status reset (a chunk starts from buffers that held everything)."""
    z = jnp.zeros((), jnp.int32)
    status = slabs.SlabStatus(overflow=jnp.zeros((), bool), thin=jnp.zeros((), bool), need_capacity=z, need_halo=z)
    return dataclasses.replace(s, lists=verlet.clear_flags(s.lists), status=status)


@dataclasses.dataclass(frozen=True)
class SlabLists:
    """The host's view of a chunk's lists and slab buffers: the lists' flags and counts
    reduced over the devices, and the slab status."""

    lists: verlet.NeighbourLists  # status fields only (host values), the largest over the devices
    slab: slabs.SlabStatus  # host values, reduced over the devices

    @property
    def overflow(self) -> bool:
        return bool(self.lists.overflow) or bool(self.slab.overflow)

    @property
    def outside(self) -> int:
        return int(self.lists.outside)

    @property
    def builds(self) -> int:
        return int(self.lists.builds)


class SlabFlowProgram(FlowProgram):
    """A 2-D fluid in its rigid walls, split into ``devices`` slabs (:mod:`jaxfsi.fluid.slabs`).

    Raises ``ValueError`` before compiling for walls with pressure facets (their positions
    are sums over all particles), fewer than two devices, more devices than are visible, or
    inner slabs narrower than the halo at the start."""

    def __init__(self, model: flow.FlowModel, cfg: verlet.SearchConfig, fluid0: FluidState, monitor, blow_up, devices):
        super().__init__(model, cfg, fluid0, monitor, blow_up, 1)
        if model.walls.n_pressure:
            raise ValueError("a slab decomposition needs walls without pressure facets (use the partitioner)")
        if devices > len(jax.devices()):
            raise ValueError(f"devices must be in 2 .. {len(jax.devices())} (the visible devices; got {devices})")
        self.particles = int(fluid0.x.shape[0])
        self.scfg = slabs.plan(cfg, np.asarray(fluid0.x), devices)
        self.sharding = NamedSharding(slabs.mesh(devices), PartitionSpec(slabs.AXIS))
        self._template = None

    def _init(self, fluid, t, n_step, x_ref=None):
        return _slab_init(self.model, self.cfg, self.scfg, self.monitor, fluid, t, n_step, x_ref)

    def start(self):
        dtype = self.fluid0.x.dtype
        state, rec = self._init(self.fluid0, jnp.zeros((), dtype), jnp.zeros((), jnp.int32))
        rec0 = {k: v[None] for k, v in flow.flatten_record(rec).items()}
        self.e0 = float(rec0["kinetic"][0] + rec0["internal"][0] + rec0["potential"][0])
        self.scale = abs(self.e0) + 1e-30 + abs(float(rec0["potential"][0]))
        return state, rec0

    def chunk(self, state, n, length):
        state = jax.device_put(state, self.sharding)
        args = (self.model, self.cfg, self.scfg, self.monitor, state, jnp.int32(n))
        return _slab_chunk(*args, length=length, particles=self.particles)

    def lists(self, state):
        flags = dataclasses.replace(state.lists, pairs=None, facets=None, x_ref=None, facet_ref=None)
        lists, status = slabs.host_values((flags, state.status))
        reduced = jax.tree.map(lambda a: np.max(a) if a.dtype != bool else np.any(a), lists)
        reduced = dataclasses.replace(reduced, builds=np.asarray(lists.builds).reshape(-1)[0])
        slab = jax.tree.map(lambda a: np.max(a) if a.dtype != bool else np.any(a), status)
        return SlabLists(lists=reduced, slab=slab)

    def cleared(self, state):
        return state  # inside the chunk (_cleared)

    def grow(self, status: SlabLists):
        if bool(status.slab.thin):  # no buffer size cures it (the host loop would start again forever)
            raise ValueError(
                f"devices={self.scfg.devices}: an inner slab is narrower than the halo ({float(self.scfg.halo):.4g} m "
                f"= {slabs.HALO_SUPPORTS} x 2h + skin); use fewer devices, a finer lattice or the partitioner"
            )
        if bool(status.lists.overflow):
            self.cfg = self.cfg.grown(status.lists)
        if bool(status.slab.overflow):
            self.scfg = self.scfg.grown(status.slab, self.cfg.pad_multiple)
        self._template = None

    def regrow(self, state, status: SlabLists):
        if bool(status.slab.thin):
            t, n = (a.reshape(-1)[0] for a in slabs.host_values((state.t, state.n)))
            t, w = float(t), float(self.scfg.halo)
            raise SimulationError(
                f"an inner slab became narrower than the halo ({w:.4g} m) after t = {t:.6g} s in the fluid: "
                f"use fewer devices (devices={self.scfg.devices}) or the partitioner",
                int(n) + 1,
                "fluid",
                t,
            )
        self.grow(status)
        fluid, _ = slabs.gather_host(state, self.particles)
        t, n = (jnp.asarray(a.reshape(-1)[0]) for a in slabs.host_values((state.t, state.n)))
        return self._init(jax.tree.map(jnp.asarray, fluid), t, n)[0]  # stale lists: the chunk builds them

    def exported(self, state):
        """The single-device :class:`~jaxfsi.fluid.flow.FlowState` (stale lists of the
        search configuration's shapes carrying ``x_ref``, the positions of the last build)."""
        if not isinstance(state, slabs.SlabState):
            return state
        fluid, x_ref = slabs.gather_host(state, self.particles)
        if self._template is None:  # zeros of the single-device lists' shapes (host arrays: no compile)
            shapes = jax.eval_shape(verlet.build, self.cfg, self.fluid0.x, self.model.walls.rigid.x)
            self._template = jax.tree.map(lambda a: np.zeros(a.shape, a.dtype), shapes)
        lists = eqx.tree_at(lambda t: t.x_ref, self._template, x_ref)
        t, n = (a.reshape(-1)[0] for a in slabs.host_values((state.t, state.n)))
        return flow.FlowState(fluid=fluid, lists=lists, t=t, n=n)

    def time(self, state) -> float:
        return float(slabs.host_values(state.t).reshape(-1)[0])

    def imported(self, state):
        x_ref = np.asarray(state.lists.x_ref)
        fluid = jax.tree.map(jnp.asarray, state.fluid)
        at = jnp.asarray(x_ref) if np.all(np.isfinite(x_ref)) else None
        return self._init(fluid, jnp.asarray(state.t), jnp.asarray(state.n, jnp.int32), at)[0]

    def host_values(self) -> dict:
        return {**super().host_values(), "slabs": [self.scfg.capacity, self.scfg.halo_capacity]}

    def _stale(self, state):
        return state  # a slab state takes its lists from the regrouping (imported, regrow)

    def restore(self, state, host):
        state = super().restore(state, host)
        cap, halo = host.get("slabs", [self.scfg.capacity, self.scfg.halo_capacity])
        self.scfg = dataclasses.replace(self.scfg, capacity=int(cap), halo_capacity=int(halo))
        self._template = None
        return state
