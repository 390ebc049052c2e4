"""Run any scene end to end: validate, build, simulate in chunks through the one host loop
(:func:`jaxfsi.hostloop.run_chunks`), write ``run.h5``, ``summary.json`` and the figures.

What differs between a coupled scene (fluid + solid, 1-D and 2-D) and a 2-D fluid in its
rigid tank is what a run writes and reports: :class:`jaxfsi.runner_coupled.CoupledRun` and
:class:`jaxfsi.runner_fluid.FluidRun` (their module docstrings give the ``run.h5`` layouts).
Everything else is here, once: the chunking (one snapshot per chunk), the file's attributes
(every parameter, so a run can be reproduced from its file), the timings and the summary.

``summary.json`` timings (s): ``compile_time_s`` (compiling only: tracing, lowering, XLA or
a persistent-cache load), ``wall_time_s`` (stepping of the kept chunks), ``rerun_time_s``
(stepping of chunks re-run after a neighbour list overflowed), ``checkpoint_time_s`` (saving
the state, ``checkpoints`` times), ``compile_cache`` (``hit``, ``miss`` or ``off``) and
``backend_compiles`` (programs compiled or loaded).

Resume (:func:`resume_scene`, ``jaxfsi run SCENE --resume DIR``): a run with an output
directory saves its full state into ``run.h5`` every ``checkpoint_every`` chunks and after the
last one (:mod:`jaxfsi.io.checkpoint`). A resumed run takes the file's parameters (only
``t_end`` may change), drops the rows written after the checkpoint, and goes on from it with
the same chunks, appending to the same series: it writes what the uninterrupted run would
have written.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys
import time
from pathlib import Path

import h5py
import jax
import numpy as np

from . import __version__, partition
from .compilation import CompileMeter, cache_status, enable_cache
from .hostloop import Restart
from .io import checkpoint
from .io.hdf5 import RunWriter
from .runner_coupled import CoupledRun, energy_series, momentum_series
from .runner_fluid import FluidRun
from .scenes.params import CHECKPOINT_EVERY, apply_overrides, flatten, unflatten
from .scenes.registry import get

__all__ = ["run_scene", "resume_scene", "energy_series", "momentum_series", "default_chunk"]

#: rows of one compiled chunk when a run takes no snapshots
MAX_CHUNK = 1000


def default_chunk(steps: int, snapshots: int) -> int:
    """Steps per chunk: one chunk per snapshot, else up to :data:`MAX_CHUNK` steps."""
    return max(1, math.ceil(steps / snapshots)) if snapshots else min(steps, MAX_CHUNK)


def _finite(obj):
    """NaN / inf as ``None`` so that summary.json is strict JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def run_scene(
    name: str,
    params,
    out: str | Path | None = None,
    progress: bool = True,
    plots: bool = True,
    magnification: float | None = None,
    cache: bool = True,
) -> dict:
    """Run scene ``name`` with ``params``; write into ``out`` if given. Returns the summary.

    ``magnification``: factor on the solid's displacement in the 2-D ``frame.png`` and
    ``run.gif`` (``None``: ``params.magnification`` where the scene's parameters have one,
    else automatic). ``cache``: use the persistent compilation cache
    (:func:`jaxfsi.compilation.enable_cache`: ``$JAXFSI_CACHE_DIR``, ``off`` to disable).
    With ``out``, the state is saved every ``params.checkpoint_every`` chunks
    (:func:`resume_scene` continues from it).
    Raises ``ValueError`` (bad parameters, before anything is compiled) or
    :class:`SimulationError` (NaN / blow-up; the files written so far stay readable).
    """
    return _run(get(name), params, out, progress, plots, magnification, cache, None)


@dataclasses.dataclass(frozen=True)
class _Resumed:
    saved: checkpoint.Saved
    chunk: int


def resume_scene(
    name: str,
    out: str | Path,
    sets: list[str] | tuple[str, ...] = (),
    progress: bool = True,
    plots: bool = True,
    magnification: float | None = None,
    cache: bool = True,
) -> dict:
    """Continue the run of scene ``name`` in ``out`` from the last checkpoint of its
    ``run.h5``, to the ``t_end`` of ``sets`` (``["t_end=0.5"]``; default: the file's).
    Returns the summary of the whole run (its timings: this call's).

    The parameters are the file's; a setting that changes anything but ``t_end``, a file of
    another scene or checkpoint layout, a damaged file, or a ``t_end`` the checkpoint has
    already reached is a ``ValueError`` (:class:`~jaxfsi.io.checkpoint.CheckpointError`,
    one line), before anything is compiled."""
    scene = get(name)
    path = Path(out) / "run.h5"
    where = str(path)
    if not path.is_file():
        raise checkpoint.CheckpointError(f"no run file {where} to resume")
    try:
        with h5py.File(path, "r") as f:
            saved = checkpoint.read(f, scene.name, where)
    except OSError as err:
        detail = " ".join(str(err).split())
        if "lock" in detail:
            raise checkpoint.CheckpointError(f"{where} is open in another process (a run still going?)") from None
        raise checkpoint.CheckpointError(f"{where} cannot be read (damaged?): {detail}") from None
    given = saved.run["params"]
    try:
        params = unflatten(scene.params, given)
    except (ValueError, TypeError) as err:
        raise checkpoint.CheckpointError(f"{where}: its parameters do not fit this version ({err})") from None
    wanted, before = apply_overrides(params, list(sets)), flatten(params)
    changed = [k for k, v in flatten(wanted).items() if k != "t_end" and v != before.get(k)]
    if changed:
        raise ValueError(f"--resume: the parameters are those of {where}; only t_end may change (got {changed[0]})")
    if wanted.t_end <= saved.t:
        raise ValueError(_nothing_to_run(out, saved, wanted.t_end))
    resumed = _Resumed(saved, int(saved.run["chunk"]))
    return _run(scene, wanted, Path(out), progress, plots, magnification, cache, resumed)


