"""O(N) cell-list neighbour search in 1-D and 2-D, fixed capacity, never silently dropping
a neighbour.

Result: the slot-major :class:`~jaxfsi.fluid.neighbours.Neighbours` ``(S, N)`` of the pair
passes, holding every ``j != i`` with ``|x_j - x_i| < radius`` (positions in m, radius in m,
any consistent length unit works). ``S`` (the capacity) and the cell capacity are static;
everything else is traced, so :func:`build` runs inside ``jit`` / ``lax.scan``.

Algorithm (shapes: ``N`` particles, ``d`` dimensions, ``S`` slots, ``C`` cell capacity):

1. Cell of each particle on a grid of cubic cells of side ``cell_size >= radius``, with one
   empty ghost layer around it (so the ``3^d`` neighbouring cells of any cell exist).
   Particles outside the grid box (by more than a few ulps; NaN counts as outside) are
   clamped into the edge cells and counted in ``outside``. Since an edge cell stretched to
   infinity is still >= radius wide, the clamped search misses nothing, but the flag is
   raised: the box was wrong and edge cells fill up. Cell ids are row-major, axis 0 fastest.
2. One integer sort of the packed key ``cell_id << b | i`` (XLA's CPU sort of a single
   integer array is ~5x faster than a two-operand sort; uint64 keys when x64 is on, a
   two-operand sort when no key fits) gives the cell order; the start of every cell comes
   from ``searchsorted`` on the sorted ids, ``(n_cells + 1,)``.
3. Because axis 0 is fastest, the 3 cells ``c - 1, c, c + 1`` along axis 0 are contiguous
   in the sorted order: the candidates of a particle are ``3^(d-1)`` *strips* of at most
   ``3 C`` consecutive sorted particles. One ``fori_loop`` tests them 8 at a time
   (distance and self test, gathers from the sorted coordinates only, ``(N,)`` temporaries)
   and packs the results into bit words ``(3^(d-1) ceil(3C/32), N)`` uint32. It runs to the
   longest strip present, not to ``3 C``.
4. Compaction without scatter: slot ``s`` of a particle holds its ``s``-th set bit, found by
   prefix popcounts over its words (a select chain) and a binary search with popcounts
   inside the word. This is one dense element-wise pass over ``(S, N)``, done in the
   original particle order, so the lists need no permutation back.

Peak memory is ``O(N (S + 3^d C / 32))``; no ``(N, N)`` or ``(N, 3^d C)`` array is formed.
``overflow`` is set when a particle has more than ``S`` neighbours, a cell holds more than
``C`` particles, a particle lies outside the grid box or the radius exceeds the cell size;
``max_count`` (exact unless a cell overflowed) and ``max_cell_count`` let the host
reallocate (:func:`build_with_reallocation`).
"""

from __future__ import annotations

import itertools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax

from .neighbours import Neighbours
from .vec import pairwise

_WORD = 32  # bits per mask word
_UNROLL = 8  # candidates tested per loop iteration (divides _WORD)


class CellGrid(eqx.Module):
    """Static description of the search grid: ``shape`` cubic cells of side ``cell_size``
    from ``origin``; the grid box is ``[origin, origin + shape * cell_size]``."""

    origin: Array  # (d,) lower corner of the domain box, m
    cell_size: float = eqx.field(static=True)  # >= search radius, m
    shape: tuple[int, ...] = eqx.field(static=True)  # cells per axis

    @property
    def dim(self) -> int:
        return len(self.shape)

    @property
    def upper(self) -> tuple[float, ...]:
        """Upper corner of the grid box (d,), m (contains the box given to :func:`make_grid`)."""
        o = np.asarray(self.origin, dtype=np.float64)
        return tuple(float(o[a]) + self.shape[a] * self.cell_size for a in range(self.dim))


class NeighbourSearch(eqx.Module):
    """Result of :func:`build`, carried in the state between chunks and read on the host."""

    neighbours: Neighbours  # (S, N) slot-major, S = capacity
    overflow: Array  # bool (): some neighbour may be missing (see module docstring)
    max_count: Array  # int32 (): largest neighbour count (a lower bound if a cell overflowed)
    max_cell_count: Array  # int32 (): largest number of particles in one cell
    outside: Array  # int32 (): particles outside the grid box (clamped into edge cells)


