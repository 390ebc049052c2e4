"""What a run of a coupled scene (fluid + solid, 1-D and 2-D) writes and reports:
:class:`CoupledRun` for :func:`jaxfsi.runner.run_scene`. Figures: ``interface.png``,
``energy.png``; 2-D scenes also ``frame.png``, ``run.gif`` and ``run.xdmf``; then the scene's
own :attr:`Scene.figures`.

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
    /checkpoint/   the last complete state, for ``--resume`` (:mod:`jaxfsi.io.checkpoint`)

``run.xdmf`` (2-D, with snapshots) describes the particles and the mesh as a time series for
ParaView (:func:`jaxfsi.io.xdmf.write_xdmf`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.hdf5 import RunWriter
from .io.mesh import STRESS_FIELDS, mesh_arrays, stress_measures
from .io.xdmf import write_xdmf
from .simulate import RunOutput, simulate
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


class CoupledRun:
    """A coupled scene's run: its build, its rows of ``run.h5`` and its part of the summary."""

    def __init__(self, scene, params, magnification: float | None = None):
        self.scene, self.params = scene, params
        self.model, self.scheme, self.fluid0, self.solid0 = scene.build(params)
        self.two_d = is_2d(self.model, self.fluid0)
        self.magnification = getattr(params, "magnification", None) if magnification is None else magnification
        self.steps = scene.steps(params, self.scheme)
        self.n_snap = getattr(params, "snapshots", 0)
        self.frames: list[tuple] = []  # 2-D: (t, x, p, u, stress) of each snapshot
        self.cumulative = {"interface": 0.0, "walls": 0.0}
        #: the scene's checks at every chunk end: the largest value of each, and when
        self.chunk_checks: dict[str, dict[str, float]] = {}

    @property
    def particles(self) -> int:
        """The run's fluid particle count."""
        return int(self.fluid0.x.shape[0])

    def info(self) -> dict:
        s = self.scheme
        return {"scheme": s.name, "m": s.m, "dt_f": float(s.dt_f), "dt_s": float(s.dt_s), "steps": self.steps}

    def open(self, writer: RunWriter) -> None:
        if self.two_d:
            writer.write(
                "mesh/solid",
                mesh_arrays(self.model.solid.mesh),
                {"cells": f"each {type(self.model.solid.mesh.element).__name__} split into 4-node quadrilaterals"},
            )

    def resume(self, writer: RunWriter) -> None:
        """Go on with a run file cut back to its checkpoint: the cumulative energies from its
        last rows, the 2-D frames from its snapshots."""
        f = writer.file
        self.cumulative = {
            "interface": float(f["energy/interface_cumulative"][-1]),
            "walls": float(f["energy/walls_work_cumulative"][-1]),
        }
        if self.two_d and self.n_snap:
            snap = f["snapshots"]
            for k, t in enumerate(snap["t"][:]):
                stress = snap[f"solid/{FRAME_STRESS}"][k]
                self.frames.append((float(t), snap["fluid/x"][k], snap["fluid/p"][k], snap["solid/u"][k], stress))

    def history(self, writer: RunWriter) -> dict[str, dict[str, np.ndarray]]:
        """The whole run's series and energies as written (a resumed run's summary)."""
        return {g: {k: v[:] for k, v in writer.file[g].items()} for g in ("series", "energy")}

    def simulate(self, chunk: int, on_chunk, progress: bool, **kw) -> RunOutput:
        """``kw``: restart, checkpoint, checkpoint_every (:func:`jaxfsi.simulate.simulate`)."""
        args = (self.model, self.scheme, self.fluid0, self.solid0, self.steps)
        return simulate(*args, chunk=chunk, on_chunk=on_chunk, progress=progress, label=self.scene.name, **kw)

    def _energy_chunk(self, recs) -> dict:
        """:func:`energy_series` of one chunk, its cumulative columns continued from the last."""
        e = energy_series(recs)
        e["interface_cumulative"] = e["interface_cumulative"] + self.cumulative["interface"]
        e["walls_work_cumulative"] = e["walls_work_cumulative"] + self.cumulative["walls"]
        e["total_closed"] = e["total"] + e["walls_work_cumulative"]
        self.cumulative["interface"] = float(e["interface_cumulative"][-1])
        self.cumulative["walls"] = float(e["walls_work_cumulative"][-1])
        return e

    def check_chunk(self, state) -> None:
        """The scene's checks (e.g. particles inside the obstacle) on the state that ends a
        chunk: a leak that closes again before the end is still reported."""
        if not self.scene.check:
            return
        t = float(state.t)
        for name, value in self.scene.check(self.params, self.model, state).items():
            seen = self.chunk_checks.get(name)
            if seen is None or value > seen["max"]:
                self.chunk_checks[name] = {"max": float(value), "t": t}

    def write_chunk(self, writer: RunWriter, recs, state) -> None:
        writer.append("series", {"t": recs["t"], **self.scene.monitors(recs)})
        writer.append("energy", self._energy_chunk(recs))
        writer.append("momentum", momentum_series(recs))
        if self.n_snap:
            t = float(state.t)
            scene, model = self.scene, self.model
            fields = snapshot_2d(scene, model, state) if self.two_d else scene.snapshot(model, state)
            writer.snapshot(t, fields)
            if self.two_d and (not self.frames or t > self.frames[-1][0]):
                f, s = fields["fluid"], fields["solid"]
                self.frames.append((t, f["x"], f["p"], s["u"], s[FRAME_STRESS]))

    def results(self, result: RunOutput, history: dict | None = None) -> dict:
        """The summary's errors, energy and checks; keeps the series for :meth:`finish`.
        ``history``: the whole run's written series (:meth:`history`) where ``result`` holds
        only the rows of a resumed run."""
        scene, params, r = self.scene, self.params, result.records
        if history is None:
            self.t, self.series, self.energy = r["t"], scene.monitors(r), energy_series(r)
        else:
            self.t = history["series"]["t"]
            self.series = {k: v for k, v in history["series"].items() if k != "t"}
            self.energy = history["energy"]
        self.ref = scene.reference_series(params, self.t) if scene.reference_series else None
        errs = scene.errors(params, self.series, self.ref) if (self.ref is not None and scene.errors) else {}
        total = self.energy["total_closed"]
        e0 = float(total[0])
        out = {
            "time_per_step_s": result.wall_time_s / max(result.steps, 1),
            "errors": errs,
            "energy": {
                "initial_J": e0,
                "max_relative_increase": float((total.max() - e0) / abs(e0)) if e0 else float("nan"),
                "final_relative_change": float((total[-1] - e0) / abs(e0)) if e0 else float("nan"),
                "interface_cumulative_J": float(self.energy["interface_cumulative"][-1]),
            },
        }
        checks = scene.check(params, self.model, result.state) if scene.check else {}
        if checks:
            out["checks"] = checks
        if self.chunk_checks:  # over every chunk end of this call (a resumed run: its own chunks)
            out["checks_over_chunks"] = self.chunk_checks
        return out

    def finish(self, writer: RunWriter, result: RunOutput) -> None:
        if self.ref is not None:
            writer.write("reference", {"t": self.t, **self.ref}, {"kind": "exact"})

    def after_close(self, out: Path) -> None:
        if self.two_d and self.n_snap:
            write_xdmf(out / "run.h5")  # ParaView: particles and the mesh as a time series

    def figures(self, out: Path, result: RunOutput) -> None:
        from .io.plots import plot_energy, plot_series  # matplotlib: only where figures are drawn

        name, scheme, t = self.scene.name, self.scheme, self.t
        plot_series(t, self.series, self.ref, out / "interface.png", title=f"{name}: {scheme.name}, m = {scheme.m}")
        plot_energy(self.energy, out / "energy.png", title=f"{name}: energy audit ({scheme.name})")
        if self.two_d and self.frames:
            _figures_2d(name, scheme, self.model, self.fluid0, self.frames, out, self.magnification)
        if self.scene.figures is not None:
            self.scene.figures(self.params, out, t, self.series, self.ref)
