"""What a run of a 2-D fluid scene (``still-tank``, ``dam-break``) writes and reports:
:class:`FluidRun` for :func:`jaxfsi.runner.run_scene` (one snapshot per chunk). Figures:
``series.png``, ``energy.png``, ``frame.png``, ``run.gif``; ``run.xdmf`` for ParaView.

``run.h5`` layout (see :mod:`jaxfsi.io.hdf5`)::

    /              attrs: every parameter (dotted names), scene, steps, dt, precision, dtype,
                   particles, versions, command
    /series/       t, max_speed and the scene's monitors (front_position, ...)
    /energy/       t, kinetic, internal, potential, total (J per unit depth)
    /momentum/     t, momentum_x, momentum_y (kg m/s per unit depth)
    /snapshots/    t; fluid/x (k, N, 2), fluid/v (k, N, 2), fluid/p (k, N), fluid/rho (k, N)
    /reference/    dam-break: Martin & Moyce's front on /series/t, and their points (T, Z)
    /checkpoint/   the last complete state, for ``--resume`` (:mod:`jaxfsi.io.checkpoint`)
"""

from __future__ import annotations

import math
from pathlib import Path

import jax
import numpy as np

from .fluid import flow
from .io.hdf5 import RunWriter
from .io.xdmf import write_xdmf
from .scenes import dam_break
from .simulate import FlowOutput, simulate_flow

_RECORD_KEYS = ("t", "kinetic", "internal", "potential", "max_speed")


