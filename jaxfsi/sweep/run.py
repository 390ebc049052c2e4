"""A sweep: many members of one coupled scene, differing in physical parameters, run as one
compiled, vmapped program with the batch axis sharded over the visible devices.

    res = sweep("shock-1d", params, [Range("solid.E", 3e10, 1.2e11, 8, log=True)], out="runs/E")
    res.series["interface_displacement"]     # (B, T) m, res.t (T,) s
    res.values["solid.E"]                    # (B,) Pa

Order of work: the grid of values (:mod:`jaxfsi.sweep.grid`), each member's parameters and
build with the scene's builder, one time axis, the structure check (a parameter that changes
it is named in a one-line ``ValueError``), then the batch in pieces of at most ``max_batch``
members through :func:`jaxfsi.hostloop.run_chunks` (:class:`~jaxfsi.sweep.batch.BatchedProgram`).
Every piece has one padded size, so the program compiles once.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..hostloop import CHUNK_ROWS, run_chunks
from ..runner_coupled import energy_series
from ..scenes.params import override
from ..scenes.registry import get
from ..simulate import CoupledProgram
from .batch import BatchedProgram, StructureMismatch, check_structure
from .devices import batch_mesh, describe, padded_size
from .grid import Axis, axes_of, check_variable, common_time_steps, grid, member_params


@dataclasses.dataclass
class SweepResult:
    """What :func:`sweep` returns. ``values[name]`` (B,) the varied values of each member,
    ``params[i]`` member ``i``'s full parameters (its serial run: ``run_scene(scene,
    params[i])``); ``t`` (T,) s the shared time axis (T = steps + 1, the initial state first);
    ``records[field]`` (B, T, ...) every step-record field; ``series[name]`` (B, T, ...) the
    scene's monitors; ``energy[name]`` (B, T) J (:func:`jaxfsi.runner_coupled.energy_series`);
    ``errors[i]`` member ``i``'s errors against the scene's reference (empty without one).
    Times in s: ``compile_time_s`` compiling only, ``wall_time_s`` stepping of the kept
    chunks, ``rerun_time_s`` chunks re-run after a list overflow."""

    scene: str
    names: tuple[str, ...]
    values: dict[str, np.ndarray]
    params: list
    t: np.ndarray
    records: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    energy: dict[str, np.ndarray]
    errors: list[dict]
    steps: int
    scheme: str
    m: int
    dt_f: float
    dt_s: float
    devices: list[str]
    pieces: int
    padded_batch: int
    compile_time_s: float
    wall_time_s: float
    rerun_time_s: float
    reallocations: int
    setup_time_s: float

    @property
    def batch(self) -> int:
        return len(self.params)

    def label(self, i: int) -> str:
        """``"member i (name = value, ...)"``."""
        return f"member {i} ({', '.join(f'{n} = {self.values[n][i]:.6g}' for n in self.names)})"


def _labels(names, values, indices) -> list[str]:
    return [f"member {i} ({', '.join(f'{n} = {values[n][i]:.6g}' for n in names)})" for i in indices]


def _culprit(scene, base, member, names: Sequence[str], detail: str) -> ValueError:
    """The one-line error for a member whose structure differs: the varied parameter that
    alone changes the structure of ``base`` (member 0)."""
    for name in names:
        value = member
        for part in name.split("."):
            value = getattr(value, part)
        try:
            alone = scene.build(override(base, name, repr(float(value))))
            check_structure([tuple(scene.build(base)), tuple(alone)])
        except ValueError as err:  # a StructureMismatch, or this value alone is not a valid run
            if not isinstance(err, StructureMismatch):
                continue
            return ValueError(
                f"{name} changes the run's structure ({detail}) and cannot vary in one sweep (run one sweep per value)"
            )
    return ValueError(f"the varied parameters {', '.join(names)} change the run's structure together ({detail})")


def sweep(
    scene: str,
    params=None,
    vary: Sequence[Axis] | Mapping[str, Sequence[float]] = (),
    *,
    out: str | Path | None = None,
    max_batch: int | None = None,
    devices=None,
    progress: bool = False,
    plots: bool = True,
    blow_up: float = 100.0,
) -> SweepResult:
    """Run every member of the grid ``vary`` (:class:`~jaxfsi.sweep.grid.Range`,
    :class:`~jaxfsi.sweep.grid.Values`, or ``{name: values}``) of coupled scene ``scene``,
    the other parameters from ``params`` (default: the scene's), as one compiled program.

    ``max_batch``: at most this many members at a time (a larger batch runs in pieces of
    this size; default all at once). ``devices``: the devices the batch axis is split over
    (:func:`jaxfsi.sweep.devices.batch_mesh`: default every visible one). ``out``: write
    ``sweep.h5``, ``summary.json`` and ``sweep.png`` there (:mod:`jaxfsi.sweep.output`).

    ``ValueError`` (one line, before anything is compiled) for an unknown or structural
    parameter (counts, options, ``m``, the scheme), a bad range, a bad member (naming it),
    or a float parameter that changes the structure; :class:`~jaxfsi.errors.SimulationError`
    naming the member for a NaN or blow-up.
    """
    t_setup = time.perf_counter()
    sc = get(scene)
    if sc.kind != "coupled":
        raise ValueError(f"scene must be a coupled scene for a sweep (got {scene!r}, a {sc.kind} scene)")
    params = sc.params() if params is None else params
    if getattr(params, "devices", 1) != 1:
        raise ValueError("devices must be 1 in a sweep (it splits the batch over devices: give devices to the sweep)")
    axes = axes_of(vary)
    for a in axes:
        check_variable(params, a.name)
    if max_batch is not None and (not isinstance(max_batch, int) or isinstance(max_batch, bool) or max_batch < 1):
        raise ValueError(f"max_batch must be an integer >= 1 (got {max_batch!r})")
    names = tuple(a.name for a in axes)
    values = grid(axes)
    b = len(values[names[0]])
    labels = _labels(names, values, range(b))
    members = member_params(params, values)

    def build(i, p):
        try:
            return sc.build(p)
        except ValueError as err:
            raise ValueError(f"{labels[i]}: {err}") from None

    built = [build(i, p) for i, p in enumerate(members)]
    aligned = common_time_steps(members, [s for _, s, _, _ in built])
    if aligned is not members:
        members = aligned
        built = [build(i, p) for i, p in enumerate(members)]
    steps = [sc.steps(p, s) for p, (_, s, _, _) in zip(members, built, strict=True)]
    if len(set(steps)) > 1:
        raise ValueError(
            f"the members have {min(steps)} to {max(steps)} steps: {', '.join(names)} must not change the number "
            "of steps (the members share one time axis)"
        )
    trees = [tuple(x) for x in built]  # (model, scheme, fluid0, solid0)
    for i in range(1, b):
        try:
            check_structure([trees[0], trees[i]])
        except StructureMismatch as err:
            raise _culprit(sc, members[0], members[i], names, err.detail) from None
    mesh = batch_mesh(devices)
    piece = min(b, max_batch or b)
    size = padded_size(piece, mesh)
    setup = time.perf_counter() - t_setup

    parts, compile_s, wall_s, rerun_s, reallocs = [], 0.0, 0.0, 0.0, 0
    starts = list(range(0, b, piece))
    for k, lo in enumerate(starts):
        idx = range(lo, min(lo + piece, b))
        programs = [CoupledProgram(*built[i], blow_up) for i in idx]
        program = BatchedProgram(programs, mesh, [labels[i] for i in idx], pad_to=size)
        label = f"{scene} sweep" + (f" {k + 1}/{len(starts)}" if len(starts) > 1 else "")
        res = run_chunks(program, steps[0], rows=CHUNK_ROWS, progress=progress, label=label)
        parts.append(res.records)
        compile_s += res.compile_time_s
        wall_s += res.wall_time_s
        rerun_s += res.rerun_time_s
        reallocs += res.reallocations
    t = parts[0]["t"]
    records = {k: np.moveaxis(np.concatenate([p[k] for p in parts], axis=1), 1, 0) for k in parts[0] if k != "t"}
    records["t"] = np.broadcast_to(t, (b, t.size))
    per_member = [{k: v[i] for k, v in records.items()} for i in range(b)]
    series = _stacked([sc.monitors(r) for r in per_member])
    energy = _stacked([energy_series(r) for r in per_member])
    energy.pop("t")
    errors = []
    for i in range(b):
        ref = sc.reference_series(members[i], t) if sc.reference_series else None
        mine = {k: v[i] for k, v in series.items()}
        errors.append(sc.errors(members[i], mine, ref) if (ref is not None and sc.errors) else {})
    s0 = built[0][1]
    result = SweepResult(
        scene=scene,
        names=names,
        values=values,
        params=members,
        t=t,
        records=records,
        series=series,
        energy=energy,
        errors=errors,
        steps=steps[0],
        scheme=s0.name,
        m=int(s0.m),
        dt_f=float(s0.dt_f),
        dt_s=float(s0.dt_s),
        devices=describe(mesh),
        pieces=len(starts),
        padded_batch=size,
        compile_time_s=compile_s,
        wall_time_s=wall_s,
        rerun_time_s=rerun_s,
        reallocations=reallocs,
        setup_time_s=setup,
    )
    if out is not None:
        from .output import write

        write(result, out, plots=plots)
    return result


def _stacked(rows: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([r[k] for r in rows]) for k in rows[0]}


def runs_per_second(result: SweepResult) -> float:
    """Members completed per second of stepping (compile excluded)."""
    return result.batch / result.wall_time_s if result.wall_time_s > 0 else math.nan
