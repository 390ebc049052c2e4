"""What a sweep writes (host side): ``sweep.h5``, ``summary.json``, ``sweep.png``.

``sweep.h5`` layout (see :mod:`jaxfsi.io.hdf5`)::

    /              attrs: the fixed parameters (dotted names; the time steps as the members
                   share them), scene, scheme, m, dt_f, dt_s, steps, batch, varied, devices,
                   versions, command
    /parameters/   one dataset per varied parameter, (B,), in its own unit
    /series/       t (T,) s; each monitored series (B, T) or (B, T, ...)
    /energy/       t (T,) s; fluid_kinetic, ..., total, total_closed (B, T) J
    /errors/       each error against the scene's reference (B,), where it has one

``summary.json``: the members' values and errors, the timings (``compile_time_s`` compiling
only, ``wall_time_s`` stepping, ``runs_per_s`` members per second of stepping,
``setup_time_s`` building and checking the members), the devices and the batch layout.
"""

from __future__ import annotations

import json
import math
import platform
import sys
from pathlib import Path

import jax
import numpy as np

from .. import __version__
from ..io.hdf5 import RunWriter
from ..scenes.params import flatten


def _finite(obj):
    """NaN / inf as ``None`` (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def fixed_parameters(result) -> dict:
    """Every parameter of member 0 but the varied ones (dotted names, plain values)."""
    return {k: v for k, v in flatten(result.params[0]).items() if k not in result.names}


def run_info(result) -> dict:
    """What the sweep ran: scene, scheme, steps, batch, varied names, devices."""
    return {
        "scene": result.scene,
        "scheme": result.scheme,
        "m": result.m,
        "dt_f": result.dt_f,
        "dt_s": result.dt_s,
        "steps": result.steps,
        "batch": result.batch,
        "varied": list(result.names),
        "devices": result.devices,
    }


def summary(result) -> dict:
    wall = result.wall_time_s
    return _finite(
        {
            **run_info(result),
            "device_count": len(result.devices),
            "pieces": result.pieces,
            "padded_batch": result.padded_batch,
            "compile_time_s": result.compile_time_s,
            "wall_time_s": wall,
            "rerun_time_s": result.rerun_time_s,
            "setup_time_s": result.setup_time_s,
            "runs_per_s": result.batch / wall if wall > 0 else float("nan"),
            "reallocations": result.reallocations,
            "members": [
                {
                    "index": i,
                    "values": {n: float(result.values[n][i]) for n in result.names},
                    "errors": {k: float(v) for k, v in result.errors[i].items()},
                }
                for i in range(result.batch)
            ],
            "fixed_parameters": fixed_parameters(result),
            "jaxfsi_version": __version__,
        }
    )


def write(result, out: str | Path, plots: bool = True) -> list[Path]:
    """Write ``sweep.h5``, ``summary.json`` and (``plots``) ``sweep.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    attrs = {
        **fixed_parameters(result),
        **run_info(result),
        "jaxfsi_version": __version__,
        "jax_version": jax.__version__,
        "numpy_version": np.__version__,
        "python": platform.python_version(),
        "command": " ".join(sys.argv),
    }
    paths = [out / "sweep.h5", out / "summary.json"]
    with RunWriter(paths[0], attrs) as w:
        w.write("parameters", {n: result.values[n] for n in result.names})
        w.write("series", {"t": result.t, **result.series})
        w.write("energy", {"t": result.t, **result.energy})
        if result.errors and result.errors[0]:
            w.write("errors", {k: np.array([e[k] for e in result.errors]) for k in result.errors[0]})
    paths[1].write_text(json.dumps(summary(result), indent=2))
    if plots:
        paths.append(plot_members(result, out / "sweep.png"))
    return paths


def plot_members(result, path: Path) -> Path:
    """One panel per monitored series, one line per member (coloured in member order,
    labelled by its values up to 12 members)."""
    from ..io.plots import _UNITS, plt

    names = list(result.series)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True, squeeze=False)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, result.batch))
    for ax, name in zip(axes[:, 0], names, strict=True):
        label, unit, scale = _UNITS.get(name, (name.replace("_", " "), "", 1.0))
        y = result.series[name].reshape(result.batch, result.t.size, -1)[..., 0]
        for i in range(result.batch):
            text = ", ".join(f"{n} = {result.values[n][i]:.4g}" for n in result.names)
            ax.plot(result.t * 1e3, y[i] * scale, color=colours[i], lw=1.0, label=text)
        ax.set_ylabel(f"{label} ({unit})" if unit else label)
        ax.grid(alpha=0.3)
    if result.batch <= 12:
        axes[0, 0].legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("t (ms)")
    axes[0, 0].set_title(f"{result.scene}: {result.batch} members ({result.scheme}, m = {result.m})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
