"""Run a 2-D fluid scene (``still-tank``, ``dam-break``) end to end: validate, build, simulate
in chunks (one snapshot per chunk), write ``run.h5``, ``summary.json`` and the figures
(``series.png``, ``energy.png``, ``frame.png``, ``run.gif``).

``run.h5`` layout (see :mod:`jaxfsi.io.hdf5`)::

    /              attrs: every parameter (dotted names), scene, steps, dt, precision, dtype,
                   particles, versions, command
    /series/       t, max_speed and the scene's monitors (front_position, ...)
    /energy/       t, kinetic, internal, potential, total (J per unit depth)
    /momentum/     t, momentum_x, momentum_y (kg m/s per unit depth)
    /snapshots/    t; fluid/x (k, N, 2), fluid/v (k, N, 2), fluid/p (k, N), fluid/rho (k, N)
    /reference/    dam-break: Martin & Moyce's front on /series/t, and their points (T, Z)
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
from .fluid import flow
from .io.hdf5 import RunWriter
from .io.xdmf import write_xdmf
from .scenes import dam_break
from .scenes.params import flatten
from .scenes.registry import get
from .simulate import SimulationError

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


def _finite(obj):
    """NaN / inf as ``None`` so that summary.json is strict JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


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


def run_fluid_scene(
    name: str, params, out: str | Path | None = None, progress: bool = True, plots: bool = True
) -> dict:
    """Run the 2-D fluid scene ``name`` with ``params``; write into ``out`` if given.
    Returns the summary.

    Raises ``ValueError`` (bad parameters, before anything is compiled) or
    :class:`SimulationError` (NaN, blow-up or a particle leaving the tank; ``run.h5`` keeps
    what was written so far and stays readable).
    """
    scene = get(name)
    if scene.kind != "fluid":
        raise ValueError(f"scene {name!r} is not a 2-D fluid scene; use jaxfsi.runner.run_scene")
    model, cfg, fluid0 = scene.build(params)
    steps = scene.steps(params, model)
    n_snap = params.snapshots
    chunk = max(1, math.ceil(steps / n_snap)) if n_snap else min(steps, 1000)
    flat = flatten(params)
    dtype = str(np.asarray(fluid0.x).dtype)
    info = {
        "scene": name,
        "precision": scene.precision(params),
        "dtype": dtype,
        "x64_enabled": bool(jax.config.jax_enable_x64),
        "particles": int(fluid0.x.shape[0]),
        "steps": steps,
        "dt": float(model.dt),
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
            "numpy_version": np.__version__,
            "python": platform.python_version(),
            "command": " ".join(sys.argv),
        }
        writer = RunWriter(out / "run.h5", attrs)

    frames: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, x, p) of each snapshot, for the GIF

    def on_chunk(recs, state):
        if writer is None:
            return
        writer.append("series", {"t": recs["t"], **monitored_series(recs)})
        writer.append("energy", energy_series(recs))
        writer.append("momentum", {"t": recs["t"], **{k: v for k, v in recs.items() if k.startswith("momentum_")}})
        t = float(state.t)
        # one snapshot per completed chunk (a chunk cut short by a blow-up passes the old state)
        if n_snap and (not frames or t > frames[-1][0]):
            fields = snapshot_fields(model, state)
            writer.snapshot(t, fields)
            frames.append((t, fields["fluid"]["x"], fields["fluid"]["p"]))

    try:
        result = flow.simulate(
            model,
            cfg,
            fluid0,
            steps,
            chunk=chunk,
            monitor=scene.monitor(params) if scene.monitor else None,
            on_chunk=on_chunk,
            progress=progress,
            label=name,
        )
    except SimulationError:
        if writer is not None:
            writer.close()
        raise
    r = result.records
    series = monitored_series(r)
    energy = energy_series(r)
    final = result.state.fluid
    errs = dict(scene.check(params, model, final)) if scene.check else {}
    ref = scene.reference_series(params, r["t"]) if scene.reference_series else None
    if ref is not None and scene.errors:
        errs.update(scene.errors(params, series, ref, r["t"]))
    total = energy["total"]
    e0 = float(total[0])
    cap = result.cfg
    summary = {
        **info,
        "wall_time_s": result.wall_time_s,
        "compile_time_s": result.compile_time_s,
        "particle_steps_per_s": info["particles"] * steps / result.wall_time_s if result.wall_time_s > 0 else None,
        "neighbours": {
            "builds": result.builds,
            "reallocations": result.reallocations,
            "capacity": cap.capacity,
            "cell_capacity": cap.cell_capacity,
            "facet_capacity": cap.facet_capacity,
            "facet_cell_capacity": cap.facet_cell_capacity,
        },
        "parameters": flat,
        "errors": errs,
        "energy": {
            "initial_J": e0,
            "final_J": float(total[-1]),
            "final_relative_change": float((total[-1] - e0) / abs(e0)) if e0 else float("nan"),
            "max_relative_increase": float((total.max() - e0) / abs(e0)) if e0 else float("nan"),
        },
        "final": {k: float(v[-1]) for k, v in series.items()},
        "jaxfsi_version": __version__,
    }
    summary = _finite(summary)
    if writer is not None:
        if ref is not None:
            from .reference import martin_moyce

            big_t, big_z = martin_moyce.data()
            writer.write(
                "reference",
                {"t": r["t"], **ref, "data_T": big_t, "data_Z": big_z},
                {"kind": "experiment", "source": "Martin & Moyce 1952, n^2 = 2 (T = t sqrt(2 g / a), Z = z / a)"},
            )
        writer.close()
        write_xdmf(out / "run.h5")  # ParaView: particles as a time series
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        if plots:
            x_final = np.asarray(final.x)
            p_final = np.asarray(model.fluid.eos.pressure(final.rho))
            _figures(name, params, scene, model, r, series, energy, frames, (x_final, p_final), out)
    return summary
