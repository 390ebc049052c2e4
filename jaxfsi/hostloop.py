"""The one host loop: compiled chunks of steps, run and checked on the host.

Every run, coupled or fluid-only, 1-D or 2-D, is a :class:`ChunkProgram`: a compiled chunk
``(state, n) -> (state, records)`` of a fixed number of rows (the first ``n`` of them steps,
:func:`jaxfsi.scan.masked_scan`) and the host-side rules that go with it: how its records
flatten to NumPy arrays, where a record says NaN or blow-up, the neighbour lists the state
carries and how to grow them. :func:`run_chunks` runs ``steps`` steps of it:

- a chunk whose lists overflowed is re-run from its start with grown buffers (a neighbour
  is never dropped); a particle outside the search grid stops the run;
- a NaN or blow-up stops the run with :class:`~jaxfsi.errors.SimulationError` naming the
  step and the subdomain, after ``on_chunk`` received the chunk's valid rows;
- a progress bar on stderr for runs longer than a couple of seconds;
- timing: ``compile_time_s`` is compiling only (tracing, lowering, XLA, measured by
  :class:`~jaxfsi.compilation.CompileMeter`, wherever it happened), ``wall_time_s`` is the
  stepping of the chunks that were kept, ``rerun_time_s`` the stepping of chunks thrown away
  because a buffer overflowed, and of the rebuild of their lists.
"""

from __future__ import annotations

import abc
import dataclasses
import time
from collections.abc import Callable

import numpy as np

from .compilation import CompileMeter, CompileStats
from .errors import SimulationError
from .io.progress import Progress


@dataclasses.dataclass(frozen=True)
class Failure:
    """The first bad row of a chunk: ``row`` (0-based), ``kind`` (what went wrong) and
    ``where`` (the subdomain: ``fluid``, ``solid``, ``fluid and solid`` or ``coupled system``)."""

    row: int
    kind: str
    where: str


class ChunkProgram(abc.ABC):
    """A run as the host loop sees it. Subclasses hold the model and the structure (scheme,
    search configuration) and compile their chunk through module-level ``jax.jit`` functions,
    so that a second run of the same structure compiles nothing."""

    @abc.abstractmethod
    def start(self):
        """``(state, records0)``: the initial state and its record, flattened (1 row)."""

    @abc.abstractmethod
    def chunk(self, state, n: int, length: int):
        """``(state, records)`` after ``n <= length`` steps; ``records`` a pytree of ``length``
        rows (device arrays; the rows past ``n`` are padding)."""

    @abc.abstractmethod
    def flatten(self, records) -> dict[str, np.ndarray]:
        """The chunk's records as NumPy arrays, one row per step."""

    @abc.abstractmethod
    def first_failure(self, records: dict[str, np.ndarray]) -> Failure | None:
        """The first row with NaN or a blow-up, if any."""

    def lists(self, state):
        """The neighbour lists the state carries (``None``: none)."""
        return None

    def cleared(self, state):
        """``state`` with its lists' status flags cleared (before a chunk)."""
        return state

    def regrow(self, state, lists):
        """After a chunk whose ``lists`` overflowed: the program grows its capacities and
        returns ``state`` (the chunk's start) with fresh lists of them."""
        raise NotImplementedError

    def accepted(self, records: dict[str, np.ndarray]) -> None:  # noqa: B027 (optional hook)
        """Called with every chunk that was kept (e.g. to accumulate a blow-up scale)."""

    initial_builds: int = 0  # list builds done by ``start``


@dataclasses.dataclass
class LoopResult:
    """What :func:`run_chunks` returns. ``records``: every flattened record field, the initial
    state first (``steps + 1`` rows). Times in s; ``compile`` the compile work seen."""

    records: dict[str, np.ndarray]
    state: object
    steps: int
    wall_time_s: float
    compile_time_s: float
    rerun_time_s: float
    builds: int
    reallocations: int
    compile: CompileStats


def overflow_error(lists, done: int, length: int, t: float) -> SimulationError | None:
    """A particle outside the search grid (it left the domain box) as an error, else None."""
    outside = int(lists.outside)
    if outside > 0:
        return SimulationError(
            f"{outside} particles left the domain box during steps {done + 1}..{done + length} in the fluid",
            done + 1,
            "fluid",
            t,
        )
    return None


def compiled_length(chunk: int) -> int:
    """The row count a chunk of ``chunk`` steps is compiled for: the next power of two (the
    rows past ``chunk`` are masked), so that runs whose chunks differ by less than 2x (another
    end time, another step) share one compiled program."""
    return 1 << max(0, int(chunk) - 1).bit_length()


def run_chunks(
    program: ChunkProgram,
    steps: int,
    *,
    chunk: int | None = None,
    on_chunk: Callable[[dict[str, np.ndarray], object], None] | None = None,
    progress: bool = True,
    label: str = "run",
) -> LoopResult:
    """Run ``steps`` steps of ``program`` in chunks of ``chunk`` (default: all at once).

    One compiled chunk length, :func:`compiled_length` of ``chunk``, serves the whole run
    (the rows past each chunk's steps are masked).
    ``on_chunk(records, state)`` gets the initial record first, then every kept chunk's
    records and the state after it (and, before an error is raised, the valid rows of the
    failing chunk with the state before it).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1 (got {steps})")
    chunk = max(1, min(chunk or steps, steps))
    rows = compiled_length(chunk)
    with CompileMeter() as meter:
        state, rec0 = program.start()
        if on_chunk:
            on_chunk(rec0, state)
        parts = [rec0]
        done, builds, reallocs = 0, program.initial_builds, 0
        wall, rerun = 0.0, 0.0
        bar = Progress(steps, label=label, enabled=progress)
        try:
            while done < steps:
                length = min(chunk, steps - done)
                c0, t0 = meter.snapshot().seconds, time.perf_counter()
                new, rec = program.chunk(program.cleared(state), length, rows)
                lists = program.lists(new)
                if lists is not None and bool(lists.overflow):
                    err = overflow_error(lists, done, length, float(np.asarray(state.t)))
                    if err is not None:
                        raise err
                    state = program.regrow(state, lists)
                    reallocs += 1
                    rerun += (time.perf_counter() - t0) - (meter.snapshot().seconds - c0)
                    continue
                recs = {k: v[:length] for k, v in program.flatten(rec).items()}
                wall += (time.perf_counter() - t0) - (meter.snapshot().seconds - c0)
                bad = program.first_failure(recs)
                if bad is not None:
                    if on_chunk and bad.row > 0:
                        on_chunk({k: v[: bad.row] for k, v in recs.items()}, state)
                    step = done + bad.row + 1
                    t_last = float(recs["t"][bad.row - 1]) if bad.row > 0 else float(np.asarray(state.t))
                    raise SimulationError(
                        f"{bad.kind} at step {step} in the {bad.where} (last good time t = {t_last:.6g} s)",
                        step,
                        bad.where,
                        t_last,
                    )
                if lists is not None:
                    builds += int(lists.builds)
                program.accepted(recs)
                state = new
                done += length
                parts.append(recs)
                if on_chunk:
                    on_chunk(recs, state)
                bar.update(done, f"t = {float(recs['t'][-1]):.4g} s")
        finally:
            bar.close()
    stats = meter.stats
    records = {k: np.concatenate([p[k] for p in parts], axis=0) for k in rec0}
    return LoopResult(
        records=records,
        state=state,
        steps=steps,
        wall_time_s=max(wall, 0.0),
        compile_time_s=stats.seconds,
        rerun_time_s=max(rerun, 0.0),
        builds=builds,
        reallocations=reallocs,
        compile=stats,
    )