def make_grid(lower, upper, radius: float) -> CellGrid:
    """Grid covering the box ``[lower, upper]`` (each ``(d,)`` or a scalar in 1-D, m) with
    cubic cells of side ``>= radius``, as few cells as possible.

    Raises ``ValueError`` for ``radius <= 0`` (or not finite) and for an empty or degenerate
    box (``upper <= lower`` on some axis, shapes that differ, non-finite corners).
    """
    r = float(radius)
    if not (math.isfinite(r) and r > 0.0):
        raise ValueError(f"radius must be finite and > 0 (got radius={radius!r})")
    lo = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    hi = np.atleast_1d(np.asarray(upper, dtype=np.float64))
    if lo.ndim != 1 or hi.shape != lo.shape or lo.size == 0:
        raise ValueError(f"lower and upper must be (d,) of the same d (got lower={lo.shape}, upper={hi.shape})")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"lower and upper must be finite (got lower={lo}, upper={hi})")
    if np.any(hi <= lo):
        raise ValueError(f"empty box: upper must exceed lower on every axis (got lower={lo}, upper={hi})")
    extent = hi - lo
    counts = []
    for e in extent:
        n = max(1, int(math.floor(e / r)))
        while n > 1 and e / n < r:
            n -= 1
        counts.append(n)
    cell = max(max(float(e / n) for e, n in zip(extent, counts)), r)
    shape = []
    for e in extent:
        n = max(1, int(math.ceil(e / cell)))
        if n > 1 and (n - 1) * cell >= e:
            n -= 1
        shape.append(n)
    return CellGrid(origin=jnp.asarray(lo), cell_size=cell, shape=tuple(shape))


def _strip_offsets(strides: list[int]) -> list[int]:
    """Linear-id offsets of the ``3^(d-1)`` strips (axes 1..d-1 shifted by -1, 0, 1)."""
    return [
        sum(o * s for o, s in zip(off, strides[1:])) for off in itertools.product((-1, 0, 1), repeat=len(strides) - 1)
    ]


def _select_bit(word: Array, rank: Array) -> Array:
    """Position of the ``rank``-th (0-based) set bit of each ``word`` (uint32), by halving
    with popcounts; ``rank < popcount(word)`` is assumed."""
    pos = jnp.zeros_like(rank)
    width = _WORD // 2
    while width >= 1:
        low = lax.population_count(word & jnp.uint32((1 << width) - 1)).astype(jnp.int32)
        up = rank >= low
        rank = jnp.where(up, rank - low, rank)
        word = jnp.where(up, word >> width, word)
        pos = pos + jnp.where(up, width, 0)
        width //= 2
    return pos


def _sort_by_cell(cid: Array, n_cells: int) -> tuple[Array, Array]:
    """Stable sort of the cell ids ``(N,)``: returns the sorted ids and the order ``(N,)``.

    Packs ``cid << b | i`` into one unsigned key when it fits (XLA's CPU sort of a single
    integer array is ~5x faster than a two-operand sort), else sorts ``(cid, i)``.
    """
    n = cid.shape[0]
    bits = max(1, (n - 1).bit_length())
    for key_type, key_bits in ((jnp.uint32, 32), (jnp.uint64, 64)):
        if jax.dtypes.canonicalize_dtype(key_type) == key_type and n_cells << bits <= 1 << key_bits:
            key = lax.sort(cid.astype(key_type) << bits | lax.iota(key_type, n))
            low = key & key_type((1 << bits) - 1)
            return (key >> bits).astype(jnp.int32), low.astype(jnp.int32)
    scid, order = lax.sort((cid, lax.iota(jnp.int32, n)), num_keys=1, is_stable=True)
    return scid, order


def _check_args(x: Array, grid: CellGrid, radius, capacity: int, cell_capacity: int) -> None:
    if x.ndim != 2 or x.shape[1] != grid.dim:
        raise ValueError(f"x must be (N, {grid.dim}) for this grid (got {x.shape})")
    if capacity < 1 or cell_capacity < 1:
        raise ValueError(f"capacity and cell_capacity must be >= 1 (got {capacity}, {cell_capacity})")
    if not isinstance(radius, jax.core.Tracer):
        r = float(np.asarray(radius))
        if not r > 0.0:
            raise ValueError(f"radius must be > 0 (got radius={r})")
        if r > grid.cell_size:
            raise ValueError(f"radius={r} exceeds the grid's cell size {grid.cell_size}")