def energy_series(r: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Energies (J per unit depth) from the step records; ``total`` is summed in float64."""
    total = (
        np.asarray(r["kinetic"], np.float64)
        + np.asarray(r["internal"], np.float64)
        + np.asarray(r["potential"], np.float64)
    )
    return {
        "t": r["t"],
        "kinetic": r["kinetic"],
        "internal": r["internal"],
        "potential": r["potential"],
        "total": total,
    }


def monitored_series(r: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The scene's monitors and ``max_speed`` (everything but t, energies and momentum)."""
    skip = set(_RECORD_KEYS) | {k for k in r if k.startswith("momentum_")}
    return {**{k: v for k, v in r.items() if k not in skip}, "max_speed": r["max_speed"]}


def snapshot_fields(model: flow.FlowModel, state: flow.FlowState) -> dict[str, dict[str, np.ndarray]]:
    """Particle fields of a state, in the run's precision: x, v (m, m/s), p (Pa), rho (kg/m^3)."""
    f = state.fluid
    rho = f.rho
    return {
        "fluid": {
            "x": np.asarray(f.x),
            "v": np.asarray(f.v),
            "p": np.asarray(model.fluid.eos.pressure(rho)),
            "rho": np.asarray(rho),
        }
    }


def _figures(name, params, scene, model, r, series, energy, frames, final, out: Path) -> None:
    from .io.frames import animate_frames, plot_energy_2d, plot_frame, plot_series_2d
    from .reference import martin_moyce

    dx = params.fluid.dx
    tank = {"width": params.tank.width, "height": params.tank.height, "dx": dx}
    title = f"{name} ({scene.precision(params)}, dx = {dx:g} m)"
    if name == dam_break.NAME:
        a, g = params.column_width, params.fluid.g
        big_t, big_z = martin_moyce.data()
        plot_series_2d(
            r["t"],
            series,
            out / "series.png",
            title=title,
            time_axis=("T = t sqrt(2 g / a)", math.sqrt(2.0 * g / a)),
            scales={
                "front_position": ("Z = z / a (surge front)", 1.0 / a),
                "water_height_at_wall": ("height at the left wall / a", 1.0 / a),
            },
            markers={"front_position": (big_t, big_z, "Martin & Moyce 1952")},
        )
    else:
        plot_series_2d(r["t"], series, out / "series.png", title=title)
    plot_energy_2d(energy, out / "energy.png", title=f"{name}: energy")
    x, p = final
    plot_frame(x, p, out / "frame.png", title=f"{name}: t = {float(r['t'][-1]):.4g} s", **tank)
    if frames:
        ts, xs, ps = zip(*frames)
        animate_frames(ts, xs, ps, out / "run.gif", title=name, **tank)


class FluidRun:
    """A 2-D fluid scene's run: its build, its rows of ``run.h5`` and its part of the summary."""

    def __init__(self, scene, params, magnification: float | None = None):
        self.scene, self.params = scene, params
        self.model, self.cfg, self.fluid0 = scene.build(params)
        self.steps = scene.steps(params, self.model)
        self.n_snap = params.snapshots
        self.frames: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, x, p) of each snapshot

    @property
    def particles(self) -> int:
        """The run's fluid particle count."""
        return int(self.fluid0.x.shape[0])

    def info(self) -> dict:
        return {
            "dtype": str(np.asarray(self.fluid0.x).dtype),
            "x64_enabled": bool(jax.config.jax_enable_x64),
            "particles": int(self.fluid0.x.shape[0]),
            "steps": self.steps,
            "dt": float(self.model.dt),
        }

    def open(self, writer: RunWriter) -> None:
        pass

    def resume(self, writer: RunWriter) -> None:
        """Go on with a run file cut back to its checkpoint: the frames from its snapshots."""
        if self.n_snap:
            snap = writer.file["snapshots"]
            for k, t in enumerate(snap["t"][:]):
                self.frames.append((float(t), snap["fluid/x"][k], snap["fluid/p"][k]))

    def history(self, writer: RunWriter) -> dict[str, np.ndarray]:
        """The whole run's records as written (a resumed run's summary): the file's series,
        energies and momentum are a partition of them (less ``total``)."""
        f = writer.file
        rows = {k: v[:] for k, v in f["series"].items()}
        rows.update({k: f["energy"][k][:] for k in ("kinetic", "internal", "potential")})
        rows.update({k: v[:] for k, v in f["momentum"].items()})
        return rows

    def simulate(self, chunk: int, on_chunk, progress: bool, **kw) -> FlowOutput:
        """``kw``: restart, checkpoint, checkpoint_every (:func:`jaxfsi.simulate.simulate_flow`)."""
        scene, params = self.scene, self.params
        monitor = scene.monitor(params) if scene.monitor else None
        args = (self.model, self.cfg, self.fluid0, self.steps)
        kw = {"on_chunk": on_chunk, "progress": progress, "label": scene.name, **kw}
        return simulate_flow(*args, chunk=chunk, monitor=monitor, **kw)

    def check_chunk(self, state) -> None:
        """Nothing to check at chunk ends (the fluid's checks are of the final state)."""

    def write_chunk(self, writer: RunWriter, recs, state) -> None:
        writer.append("series", {"t": recs["t"], **monitored_series(recs)})
        writer.append("energy", energy_series(recs))
        writer.append("momentum", {"t": recs["t"], **{k: v for k, v in recs.items() if k.startswith("momentum_")}})
        t = float(state.t)
        # one snapshot per completed chunk (a chunk cut short by a blow-up passes the old state)
        if self.n_snap and (not self.frames or t > self.frames[-1][0]):
            fields = snapshot_fields(self.model, state)
            writer.snapshot(t, fields)
            self.frames.append((t, fields["fluid"]["x"], fields["fluid"]["p"]))

    def results(self, result: FlowOutput, history: dict | None = None) -> dict:
        """The summary's part of the run; ``history``: the whole run's records where ``result``
        holds only those of a resumed run (:meth:`history`)."""
        scene, params = self.scene, self.params
        r = self.records = result.records if history is None else history
        self.series = monitored_series(r)
        self.energy = energy_series(r)
        errs = dict(scene.check(params, self.model, result.state.fluid)) if scene.check else {}
        self.ref = scene.reference_series(params, r["t"]) if scene.reference_series else None
        if self.ref is not None and scene.errors:
            errs.update(scene.errors(params, self.series, self.ref, r["t"]))
        total = self.energy["total"]
        e0 = float(total[0])
        cap = result.cfg
        n = int(self.fluid0.x.shape[0])
        return {
            "particle_steps_per_s": n * result.steps / result.wall_time_s if result.wall_time_s > 0 else None,
            "neighbours": {
                "builds": result.builds,
                "reallocations": result.reallocations,
                "capacity": cap.capacity,
                "cell_capacity": cap.cell_capacity,
                "facet_capacity": cap.facet_capacity,
                "facet_cell_capacity": cap.facet_cell_capacity,
            },
            "errors": errs,
            "energy": {
                "initial_J": e0,
                "final_J": float(total[-1]),
                "final_relative_change": float((total[-1] - e0) / abs(e0)) if e0 else float("nan"),
                "max_relative_increase": float((total.max() - e0) / abs(e0)) if e0 else float("nan"),
            },
            "final": {k: float(v[-1]) for k, v in self.series.items()},
        }

    def finish(self, writer: RunWriter, result: FlowOutput) -> None:
        if self.ref is not None:
            from .reference import martin_moyce

            big_t, big_z = martin_moyce.data()
            writer.write(
                "reference",
                {"t": self.records["t"], **self.ref, "data_T": big_t, "data_Z": big_z},
                {"kind": "experiment", "source": "Martin & Moyce 1952, n^2 = 2 (T = t sqrt(2 g / a), Z = z / a)"},
            )

    def after_close(self, out: Path) -> None:
        if self.n_snap:  # snapshots = 0: no frames to describe
            write_xdmf(out / "run.h5")  # ParaView: particles as a time series

    def figures(self, out: Path, result: FlowOutput) -> None:
        final = result.state.fluid
        x_final = np.asarray(final.x)
        p_final = np.asarray(self.model.fluid.eos.pressure(final.rho))
        r = self.records
        args = (self.scene.name, self.params, self.scene, self.model, r, self.series, self.energy, self.frames)
        _figures(*args, (x_final, p_final), out)
