"""Exact linear-acoustic solution of a 1-D fluid column coupled to an elastic bar.

Independent NumPy reference (method of characteristics / d'Alembert waves).

Model (SI units throughout):

* Fluid on ``x in [-L_f, 0]``: density ``rho_f``, sound speed ``c_f``,
  impedance per unit area ``z_f = rho_f c_f``. Pressure ``p`` is
  compression-positive, velocity ``v`` is along ``+x``.
* Elastic bar on ``x in [0, L_s]``: density ``rho_s``, Young's modulus ``E``,
  ``c_s = sqrt(E / rho_s)``, ``z_s = rho_s c_s``. Stress ``sigma`` is
  tension-positive; the bar starts at rest and unstressed and is clamped
  (``v = 0``) at ``x = L_s``.
* Interface fixed at ``x = 0``: ``p(0-, t) = -sigma(0+, t)`` and ``v`` continuous.
  Fluid and bar share the cross-section ``area`` (used only for energies).
* ``LoadKind.UNIFORM``: fluid at rest at pressure ``p0`` at ``t = 0``, rigid
  closed end (``v = 0``) at ``x = -L_f``.
  ``LoadKind.HELD``: fluid at rest at pressure 0, and ``p(-L_f, t) = p0`` for
  ``t > 0``.

In each medium ``q = f(t - x/c) + g(t + x/c)`` and ``v = (f - g) / z`` with
``q = p`` in the fluid and ``q = -sigma`` in the bar. The wave functions are
stored by their value at ``x = 0``. Interface at time ``t`` (incoming ``f``
from the fluid, ``g_s`` from the bar)::

    p_I = 2 (z_s f + z_f g_s) / (z_f + z_s),  v_I = 2 (f - g_s) / (z_f + z_s)
    g = p_I - f,  f_s = p_I - g_s,  g_s(t) = f_s(t - 2 T_s),
    f(t) = +g(t - 2 T_f)          (UNIFORM, with g = p0/2 for t < 0)
    f(t) = p0 H(t - T_f) - g(t - 2 T_f)   (HELD, with g = 0 for t < T_f)

All wave functions are piecewise constant, jumping only at the event times
``t0 + 2 a T_f + 2 b T_s`` (``t0 = 0`` UNIFORM, ``t0 = T_f`` HELD), so the
solution is evaluated exactly by an event-driven sweep plus ``np.searchsorted``.
Times exactly at a jump may return either side's value; ``t < 0`` returns the
initial state.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["LoadKind", "Acoustic1D", "interface_history", "fluid_field", "solid_field", "event_times", "total_energy"]


class LoadKind(enum.Enum):
    """How the fluid column is loaded (see module docstring)."""

    UNIFORM = "uniform"
    HELD = "held"


@dataclasses.dataclass(frozen=True)
class Acoustic1D:
    """Parameters of the 1-D fluid column / elastic bar problem (SI units).

    rho_f (kg/m^3), c_f (m/s), L_f (m): fluid. rho_s (kg/m^3), E (Pa), L_s (m): bar.
    area (m^2): common cross-section. p0 (Pa): load amplitude. load: LoadKind.
    """

    rho_f: float = 1000.0
    c_f: float = 1500.0
    L_f: float = 1.0
    rho_s: float = 2700.0
    E: float = 67.5e9
    L_s: float = 1.0
    area: float = 0.01
    p0: float = 20e6
    load: LoadKind = LoadKind.UNIFORM

    def __post_init__(self) -> None:
        for name in ("rho_f", "c_f", "L_f", "rho_s", "E", "L_s", "area"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"Acoustic1D.{name} must be positive and finite, got {value!r}")
            object.__setattr__(self, name, value)
        p0 = float(self.p0)
        if not math.isfinite(p0):
            raise ValueError(f"Acoustic1D.p0 must be finite, got {p0!r}")
        object.__setattr__(self, "p0", p0)
        try:
            object.__setattr__(self, "load", LoadKind(self.load))
        except ValueError as err:
            raise ValueError(f"Acoustic1D.load must be a LoadKind, got {self.load!r}") from err

    @property
    def c_s(self) -> float:
        """Bar wave speed sqrt(E / rho_s) (m/s)."""
        return math.sqrt(self.E / self.rho_s)

    @property
    def z_f(self) -> float:
        """Fluid impedance per unit area rho_f c_f (Pa s/m)."""
        return self.rho_f * self.c_f

    @property
    def z_s(self) -> float:
        """Bar impedance per unit area rho_s c_s (Pa s/m)."""
        return self.rho_s * self.c_s

    @property
    def T_f(self) -> float:
        """One-way fluid transit time L_f / c_f (s)."""
        return self.L_f / self.c_f

    @property
    def T_s(self) -> float:
        """One-way bar transit time L_s / c_s (s)."""
        return self.L_s / self.c_s


@dataclasses.dataclass(frozen=True)
class _Sweep:
    """Interface state on [ev[k], ev[k+1]) (last interval open-ended)."""

    ev: np.ndarray  # event times (s), shape (K,)
    p: np.ndarray  # interface pressure (Pa), (K,)
    v: np.ndarray  # interface velocity (m/s), (K,)
    u: np.ndarray  # interface displacement at ev[k] (m), (K,)
    g: np.ndarray  # outgoing fluid left-going wave at x = 0 (Pa), (K,)
    fs: np.ndarray  # outgoing bar right-going wave at x = 0 (Pa), (K,)
    g_init: float  # g before ev[0] (Pa)


def _candidate_events(pr: Acoustic1D, t_end: float) -> tuple[np.ndarray, float]:
    """Sorted, de-duplicated ``t0 + 2aT_f + 2bT_s <= t_end`` (always holds t0); merge tolerance."""
    t0 = 0.0 if pr.load is LoadKind.UNIFORM else pr.T_f
    span = max(t_end, t0) - t0
    tol = 1e-10 * (max(t_end, t0) + pr.T_f + pr.T_s)
    na, nb = int(span // (2 * pr.T_f)) + 1, int(span // (2 * pr.T_s)) + 1
    if na * nb > 5_000_000:
        raise ValueError(f"too many events ({na * nb}) up to t_end = {t_end} s")
    a, b = np.meshgrid(np.arange(na), np.arange(nb), indexing="ij")
    times = np.sort((t0 + 2 * a * pr.T_f + 2 * b * pr.T_s).ravel())
    times = times[times <= max(t_end, t0)]
    keep = np.concatenate(([True], np.diff(times) > tol))
    if not keep.all():  # drop near-duplicates (coincident round trips) relative to kept ones
        kept = [times[0]]
        for tt in times[1:]:
            if tt - kept[-1] > tol:
                kept.append(tt)
        times = np.asarray(kept)
    return times, tol


@functools.lru_cache(maxsize=64)
def _sweep(pr: Acoustic1D, t_end: float) -> _Sweep:
    ev, tol = _candidate_events(pr, t_end)
    h = 0.5 * tol  # right limit offset, smaller than any gap between kept events
    zf, zs = pr.z_f, pr.z_s
    uniform = pr.load is LoadKind.UNIFORM
    g_init = 0.5 * pr.p0 if uniform else 0.0
    n = ev.size
    p, v, g, fs = (np.empty(n) for _ in range(4))
    back_f = np.searchsorted(ev, ev - 2 * pr.T_f + h, side="right") - 1
    back_s = np.searchsorted(ev, ev - 2 * pr.T_s + h, side="right") - 1
    for k in range(n):
        g_old = g[back_f[k]] if back_f[k] >= 0 else g_init
        f = g_old if uniform else pr.p0 - g_old
        gs = fs[back_s[k]] if back_s[k] >= 0 else 0.0
        p[k] = 2.0 * (zs * f + zf * gs) / (zf + zs)
        v[k] = 2.0 * (f - gs) / (zf + zs)
        g[k] = p[k] - f
        fs[k] = p[k] - gs
    u = np.concatenate(([0.0], np.cumsum(v[:-1] * np.diff(ev))))
    return _Sweep(ev, p, v, u, g, fs, g_init)


def _get_sweep(pr: Acoustic1D, t: np.ndarray, pad: float = 0.0) -> _Sweep:
    t_end = float(np.max(t)) + pad if t.size else 0.0
    return _sweep(pr, max(t_end, 0.0))


def _lookup(sw: _Sweep, arr: np.ndarray, before: float, tau: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(sw.ev, tau, side="right") - 1
    return np.where(idx >= 0, arr[np.clip(idx, 0, None)], before)


def _f_fluid(pr: Acoustic1D, sw: _Sweep, tau: np.ndarray) -> np.ndarray:
    """Fluid right-going wave at x = 0, argument tau >= 0 (Pa)."""
    g_old = _lookup(sw, sw.g, sw.g_init, tau - 2 * pr.T_f)
    if pr.load is LoadKind.UNIFORM:
        return g_old
    return np.where(tau > pr.T_f, pr.p0, 0.0) - g_old


def _check_range(x: np.ndarray, lo: float, hi: float, name: str) -> None:
    eps = 1e-12 * (hi - lo)
    if np.any(x < lo - eps) or np.any(x > hi + eps):
        raise ValueError(f"{name} must lie in [{lo}, {hi}]")


def interface_history(problem: Acoustic1D, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interface pressure p_I (Pa), velocity v_I (m/s, +x into the bar), displacement u_I (m).

    t: times (s), any shape; the three outputs have the shape of t (float64).
    """
    t = np.asarray(t, dtype=np.float64)
    sw = _get_sweep(problem, t)
    idx = np.searchsorted(sw.ev, t, side="right") - 1
    ok, j = idx >= 0, np.clip(idx, 0, None)
    p_before = problem.p0 if problem.load is LoadKind.UNIFORM else 0.0
    p = np.where(ok, sw.p[j], p_before)
    v = np.where(ok, sw.v[j], 0.0)
    u = np.where(ok, sw.u[j] + sw.v[j] * (t - sw.ev[j]), 0.0)
    return p, v, u


