"""Figures of 2-D runs (matplotlib, Agg backend, host side): monitored series, energy, a frame
of the particles coloured by pressure -- with, for a coupled run, the solid's deformed mesh
coloured by a stress measure (:class:`MeshLayer`) -- and an animated GIF of the snapshots."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

#: a deformation whose largest displacement is below this fraction of the mesh's largest
#: extent is drawn magnified (:func:`display_magnification`)
SMALL_DEFORMATION = 0.01
#: a magnified deformation is drawn with its largest displacement about this fraction of the
#: mesh's largest extent (the factor rounded down to 1, 2 or 5 times a power of ten)
MAGNIFIED_DISPLACEMENT = 0.1
#: percentiles (%) of the colour range over all frames: spikes do not wash the colours out
COLOUR_PERCENTILES = (0.5, 99.5)
#: longer side (inches) of the axes of a frame with a mesh (the figure fits the view's aspect)
MESH_FRAME_AXES = 6.5
#: room (inches) around those axes: (width: y labels and the pressure colour bar, height:
#: the title, x labels and the stress colour bar)
MESH_FRAME_MARGINS = (2.8, 2.2)
#: line width (points) of the drawn cells' edges (thin: the colours stay readable)
CELL_EDGE_WIDTH = 0.15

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


def _colour_limits(ps: Sequence[np.ndarray]) -> tuple[float, float]:
    """Colour range: the :data:`COLOUR_PERCENTILES` over all frames (impact spikes do not wash
    it out)."""
    allp = np.concatenate([np.asarray(p, np.float64).ravel() for p in ps])
    allp = allp[np.isfinite(allp)]
    if allp.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(allp, COLOUR_PERCENTILES)
    if hi <= lo:
        lo, hi = lo - 0.5 * (abs(lo) + 1.0), hi + 0.5 * (abs(hi) + 1.0)
    return float(lo), float(hi)


def _tank_axes(
    width: float,
    height: float,
    dx: float,
    figsize=(6.4, 5.2),
    *,
    walls: np.ndarray | None = None,
    bounds: tuple[float, float, float, float] | None = None,
):
    """Equal-aspect axes on the tank ``[0, width] x [0, height]`` (m) padded by ``2 dx``, drawn
    as its outline or, if given, as the wall segments ``walls`` (K, 2, 2) (m, see
    :func:`wall_segments`, which widen the view where they leave the tank); ``bounds = (x0, x1,
    y0, y1)`` (m) widens it too (a mesh outside the tank). ``figsize=None``: a figure
    fitted to the view (:data:`MESH_FRAME_AXES`, :data:`MESH_FRAME_MARGINS`)."""
    x0, x1, y0, y1 = 0.0, width, 0.0, height
    if walls is not None:
        pts = np.asarray(walls, np.float64).reshape(-1, 2)
        x0, x1, y0, y1 = (
            min(x0, pts[:, 0].min()),
            max(x1, pts[:, 0].max()),
            min(y0, pts[:, 1].min()),
            max(y1, pts[:, 1].max()),
        )
    if bounds is not None:
        x0, x1, y0, y1 = min(x0, bounds[0]), max(x1, bounds[1]), min(y0, bounds[2]), max(y1, bounds[3])
    pad = 2.0 * dx
    if figsize is None:
        aspect = (y1 - y0 + 2 * pad) / (x1 - x0 + 2 * pad)
        w_ax, h_ax = (
            (MESH_FRAME_AXES / aspect, MESH_FRAME_AXES)
            if aspect >= 1.0
            else (MESH_FRAME_AXES, MESH_FRAME_AXES * aspect)
        )
        figsize = (max(w_ax + MESH_FRAME_MARGINS[0], MESH_FRAME_AXES), h_ax + MESH_FRAME_MARGINS[1])
    fig, ax = plt.subplots(figsize=figsize)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    if walls is None:
        ax.plot([0.0, width, width, 0.0, 0.0], [0.0, 0.0, height, height, 0.0], color="0.2", lw=1.5)
    else:
        ax.add_collection(LineCollection(np.asarray(walls, np.float64), colors="0.2", linewidths=1.5))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig, ax


def wall_segments(x: np.ndarray, n: np.ndarray, s: np.ndarray) -> np.ndarray:
    """End points (K, 2, 2), m, of the 2-D wall facets with centres ``x`` (K, 2) m, unit
    normals ``n`` (K, 2) and lengths ``s`` (K,) m (a :class:`~jaxfsi.fluid.state.WallFacets`)."""
    x, n = np.asarray(x, np.float64), np.asarray(n, np.float64)
    half = 0.5 * np.asarray(s, np.float64)[:, None] * np.stack([-n[:, 1], n[:, 0]], axis=1)
    return np.stack([x - half, x + half], axis=1)


def display_magnification(X: np.ndarray, us: Sequence[np.ndarray]) -> float:
    """Factor by which to draw the displacements ``us[k]`` (n, 2), m, of a mesh with
    reference nodes ``X`` (n, 2), m: 1 unless the largest displacement is below
    :data:`SMALL_DEFORMATION` of the mesh's largest extent ``L``; then about
    ``MAGNIFIED_DISPLACEMENT L / max |u|``, rounded down to 1, 2 or 5 times a power of ten."""
    X = np.asarray(X, np.float64)
    extent = float(np.max(X.max(axis=0) - X.min(axis=0)))
    umax = max((float(np.max(np.linalg.norm(np.asarray(u, np.float64), axis=1))) for u in us), default=0.0)
    if not (umax > 0.0 and math.isfinite(umax)) or umax >= SMALL_DEFORMATION * extent:
        return 1.0
    raw = MAGNIFIED_DISPLACEMENT * extent / umax
    decade = 10.0 ** math.floor(math.log10(raw))
    return max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= raw * (1 + 1e-12))


@dataclasses.dataclass(frozen=True)
class MeshLayer:
    """A 2-D solid mesh drawn in its deformed configuration ``X + magnification u``, its cells
    coloured by a per-cell value (a stress measure).

    ``X`` (n, 2) m reference nodes; ``cells`` (n_c, 4) node indices of 4-node quadrilaterals,
    counter-clockwise (:func:`jaxfsi.io.mesh.sub_cells`); ``label``: the colour bar's label
    with its unit; ``magnification``: factor on the displacement (1: true deformation; see
    :func:`display_magnification`).
    """

    X: np.ndarray
    cells: np.ndarray
    label: str = "von Mises stress (Pa)"
    magnification: float = 1.0

    def polygons(self, u: np.ndarray) -> np.ndarray:
        """Cell corners (n_c, 4, 2), m, drawn for the displacement ``u`` (n, 2), m."""
        x = np.asarray(self.X, np.float64) + self.magnification * np.asarray(u, np.float64)
        return x[np.asarray(self.cells)]

    def bounds(self, us: Sequence[np.ndarray]) -> tuple[float, float, float, float]:
        """``(x0, x1, y0, y1)`` (m) of the drawn mesh over the displacements ``us``."""
        pts = np.concatenate([self.polygons(u).reshape(-1, 2) for u in us])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _mesh_collection(fig, ax, mesh: MeshLayer, u, value, lim):
    """The deformed cells coloured by ``value`` (n_c,), with a horizontal colour bar below."""
    pc = PolyCollection(
        mesh.polygons(u),
        array=np.asarray(value, np.float64),
        cmap="inferno",
        edgecolors="0.5",
        linewidths=CELL_EDGE_WIDTH,
    )
    pc.set_clim(*lim)
    ax.add_collection(pc)
    fig.colorbar(pc, ax=ax, orientation="horizontal", location="bottom", fraction=0.04, pad=0.1, label=mesh.label)
    return pc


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
    mesh: MeshLayer | None = None,
    u: np.ndarray | None = None,
    value: np.ndarray | None = None,
    walls: np.ndarray | None = None,
) -> None:
    """Particles at ``x`` (N, 2), m, coloured by their pressure ``p`` (N,), Pa, in the tank
    outline ``[0, width] x [0, height]`` (or the wall segments ``walls`` (K, 2, 2), m), equal
    aspect, with a colour bar; with a ``mesh``, its cells drawn displaced by ``u`` (n, 2), m,
    coloured by ``value`` (n_c,), with a second colour bar below."""
    if mesh is not None:
        fig, ax = _tank_axes(width, height, dx, None, walls=walls, bounds=mesh.bounds([u]))
        _mesh_collection(fig, ax, mesh, u, value, _colour_limits([value]))
    else:
        fig, ax = _tank_axes(width, height, dx, walls=walls)
    _pressure_scatter(fig, ax, x, p, dx, _colour_limits([p]))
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
    mesh: MeshLayer | None = None,
    us: Sequence[np.ndarray] | None = None,
    values: Sequence[np.ndarray] | None = None,
    walls: np.ndarray | None = None,
) -> None:
    """Animated GIF (Pillow) of the snapshots ``(times[k], xs[k], ps[k])``, one colour range
    for all frames; with a ``mesh``, its cells displaced by ``us[k]`` (n, 2), m, coloured by
    ``values[k]`` (n_c,) (one range too). ``walls``: as in :func:`plot_frame`."""
    if len(xs) == 0:
        raise ValueError("no snapshots to animate")
    lim = _colour_limits(ps)
    pc = None
    if mesh is not None:
        fig, ax = _tank_axes(width, height, dx, None, walls=walls, bounds=mesh.bounds(us))
        pc = _mesh_collection(fig, ax, mesh, us[0], values[0], _colour_limits(values))
    else:
        fig, ax = _tank_axes(width, height, dx, walls=walls)
    sc = _pressure_scatter(fig, ax, xs[0], ps[0], dx, lim)
    head = ax.set_title("")

    def draw(k):
        sc.set_offsets(np.asarray(xs[k], np.float64))
        sc.set_array(np.asarray(ps[k], np.float64))
        if pc is not None:
            pc.set_verts(mesh.polygons(us[k]))
            pc.set_array(np.asarray(values[k], np.float64))
        head.set_text(f"{title}  t = {times[k]:.4g} s".strip())
        return (sc, head) if pc is None else (sc, pc, head)

    anim = FuncAnimation(fig, draw, frames=len(xs), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
