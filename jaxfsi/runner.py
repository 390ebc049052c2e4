"""Run a coupled scene end to end: validate, build, simulate in chunks, write ``run.h5``,
``summary.json`` and the figures (``interface.png``, ``energy.png``; 2-D scenes also
``frame.png``, ``run.gif`` and ``run.xdmf``; then the scene's own :attr:`Scene.figures`).

``run.h5`` layout (see :mod:`jaxfsi.io.hdf5`)::

    /              attrs: every parameter (dotted names), scene, scheme, m, dt_f, dt_s, steps,
                   precision, versions, command
    /series/       t and the scene's monitors
    /energy/       t, fluid_kinetic, ..., total, total_closed (J, per unit depth in 2-D)
    /momentum/     t, fluid_momentum, wall_impulse, interface impulses
    /snapshots/    t (k,) s and the scene's ``snapshot`` fields; a 2-D scene (a
                   :class:`~jaxfsi.solid.continuum.Continuum2D` solid, fluid x (N, 2)):
                   fluid/x (k, N, 2) m, fluid/v (k, N, 2) m/s, fluid/p (k, N) Pa,
                   fluid/rho (k, N) kg/m^3; solid/X, solid/u (k, n, 2) m, solid/v (k, n, 2)
                   m/s, solid/sigma_xx, sigma_yy, sigma_xy, sigma_zz, von_mises (k, n_c) Pa
                   per drawn cell (:mod:`jaxfsi.io.mesh`)
    /mesh/solid/   2-D only, written once: X (n, 2) m, elements (n_el, n_en), cells (n_c, 4)
                   (each Q9 split into four 4-node quadrilaterals), cell_element (n_c,)
    /reference/    the scene's reference series on /series/t, where it has one

``run.xdmf`` (2-D, with snapshots) describes the particles and the mesh as a time series for
ParaView (:func:`jaxfsi.io.xdmf.write_xdmf`).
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
from .io.hdf5 import RunWriter
from .io.mesh import STRESS_FIELDS, mesh_arrays, stress_measures
from .io.plots import plot_energy, plot_series
from .io.xdmf import write_xdmf
from .scenes.params import flatten
from .scenes.registry import get
from .simulate import SimulationError, simulate
from .solid.continuum import Continuum2D

#: the per-cell stress measure that colours the mesh in frame.png and run.gif
FRAME_STRESS = "von_mises"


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


def is_2d(model, fluid0) -> bool:
    """Whether a coupled model is a 2-D scene: a :class:`Continuum2D` solid and particles in
    two dimensions (``fluid0.x`` (N, 2))."""
    return isinstance(model.solid.mesh, Continuum2D) and np.shape(fluid0.x)[-1] == 2


def snapshot_2d(scene, model, state) -> dict[str, dict[str, np.ndarray]]:
    """The scene's snapshot of a 2-D coupled state, its solid part completed with what the
    2-D output needs (``u``, ``v`` (n, 2) and the per-cell stress measures of
    :func:`jaxfsi.io.mesh.stress_measures`) where the scene's ``snapshot`` left them out."""
    fields = dict(scene.snapshot(model, state))
    solid = {"u": np.asarray(state.solid.u), "v": np.asarray(state.solid.v), **fields.get("solid", {})}
    if not set(STRESS_FIELDS) <= set(solid):
        solid = {**stress_measures(model.solid.mesh, state.solid.u), **solid}
    fields["solid"] = solid
    return fields


def _figures_2d(name, scheme, model, fluid0, frames, out: Path, magnification: float | None) -> None:
    """``frame.png`` (the last snapshot) and ``run.gif`` (all of them): particles coloured by
    pressure, the deformed mesh by the von Mises stress, the rigid walls drawn."""
    from .io.frames import MeshLayer, animate_frames, display_magnification, plot_frame, wall_segments

    rigid = model.walls.rigid
    walls = wall_segments(rigid.x, rigid.n, rigid.s) if rigid.count else None
    arrays = mesh_arrays(model.solid.mesh)
    ts, xs, ps, us, ss = zip(*frames)
    mag = display_magnification(arrays["X"], us) if magnification is None else float(magnification)
    mesh = MeshLayer(arrays["X"], arrays["cells"], label="von Mises stress (Pa)", magnification=mag)
    dx = float(np.sqrt(np.median(np.asarray(fluid0.omega, np.float64))))  # particle spacing (m)
    hi = walls.reshape(-1, 2).max(axis=0) if walls is not None else np.max(xs[0], axis=0)
    tank = {"width": float(hi[0]), "height": float(hi[1]), "dx": dx, "walls": walls, "mesh": mesh}
    shown = "" if mag == 1.0 else f", displacement x {mag:g}"
    head = f"{name} ({scheme.name})"
    plot_frame(
        xs[-1], ps[-1], out / "frame.png", title=f"{head}: t = {ts[-1]:.4g} s{shown}", u=us[-1], value=ss[-1], **tank
    )
    animate_frames(ts, xs, ps, out / "run.gif", title=f"{head}{shown}", us=us, values=ss, **tank)


def run_scene(
    name: str,
    params,
    out: str | Path | None = None,
    progress: bool = True,
    plots: bool = True,
    magnification: float | None = None,
) -> dict:
    """Run scene ``name`` with ``params``; write into ``out`` if given. Returns the summary.

    ``magnification``: factor on the solid's displacement in the 2-D ``frame.png`` and
    ``run.gif`` (``None``: ``params.magnification`` where the scene's parameters have one,
    else automatic, :func:`jaxfsi.io.frames.display_magnification`: 1 for a visible
    deformation). Raises ``ValueError`` (bad parameters, before anything is compiled) or
    :class:`SimulationError` (NaN / blow-up; the files written so far stay readable).
    """
    scene = get(name)
    model, scheme, fluid0, solid0 = scene.build(params)
    two_d = is_2d(model, fluid0)
    if magnification is None:
        magnification = getattr(params, "magnification", None)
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
        if two_d:
            writer.write(
                "mesh/solid",
                mesh_arrays(model.solid.mesh),
                {"cells": f"each {type(model.solid.mesh.element).__name__} split into 4-node quadrilaterals"},
            )

    frames: list[tuple] = []  # 2-D: (t, x, p, u, stress) of each snapshot, for frame.png and run.gif

    def on_chunk(recs, state):
        if writer is None:
            return
        writer.append("series", {"t": recs["t"], **scene.monitors(recs)})
        writer.append("energy", energy_series_chunk(recs))
        writer.append("momentum", momentum_series(recs))
        if n_snap:
            t = float(state.t)
            fields = snapshot_2d(scene, model, state) if two_d else scene.snapshot(model, state)
            writer.snapshot(t, fields)
            if two_d and (not frames or t > frames[-1][0]):
                f, s = fields["fluid"], fields["solid"]
                frames.append((t, f["x"], f["p"], s["u"], s[FRAME_STRESS]))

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
        if two_d and n_snap:
            write_xdmf(out / "run.h5")  # ParaView: particles and the mesh as a time series
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        if plots:
            plot_series(r["t"], series, ref, out / "interface.png", title=f"{name}: {scheme.name}, m = {scheme.m}")
            plot_energy(energy, out / "energy.png", title=f"{name}: energy audit ({scheme.name})")
            if two_d and frames:
                _figures_2d(name, scheme, model, fluid0, frames, out, magnification)
            if scene.figures is not None:
                scene.figures(params, out, r["t"], series, ref)
    return summary