def fluid_field(problem: Acoustic1D, x: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Fluid pressure (Pa, compression +) and velocity (m/s, +x) at x (m) in [-L_f, 0], t (s).

    x and t broadcast against each other; outputs have the broadcast shape.
    """
    x, t = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(t, dtype=np.float64))
    _check_range(x, -problem.L_f, 0.0, "x")
    sw = _get_sweep(problem, t)
    tp = np.maximum(t, 0.0)
    f = _f_fluid(problem, sw, tp - x / problem.c_f)
    g = _lookup(sw, sw.g, sw.g_init, tp + x / problem.c_f)
    p0_init = problem.p0 if problem.load is LoadKind.UNIFORM else 0.0
    p = np.where(t >= 0, f + g, p0_init)
    v = np.where(t >= 0, (f - g) / problem.z_f, 0.0)
    return p, v


def solid_field(problem: Acoustic1D, x: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Bar stress sigma (Pa, tension +) and velocity (m/s, +x) at x (m) in [0, L_s], t (s).

    x and t broadcast against each other; outputs have the broadcast shape.
    """
    x, t = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(t, dtype=np.float64))
    _check_range(x, 0.0, problem.L_s, "x")
    sw = _get_sweep(problem, t)
    tp = np.maximum(t, 0.0)
    fs = _lookup(sw, sw.fs, 0.0, tp - x / problem.c_s)
    gs = _lookup(sw, sw.fs, 0.0, tp + x / problem.c_s - 2 * problem.T_s)
    sigma = np.where(t >= 0, -(fs + gs), 0.0)
    v = np.where(t >= 0, (fs - gs) / problem.z_s, 0.0)
    return sigma, v


