"""Cell-list neighbour search against an O(N^2) brute force: exact sets, overflow flags,
reallocation, particles outside the box, lattice counts, argument errors."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.fluid.cells import (
    CellGrid,
    NeighbourSearch,
    _build_jit,
    _sort_by_cell,
    brute_force,
    build,
    build_cross,
    build_with_reallocation,
    make_grid,
)

# The jitted build that build_with_reallocation uses: tests sharing shapes share compiles.
jbuild = _build_jit


def lists(res: NeighbourSearch) -> list[list[int]]:
    """Valid neighbour indices of each particle, in slot order."""
    idx = np.asarray(res.neighbours.idx)
    mask = np.asarray(res.neighbours.mask)
    return [idx[mask[:, i], i].tolist() for i in range(idx.shape[1])]


def assert_exact(res: NeighbourSearch, x, radius):
    """Exact set equality with the brute force, no duplicates, no self, valid padding."""
    n = len(x)
    ref = brute_force(x, radius)
    idx = np.asarray(res.neighbours.idx)
    mask = np.asarray(res.neighbours.mask)
    assert idx.shape == mask.shape and idx.shape[1] == n and idx.dtype == np.int32
    assert np.all((idx >= 0) & (idx < n)), "every slot, masked or not, holds a valid index"
    assert np.all(mask[1:] <= mask[:-1]), "valid slots come first"
    assert np.all(idx[~mask] == np.broadcast_to(np.arange(n), idx.shape)[~mask]), "masked slots hold i"
    for i, got in enumerate(lists(res)):
        assert len(got) == len(set(got)), f"duplicate neighbour of {i}"
        assert i not in got, f"{i} lists itself"
        assert set(got) == ref[i], f"particle {i}: {sorted(set(got) ^ ref[i])} differ"
    assert int(res.max_count) == max(len(s) for s in ref)
    assert not bool(res.overflow)


def needs(x, grid: CellGrid, radius) -> tuple[int, int]:
    """(max neighbour count, max cell occupancy) from NumPy, rounded up to shared shapes."""
    x = np.asarray(x).reshape(len(x), -1)
    cell = np.clip(np.floor((x - np.asarray(grid.origin)) / grid.cell_size), 0, np.asarray(grid.shape) - 1)
    _, occupancy = np.unique(cell.astype(int), axis=0, return_counts=True)
    count = max(len(s) for s in brute_force(x, radius))
    return 32 * math.ceil((count + 1) / 32), 1 << int(occupancy.max() - 1).bit_length()


def points(kind: str, n: int, d: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    uniform = rng.random((n, d))
    if kind == "uniform":
        return uniform
    centres = rng.random((5, d))  # clustered: Gaussian blobs, clipped into the box
    x = np.clip(centres[rng.integers(0, 5, n)] + 0.05 * rng.standard_normal((n, d)), 0.0, 1.0)
    return x if kind == "clustered" else np.concatenate([x[: n // 2], uniform[n // 2 :]])


@pytest.mark.parametrize(
    "kind, n, d, radius",
    [
        ("uniform", 500, 2, 0.12),
        ("uniform", 2000, 2, 0.067),
        ("clustered", 2000, 2, 0.03),
        ("mixed", 1000, 1, 0.002),
    ],
)
def test_random_points_match_brute_force(kind, n, d, radius):
    x = points(kind, n, d, seed=n + d)
    grid = make_grid(np.zeros(d), np.ones(d), radius)
    capacity, cell_capacity = needs(x, grid, radius)
    res = jbuild(jnp.asarray(x), grid, radius, capacity, cell_capacity)
    assert_exact(res, x, radius)
    assert int(res.outside) == 0


def test_concrete_radius_inside_a_jitted_step():
    """``build`` inside a user's jit with the radius a Python constant equals the jitted
    build with a traced radius (and the brute force)."""
    x = points("uniform", 500, 2, seed=502)  # the points of the 500-uniform case
    grid = make_grid([0.0, 0.0], [1.0, 1.0], 0.12)
    capacity, cell_capacity = needs(x, grid, 0.12)
    traced = jbuild(jnp.asarray(x), grid, 0.1, capacity, cell_capacity)
    step = jax.jit(lambda x: build(x, grid, 0.1, capacity, cell_capacity).neighbours)
    nbr = step(jnp.asarray(x))
    assert np.array_equal(np.asarray(nbr.idx), np.asarray(traced.neighbours.idx))
    assert np.array_equal(np.asarray(nbr.mask), np.asarray(traced.neighbours.mask))
    assert_exact(traced, x, 0.1)


def test_overflow_sets_flag_and_reallocation_recovers():
    x = points("uniform", 2000, 2, seed=2002)  # the points of the 2000-uniform case
    radius = 0.067
    grid = make_grid([0.0, 0.0], [1.0, 1.0], radius)
    ref = brute_force(x, radius)
    true_max = max(len(s) for s in ref)
    occupancy = needs_occupancy(x, grid)

    cramped = jbuild(jnp.asarray(x), grid, radius, 8, 4)  # 8 slots, cells of 4: both overflow
    assert bool(cramped.overflow)
    assert int(cramped.max_cell_count) == occupancy > 4
    assert int(cramped.max_count) <= true_max  # a lower bound while cells overflow

    # the helper's next try: slots to max_count + 25 %, cell capacity doubled past the fullest cell
    capacity = max(9, math.ceil(1.25 * int(cramped.max_count)))
    cell_capacity = 4 * 2 ** math.ceil(math.log2(occupancy / 4))
    assert capacity < true_max
    small = jbuild(jnp.asarray(x), grid, radius, capacity, cell_capacity)
    assert bool(small.overflow)
    assert int(small.max_count) == true_max  # exact now that no cell overflows
    for i, got in enumerate(lists(small)):  # what was kept is right, only truncated
        assert set(got) <= ref[i] and len(got) == min(len(ref[i]), capacity)

    res, capacity, cell_cap = build_with_reallocation(jnp.asarray(x), grid, radius, 8, 4)
    assert_exact(res, x, radius)
    assert capacity == math.ceil(1.25 * true_max) >= true_max and cell_cap == cell_capacity >= occupancy
    assert res.neighbours.slots == capacity

    with pytest.raises(ValueError, match="max_capacity"):
        build_with_reallocation(jnp.asarray(x), grid, radius, 8, 4, max_capacity=true_max - 1)


def needs_occupancy(x, grid: CellGrid) -> int:
    cell = np.clip(np.floor((x - np.asarray(grid.origin)) / grid.cell_size), 0, np.asarray(grid.shape) - 1)
    return int(np.unique(cell.astype(int), axis=0, return_counts=True)[1].max())


def test_particles_outside_the_box_set_overflow_and_are_still_searched():
    x = points("uniform", 2000, 2, seed=2002)
    x[:3] = [[-0.02, 0.5], [1.01, 0.3], [0.4, 1.5]]  # three particles outside
    radius = 0.067
    grid = make_grid([0.0, 0.0], [1.0, 1.0], radius)
    capacity, cell_capacity = needs(x, grid, radius)
    res = jbuild(jnp.asarray(x), grid, radius, capacity, cell_capacity)
    assert bool(res.overflow) and int(res.outside) == 3
    # clamping into the edge cells loses nothing (cells >= radius): the lists are exact anyway
    ref = brute_force(x, radius)
    assert [set(s) for s in lists(res)] == ref
    with pytest.raises(ValueError, match="3 of 2000 particles"):
        build_with_reallocation(jnp.asarray(x), grid, radius, capacity, cell_capacity)


def test_box_corners_are_inside():
    grid = make_grid([0.1, -0.3], [0.7, 0.2], 0.07)
    assert grid.cell_size >= 0.07
    assert all(u >= b for u, b in zip(grid.upper, (0.7, 0.2)))
    x = jnp.asarray([[0.1, -0.3], [0.7, 0.2], [0.1, 0.2], [0.7, -0.3], [0.4, 0.0]])
    res = jbuild(x.astype(jnp.float32), grid, 0.07, 4, 4)  # float32: the harder rounding
    assert int(res.outside) == 0 and not bool(res.overflow)


def square_lattice(m: int, dx: float) -> np.ndarray:
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    return np.stack([i.ravel(), j.ravel()], axis=1) * dx


def hex_lattice(m: int, dx: float) -> np.ndarray:
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    return np.stack([(i + 0.5 * (j % 2)).ravel(), (j * math.sqrt(3) / 2).ravel()], axis=1) * dx


@pytest.mark.parametrize(
    "lattice, dx, scale, interior",
    [
        (square_lattice, 1.0, 1.0, 24),  # a^2 + b^2 < 9 exactly: (3,0) and (0,3) excluded
        (square_lattice, 1.0, 1.0 + 1e-9, 28),  # just above 3 dx: they come in
        (hex_lattice, 1.0, 1.0 - 1e-6, 30),  # shells 1, sqrt3, 2, sqrt7 (6+6+6+12)
        (hex_lattice, 1.0, 1.0 + 1e-6, 36),  # + the shell at 3 dx
        (square_lattice, 1.0, 1.0, None),  # shifted by 0.1 dx: rounding decides at 3 dx
    ],
)
def test_lattice_counts(lattice, dx, scale, interior):
    """h = 1.5 dx, radius 2h = 3 dx (times ``scale``): every count equals the brute force,
    and the interior count the hand count. One grid for all (a shared compile)."""
    m = 24
    x = lattice(m, dx) + (0.1 * dx if interior is None else 0.0)
    radius = 2 * 1.5 * dx * scale
    grid = make_grid([-dx, -dx], [m * dx, m * dx], 3.0 * dx * (1 + 1e-6))
    res = jbuild(jnp.asarray(x), grid, radius, 48, 32)
    assert_exact(res, x, radius)
    counts = np.asarray(res.neighbours.mask).sum(axis=0)
    away = np.all((x >= x.min(axis=0) + 3.5 * dx) & (x <= x.max(axis=0) - 3.5 * dx), axis=1)
    assert away.sum() > 100
    if interior is not None:
        assert np.all(counts[away] == interior)


def test_float32_positions():
    x = points("uniform", 2000, 2, seed=2002).astype(np.float32)
    radius = 0.067
    grid = make_grid([0.0, 0.0], [1.0, 1.0], radius)
    capacity, cell_capacity = needs(x, grid, radius)
    res = jbuild(jnp.asarray(x), grid, radius, capacity, cell_capacity)
    ref = brute_force(x, np.float32(radius))  # same float32 points; no pair within rounding of r (fixed seed)
    assert [set(s) for s in lists(res)] == ref


@pytest.mark.parametrize("radius", [0.0, -0.1, float("nan")])
def test_bad_radius(radius):
    with pytest.raises(ValueError, match="radius"):
        make_grid([0.0, 0.0], [1.0, 1.0], radius)
    grid = make_grid([0.0, 0.0], [1.0, 1.0], 0.1)
    with pytest.raises(ValueError, match="radius"):
        build(jnp.zeros((3, 2)), grid, radius, 4, 4)


@pytest.mark.parametrize(
    "lower, upper",
    [([0.0, 0.0], [1.0, 0.0]), ([0.0, 0.0], [1.0, -1.0]), (0.5, 0.5), ([0.0, 0.0], [1.0, 1.0, 1.0])],
)
def test_empty_or_degenerate_box(lower, upper):
    with pytest.raises(ValueError, match="upper"):
        make_grid(lower, upper, 0.1)


def test_radius_larger_than_cells():
    grid = make_grid([0.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="cell size"):
        build(jnp.zeros((3, 1)), grid, 0.2, 4, 4)
    with pytest.raises(ValueError, match="cell size"):
        build_with_reallocation(jnp.zeros((3, 1)), grid, 0.2, 4, 4)


@pytest.mark.parametrize("n_cells", [64, 1 << 40, 1 << 60])
def test_sort_by_cell_paths(n_cells):
    """Packed-key and two-operand sorts give the stable order."""
    cid = np.random.default_rng(0).integers(0, 50, 300).astype(np.int32)
    scid, order = _sort_by_cell(jnp.asarray(cid), n_cells)
    assert np.array_equal(np.asarray(order), np.argsort(cid, kind="stable"))
    assert np.array_equal(np.asarray(scid), np.sort(cid))


# --- cross search (particle -> facet centres) -------------------------------------------

_cross_jit = jax.jit(build_cross, static_argnames=("capacity", "cell_capacity"))


def _cross_reference(x, y, radius):
    d2 = np.sum((np.asarray(x, np.float64)[:, None, :] - np.asarray(y, np.float64)[None, :, :]) ** 2, axis=-1)
    return [set(np.flatnonzero(row < radius**2).tolist()) for row in d2]


@pytest.mark.parametrize("seed", [0, 1])
def test_cross_search_matches_brute_force(seed):
    """Every source within the radius of each query, exactly once, for random queries and
    sources (facet centres on a polyline plus random points)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, size=(1500, 2))
    t = np.linspace(0.0, 1.0, 200)
    y = np.concatenate([np.stack([t, 0.0 * t + 0.5], 1), rng.uniform(0.0, 1.0, size=(100, 2))])
    grid = make_grid([0.0, 0.0], [1.0, 1.0], 0.03)
    res = _cross_jit(jnp.asarray(x), jnp.asarray(y), grid, 0.03, capacity=24, cell_capacity=16)
    assert not bool(res.overflow)
    ref = _cross_reference(x, y, 0.03)
    got = lists(res)
    assert all(len(g) == len(set(g)) for g in got), "no duplicates"
    assert [set(g) for g in got] == ref
    assert int(res.max_count) == max(len(r) for r in ref)


