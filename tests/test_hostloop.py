"""The host loop's rules on a program without JAX (jaxfsi/hostloop.py): a chunk whose lists
overflow is thrown away and re-run from its start with grown buffers, initial lists that
overflow start the run again, and neither changes the records."""

import dataclasses

import numpy as np
import pytest

from jaxfsi.errors import SimulationError
from jaxfsi.hostloop import ChunkProgram, run_chunks


@dataclasses.dataclass(frozen=True)
class Lists:
    overflow: bool
    outside: int = 0
    builds: int = 1


@dataclasses.dataclass(frozen=True)
class State:
    t: float
    x: float  # a value stepped as x <- 0.5 x + 1
    need: int  # slots the lists need after this state's builds
    overflow: bool


class Toy(ChunkProgram):
    """``x <- 0.5 x + 1`` per step; the lists need ``need(step)`` slots of ``capacity``."""

    def __init__(self, capacity, need, outside_at=None):
        self.capacity, self.need, self.outside_at = capacity, need, outside_at
        self.calls = []  # (first step, n, capacity) of every chunk call
        self.starts = 0

    def start(self):
        self.starts += 1
        need = self.need(0)
        return State(0.0, 0.0, need, need > self.capacity), {"t": np.zeros(1), "x": np.zeros(1)}

    def chunk(self, state, n, length):
        k0 = round(state.t)
        self.calls.append((k0, n, self.capacity))
        x, xs, need, over = state.x, [], state.need, state.overflow
        for k in range(k0 + 1, k0 + n + 1):
            x = 0.5 * x + 1.0
            xs.append(x)
            need = max(need, self.need(k))
            over = over or self.need(k) > self.capacity
        rows = {"t": np.arange(k0 + 1, k0 + length + 1, dtype=float), "x": np.array(xs + [0.0] * (length - n))}
        return State(float(k0 + n), x, need, over), rows

    def flatten(self, records):
        return records

    def first_failure(self, records):
        return None

    def lists(self, state):
        outside = int(self.outside_at is not None and round(state.t) >= self.outside_at)
        return Lists(overflow=state.overflow or bool(outside), outside=outside)

    def cleared(self, state):
        return dataclasses.replace(state, overflow=False)

    def grow(self, lists):
        self.capacity *= 2

    def regrow(self, state, lists):
        self.grow(lists)
        return dataclasses.replace(state, overflow=state.need > self.capacity)


def _exact(steps):
    x, out = 0.0, [0.0]
    for _ in range(steps):
        x = 0.5 * x + 1.0
        out.append(x)
    return np.array(out)


def test_a_chunk_that_overflows_is_run_again_from_its_start():
    """The need rises past the capacity at step 25: the call covering it (steps 21-30, rows of
    10) is run again with the doubled capacity; the records equal the exact map's (1e-15)."""
    prog = Toy(capacity=4, need=lambda k: 6 if k >= 25 else 3)
    res = run_chunks(prog, 40, chunk=20, rows=10, progress=False)
    assert res.reallocations == 1 and prog.starts == 1
    assert prog.calls == [(0, 10, 4), (10, 10, 4), (20, 10, 4), (20, 10, 8), (30, 10, 8)]
    np.testing.assert_allclose(res.records["x"], _exact(40), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(res.records["t"], np.arange(41.0))
    assert res.rerun_time_s >= 0.0 and res.steps == 40


def test_initial_lists_that_overflow_start_the_run_again():
    """Too small for the initial lists: the run starts again with grown buffers (twice here:
    4 -> 8 -> 16 for a need of 10) and no chunk is ever called with the small ones."""
    prog = Toy(capacity=4, need=lambda k: 10)
    res = run_chunks(prog, 12, rows=8, progress=False)
    assert prog.starts == 3 and res.reallocations == 2
    assert {cap for _, _, cap in prog.calls} == {16}
    np.testing.assert_allclose(res.records["x"], _exact(12), rtol=0, atol=1e-15)


def test_a_particle_outside_the_box_stops_the_run_with_its_steps():
    prog = Toy(capacity=4, need=lambda k: 3, outside_at=7)
    with pytest.raises(SimulationError, match=r"left the domain box during steps 6\.\.10 in the fluid"):
        run_chunks(prog, 20, rows=5, progress=False)
