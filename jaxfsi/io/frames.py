"""Figures of 2-D fluid runs (matplotlib, Agg backend, host side): monitored series, energy,
a frame of the particles coloured by pressure, and an animated GIF of the snapshots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

_LABELS = {
    "max_speed": ("max speed", "m/s"),
    "bottom_pressure": ("mean pressure, bottom row", "Pa"),
    "surface_height": ("free-surface height", "m"),
    "front_position": ("surge front x", "m"),
    "water_height_at_wall": ("water height at the left wall", "m"),
}


def plot_series_2d(
    t: np.ndarray,
    series: dict[str, np.ndarray],
    path: str | Path,
    *,
    title: str = "",
    time_axis: tuple[str, float] = ("t (s)", 1.0),
    scales: dict[str, tuple[str, float]] | None = None,
    markers: dict[str, tuple[np.ndarray, np.ndarray, str]] | None = None,
) -> None:
    """One panel per series against ``t * time_axis[1]``.

    ``scales[name] = (label, factor)`` replaces a series' label and multiplies it (e.g. a
    dimensionless ``Z = z / a``); ``markers[name] = (x, y, label)`` adds measured points, in
    the plotted units, as markers (kept to the time range of the run).
    """
    scales, markers = scales or {}, markers or {}
    names = list(series)
    x_label, x_scale = time_axis
    x = np.asarray(t, np.float64) * x_scale
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        if name in scales:
            label, factor = scales[name]
        else:
            text, unit = _LABELS.get(name, (name.replace("_", " "), ""))
            label, factor = (f"{text} ({unit})" if unit else text), 1.0
        ax.plot(x, np.asarray(series[name], np.float64) * factor, lw=1.2, label="jaxfsi")
        if name in markers:
            mx, my, mlabel = markers[name]
            mx, my = np.asarray(mx, np.float64), np.asarray(my, np.float64)
            keep = mx <= x[-1] * 1.05 if x.size else np.zeros(mx.shape, bool)
            ax.plot(mx[keep], my[keep], "ko", ms=5, mfc="none", label=mlabel)
            ax.legend(loc="best", fontsize=8)
        ax.set_ylabel(label)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(x_label)
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_energy_2d(energy: dict[str, np.ndarray], path: str | Path, title: str = "") -> None:
    """Each energy's change from its initial value (top) and the total's relative change (bottom)."""
    t = np.asarray(energy["t"], np.float64)
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name in ("kinetic", "internal", "potential", "total"):
        e = np.asarray(energy[name], np.float64)
        a0.plot(t, e - e[0], "k" if name == "total" else "-", lw=1.4 if name == "total" else 1.0, label=name)
    a0.set_ylabel("E - E(0) (J/m)")
    total = np.asarray(energy["total"], np.float64)
    e0 = total[0]
    a1.plot(t, (total - e0) / abs(e0) if e0 else total - e0, "k", lw=1.2, label="total")
    a1.axhline(0.0, color="0.6", lw=0.8)
    a1.set_ylabel("(E - E0) / |E0|")
    a1.set_xlabel("t (s)")
    for a in (a0, a1):
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=8)
    if title:
        a0.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _pressure_limits(ps: Sequence[np.ndarray]) -> tuple[float, float]:
    """Colour range: 0.5 and 99.5 percentiles over all frames (impact spikes do not wash it out)."""
    allp = np.concatenate([np.asarray(p, np.float64).ravel() for p in ps])
    allp = allp[np.isfinite(allp)]
    if allp.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(allp, [0.5, 99.5])
    if hi <= lo:
        lo, hi = lo - 0.5 * (abs(lo) + 1.0), hi + 0.5 * (abs(hi) + 1.0)
    return float(lo), float(hi)


def _tank_axes(width: float, height: float, dx: float, figsize=(6.4, 5.2)):
    fig, ax = plt.subplots(figsize=figsize)
    pad = 2.0 * dx
    ax.set_xlim(-pad, width + pad)
    ax.set_ylim(-pad, height + pad)
    ax.set_aspect("equal")
    ax.plot([0.0, width, width, 0.0, 0.0], [0.0, 0.0, height, height, 0.0], color="0.2", lw=1.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig, ax


def _marker_area(fig, ax, dx: float) -> float:
    """Scatter marker area (pt^2) of a disc about ``dx`` across in data units."""
    ax.apply_aspect()
    box = ax.get_position()
    x0, x1 = ax.get_xlim()
    pt_per_m = box.width * fig.get_figwidth() * 72.0 / (x1 - x0)
    return max((0.9 * dx * pt_per_m) ** 2, 1.0)


def _pressure_scatter(fig, ax, x, p, dx, lim):
    """Scatter with a colour bar; markers sized once the colour bar has taken its room."""
    x = np.asarray(x, np.float64)
    sc = ax.scatter(x[:, 0], x[:, 1], c=np.asarray(p, np.float64), cmap="viridis", vmin=lim[0], vmax=lim[1])
    sc.set_linewidths(0)
    fig.colorbar(sc, ax=ax, label="p (Pa)")
    sc.set_sizes([_marker_area(fig, ax, dx)])
    return sc


def plot_frame(
    x: np.ndarray,
    p: np.ndarray,
    path: str | Path,
    *,
    width: float,
    height: float,
    dx: float,
    title: str = "",
) -> None:
    """Particles at ``x`` (N, 2), m, coloured by their pressure ``p`` (N,), Pa, in the tank
    outline ``[0, width] x [0, height]``, equal aspect, with a colour bar."""
    fig, ax = _tank_axes(width, height, dx)
    _pressure_scatter(fig, ax, x, p, dx, _pressure_limits([p]))
    if title:
        ax.set_title(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def animate_frames(
    times: Sequence[float],
    xs: Sequence[np.ndarray],
    ps: Sequence[np.ndarray],
    path: str | Path,
    *,
    width: float,
    height: float,
    dx: float,
    title: str = "",
    fps: float = 8.0,
    dpi: int = 80,
) -> None:
    """Animated GIF (Pillow) of the snapshots ``(times[k], xs[k], ps[k])``, one colour range
    for all frames."""
    if len(xs) == 0:
        raise ValueError("no snapshots to animate")
    lim = _pressure_limits(ps)
    fig, ax = _tank_axes(width, height, dx)
    sc = _pressure_scatter(fig, ax, xs[0], ps[0], dx, lim)
    head = ax.set_title("")

    def draw(k):
        sc.set_offsets(np.asarray(xs[k], np.float64))
        sc.set_array(np.asarray(ps[k], np.float64))
        head.set_text(f"{title}  t = {times[k]:.4g} s".strip())
        return (sc, head)

    anim = FuncAnimation(fig, draw, frames=len(xs), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
