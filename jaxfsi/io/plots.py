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
    """Each side's energy change (top), the total's relative change (middle; with the work on a
    held end added where there is one), and the cumulative interface energy (bottom)."""
    t = energy["t"] * 1e3
    fig, (a0, a1, a2) = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    e0 = energy["total"][0]
    a0.plot(t, energy["fluid"] - energy["fluid"][0], label="fluid")
    a0.plot(t, energy["solid"] - energy["solid"][0], label="solid")
    a0.set_ylabel("energy change (J)")
    a1.plot(t, (energy["total"] - e0) / abs(e0), "k", lw=1.2, label="total (fluid + solid)")
    if np.any(energy["walls_work_cumulative"] != 0):
        a1.plot(t, (energy["total_closed"] - e0) / abs(e0), "k:", label="total + work on the held end")
    a1.axhline(0.0, color="0.6", lw=0.8)
    a1.set_ylabel("(E - E0) / E0")
    a2.plot(t, energy["interface_cumulative"], label="cumulative interface energy W_s - W_f")
    a2.set_ylabel("interface energy (J)")
    a2.set_xlabel("t (ms)")
    for a in (a0, a1, a2):
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=8)
    if title:
        a0.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
