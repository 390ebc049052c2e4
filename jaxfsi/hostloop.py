"""The one host loop: compiled chunks of steps, run and checked on the host.

Every run, coupled or fluid-only, 1-D or 2-D, is a :class:`ChunkProgram`: a compiled chunk
``(state, n) -> (state, records)`` of a fixed number of rows (the first ``n`` of them steps,
:func:`jaxfsi.scan.masked_scan`) and the host-side rules that go with it: how its records
flatten to NumPy arrays, where a record says NaN or blow-up, the neighbour lists the state
carries and how to grow them. :func:`run_chunks` runs ``steps`` steps of it:

- a chunk whose lists overflowed is re-run from its start with grown buffers (a neighbour
  is never dropped), and initial lists that overflowed start the run again with grown
  buffers; a particle outside the search grid stops the run;
- a NaN or blow-up stops the run with :class:`~jaxfsi.errors.SimulationError` naming the
  step and the subdomain, after ``on_chunk`` received the chunk's valid rows;
- a progress bar on stderr for runs longer than a couple of seconds;
- checkpoints: ``checkpoint(state, done, host)`` after every ``checkpoint_every`` kept chunks
  and after the last one (``host``: :meth:`ChunkProgram.host_values`); a run given a
  :class:`Restart` continues from such a checkpoint instead of its initial state, and runs on
  exactly as the uninterrupted run would have (same compiled chunk, same state, same host
  values);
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

    def grow(self, lists) -> None:
        """Grow the program's list capacities to what ``lists`` found (the next call of
        :meth:`start` or :meth:`chunk` uses them)."""
        raise NotImplementedError

    def regrow(self, state, lists):
        """After a chunk whose ``lists`` overflowed: the program grows its capacities and
        returns ``state`` (the chunk's start) with fresh lists of them."""
        raise NotImplementedError

    def exported(self, state):
        """The state as the caller sees it (``on_chunk``, checkpoints, the result): by
        default the program's own. A program whose state is laid out for its devices
        (:class:`jaxfsi.simulate_slabs.SlabFlowProgram`) gives the single-device one."""
        return state

    def time(self, state) -> float:
        """The physical time of ``state``, s."""
        return float(np.asarray(state.t))

    def imported(self, state):
        """The inverse of :meth:`exported`: the program's state from a caller's (a restart)."""
        return state

    def accepted(self, records: dict[str, np.ndarray]) -> None:  # noqa: B027 (optional hook)
        """Called with every chunk that was kept (e.g. to accumulate a blow-up scale)."""

    def host_values(self) -> dict:
        """What the program keeps on the host and a resumed run needs (plain JSON values:
        a blow-up scale, the list capacities grown so far)."""
        return {}

    def restore(self, state, host: dict):  # noqa: B027 (optional hook)
        """After :meth:`start`: take ``host`` (from :meth:`host_values`) and return ``state``
        (the fresh initial state, whose structure the saved leaves go into) with the buffers
        those values describe."""
        return state


@dataclasses.dataclass(frozen=True)
class Restart:
    """Where a resumed run starts: ``done`` steps already run, the program's ``host`` values
    then, and ``state(template)``: the saved state, its leaves put into ``template`` (the
    fresh initial state after :meth:`ChunkProgram.restore`, so the structure is the code's)."""

    done: int
    host: dict
    state: Callable[[object], object]


@dataclasses.dataclass
class LoopResult:
    """What :func:`run_chunks` returns. ``records``: every flattened record field, the initial
    state first (``steps + 1`` rows; a resumed run: only the rows it ran). ``steps``: the steps
    run by this call. Times in s; ``compile`` the compile work seen."""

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


#: rows of the compiled chunk: every call runs up to this many steps (the rest masked, about
#: 1 % of a step's cost per masked row, measured on shock-1d and the dam break). Fixed, so
#: that the compiled program does not depend on the number of steps, the end time or the
#: snapshot interval.
CHUNK_ROWS = 256


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}


