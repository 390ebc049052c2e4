"""Run any scene end to end: validate, build, simulate in chunks through the one host loop
(:func:`jaxfsi.hostloop.run_chunks`), write ``run.h5``, ``summary.json`` and the figures.

What differs between a coupled scene (fluid + solid, 1-D and 2-D) and a 2-D fluid in its
rigid tank is what a run writes and reports: :class:`jaxfsi.runner_coupled.CoupledRun` and
:class:`jaxfsi.runner_fluid.FluidRun` (their module docstrings give the ``run.h5`` layouts).
Everything else is here, once: the chunking (one snapshot per chunk), the file's attributes
(every parameter, so a run can be reproduced from its file), the timings and the summary.

``summary.json`` timings (s): ``compile_time_s`` (compiling only: tracing, lowering, XLA or
a persistent-cache load), ``wall_time_s`` (stepping of the kept chunks), ``rerun_time_s``
(stepping of chunks re-run after a neighbour list overflowed), ``compile_cache`` (``hit``,
``miss`` or ``off``) and ``backend_compiles`` (programs compiled or loaded).
"""

from __future__ import annotations

import json
import math
import platform
import sys
from pathlib import Path

import jax
import numpy as np

from . import __version__
from .compilation import CompileMeter, cache_status, enable_cache
from .errors import SimulationError
from .io.hdf5 import RunWriter
from .runner_coupled import CoupledRun, energy_series, momentum_series
from .runner_fluid import FluidRun
from .scenes.params import flatten
from .scenes.registry import get

__all__ = ["run_scene", "energy_series", "momentum_series", "default_chunk"]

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
    Raises ``ValueError`` (bad parameters, before anything is compiled) or
    :class:`SimulationError` (NaN / blow-up; the files written so far stay readable).
    """
    scene = get(name)
    enable_cache(enabled=cache)
    with CompileMeter() as meter:
        run = (FluidRun if scene.kind == "fluid" else CoupledRun)(scene, params, magnification)
        chunk = default_chunk(run.steps, run.n_snap)
        flat = flatten(params)
        info = {"scene": name, **run.info(), "precision": scene.precision(params)}
        out = Path(out) if out is not None else None
        writer = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            attrs = {
                **flat,
                **info,
                "jaxfsi_version": __version__,
                "jax_version": jax.__version__,
                "numpy_version": np.__version__,
                "python": platform.python_version(),
                "command": " ".join(sys.argv),
            }
            writer = RunWriter(out / "run.h5", attrs)
            run.open(writer)

        def on_chunk(recs, state):
            if writer is not None:
                run.write_chunk(writer, recs, state)

        try:
            result = run.simulate(chunk, on_chunk, progress)
        except SimulationError:
            if writer is not None:
                writer.close()
            raise
    stats = meter.stats
    summary = {
        **info,
        "wall_time_s": result.wall_time_s,
        "compile_time_s": stats.seconds,
        "rerun_time_s": result.rerun_time_s,
        "compile_cache": cache_status(stats),
        "backend_compiles": stats.backend_compiles,
        "parameters": flat,
        **run.results(result),
        "jaxfsi_version": __version__,
    }
    summary = _finite(summary)
    if writer is not None:
        run.finish(writer, result)
        writer.close()
        run.after_close(out)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        if plots:
            run.figures(out, result)
    return summary
