"""Geometry of 2-D fluid scenes (host-side NumPy): particles on a lattice, hydrostatic
density, and rigid walls as polylines of facets.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .eos import AbstractEOS
from .state import FluidState, WallFacets


def lattice_block(lower, upper, dx: float) -> np.ndarray:
    """Cell centres of a square lattice of spacing ``dx`` (m) filling ``[lower, upper]``
    (each (2,), m): ``(N, 2)``, row-major with x fastest (neighbours are close in memory).

    Raises ``ValueError`` when the block holds fewer than one cell along an axis.
    """
    lo, hi = np.asarray(lower, np.float64), np.asarray(upper, np.float64)
    if not dx > 0.0:
        raise ValueError(f"fluid.dx must be > 0 (got {dx})")
    counts = np.floor((hi - lo) / dx + 1e-9).astype(int)
    if np.any(counts < 1):
        raise ValueError(f"block {lo.tolist()}..{hi.tolist()} holds no lattice cell of dx={dx}")
    ax = [lo[a] + dx * (np.arange(counts[a]) + 0.5) for a in range(2)]
    gx, gy = np.meshgrid(ax[0], ax[1], indexing="xy")
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


@jax.jit
def _hydrostatic_density(eos: AbstractEOS, g, depth):
    """The EOS's density (kg/m^3) under its hydrostatic pressure at ``depth`` (m), float32
    unless x64 is on: one compiled program (as eager ops, a dozen compiles: 0.35 s of a cold run)."""
    return eos.density(eos.hydrostatic_pressure(g, depth))


def hydrostatic_state(x: np.ndarray, dx: float, eos: AbstractEOS, g: float, y_surface: float, dtype) -> FluidState:
    """Particles at rest at ``x`` (N, 2), each of volume ``dx^2``, with the hydrostatic
    pressure of the EOS below ``y_surface`` (Pa; ``g`` > 0 in m/s^2, gravity along -y;
    :meth:`~jaxfsi.fluid.eos.AbstractEOS.hydrostatic_pressure`) and its density."""
    rho = np.asarray(_hydrostatic_density(eos, g, jnp.asarray(y_surface - np.asarray(x)[:, 1])), np.float64)
    omega = np.full(x.shape[0], dx * dx)
    return FluidState(
        x=jnp.asarray(x, dtype),
        v=jnp.zeros(x.shape, dtype),
        omega=jnp.asarray(omega, dtype),
        mass=jnp.asarray(rho * omega, dtype),
        wall_x=jnp.zeros((0, 2), dtype),
    )


def polyline_facets(points, ds: float, fluid_on_left: bool = True, dtype=jnp.float64) -> WallFacets:
    """Facets of length ``<= ds`` (m) along the open polyline ``points`` (P, 2), m.

    Each segment is split into ``ceil(length/ds)`` equal facets. Normals point *out of the
    fluid, into the wall* (physics.md §1): with ``fluid_on_left`` the fluid lies on the left
    when walking along the polyline (a counter-clockwise tank outline), so the normal is the
    right-hand normal ``(t_y, -t_x)``.
    """
    pts = np.asarray(points, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
        raise ValueError(f"points must be (P >= 2, 2) (got {pts.shape})")
    if not ds > 0.0:
        raise ValueError(f"facet length ds must be > 0 (got {ds})")
    xs, ns, ss = [], [], []
    for a, b in zip(pts[:-1], pts[1:]):
        seg = b - a
        length = float(np.hypot(*seg))
        if length <= 0.0:
            raise ValueError(f"degenerate polyline segment at {a.tolist()}")
        k = max(1, math.ceil(length / ds - 1e-9))
        t = seg / length
        normal = np.array([t[1], -t[0]]) if fluid_on_left else np.array([-t[1], t[0]])
        frac = (np.arange(k) + 0.5) / k
        xs.append(a[None, :] + frac[:, None] * seg[None, :])
        ns.append(np.broadcast_to(normal, (k, 2)))
        ss.append(np.full(k, length / k))
    return WallFacets(
        x=jnp.asarray(np.concatenate(xs), dtype),
        n=jnp.asarray(np.concatenate(ns), dtype),
        s=jnp.asarray(np.concatenate(ss), dtype),
    )


def rectangle_outline(width: float, height: float) -> np.ndarray:
    """Closed counter-clockwise outline of the tank ``[0, width] x [0, height]`` (5, 2):
    the fluid inside lies on the left of each segment."""
    return np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height], [0.0, 0.0]])
