"""Run a scene end to end: validate, build, simulate in chunks, write ``run.h5``,
``summary.json`` and the figures."""

from __future__ import annotations

import json
import math
import platform
import sys
from pathlib import Path

import jax
import numpy as np

from . import __version__
from .io.hdf5 import RunWriter
from .io.plots import plot_energy, plot_series
from .scenes.params import flatten
from .scenes.registry import get
from .simulate import SimulationError, simulate


def energy_series(r: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Energy audit (J) from the step records: each side's energy, the interface work as each
    side's update sees it and their difference (seed eq. 11), and the totals.

    ``total = fluid + solid`` with the solid's algorithmic energy (explicit Newmark's
    conserved quantity) and, under gravity, each side's potential energy (``fluid`` and
    ``solid`` include it; zero without gravity); ``total_closed`` adds the work the fluid did on its own moving
    (pressure) facets, so it is the quantity that only dissipation may lower.
    """
    fluid = r["fluid_kinetic"] + r["fluid_internal"] + r["fluid_potential"]
    solid = r["solid_kinetic"] + r["solid_strain"] + r["solid_algorithmic"] + r["solid_potential"]
    interface = r["work_solid"] - r["work_fluid"]
    walls = np.cumsum(r["work_walls"])
    return {
        "t": r["t"],
        "fluid_kinetic": r["fluid_kinetic"],
        "fluid_internal": r["fluid_internal"],
        "fluid_potential": r["fluid_potential"],
        "solid_kinetic": r["solid_kinetic"],
        "solid_strain": r["solid_strain"],
        "solid_algorithmic": r["solid_algorithmic"],
        "solid_potential": r["solid_potential"],
        "solid_rebase": r["solid_rebase"],
        "fluid": fluid,
        "solid": solid,
        "work_fluid": r["work_fluid"],
        "work_solid": r["work_solid"],
        "interface": interface,
        "interface_cumulative": np.cumsum(interface),
        "walls_work_cumulative": walls,
        "total": fluid + solid,
        "total_closed": fluid + solid + walls,
    }


def momentum_series(r: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {
        "t": r["t"],
        "fluid_momentum": r["fluid_momentum"],
        "wall_impulse": r["wall_impulse"],
        "interface_impulse_fluid": r["interface_impulse_fluid"],
        "interface_impulse_solid": r["interface_impulse_solid"],
    }


def run_scene(name: str, params, out: str | Path | None = None, progress: bool = True, plots: bool = True) -> dict:
    """Run scene ``name`` with ``params``; write into ``out`` if given. Returns the summary.

    Raises ``ValueError`` (bad parameters, before anything is compiled) or
    :class:`SimulationError` (NaN / blow-up; the files written so far stay readable).
    """
    scene = get(name)
    model, scheme, fluid0, solid0 = scene.build(params)
    steps = scene.steps(params, scheme)
    n_snap = getattr(params, "snapshots", 0)
    chunk = max(1, math.ceil(steps / n_snap)) if n_snap else min(steps, 1000)
    flat = flatten(params)
    info = {
        "scene": name,
        "scheme": scheme.name,
        "m": scheme.m,
        "dt_f": float(scheme.dt_f),
        "dt_s": float(scheme.dt_s),
        "steps": steps,
        "precision": scene.precision(params),
    }
    out = Path(out) if out is not None else None
    writer = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        attrs = {
            **flat,
            **info,
            "jaxfsi_version": __version__,
            "jax_version": jax.__version__,
            "command": " ".join(sys.argv),
            "python": platform.python_version(),
        }
        writer = RunWriter(out / "run.h5", attrs)

    def on_chunk(recs, state):
        if writer is None:
            return
        writer.append("series", {"t": recs["t"], **scene.monitors(recs)})
        writer.append("energy", energy_series_chunk(recs))
        writer.append("momentum", momentum_series(recs))
        if n_snap:
            writer.snapshot(float(state.t), scene.snapshot(model, state))

    cumulative = {"interface": 0.0, "walls": 0.0}

    def energy_series_chunk(recs):
        e = energy_series(recs)
        e["interface_cumulative"] = e["interface_cumulative"] + cumulative["interface"]
        e["walls_work_cumulative"] = e["walls_work_cumulative"] + cumulative["walls"]
        e["total_closed"] = e["total"] + e["walls_work_cumulative"]
        cumulative["interface"] = float(e["interface_cumulative"][-1])
        cumulative["walls"] = float(e["walls_work_cumulative"][-1])
        return e

    try:
        result = simulate(
            model, scheme, fluid0, solid0, steps, chunk=chunk, on_chunk=on_chunk, progress=progress, label=name
        )
    except SimulationError:
        if writer is not None:
            writer.close()
        raise
    r = result.records
    series = scene.monitors(r)
    energy = energy_series(r)
    ref = scene.reference_series(params, r["t"]) if scene.reference_series else None
    errs = scene.errors(params, series, ref) if (ref is not None and scene.errors) else {}
    e0 = float(energy["total_closed"][0])
    checks = scene.check(params, model, result.state) if scene.check else {}
    summary = {
        **info,
        "wall_time_s": result.wall_time_s,
        "compile_time_s": result.compile_time_s,
        "time_per_step_s": result.wall_time_s / steps,
        "parameters": flat,
        "errors": errs,
        "energy": {
            "initial_J": e0,
            "max_relative_increase": float((energy["total_closed"].max() - e0) / abs(e0)) if e0 else float("nan"),
            "final_relative_change": float((energy["total_closed"][-1] - e0) / abs(e0)) if e0 else float("nan"),
            "interface_cumulative_J": float(energy["interface_cumulative"][-1]),
        },
        "jaxfsi_version": __version__,
    }
    if checks:
        summary["checks"] = checks
    if writer is not None:
        if ref is not None:
            writer.write("reference", {"t": r["t"], **ref}, {"kind": "exact"})
        writer.close()
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        if plots:
            plot_series(r["t"], series, ref, out / "interface.png", title=f"{name}: {scheme.name}, m = {scheme.m}")
            plot_energy(energy, out / "energy.png", title=f"{name}: energy audit ({scheme.name})")
    return summary
