"""Figures of a run (matplotlib, Agg backend, host side)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

_UNITS = {
    "interface_pressure": ("interface pressure", "MPa", 1e-6),
    "interface_velocity": ("interface velocity", "m/s", 1.0),
    "interface_displacement": ("interface displacement", "mm", 1e3),
}


def plot_series(t: np.ndarray, series: dict, ref: dict | None, path: str | Path, title: str = "") -> None:
    """One panel per monitored series, against the reference where there is one."""
    names = list(series)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        label, unit, scale = _UNITS.get(name, (name.replace("_", " "), "", 1.0))
        ax.plot(t * 1e3, series[name] * scale, lw=1.2, label="jaxfsi")
        if ref is not None and name in ref:
            ax.plot(t * 1e3, ref[name] * scale, "k--", lw=1.0, label="exact")
        ax.set_ylabel(f"{label} ({unit})" if unit else label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best")
    axes[-1, 0].set_xlabel("t (ms)")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_energy(energy: dict, path: str | Path, title: str = "") -> None:
    """Energies of both subdomains and their sum (top), the interface energy (bottom)."""
    t = energy["t"] * 1e3
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    e0 = energy["total"][0]
    for name in ("fluid", "solid"):
        a0.plot(t, energy[name] - (e0 if name == "fluid" else 0.0), label=f"{name}" + (" - E0" if name == "fluid" else ""))
    a0.plot(t, energy["total"] - e0, "k", lw=1.5, label="total - E0")
    if np.any(energy["walls_work_cumulative"] != 0):
        a0.plot(t, energy["total_closed"] - e0, "k:", label="total + work on held end - E0")
    a0.set_ylabel("energy (J)")
    a0.legend(loc="best", fontsize=8)
    a0.grid(alpha=0.3)
    a1.plot(t, energy["interface_cumulative"], label="cumulative interface energy W_s - W_f")
    a1.set_ylabel("interface energy (J)")
    a1.set_xlabel("t (ms)")
    a1.legend(loc="best", fontsize=8)
    a1.grid(alpha=0.3)
    if title:
        a0.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
