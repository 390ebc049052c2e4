"""A 2-D fluid run split into slabs over devices: a spatial domain decomposition with halo
exchange (docs/slabs.md).

Along one axis (``SlabConfig.axis``: by default the one whose thinnest slab is widest,
chosen again at every regroup) the domain is cut into ``D`` slabs, one
per device of a one-axis mesh (``AXIS``), each holding about ``N / D`` particles. A device
keeps, in a buffer of ``SlabConfig.capacity`` entries sorted by the particles' global index:

- the particles it **owns** (those in its slab at the last list build), and
- its **halo**: the particles of the two neighbouring slabs within ``SlabConfig.halo`` of
  its own, copies that the owners refresh before each RK2 stage (``lax.ppermute``, at most
  ``SlabConfig.halo_capacity`` entries each way).

Each device steps its whole buffer with the single-device step functions
(:func:`jaxfsi.fluid.boundary.stage_rates`); the owned particles come out exact, because
every particle that an owned one depends on within one stage is in the buffer with the
owner's values. One stage reads the neighbours' fields (gradients, wall states), which read
their own neighbours: two kernel supports, :data:`HALO_SUPPORTS`, plus the Verlet skin,
since the halo is chosen when the lists are built and particles move by up to half the skin
before the next build.

The lists are built on every device from its own buffer (``valid``: the empty entries list
nothing) at the steps the single-device run rebuilds them: the decision takes the largest
displacement and speed over all devices (``lax.pmax``), so it is the same decision. At a
build the owned particles of all devices are gathered (``lax.all_gather``, N entries: the
only communication of the whole state, once per list build; the records and the scenes'
monitors, :class:`~jaxfsi.fluid.flow.ReducedMonitor`, are reduced per device), the slab edges are put at the
quantiles of the positions (equal particle counts: the load follows the flow), and every
device takes its new owned particles and halo from that gathered state. Because the buffers
are sorted by global index and the cell lists order candidates by cell and index, every
owned particle sees its neighbours in the order the single-device lists give, and its
update is the same arithmetic: the split run equals the single-device one (tests/test_slabs.py).

Full buffers (more particles in a slab and its halo than ``capacity``, a larger halo than
``halo_capacity``) raise ``overflow``; the host grows the buffers and re-runs the chunk
(:func:`jaxfsi.simulate.simulate_flow`). An inner slab narrower than the halo (its halo
would reach two slabs away) is flagged ``thin``: the host stops with a clear error (use
fewer devices or a finer lattice).

State: every leaf of :class:`SlabState` has a leading device axis ``D`` (split over the
mesh); the step functions below see one device's part without it.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax
from jax.sharding import Mesh, PartitionSpec

from ..partition import AXIS  # the mesh axis of the slabs: that of the partitioner's mesh
from . import rates as fr
from . import verlet
from .boundary import FluidWalls, stage_rates
from .flow import FlowRecord, ReducedMonitor, potential, step_motion
from .model import SPHALE
from .state import FluidState

#: halo width beyond a slab, in kernel supports (2h), before the Verlet skin is added: one
#: stage reads the neighbours' fields, which read their neighbours (measured on the dam break
#: at 5 mm, 214 steps: one support departs by 1.7e-3 relative in v, two leave the owned
#: particles bitwise those of the one-device run)
HALO_SUPPORTS = 2
#: margin of the buffers over what the initial state needs (the flow moves particles
#: between slabs; an overflow grows them)
MARGIN = 1.25


class SlabConfig(eqx.Module):
    """The static description of a slab decomposition.

    Attributes:
        devices: number of slabs (devices of the mesh), >= 2.
        capacity: entries of a device's buffer (owned + halo), a multiple of the lists'
            ``pad_multiple``.
        halo_capacity: entries of one halo exchange in one direction.
        halo: halo width beyond the slab edge, m (:data:`HALO_SUPPORTS` supports + skin);
            traced (another width compiles nothing).
        axis: the axis the slabs are cut along (0: x, 1: y), or ``None``: chosen at every
            regroup, the axis whose thinnest inner slab is widest (for two slabs, the one
            along which the particles extend furthest; ties go to x).
    """

    devices: int = eqx.field(static=True)
    capacity: int = eqx.field(static=True)
    halo_capacity: int = eqx.field(static=True)
    halo: Array | float
    axis: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.devices < 2:
            raise ValueError(f"devices must be >= 2 for a slab decomposition (got {self.devices})")
        if self.capacity < 1 or self.halo_capacity < 1:
            raise ValueError(f"capacity and halo_capacity must be >= 1 (got {self.capacity}, {self.halo_capacity})")
        if not isinstance(self.halo, jax.core.Tracer) and not float(self.halo) > 0.0:
            raise ValueError(f"halo must be > 0 m (got {self.halo})")

    def grown(self, status: SlabStatus, pad_multiple: int = 1) -> SlabConfig:
        """Buffers large enough for what ``status`` (host values) found, with :data:`MARGIN`."""
        cap, halo = self.capacity, self.halo_capacity
        if int(status.need_capacity) > cap:
            cap = _round_up(math.ceil(MARGIN * int(status.need_capacity)), pad_multiple)
        if int(status.need_halo) > halo:
            halo = math.ceil(MARGIN * int(status.need_halo))
        return dataclasses.replace(self, capacity=cap, halo_capacity=halo)


class SlabStatus(eqx.Module):
    """What the host reads after a chunk: buffers that overflowed (accumulated since the
    chunk start) and what they needed, and a slab narrower than the halo."""

    overflow: Array  # bool ()
    thin: Array  # bool ()
    need_capacity: Array  # int32 (): the largest buffer a device needed
    need_halo: Array  # int32 (): the largest halo exchange a device needed


class SlabState(eqx.Module):
    """One device's part (the batched state carries a leading device axis on every leaf).

    ``C`` = ``SlabConfig.capacity``, ``H`` = ``SlabConfig.halo_capacity``."""

    fluid: FluidState  # (C, ...) sorted by global index; empty entries inert (zero mass and volume)
    gid: Array  # (C,) int32 global index of each entry (N: empty)
    owned: Array  # (C,) bool
    send: Array  # (2, H) int32 entries sent to the left / right neighbour at an exchange (C: none)
    recv: Array  # (2, H) int32 entries filled from the left / right neighbour (C: none)
    bounds: Array  # (2,) the slab [lo, hi) along the cut's axis at the last build, m
    axis: Array  # int32 (): the axis the slabs were cut along at the last build
    lists: verlet.NeighbourLists  # of the C entries
    status: SlabStatus
    t: Array  # s
    n: Array  # step count


def _round_up(n: int, multiple: int) -> int:
    return -(-max(1, n) // multiple) * multiple


def _edges(xa: Array, n: int, devices: int) -> Array:
    """Slab edges (D + 1,): -inf, the positions at the quantiles k N / D, +inf."""
    xs = jnp.sort(xa)
    inner = xs[jnp.asarray([(n * k) // devices for k in range(1, devices)])]
    inf = jnp.full((1,), jnp.inf, xa.dtype)
    return jnp.concatenate([-inf, inner, inf])


def _flat(mask: Array, size: int, fill: int) -> tuple[Array, Array]:
    """Indices of the set entries of ``mask`` in order, ``size`` of them (``fill`` after the
    last), and how many were set."""
    return jnp.flatnonzero(mask, size=size, fill_value=fill).astype(jnp.int32), jnp.sum(mask, dtype=jnp.int32)


def _rows(a: Array, idx: Array) -> Array:
    """Rows ``idx`` of ``a``; an index past the end gives zeros."""
    return jnp.take(a, idx, axis=0, mode="fill", fill_value=0)


def _take(f: FluidState, idx: Array) -> FluidState:
    """Entries ``idx`` of ``f``; an index past the end gives an empty (inert) entry."""
    return FluidState(
        x=_rows(f.x, idx), v=_rows(f.v, idx), omega=_rows(f.omega, idx), mass=_rows(f.mass, idx), wall_x=f.wall_x
    )


def _score(xa, edges, devices: int):
    """How well a cut suits the halo: its thinnest inner slab (D >= 3), or the particles'
    extent along the axis (two slabs, no inner one). ``xa`` and ``edges``: NumPy or jax."""
    if devices >= 3:
        return (edges[2:devices] - edges[1 : devices - 1]).min()
    return xa.max() - xa.min()


def _cut(at: Array, n: int, devices: int, axis: int | None):
    """The cut of the positions ``at`` (N, d): the coordinate it is along (N,), its edges
    (D + 1,) and the axis (int32), ``axis`` or (``None``) the best-scoring one."""
    best = None
    for a in range(at.shape[1]) if axis is None else (axis,):
        xa = at[:, a]
        edges = _edges(xa, n, devices)
        here = (_score(xa, edges, devices), xa, edges, jnp.int32(a))
        if best is None:
            best = here
        else:
            take = here[0] > best[0]
            best = tuple(jnp.where(take, h, b) for h, b in zip(here, best))
    return best[1], best[2], best[3]


def _select(scfg: SlabConfig, cfg: verlet.SearchConfig, walls: FluidWalls, g: FluidState, at: Array, lists):
    """This device's part of the whole fluid ``g`` (N particles in global order) as grouped
    at the positions ``at`` (N, d) (those of the list build): its slab at the quantile
    edges, its buffer (values from ``g``), the exchange maps and the lists built at ``at``
    (their flags merged into ``lists``'; ``lists=None``: stale lists, which the next step
    builds). Returns ``(SlabState fields..., status)`` without ``t`` and ``n``."""
    n, d_count, w = g.x.shape[0], scfg.devices, scfg.halo
    d = lax.axis_index(AXIS)
    xa, edges, axis = _cut(at, n, d_count, scfg.axis)
    lo, hi = edges[d], edges[d + 1]
    widths = edges[2:d_count] - edges[1 : d_count - 1]  # the inner slabs (D >= 3)
    thin = jnp.any(widths < w) if d_count >= 3 else jnp.zeros((), bool)
    idx, need = _flat((xa >= lo - w) & (xa < hi + w), scfg.capacity, n)
    local = _take(g, idx)
    valid = idx < n
    la = _rows(xa, idx)
    owned = valid & (la >= lo) & (la < hi)
    c, hc = scfg.capacity, scfg.halo_capacity
    s_left = _flat(owned & (la < lo + w) & (d > 0), hc, c)[0]
    s_right = _flat(owned & (la >= hi - w) & (d < d_count - 1), hc, c)[0]
    r_left = _flat(valid & (la < lo), hc, c)[0]
    r_right = _flat(valid & (la >= hi), hc, c)[0]
    # the exchanges' sizes counted on the whole fluid (a buffer too small cuts its own count)
    mine = (xa >= lo) & (xa < hi)
    counts = [
        jnp.sum(mine & (xa < lo + w) & (d > 0)),
        jnp.sum(mine & (xa >= hi - w) & (d < d_count - 1)),
        jnp.sum((xa >= lo - w) & (xa < lo)),
        jnp.sum((xa >= hi) & (xa < hi + w)),
    ]
    need_halo = functools.reduce(jnp.maximum, counts).astype(jnp.int32)
    x_at = _rows(at, idx)
    if lists is None:
        lists = verlet.stale(cfg, x_at, walls.rigid.x)
    else:
        lists = verlet._merge(lists, verlet.build(cfg, x_at, walls.rigid.x, valid))
    bad = (need > c) | (need_halo > hc)
    status = SlabStatus(overflow=bad | thin, thin=thin, need_capacity=need, need_halo=need_halo)
    maps = jnp.stack([s_left, s_right]), jnp.stack([r_left, r_right])
    return local, idx, owned, *maps, jnp.stack([lo, hi]), axis, lists, status


def _gathered(s: SlabState, n: int) -> FluidState:
    """The whole fluid (N particles in global order) from the owned entries of all devices
    (the same on every device)."""
    gid = jnp.where(s.owned, s.gid, n)
    f = s.fluid
    parts = lax.all_gather((gid, f.x, f.v, f.omega, f.mass), AXIS, tiled=True)
    gid, x, v, omega, mass = parts

    def put(a):
        return jnp.zeros((n,) + a.shape[1:], a.dtype).at[gid].set(a, mode="drop")

    return FluidState(x=put(x), v=put(v), omega=put(omega), mass=put(mass), wall_x=f.wall_x)


def _exchange(scfg: SlabConfig, s: SlabState, f: FluidState) -> FluidState:
    """``f`` with its halo entries replaced by their owners' values (one ``ppermute`` each
    way)."""
    d = scfg.devices
    leaves = (f.x, f.v, f.omega, f.mass)
    to_left = tuple(_rows(a, s.send[0]) for a in leaves)
    to_right = tuple(_rows(a, s.send[1]) for a in leaves)
    from_right = lax.ppermute(to_left, AXIS, [(i, i - 1) for i in range(1, d)])
    from_left = lax.ppermute(to_right, AXIS, [(i, i + 1) for i in range(d - 1)])
    out = [
        a.at[s.recv[0]].set(b, mode="drop").at[s.recv[1]].set(c, mode="drop")
        for a, b, c in zip(leaves, from_left, from_right)
    ]
    return FluidState(x=out[0], v=out[1], omega=out[2], mass=out[3], wall_x=f.wall_x)


def _global_max_norm(a: Array, owned: Array) -> Array:
    """:func:`verlet.max_norm` over the owned entries of all devices (the square root is
    monotone: the largest of the devices' norms is the norm of the largest)."""
    return lax.pmax(verlet.max_norm(jnp.where(owned[:, None], a, 0.0)), AXIS)


def init(scfg: SlabConfig, cfg: verlet.SearchConfig, walls: FluidWalls, fluid: FluidState, t, n_step, x_ref=None):
    """One device's part of the whole ``fluid`` at time ``t``, step ``n_step`` (inside
    :func:`mesh_map`). Without ``x_ref``: grouped at the current positions with stale
    lists (the first :func:`step` builds them, as a single-device run starts). With
    ``x_ref`` (N, d), the positions of the last list build (a restart): grouped and listed
    as they were then, so the run goes on as it would have."""
    at = fluid.x if x_ref is None else x_ref
    lists = None if x_ref is None else verlet.stale(cfg, fluid.x, walls.rigid.x)
    local, gid, owned, send, recv, bounds, axis, lists, status = _select(scfg, cfg, walls, fluid, at, lists)
    if x_ref is not None:  # one build, counted in no chunk
        lists = dataclasses.replace(lists, builds=jnp.zeros((), jnp.int32))
    return SlabState(local, gid, owned, send, recv, bounds, axis, lists, status, t=t, n=n_step)


def step(model, cfg: verlet.SearchConfig, scfg: SlabConfig, s: SlabState, n: int) -> SlabState:
    """One step of one device's part (inside :func:`mesh_map`): the halo refreshed, the
    lists rebuilt (and the particles regrouped) where the single-device step rebuilds them,
    then one RK2 mid-point step of the buffer. ``model``: a
    :class:`~jaxfsi.fluid.flow.FlowModel`; ``n``: the particle count."""
    f = _exchange(scfg, s, s.fluid)
    motion = step_motion(model, _global_max_norm(f.v, s.owned))
    moved = _global_max_norm(f.x - s.lists.x_ref, s.owned) + motion
    s = dataclasses.replace(s, fluid=f)

    def regroup(s):
        g = _gathered(s, n)
        local, gid, owned, send, recv, bounds, axis, lists, st = _select(scfg, cfg, model.walls, g, g.x, s.lists)
        status = SlabStatus(
            overflow=s.status.overflow | st.overflow,
            thin=s.status.thin | st.thin,
            need_capacity=jnp.maximum(s.status.need_capacity, st.need_capacity),
            need_halo=jnp.maximum(s.status.need_halo, st.need_halo),
        )
        return SlabState(local, gid, owned, send, recv, bounds, axis, lists, status, s.t, s.n)

    s = lax.cond(2.0 * moved >= cfg.skin, regroup, lambda s: s, s)
    fluid = _rk2(model.fluid, model.walls, scfg, s, model.dt)
    return dataclasses.replace(s, fluid=fluid, t=s.t + model.dt, n=s.n + 1)


def _rk2(model: SPHALE, walls: FluidWalls, scfg: SlabConfig, s: SlabState, dt) -> FluidState:
    """:func:`jaxfsi.fluid.boundary.rk2_step` of the buffer, the halo refreshed before the
    second stage."""
    y0 = s.fluid

    def stage_k(k, y):
        y = lax.cond(k == 0, lambda y: y, lambda y: _exchange(scfg, s, y), y)
        rates = stage_rates(model, s.lists.pairs, walls, y, s.lists.facets)[0]
        return fr.advance(y0, rates, jnp.where(k == 0, 0.5, 1.0) * dt)

    return lax.fori_loop(0, 2, jax.checkpoint(stage_k), y0)


def record(model, s: SlabState, n: int, monitor=None):
    """The :class:`~jaxfsi.fluid.flow.FlowRecord` of the whole fluid: sums over the owned
    entries of all devices (``lax.psum``). A :class:`~jaxfsi.fluid.flow.ReducedMonitor`
    (the scenes' monitors) is reduced the same way; any other ``monitor`` sees the whole
    fluid, gathered every step (``N`` entries per device per step)."""
    f, own = s.fluid, s.owned
    mine = dataclasses.replace(f, mass=jnp.where(own, f.mass, 0.0))  # the others weigh nothing
    v2 = sum(f.v[:, a] ** 2 for a in range(f.x.shape[1]))
    kin = 0.5 * jnp.sum(mine.mass * v2)
    # the density of the owned entries only (an empty entry's is 0, its internal energy not finite)
    internal = jnp.sum(jnp.where(own, f.mass * model.fluid.eos.internal_energy(f.rho), 0.0))
    sums = (kin, internal, potential(model, mine), fr.momentum(mine))
    kin, internal, pot, mom = lax.psum(sums, AXIS)
    speed = jnp.sqrt(lax.pmax(jnp.max(jnp.where(own, v2, 0.0)), AXIS))
    if monitor is None:
        mons = {}
    elif isinstance(monitor, ReducedMonitor):  # each device's own particles, then combined
        reduce = {"max": lax.pmax, "sum": lax.psum}
        parts = monitor.parts(model, f, own)
        mons = monitor.combine({k: reduce[op](v, AXIS) for k, (op, v) in parts.items()})
    else:  # any other monitor sees the whole fluid, gathered every step
        mons = monitor(model, _gathered(s, n))
    return FlowRecord(
        t=s.t, kinetic=kin, internal=internal, potential=pot, momentum=mom, max_speed=speed, monitors=mons
    )


def mesh(devices: int) -> Mesh:
    """The one-axis mesh of the first ``devices`` visible devices."""
    return Mesh(np.asarray(jax.devices()[:devices]), (AXIS,))


def mesh_map(fn, devices: int, split_in: tuple[bool, ...], split_out):
    """``fn`` (one device's view) mapped over the mesh: the arguments marked in ``split_in``
    carry the leading device axis (split; each device sees its own part, the axis removed),
    the others are replicated; ``split_out`` likewise for the outputs (a tuple of bools)."""

    def squeeze(t):
        return jax.tree.map(lambda a: a[0], t)

    def expand(t):
        return jax.tree.map(lambda a: a[None], t)

    def local(*args):
        args = [squeeze(a) if sp else a for a, sp in zip(args, split_in)]
        out = fn(*args)
        return tuple(expand(o) if sp else o for o, sp in zip(out, split_out))

    spec = [PartitionSpec(AXIS) if sp else PartitionSpec() for sp in split_in]
    out_spec = tuple(PartitionSpec(AXIS) if sp else PartitionSpec() for sp in split_out)
    # check_vma off: the single-device step functions start loop carries from replicated
    # constants (zeros) that become per-device values; the replicated outputs are reduced
    # with psum / pmax / all_gather and so are the same on every device
    return jax.shard_map(local, mesh=mesh(devices), in_specs=tuple(spec), out_specs=out_spec, check_vma=False)


def plan(cfg: verlet.SearchConfig, x0: np.ndarray, devices: int, axis: int | None = None) -> SlabConfig:
    """A slab configuration for the initial positions ``x0`` (N, d) on ``devices`` devices:
    the halo of :data:`HALO_SUPPORTS` supports plus the skin, buffers :data:`MARGIN` x what
    the initial state needs along the start's cut (host-side, NumPy; ``axis``: as
    :attr:`SlabConfig.axis`, ``None`` chosen at every regroup).

    Raises ``ValueError`` for fewer than 2 devices, an axis the positions lack, fewer
    particles than devices, or inner slabs narrower than the halo (use fewer devices)."""
    x0 = np.asarray(x0, dtype=np.float64)
    n = x0.shape[0]
    if not isinstance(devices, int) or devices < 2:
        raise ValueError(f"devices must be an integer >= 2 for a slab decomposition (got {devices!r})")
    if axis is not None and not 0 <= axis < x0.shape[1]:
        raise ValueError(f"axis must be None or in 0 .. {x0.shape[1] - 1} (got {axis})")
    if n < devices:
        raise ValueError(f"{n} particles cannot be split into {devices} slabs")
    w = HALO_SUPPORTS * float(cfg.support) + float(cfg.skin)
    cuts = []
    for a in range(x0.shape[1]) if axis is None else (axis,):
        xa = x0[:, a]
        xs = np.sort(xa)
        edges = np.concatenate([[-np.inf], xs[[(n * k) // devices for k in range(1, devices)]], [np.inf]])
        cuts.append((_score(xa, edges, devices), a, xa, edges))
    _, start_axis, xa, edges = max(cuts, key=lambda c: c[0])  # the first of equal scores: as _cut
    widths = np.diff(edges)[1:-1]
    if devices >= 3 and np.any(widths < w):
        raise ValueError(
            f"devices={devices}: the inner slabs ({np.min(widths):.4g} m wide at the start, cut along "
            f"{'xyz'[start_axis]}) must be at least "
            f"as wide as the halo ({w:.4g} m = {HALO_SUPPORTS} x 2h + skin); use fewer devices or a finer lattice"
        )
    need, halo = 0, 0
    for d in range(devices):
        lo, hi = edges[d], edges[d + 1]
        need = max(need, int(np.sum((xa >= lo - w) & (xa < hi + w))))
        halo = max(halo, int(np.sum((xa >= lo - w) & (xa < lo))), int(np.sum((xa >= hi) & (xa < hi + w))))
    return SlabConfig(
        devices=devices,
        capacity=_round_up(math.ceil(MARGIN * need), cfg.pad_multiple),
        halo_capacity=max(1, math.ceil(MARGIN * halo)),
        halo=np.float64(w),
        axis=axis,
    )


def host_values(tree):
    """Every leaf of ``tree`` (arrays split over the mesh) whole, as NumPy, on the host. A
    collective over the processes (``multihost_utils.process_allgather``): in a run of several
    processes (``jax.distributed``) every process calls it and gets the whole arrays; in one
    process it is ``jax.device_get``."""
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def gather_host(s: SlabState, n: int) -> tuple[FluidState, np.ndarray]:
    """On the host, from a batched state: the whole fluid (N particles in global order,
    NumPy) and the positions of the last list build ``x_ref`` (N, d) (inf before the first
    build)."""
    gid, owned, f, x_ref = host_values((s.gid, s.owned, s.fluid, s.lists.x_ref))
    sel = owned.reshape(-1)
    ids = gid.reshape(-1)[sel]

    def put(a):
        out = np.zeros((n,) + a.shape[2:], a.dtype)
        out[ids] = a.reshape((-1,) + a.shape[2:])[sel]
        return out

    fluid = FluidState(x=put(f.x), v=put(f.v), omega=put(f.omega), mass=put(f.mass), wall_x=np.asarray(f.wall_x[0]))
    return fluid, put(x_ref)