def _cells(x: Array, grid: CellGrid, valid: Array | None = None):
    """Cell id of each point (with the ghost layer), the count of points outside the grid
    box, the linear strides and the number of cells. A point that ``valid`` (N,) marks
    False gets the id ``n_cells`` (past every cell: it sorts last and no cell holds it) and
    is never counted outside."""
    n, d = x.shape
    dtype, cs = x.dtype, grid.cell_size
    padded = [s + 2 for s in grid.shape]
    strides = [1]
    for a in range(1, d):
        strides.append(strides[-1] * padded[a - 1])
    n_cells = strides[-1] * padded[-1]
    if n_cells >= 2**31 - 1:
        raise ValueError(f"grid of {grid.shape} cells is too large for int32 cell ids")
    origin = grid.origin.astype(dtype)
    cid = jnp.zeros(n, jnp.int32)
    inside = jnp.ones(n, bool)
    for a in range(d):
        xa = x[:, a]
        top = origin[a] + jnp.asarray(grid.shape[a] * cs, dtype)
        slack = 4 * jnp.finfo(dtype).eps * (jnp.abs(origin[a]) + jnp.abs(top))  # a few ulps
        inside = inside & (xa >= origin[a] - slack) & (xa <= top + slack)
        t = (xa - origin[a]) / jnp.asarray(cs, dtype)
        t = jnp.clip(jnp.where(jnp.isnan(t), 0.0, t), 0.0, grid.shape[a] - 1)
        cid = cid + (jnp.floor(t).astype(jnp.int32) + 1) * strides[a]
    if valid is not None:
        cid, inside = jnp.where(valid, cid, n_cells), inside | ~valid
    return cid, jnp.sum(~inside, dtype=jnp.int32), strides, n_cells


def _query_cells(cid: Array, strides: list[int], n_cells: int) -> Array:
    """The cells the queries search from: an invalid point's (``n_cells``) replaced by the
    first interior cell, whose 3^d neighbours all exist (its results are masked)."""
    return jnp.where(cid == n_cells, sum(strides), cid)