def test_cross_search_flags_overflow():
    """Too few slots or too small a cell capacity raises the flag (never a silent drop)."""
    t = np.linspace(0.0, 1.0, 400)
    y = np.stack([t, 0.5 + 0.0 * t], 1)
    x = np.array([[0.5, 0.5], [0.2, 0.51]])
    grid = make_grid([0.0, 0.0], [1.0, 1.0], 0.05)
    few_slots = _cross_jit(jnp.asarray(x), jnp.asarray(y), grid, 0.05, capacity=8, cell_capacity=32)
    assert bool(few_slots.overflow) and int(few_slots.max_count) > 8
    small_cells = _cross_jit(jnp.asarray(x), jnp.asarray(y), grid, 0.05, capacity=64, cell_capacity=4)
    assert bool(small_cells.overflow) and int(small_cells.max_cell_count) > 4


def test_invalid_entries_take_no_part_and_leave_the_valid_lists_as_they_are():
    """A ``valid`` mask (the empty slots of the slabs' buffers, jaxfsi/fluid/slabs.py):
    invalid entries scattered anywhere, inside the box and outside it, list nobody, are
    listed by nobody and count neither in a cell nor outside; every valid entry's list is
    that of a build of the valid entries alone, in the same slot order (the order the slab
    decomposition's exactness rests on); the cross search likewise for its queries."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 1.0, size=(600, 2))
    valid = rng.uniform(size=600) > 0.3
    x[~valid] = rng.uniform(-3.0, 3.0, size=((~valid).sum(), 2))  # many outside the box
    ids = np.flatnonzero(valid)
    grid = make_grid([0.0, 0.0], [1.0, 1.0], 0.07)
    masked = jbuild(jnp.asarray(x), grid, 0.07, capacity=40, cell_capacity=24, valid=jnp.asarray(valid))
    alone = jbuild(jnp.asarray(x[valid]), grid, 0.07, capacity=40, cell_capacity=24)
    assert not bool(masked.overflow) and int(masked.outside) == 0
    got, ref = lists(masked), lists(alone)
    assert [got[i] for i in ids] == [ids[r].tolist() for r in ref]
    assert all(got[i] == [] for i in np.flatnonzero(~valid))
    assert int(masked.max_count) == int(alone.max_count)
    assert int(masked.max_cell_count) == int(alone.max_cell_count)
    facets = rng.uniform(0.0, 1.0, size=(80, 2))
    cm = _cross_jit(
        jnp.asarray(x), jnp.asarray(facets), grid, 0.07, capacity=16, cell_capacity=16, valid=jnp.asarray(valid)
    )
    ca = _cross_jit(jnp.asarray(x[valid]), jnp.asarray(facets), grid, 0.07, capacity=16, cell_capacity=16)
    assert int(cm.outside) == 0 and not bool(cm.overflow)
    gc, rc = lists(cm), lists(ca)
    assert [gc[i] for i in ids] == rc and all(gc[i] == [] for i in np.flatnonzero(~valid))
    # without the mask the same points overflow (outside the box): the mask is what hides them
    out_of_box = int(np.sum(np.any((x < 0.0) | (x > grid.upper[0]), axis=1)))
    assert (
        out_of_box > 100
        and int(jbuild(jnp.asarray(x), grid, 0.07, capacity=40, cell_capacity=24).outside) == out_of_box
    )