def _nothing_to_run(out, saved: checkpoint.Saved, t_end: float) -> str:
    return (
        f"the run in {out} is at t = {saved.t:.6g} s (step {saved.steps}); t_end = {t_end:g} s leaves nothing "
        "to run (give --set t_end=LATER)"
    )


def _run(scene, params, out, progress, plots, magnification, cache, resumed: _Resumed | None) -> dict:
    name = scene.name
    every = getattr(params, "checkpoint_every", CHECKPOINT_EVERY)
    if not (isinstance(every, int) and every >= 0):
        raise ValueError(f"checkpoint_every must be an integer >= 0 (got {every!r})")
    requested = getattr(params, "devices", 1)
    partition.resolve(requested, 0)  # a bad count is an error before anything is compiled
    enable_cache(enabled=cache)
    with CompileMeter() as meter:
        run = (FluidRun if scene.kind == "fluid" else CoupledRun)(scene, params, magnification)
        flat = flatten(params)
        if resumed is None:
            chunk = default_chunk(run.steps, run.n_snap)
        else:
            chunk, at = resumed.chunk, resumed.saved
            if run.steps <= at.steps:
                raise ValueError(_nothing_to_run(out, at, params.t_end))
        devices = partition.resolve(requested, run.particles)
        info = {"scene": name, **run.info(), "precision": scene.precision(params), "devices": devices}
        out = Path(out) if out is not None else None
        writer = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            # an earlier run's summary describes another run.h5: a run that fails leaves none
            (out / "summary.json").unlink(missing_ok=True)
            attrs = {
                **flat,
                **info,
                "jaxfsi_version": __version__,
                "jax_version": jax.__version__,
                "numpy_version": np.__version__,
                "python": platform.python_version(),
            }
            if resumed is None:
                writer = RunWriter(out / "run.h5", {**attrs, "command": " ".join(sys.argv)})
                run.open(writer)
            else:
                writer = RunWriter(out / "run.h5", {**attrs, "resume_command": " ".join(sys.argv)}, mode="r+")
                writer.truncate(resumed.saved.rows)
                run.resume(writer)
        saving = {"seconds": 0.0, "count": 0}
        saves = checkpoint.Checkpoints(writer.file, name) if writer is not None and every else None

        def on_chunk(recs, state):
            run.check_chunk(state)
            if writer is not None:
                run.write_chunk(writer, recs, state)

        def save(state, done, host):
            t0 = time.perf_counter()
            run_info = {"params": flat, "chunk": chunk}
            saves.write(state, done, host, writer.rows(), run_info)
            saving["seconds"] += time.perf_counter() - t0
            saving["count"] += 1

        kw = {"checkpoint": save if saves is not None else None, "checkpoint_every": every, "devices": devices}
        if hasattr(params, "decomposition"):
            kw["decomposition"] = params.decomposition
        if resumed is not None:
            at = resumed.saved
            kw["restart"] = Restart(at.steps, at.host, lambda template: checkpoint.restored(template, at.leaves))
        try:
            result = run.simulate(chunk, on_chunk, progress, **kw)
        except BaseException:  # SimulationError, an interrupt: the file stays readable
            if writer is not None:
                writer.close()
            raise
    stats = meter.stats
    history = run.history(writer) if resumed is not None else None
    summary = {
        **info,
        "wall_time_s": result.wall_time_s,
        "compile_time_s": stats.seconds,
        "rerun_time_s": result.rerun_time_s,
        "checkpoint_time_s": saving["seconds"],
        "checkpoints": saving["count"],
        "compile_cache": cache_status(stats),
        "backend_compiles": stats.backend_compiles,
        "parameters": flat,
        **run.results(result, history),
        "jaxfsi_version": __version__,
    }
    if resumed is not None:
        summary["resumed_from"] = {"t": resumed.saved.t, "step": resumed.saved.steps}
    summary = _finite(summary)
    if writer is not None:
        run.finish(writer, result)
        writer.close()
        run.after_close(out)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        if plots:
            run.figures(out, result)
    return summary