def _strip_words(xq, cq, xs, start, strides, window: int, self_pos, radius):
    """Bit words ``(R n_words, Q)`` of the candidates within ``radius`` of each query, and
    the strip starts ``lo`` (R, Q). ``xq``/``xs``: query / sorted source coordinates (d x
    arrays); ``cq`` the queries' cell ids; ``self_pos`` (Q,) the sorted position of the query
    itself among the sources (excluded) or ``None``."""
    nq, ns = cq.shape[0], xs[0].shape[0]
    n_words = -(-window // _WORD)
    offsets = _strip_offsets(strides)
    lo = jnp.stack([start[cq + off - 1] for off in offsets])  # (R, Q) strip starts
    hi = jnp.minimum(jnp.stack([start[cq + off + 2] for off in offsets]), lo + window)
    trips = (jnp.max(hi - lo) + _UNROLL - 1) // _UNROLL  # chunks of the longest strip
    r2 = radius * radius

    lane = lax.iota(jnp.int32, _UNROLL)[:, None]  # (U, 1): the candidates of one chunk

    def chunk(j, words):
        r, t = j // trips, j % trips  # strip, chunk of _UNROLL candidates
        p = lo[r][None, :] + t * _UNROLL + lane  # (U, Q) candidate positions
        pc = jnp.minimum(p, ns - 1)
        d2 = sum((xs[k][pc] - xq[k][None, :]) ** 2 for k in range(len(xs)))
        ok = (p < hi[r][None, :]) & (d2 < r2)
        if self_pos is not None:
            ok = ok & (pc != self_pos[None, :])
        # the U bits of each query, OR-ed as a pairwise tree (element-wise: one fusion, few ops)
        bits = pairwise(ok.astype(jnp.uint32) << lane.astype(jnp.uint32), jnp.bitwise_or)
        w = r * n_words + (t * _UNROLL) // _WORD
        shift = ((t * _UNROLL) % _WORD).astype(jnp.uint32)
        return lax.dynamic_update_index_in_dim(words, words[w] | (bits << shift), w, 0)

    n_strips = len(offsets)
    words = lax.fori_loop(0, n_strips * trips, chunk, jnp.zeros((n_strips * n_words, nq), jnp.uint32))
    return words, lo, n_words


def _compact(words, lo, n_words: int, order, capacity: int, default):
    """Slot ``s`` of each query holds its ``s``-th candidate (sources in original ids);
    returns ``idx, mask`` (capacity, Q) and the candidate count (Q,)."""
    nq, ns = words.shape[1], order.shape[0]
    bases = [lo[w // n_words] + (w % n_words) * _WORD for w in range(words.shape[0])]
    counts = lax.population_count(words).astype(jnp.int32)
    slot = lax.iota(jnp.int32, capacity)[:, None]
    total = jnp.zeros(nq, jnp.int32)
    word = jnp.zeros((capacity, nq), jnp.uint32)
    before = jnp.zeros((capacity, nq), jnp.int32)
    base = jnp.zeros((capacity, nq), jnp.int32)
    for w in range(words.shape[0]):
        here = slot >= total[None, :]
        word = jnp.where(here, words[w][None, :], word)
        before = jnp.where(here, total[None, :], before)
        base = jnp.where(here, bases[w][None, :], base)
        total = total + counts[w]
    mask = slot < total[None, :]
    p = jnp.minimum(base + _select_bit(word, slot - before), ns - 1)
    idx = jnp.where(mask, order[p], default[None, :])
    return idx, mask, total


def _result(idx, mask, total, max_cell, outside, radius, grid: CellGrid, capacity: int, cell_capacity: int):
    """The search result with its status flags (module docstring)."""
    max_count = jnp.max(total)
    overflow = (max_count > capacity) | (max_cell > cell_capacity) | (outside > 0) | (radius > grid.cell_size)
    return NeighbourSearch(
        neighbours=Neighbours(idx=idx, mask=mask),
        overflow=overflow,
        max_count=max_count,
        max_cell_count=max_cell,
        outside=outside,
    )


def build(
    x: Array, grid: CellGrid, radius, capacity: int, cell_capacity: int, valid: Array | None = None
) -> NeighbourSearch:
    """Neighbour lists of the positions ``x`` (N, d), m: every ``j != i`` with
    ``|x_j - x_i| < radius`` in the first slots of ``(capacity, N)``, ordered by cell and,
    within a cell, by index; the other slots are masked and hold ``i``.

    ``valid`` (N,) bool, optional: the entries that take part. An invalid entry (an empty
    slot of a fixed-size buffer, :mod:`jaxfsi.fluid.slabs`) lists nobody, nobody lists it,
    and it is neither counted in a cell nor outside the grid, wherever it lies. The lists of
    the valid entries are those of the valid entries alone, in the same order.

    ``capacity`` and ``cell_capacity`` are static ints; ``radius`` (m) may be traced and must
    not exceed ``grid.cell_size`` (else ``ValueError`` if concrete, ``overflow`` if traced).
    jit-compatible; distances are computed in the dtype of ``x``.
    """
    x = jnp.asarray(x)
    _check_args(x, grid, radius, capacity, cell_capacity)
    n = x.shape[0]
    if n == 0:
        empty = jnp.zeros((capacity, 0), jnp.int32)
        z = jnp.zeros((), jnp.int32)
        return NeighbourSearch(Neighbours(empty, empty.astype(bool)), jnp.zeros((), bool), z, z, z)
    radius = jnp.asarray(radius, x.dtype)
    cid, outside, strides, n_cells = _cells(x, grid, valid)
    scid, order = _sort_by_cell(cid, n_cells + (valid is not None))
    start = jnp.searchsorted(scid, lax.iota(jnp.int32, n_cells + 1)).astype(jnp.int32)
    max_cell = jnp.max(start[1:] - start[:-1])
    xs = [x[order, a] for a in range(x.shape[1])]  # sorted coordinates, d x (N,)
    q = lax.iota(jnp.int32, n)  # sorted position of each sorted particle
    cq = scid if valid is None else _query_cells(scid, strides, n_cells)
    # queries in the sorted order (neighbouring queries share candidates: cache friendly)
    words, lo, n_words = _strip_words(xs, cq, xs, start, strides, 3 * cell_capacity, q, radius)
    inv = jnp.zeros(n, jnp.int32).at[order].set(q)
    idx, mask, total = _compact(words[:, inv], lo[:, inv], n_words, order, capacity, q)
    if valid is not None:
        idx, mask, total = _masked(idx, mask, total, valid, q)
    return _result(idx, mask, total, max_cell, outside, radius, grid, capacity, cell_capacity)


def _masked(idx: Array, mask: Array, total: Array, valid: Array, default: Array):
    """The lists of the invalid queries emptied (their slots masked, holding ``default``)."""
    mask = mask & valid[None, :]
    return jnp.where(mask, idx, default[None, :]), mask, jnp.where(valid, total, 0)


def build_cross(
    x: Array, sources: Array, grid: CellGrid, radius, capacity: int, cell_capacity: int, valid: Array | None = None
) -> NeighbourSearch:
    """For each query point ``x`` (N, d), every source point ``sources`` (M, d) with
    ``|y_k - x_i| < radius``, in the first slots of ``(capacity, N)`` (masked slots hold 0).
    ``valid`` (N,): the queries that take part (as for :func:`build`; an invalid query lists
    no source and is not counted outside).

    Used for the particle-facet lists (sources: facet centres). ``overflow``, ``max_count``,
    ``max_cell_count`` (sources per cell) and ``outside`` (queries *or* sources outside
    the grid box) mean what they mean for :func:`build`.
    """
    x, sources = jnp.asarray(x), jnp.asarray(sources)
    _check_args(x, grid, radius, capacity, cell_capacity)
    _check_args(sources, grid, radius, capacity, cell_capacity)
    n, m = x.shape[0], sources.shape[0]
    if n == 0 or m == 0:
        idx = jnp.zeros((capacity, n), jnp.int32)
        z = jnp.zeros((), jnp.int32)
        return NeighbourSearch(Neighbours(idx, idx.astype(bool)), jnp.zeros((), bool), z, z, z)
    radius = jnp.asarray(radius, x.dtype)
    cid_s, out_s, strides, n_cells = _cells(sources.astype(x.dtype), grid)
    cid_q, out_q, _, _ = _cells(x, grid, valid)
    if valid is not None:
        cid_q = _query_cells(cid_q, strides, n_cells)
    scid, order = _sort_by_cell(cid_s, n_cells)
    start = jnp.searchsorted(scid, lax.iota(jnp.int32, n_cells + 1)).astype(jnp.int32)
    max_cell = jnp.max(start[1:] - start[:-1])
    xs = [sources[order, a].astype(x.dtype) for a in range(x.shape[1])]
    xq = [x[:, a] for a in range(x.shape[1])]
    words, lo, n_words = _strip_words(xq, cid_q, xs, start, strides, 3 * cell_capacity, None, radius)
    idx, mask, total = _compact(words, lo, n_words, order, capacity, jnp.zeros(n, jnp.int32))
    if valid is not None:
        idx, mask, total = _masked(idx, mask, total, valid, jnp.zeros(n, jnp.int32))
    return _result(idx, mask, total, max_cell, out_s + out_q, radius, grid, capacity, cell_capacity)


_build_jit = jax.jit(build, static_argnames=("capacity", "cell_capacity"))


def build_with_reallocation(
    x: Array, grid: CellGrid, radius: float, capacity: int, cell_capacity: int, max_capacity: int = 256
) -> tuple[NeighbourSearch, int, int]:
    """Host-side helper: a jitted :func:`build`, rebuilt with larger capacities while
    ``overflow`` is set (slots to ``max_count`` + 25 %, cell capacity doubled until it holds
    the fullest cell). Returns ``(result, capacity, cell_capacity)`` actually used.

    Raises ``ValueError`` if particles lie outside the grid box or more than
    ``max_capacity`` slots would be needed.
    """
    r = float(radius)
    if not r > 0.0:
        raise ValueError(f"radius must be > 0 (got radius={radius!r})")
    if r > grid.cell_size:
        raise ValueError(f"radius={r} exceeds the grid's cell size {grid.cell_size}")
    n = int(np.shape(x)[0])
    while True:
        res = _build_jit(x, grid, r, capacity, cell_capacity)
        if not bool(res.overflow):
            return res, capacity, cell_capacity
        n_out = int(res.outside)
        if n_out:
            raise ValueError(f"{n_out} of {n} particles lie outside the grid box {grid.origin.tolist()}..{grid.upper}")
        grew = False
        max_cell = int(res.max_cell_count)
        if max_cell > cell_capacity:
            while cell_capacity < max_cell:
                cell_capacity *= 2
            grew = True
        count = int(res.max_count)
        if count > capacity:
            if count > max_capacity:
                raise ValueError(f"{count} neighbours needed (max_count) exceed max_capacity={max_capacity}")
            capacity = min(max(capacity + 1, math.ceil(1.25 * count)), max_capacity)
            grew = True
        if not grew:  # pragma: no cover - overflow without a cause the host can fix
            raise RuntimeError("neighbour search overflowed without a reallocatable cause")


def brute_force(x, radius: float) -> list[set[int]]:
    """NumPy ``O(N^2)`` reference (tests only): ``{j != i : |x_j - x_i| < radius}`` per ``i``
    (squared distances compared with ``radius**2``)."""
    x = np.asarray(x, dtype=np.float64)
    x = x.reshape(x.shape[0], -1)
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    close = d2 < float(radius) ** 2
    np.fill_diagonal(close, False)
    return [set(np.flatnonzero(row).tolist()) for row in close]
