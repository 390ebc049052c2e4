"""The host loop: jit-compiled chunks of ``lax.scan`` over (macro) steps, checked between
chunks for NaN and blow-up, with a progress bar and a callback that writes results.

The model, the scheme and the state are all arguments of the compiled chunk (not
constants), so changing a physical parameter does not recompile.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .coupling.schemes.base import AbstractScheme
from .coupling.system import CoupledModel, CoupledState, StepRecord
from .errors import SimulationError
from .fluid import verlet
from .io.progress import Progress
from .scan import masked_scan

#: record fields that only the fluid side produces / only the solid side produces
FLUID_FIELDS = ("fluid_kinetic", "fluid_internal", "fluid_momentum", "work_fluid", "wall_impulse", "p_interface")
SOLID_FIELDS = ("solid_kinetic", "solid_strain", "solid_algorithmic", "u_interface", "v_interface", "work_solid")


@dataclasses.dataclass
class RunOutput:
    records: dict[str, np.ndarray]  # every StepRecord field, initial state first (steps + 1 rows)
    state: CoupledState
    steps: int
    wall_time_s: float  # run time after compilation
    compile_time_s: float
    builds: int = 0  # neighbour-list builds (schemes that rebuild them, jaxfsi.coupling.moving)
    reallocations: int = 0  # chunks re-run with grown list buffers
    scheme: AbstractScheme | None = None  # the scheme finally used (grown capacities)


def records_to_numpy(rec: StepRecord) -> dict[str, np.ndarray]:
    return {f.name: np.asarray(getattr(rec, f.name)) for f in dataclasses.fields(rec)}


def _stack0(rec: StepRecord) -> dict[str, np.ndarray]:
    return {k: v[None] for k, v in records_to_numpy(rec).items()}


def _first_bad(recs: dict[str, np.ndarray], names) -> int | None:
    bad = None
    for n in names:
        a = recs[n].reshape(recs[n].shape[0], -1)
        rows = np.nonzero(~np.all(np.isfinite(a), axis=1))[0]
        if rows.size and (bad is None or rows[0] < bad):
            bad = int(rows[0])
    return bad


def check_chunk(recs: dict[str, np.ndarray], first_step: int, energy_scale: float, blow_up: float) -> int:
    """Number of valid rows of a chunk; raises :class:`SimulationError` past them."""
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
        return recs["t"].shape[0]
    row = min(c[0] for c in candidates)
    subs = sorted({c[1] for c in candidates if c[0] == row})
    where = " and ".join(s for s in subs if s != "energy") or "coupled system"
    kind = (
        "non-finite values"
        if any(s != "energy" for s in subs)
        else (f"energy blow-up (|E| > {blow_up:g} x {energy_scale:.4g} J)")
    )
    step = first_step + row
    t = float(recs["t"][row - 1]) if row > 0 else float("nan")
    raise SimulationError(f"{kind} at step {step} in the {where} (last good time t = {t:.6g} s)", step, where, t)


def _compiled_chunk(model, scheme, aux, state, length: int):
    """The compiled chunk ``(model, scheme, aux, state, n) -> (state, records)`` of ``length``
    rows, the first ``n`` of them steps (:func:`masked_scan`)."""

    def run(model, scheme, aux, state, n):
        return masked_scan(lambda c: scheme.step(model, aux, c), state, length, n)

    return jax.jit(run).lower(model, scheme, aux, state, jnp.int32(length)).compile()


def simulate(
    model: CoupledModel,
    scheme: AbstractScheme,
    fluid0,
    solid0,
    steps: int,
    *,
    chunk: int | None = None,
    on_chunk: Callable[[dict[str, np.ndarray], CoupledState], None] | None = None,
    progress: bool = True,
    label: str = "run",
    blow_up: float = 100.0,
) -> RunOutput:
    """Run ``steps`` macro steps of ``scheme`` from the initial fluid and solid states.

    ``on_chunk(records, state)`` is called with the initial record first, then after every
    chunk with that chunk's valid records (before any error is raised), e.g. to write them.
    A NaN, or a total energy above ``blow_up`` x its initial scale, raises
    :class:`SimulationError` naming the step and the subdomain.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1 (got {steps})")
    chunk = min(chunk or steps, steps)
    t0 = time.perf_counter()
    aux = _call("prepare")(scheme, model)
    state = _call("init")(scheme, model, fluid0, solid0)
    rec0 = _stack0(_call("initial_record")(scheme, model, state))
    compiled: dict[int, object] = {}

    def fn(length: int):
        if length not in compiled:
            compiled[length] = _compiled_chunk(model, scheme, aux, state, length)
        return compiled[length]

    fn(chunk)
    compile_time = time.perf_counter() - t0
    e0 = sum(float(rec0[k][0]) for k in ("fluid_kinetic", "fluid_internal", "solid_kinetic", "solid_strain"))
    # gravity's potential energy can turn into kinetic energy (a collapsing column): it is
    # part of the scale that a blow-up is measured against
    gravity = abs(float(rec0["fluid_potential"][0])) + abs(float(rec0["solid_potential"][0]))
    base_scale, wall_work = max(abs(e0) + gravity, 1e-30), 0.0
    if on_chunk:
        on_chunk(rec0, state)
    parts = [rec0]
    bar = Progress(steps, label=label, enabled=progress)
    done, builds, reallocs, rerun_time = 0, 0, 0, 0.0
    t_run = time.perf_counter()
    try:
        while done < steps:
            length = min(chunk, steps - done)
            if state.lists is not None:
                state = dataclasses.replace(state, lists=verlet.clear_flags(state.lists))
            state_new, rec = fn(chunk)(model, scheme, aux, state, jnp.int32(length))
            rec = jax.tree.map(lambda a, k=length: a[:k], rec)
            if state_new.lists is not None:
                lists = jax.device_get(state_new.lists)
                if bool(lists.overflow):
                    tr = time.perf_counter()
                    scheme, state = _regrow(model, scheme, state, lists, done, length)
                    compiled.clear()
                    fn(chunk)
                    reallocs += 1
                    rerun_time += time.perf_counter() - tr
                    continue
                builds += int(lists.builds)
            recs = records_to_numpy(jax.device_get(rec))
            wall_work += float(np.nansum(np.abs(recs["work_walls"])))
            try:
                check_chunk(recs, done + 1, base_scale + wall_work, blow_up)
            except SimulationError as err:
                good = err.step - done - 1
                valid = {k: v[:good] for k, v in recs.items()}
                if on_chunk and good > 0:
                    on_chunk(valid, state)
                raise
            state = state_new
            done += recs["t"].shape[0]
            parts.append(recs)
            if on_chunk:
                on_chunk(recs, state)
            bar.update(done, f"t = {float(recs['t'][-1]):.4g} s")
    finally:
        bar.close()
    wall = time.perf_counter() - t_run - rerun_time
    records = {k: np.concatenate([p[k] for p in parts], axis=0) for k in rec0}
    return RunOutput(
        records=records,
        state=state,
        steps=steps,
        wall_time_s=wall,
        compile_time_s=compile_time + rerun_time,
        builds=builds,
        reallocations=reallocs,
        scheme=scheme,
    )


def _regrow(model, scheme, state, lists, done: int, length: int):
    """After a chunk whose neighbour lists overflowed: the scheme with grown capacities and
    ``state`` (the chunk's start) with fresh lists of them. A particle outside the search
    grid is a :class:`SimulationError` (it left the tank)."""
    if int(lists.outside) > 0:
        raise SimulationError(
            f"{int(lists.outside)} particles left the domain box during steps {done + 1}..{done + length} in the fluid",
            done + 1,
            "fluid",
            float(state.t),
        )
    scheme = scheme.grown(lists)
    return scheme, _call("rebuilt")(scheme, model, state)


def _call(method: str):
    """``scheme.method(*args)`` compiled with the scheme as an argument (its arrays traced,
    its static fields part of the compiled signature)."""
    return jax.jit(lambda scheme, *args: getattr(scheme, method)(*args))