def event_times(problem: Acoustic1D, t_end: float) -> np.ndarray:
    """Sorted times (s) <= t_end at which the interface state may jump, shape (K,).

    The interface state is constant between consecutive entries. For special
    parameters (e.g. z_f = z_s) some entries carry a jump of zero size.
    """
    ev = _sweep(problem, max(float(t_end), 0.0)).ev
    return ev[ev <= t_end].copy()


def _cells(lo: float, hi: float, n: int, breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints and widths of cells from a uniform n-cell grid refined at the breaks."""
    nodes = np.concatenate((np.linspace(lo, hi, n + 1), breaks[(breaks > lo) & (breaks < hi)]))
    nodes = np.unique(nodes)
    return 0.5 * (nodes[1:] + nodes[:-1]), np.diff(nodes)


def total_energy(problem: Acoustic1D, t: float, n: int = 2000) -> float:
    """Acoustic energy (J) of fluid + bar at time t (s), minus (HELD) the work of the held end.

    Midpoint quadrature of the fields on ``n`` uniform cells per medium, refined
    at every wave front (so it is exact up to rounding for these piecewise-
    constant fields). Conserved: equals its value at t = 0 for all t.
    """
    pr, t = problem, float(t)
    sw = _sweep(pr, max(t, 0.0))
    jumps = np.concatenate((sw.ev, sw.ev + 2 * pr.T_f, sw.ev + 2 * pr.T_s, [0.0, pr.T_f]))
    xf, wf = _cells(-pr.L_f, 0.0, n, np.concatenate((pr.c_f * (t - jumps), pr.c_f * (jumps - t))))
    p, vf = fluid_field(pr, xf, t)
    energy = np.sum(wf * (p**2 / (2 * pr.rho_f * pr.c_f**2) + 0.5 * pr.rho_f * vf**2))
    xs, ws = _cells(0.0, pr.L_s, n, np.concatenate((pr.c_s * (t - jumps), pr.c_s * (jumps - t))))
    sigma, vs = solid_field(pr, xs, t)
    energy += np.sum(ws * (sigma**2 / (2 * pr.E) + 0.5 * pr.rho_s * vs**2))
    energy *= pr.area
    if pr.load is LoadKind.HELD and t > 0:
        tm, wt = _cells(0.0, t, n, np.concatenate((jumps - pr.T_f, jumps + pr.T_f)))
        _, v_end = fluid_field(pr, np.full_like(tm, -pr.L_f), tm)
        energy -= pr.p0 * pr.area * np.sum(wt * v_end)
    return float(energy)