def run_chunks(
    program: ChunkProgram,
    steps: int,
    *,
    chunk: int | None = None,
    rows: int = CHUNK_ROWS,
    on_chunk: Callable[[dict[str, np.ndarray], object], None] | None = None,
    progress: bool = True,
    label: str = "run",
    restart: Restart | None = None,
    checkpoint: Callable[[object, int, dict], None] | None = None,
    checkpoint_every: int = 1,
) -> LoopResult:
    """Run ``program`` to step ``steps`` in chunks of ``chunk`` steps (default: all at once),
    from its initial state or, given ``restart``, from step ``restart.done``.

    A chunk is what ``on_chunk`` sees (e.g. one snapshot each); it runs as calls of the one
    compiled program of ``rows`` rows, each checked for list overflow, NaN and blow-up.
    ``on_chunk(records, state)`` gets the initial record first (not when restarting), then
    every chunk's records and the state after it (and, before an error is raised, the valid
    rows of the failing chunk with the state at its start). ``checkpoint(state, done, host)``
    follows ``on_chunk`` after every ``checkpoint_every``-th chunk of this call and after the
    last one (``checkpoint_every = 0``: never).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1 (got {steps})")
    if rows < 1:
        raise ValueError(f"rows must be >= 1 (got {rows})")
    if checkpoint_every < 0:
        raise ValueError(f"checkpoint_every must be >= 0 (got {checkpoint_every})")
    first = restart.done if restart is not None else 0
    if not 0 <= first < steps:
        raise ValueError(f"a restart at step {first} of a run of {steps} steps has nothing to run")
    chunk = max(1, min(chunk or steps, steps - first))
    with CompileMeter() as meter:
        state, rec0 = program.start()
        reallocs = 0
        lists = program.lists(state) if restart is None else None
        while lists is not None and bool(lists.overflow):
            # the initial lists did not fit their buffers: grow them and start again, so that
            # the initial record is that of complete lists and no chunk is compiled for
            # buffers known to be too small
            if int(lists.outside) > 0:
                raise SimulationError(
                    f"{int(lists.outside)} particles outside the domain box at the start in the fluid",
                    0,
                    "fluid",
                    program.time(state),
                )
            program.grow(lists)
            state, rec0 = program.start()
            reallocs += 1
            lists = program.lists(state)
        if restart is None:
            if on_chunk:
                on_chunk(rec0, program.exported(state))
            parts = [rec0]
        else:
            template = program.exported(program.restore(state, restart.host))
            state = program.imported(restart.state(template))
            parts = []
        done, builds, kept = first, 0, 0
        wall, rerun = 0.0, 0.0
        bar = Progress(steps - first, label=label, enabled=progress)
        try:
            while done < steps:
                length, start, got, k = min(chunk, steps - done), state, [], 0
                while k < length:
                    n = min(rows, length - k)
                    c0, t0 = meter.snapshot().seconds, time.perf_counter()
                    new, rec = program.chunk(program.cleared(state), n, rows)
                    lists = program.lists(new)
                    if lists is not None and bool(lists.overflow):
                        err = overflow_error(lists, done + k, n, program.time(state))
                        if err is not None:
                            raise err
                        state = program.regrow(state, lists)
                        reallocs += 1
                        rerun += max(0.0, (time.perf_counter() - t0) - (meter.snapshot().seconds - c0))
                        continue
                    recs = {key: v[:n] for key, v in program.flatten(rec).items()}
                    # stepping = the call's time less the compile work inside it (never < 0:
                    # an event that began before t0 is counted whole)
                    wall += max(0.0, (time.perf_counter() - t0) - (meter.snapshot().seconds - c0))
                    bad = program.first_failure(recs)
                    if bad is not None:
                        valid = _concat([*got, {key: v[: bad.row] for key, v in recs.items()}])
                        if on_chunk and valid["t"].shape[0] > 0:
                            on_chunk(valid, program.exported(start))
                        step = done + k + bad.row + 1
                        t_last = float(valid["t"][-1]) if valid["t"].shape[0] else program.time(state)
                        raise SimulationError(
                            f"{bad.kind} at step {step} in the {bad.where} (last good time t = {t_last:.6g} s)",
                            step,
                            bad.where,
                            t_last,
                        )
                    if lists is not None:
                        builds += int(lists.builds)
                    program.accepted(recs)
                    state, k = new, k + n
                    got.append(recs)
                    bar.update(done + k - first, f"t = {float(recs['t'][-1]):.4g} s")
                recs = _concat(got)
                done, kept = done + length, kept + 1
                parts.append(recs)
                saving = checkpoint and checkpoint_every and (kept % checkpoint_every == 0 or done == steps)
                public = program.exported(state) if on_chunk or saving else None
                if on_chunk:
                    on_chunk(recs, public)
                if saving:
                    checkpoint(public, done, program.host_values())
        finally:
            bar.close()
    stats = meter.stats
    records = _concat(parts)
    return LoopResult(
        records=records,
        state=program.exported(state),
        steps=steps - first,
        wall_time_s=max(wall, 0.0),
        compile_time_s=stats.seconds,
        rerun_time_s=max(rerun, 0.0),
        builds=builds,
        reallocations=reallocs,
        compile=stats,
    )
