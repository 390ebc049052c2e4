"""Wall facets in the fluid: particle-facet slots, wall weights, the fluid's facet relation
(seed eqs. 1-3).

For particle ``i`` and facet ``k`` with wall weight ``w_ik`` (``W_ik`` in the seed):

    p_E,ik = p_i - rho_i c_i (v_fb,k - v_i . n_k)                    (seed eq. 2)
    p_k    = sum_i 2 omega_i w_ik p_E,ik                              (seed eq. 1)
    K_fc,k v_fb,k + p_k = g_f,k,  K_fc,k = sum_i 2 omega_i rho_i c_i w_ik,
                                  g_f,k  = sum_i 2 omega_i (p_i + rho_i c_i v_i . n_k) w_ik   (eq. 3)

**Layout.** A particle sees its facets through :class:`FacetSlots` ``(S_w, N)``: slot ``s``
of particle ``i`` names a facet ``idx[s, i]`` (valid where ``mask``). The few facets of a
1-D scene use the *dense* slots (slot ``s`` is facet ``s`` for every particle); 2-D scenes
get them from the cell-list search (:func:`jaxfsi.fluid.cells.build_cross`). Per-facet sums
(``K_fc``, ``g_f``, ``p_k``) are a sum over the slot axis (dense) or a ``segment_sum``.

**Wall weights** (a typed option of the model):

- :class:`KernelWallWeight`: the seed's ``w_ik = W(|x_i - x_k|)``. The wall identity
  ``sum_j omega_j grad_i W_ij + sum_k s_k w_ik n_k = 0`` then holds only to ~2 % on a
  lattice and ``2p`` times the residual accelerates a still fluid.
- :class:`LatticeWallWeight` (default): ``w_ik = W_ik max(0, lambda_i . n_k)`` where
  ``lambda_i`` solves ``M_i lambda_i = -d_i`` with the kernel deficit
  ``d_i = sum_j omega_j grad_i W_ij`` and ``M_i = sum_k s_k W_ik n_k n_k^T`` (d x d).
  Then ``sum_k s_k w_ik n_k = -d_i`` exactly wherever the clamp is inactive: the identity
  holds and a still fluid stays still. Next to one flat wall ``M_i`` has rank one and this
  is ``w_ik = max(0, -n . d_i) W_ik / sum_k s_k W_ik`` (the 1-D form); the tangential part
  of ``d_i`` (a free surface meeting the wall) is not the wall's and is left alone (the
  pseudo-inverse drops the null direction of ``M_i``). At a corner ``M_i`` is regular and
  the deficit is shared between the two walls. ``docs/theory.md`` §1.3 and §1.7 derive it.
  The ratio ``lambda_i . n_k`` is capped at ``max_ratio`` (2): a deficit that no wall at
  that distance could cause is a free surface's (a cavity between the particle and the wall).
  Where the particle's support is nearly empty (a lone particle, a one-row film: no deficit
  to speak of), the weight goes over to the kernel weight (``sparse_fill``, §1.12).
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .kernel import WendlandC2
from .state import WallFacets
from .vec import computed_once, slot_any, slot_sum

#: relative eigenvalue below which a direction of ``M_i`` counts as absent (smooth filter)
RANK_TOLERANCE = 1e-3


class FacetSlots(eqx.Module):
    """The facets the particles see: ``idx`` (S_w, R) facet index, ``mask`` (S_w, R).

    The ``R`` columns are the *wall rows*: the particles ``rows`` (R,) that see any facet
    (2-D: a few percent of the particles, so the wall terms cost little), padded with
    ``row_mask = False``; ``rows = None`` means every particle, in order (``R = N``).
    ``dense`` (static): slot ``s`` is facet ``s`` for every particle (1-D scenes).
    """

    idx: Array
    mask: Array
    rows: Array | None = None
    row_mask: Array | None = None
    dense: bool = eqx.field(static=True, default=False)

    @property
    def slots(self) -> int:
        return self.idx.shape[0]

    def gather(self, values: Array) -> Array:
        """Per-facet ``values`` (K,) at every slot, (S_w, R)."""
        if self.dense:
            return jnp.broadcast_to(values[:, None], self.idx.shape)
        return values[self.idx]

    def take(self, particle_values: Array) -> Array:
        """Per-particle values (N, ...) at the wall rows, (R, ...)."""
        return particle_values if self.rows is None else particle_values[self.rows]

    def put(self, row_values: Array, n: int) -> Array:
        """Per-row values (R, ...) spread back to all ``n`` particles (zero elsewhere)."""
        if self.rows is None:
            return row_values
        keep = self.row_mask.reshape(self.row_mask.shape + (1,) * (row_values.ndim - 1))
        zeros = jnp.zeros((n,) + row_values.shape[1:], row_values.dtype)
        return zeros.at[self.rows].add(jnp.where(keep, row_values, 0.0))

    def facet_sum(self, values: Array, n_facets: int) -> Array:
        """Sum of per-slot ``values`` (S_w, R) into their facets, (K,)."""
        values = jnp.where(self.mask, values, 0.0)
        if self.dense:
            return jnp.sum(values, axis=1)
        return jax.ops.segment_sum(values.ravel(), self.idx.ravel(), num_segments=n_facets)


def compact_rows(idx: Array, mask: Array, capacity: int) -> tuple[FacetSlots, Array]:
    """Facet slots (S_w, N) of every particle -> slots of the particles that see a facet,
    at most ``capacity`` of them. Returns the slots and their count (overflow if > capacity)."""
    has = _any_rows(mask)
    count = jnp.sum(has, dtype=jnp.int32)
    (rows,) = jnp.nonzero(has, size=capacity, fill_value=0)
    rows = rows.astype(jnp.int32)
    row_mask = jnp.arange(capacity) < count
    return FacetSlots(idx=idx[:, rows], mask=mask[:, rows] & row_mask[None, :], rows=rows, row_mask=row_mask), count


def _any_rows(mask: Array) -> Array:
    """``any`` over the short slot axis (:func:`~jaxfsi.fluid.vec.slot_any`)."""
    return slot_any(mask)


def dense_slots(n_particles: int, n_facets: int) -> FacetSlots:
    """Every particle sees every facet (the 1-D scenes' few facets)."""
    idx = np.broadcast_to(np.arange(n_facets, dtype=np.int32)[:, None], (n_facets, n_particles))
    return FacetSlots(idx=jnp.asarray(idx), mask=jnp.ones((n_facets, n_particles), bool), dense=True)


class SlotGeometry(eqx.Module):
    """Particle-facet geometry per slot, all (S_w, N): distance (m), facet normal components
    (``d`` arrays), facet measure ``s`` and the slot mask (weights are zero where masked);
    ``one``, a scalar exactly 1: the divisor by which the relation's shared intermediates
    are :func:`~jaxfsi.fluid.vec.computed_once` (a constant 1.0 computes nothing once)."""

    r: Array
    n: tuple[Array, ...]
    s: Array
    mask: Array
    one: Array | float = 1.0


def slot_geometry(x: Array, facets: WallFacets, slots: FacetSlots, one=1.0) -> SlotGeometry:
    """Distances and facet data per slot (S_w, R) for particle positions ``x`` (N, d);
    ``one``: :func:`~jaxfsi.fluid.vec.run_time_one` (the default 1.0 computes nothing once)."""
    d = x.shape[1]
    xr = slots.take(x)
    rel = [slots.gather(facets.x[:, a]) - xr[None, :, a] for a in range(d)]
    sq = sum(c * c for c in rel)
    safe = jnp.where(sq > 0.0, sq, 1.0)
    r = jnp.where(sq > 0.0, jnp.sqrt(safe), 0.0)
    n = tuple(slots.gather(facets.n[:, a]) for a in range(d))
    return SlotGeometry(r=r, n=n, s=slots.gather(facets.s), mask=slots.mask, one=jnp.asarray(one, x.dtype))


class AbstractWallWeight(eqx.Module):
    @property
    def needs_fill(self) -> bool:
        """Whether the weight reads the wall rows' neighbour fill (then
        :func:`jaxfsi.fluid.rates.facet_relation` computes it)."""
        return False

    @abc.abstractmethod
    def __call__(self, kernel: WendlandC2, h, geom: SlotGeometry, deficit: Array, fill: Array | None = None) -> Array:
        """Wall weights ``w_ik`` (m^-d) per slot, (S_w, R), zero on masked slots.

        ``deficit`` is the kernel deficit ``d_i`` of the wall rows (R, d), 1/m; ``fill`` their
        neighbours' fill ``nu_i = sum_{j != i} omega_j W_ij`` (R,, -), where :attr:`needs_fill`."""


class KernelWallWeight(AbstractWallWeight):
    """The seed's wall weight ``W(|x_i - x_k|, h)``."""

    def __call__(self, kernel, h, geom, deficit, fill=None):
        return jnp.where(geom.mask, kernel.w(geom.r, h), 0.0)


def filtered_solve(m: list[list[Array]], rhs: list[Array], tolerance: float = RANK_TOLERANCE) -> list[Array]:
    """``M^+ rhs`` for symmetric positive semi-definite ``M`` (d x d, d = 1 or 2, entries
    (N,)): exact inverse on the leading eigen-direction, and ``mu/(mu^2 + (tol mu_1)^2)``
    on the second (smooth pseudo-inverse: 1/mu where well conditioned, 0 where absent)."""
    if len(rhs) == 1:
        a = m[0][0]
        return [jnp.where(a > 0.0, rhs[0] / jnp.where(a > 0.0, a, 1.0), 0.0)]
    a, b, c = m[0][0], m[0][1], m[1][1]
    mean, dif = 0.5 * (a + c), 0.5 * (a - c)
    rad2 = dif * dif + b * b
    rad = jnp.sqrt(jnp.where(rad2 > 0.0, rad2, 1.0)) * (rad2 > 0.0)
    mu1, mu2 = mean + rad, jnp.maximum(mean - rad, 0.0)
    tol = tolerance * mu1
    safe1 = jnp.where(mu1 > 0.0, mu1, 1.0)
    f1 = jnp.where(mu1 > 0.0, 1.0 / safe1, 0.0)
    f1 = jnp.where(jnp.isfinite(f1), f1, 0.0)  # mu1 denormal: 1/mu1 overflows
    den = mu2 * mu2 + tol * tol  # may underflow to 0 for a facet at the edge of the support
    f2 = jnp.where(den > 0.0, mu2 / jnp.where(den > 0.0, den, 1.0), 0.0)
    # projector on the leading direction: (M - mu2 I)/(mu1 - mu2); isotropic M: half-half
    gap = mu1 - mu2
    iso = gap <= 1e-6 * mu1
    sg = jnp.where(iso, 1.0, gap)
    p00 = jnp.where(iso, 0.5, (a - mu2) / sg)
    p01 = jnp.where(iso, 0.0, b / sg)
    p11 = jnp.where(iso, 0.5, (c - mu2) / sg)
    f2 = jnp.where(iso, f1, f2)
    q00, q01, q11 = 1.0 - p00, -p01, 1.0 - p11
    i00 = f1 * p00 + f2 * q00
    i01 = f1 * p01 + f2 * q01
    i11 = f1 * p11 + f2 * q11
    return [i00 * rhs[0] + i01 * rhs[1], i01 * rhs[0] + i11 * rhs[1]]


class LatticeWallWeight(AbstractWallWeight):
    """Lattice-consistent wall weight built from the particle's kernel deficit (module doc).

    Attributes:
        max_ratio: the largest ``w_ik / W_ik`` (-). In the continuum the kernel weight is
            exact (``lambda_i . n_k = 1``); on a lattice the ratio stays within a few percent
            of 1 (1.04 at most in the scenes' starting lattices). A larger ratio means that
            the deficit is not the wall's: water that has separated from the wall leaves a
            cavity between the particle and a facet at the edge of its support, and the
            solve would hand that facet the cavity's whole deficit (ratios up to 1e8 were
            seen in the elastic wall at dx = 5 mm), a wall stiffness beyond the time step's
            stability limit (docs/theory.md §1.12). Above ``max_ratio`` the rest of the deficit
            acts as the free surface it is.
        sparse_fill: the neighbours' fill ``nu_e`` (-) below which the weight goes over to the
            kernel weight; 0: never (the lattice weight alone). The deficit of a particle
            whose support is nearly empty is no measure of the wall: a lone particle has
            ``d_i = 0``, so ``lambda_i = 0``, and it falls through the wall it slides on; so
            does a one-row film, whose neighbours all lie in its row (docs/theory.md §1.12).
            With the neighbours' fill ``nu_i = sum_{j != i} omega_j W_ij`` and
            ``phi_i = max(0, 1 - nu_i / nu_e)``,
            ``w_ik = W_ik [(1 - phi_i) clip(lambda_i . n_k, 0, max_ratio) + phi_i]``: the lattice
            weight wherever ``nu_i >= nu_e``, the kernel weight for a lone particle. The 2-D
            scenes use 0.28: below ``nu_i`` of every wall row of a lattice (0.31 in a 90°
            corner, 0.49-0.50 along a flat wall, for h = 1.4-1.5 dx), above that of a one-row
            film (0.25, so ``phi = 0.11``, which holds it) and of a particle with one
            neighbour at dx (0.11-0.12, ``phi = 0.6``).
    """

    max_ratio: float = eqx.field(static=True, default=2.0)
    sparse_fill: float = eqx.field(static=True, default=0.0)

    def __check_init__(self):
        if not self.max_ratio >= 1.0:
            raise ValueError(f"max_ratio must be >= 1 (the continuum weight's ratio; got {self.max_ratio!r})")
        if not 0.0 <= self.sparse_fill < 1.0:
            raise ValueError(f"sparse_fill must be in [0, 1) (0: off; got {self.sparse_fill!r})")

    @property
    def needs_fill(self) -> bool:
        return self.sparse_fill > 0.0

    def __call__(self, kernel, h, geom, deficit, fill=None):
        d = deficit.shape[1]
        wk = computed_once(jnp.where(geom.mask, kernel.w(geom.r, h), 0.0), geom.one)  # (S_w, N)
        sw = geom.s * wk
        m = computed_once([[slot_sum(sw * geom.n[a] * geom.n[b]) for b in range(d)] for a in range(d)], geom.one)
        lam = computed_once(filtered_solve(m, [-deficit[:, a] for a in range(d)]), geom.one)  # deficit at the wall rows
        ln = sum(lam[a][None, :] * geom.n[a] for a in range(d))
        ratio = jnp.clip(ln, 0.0, self.max_ratio)
        if not self.needs_fill:
            return computed_once(wk * ratio, geom.one)
        if fill is None:
            raise ValueError("a LatticeWallWeight with sparse_fill > 0 needs the wall rows' neighbour fill")
        phi = self.sparse_share(fill)[None, :]
        return computed_once(wk * (ratio + phi * (1.0 - ratio)), geom.one)

    def sparse_share(self, fill: Array) -> Array:
        """``phi_i = max(0, 1 - nu_i / nu_e)`` (R,) for the neighbours' fill ``nu_i`` (R,)."""
        return jnp.maximum(0.0, 1.0 - fill * (1.0 / self.sparse_fill))


class WallRelation(eqx.Module):
    """The fluid's facet relation ``K v_fb + p = g`` (seed eq. 3) and the weights behind it."""

    w: Array  # (S_w, R) wall weights per slot (R wall rows)
    slots: FacetSlots
    geom: SlotGeometry
    K: Array  # (K,) Pa s/m
    g: Array  # (K,) Pa
    q: Array | None = None  # (S_w, R) Pa added to the particles' left states (jaxfsi/fluid/wall_state.py)
    b: Array | None = None  # (R, d, d) B_i of the wall rows, where the wall state needed it
    c: Array | None = None  # (R, d, d) near-wall correction C_i of the wall rows, where the wall state needed it

    def pressure(self, v_fb: Array) -> Array:
        """Facet pressure (Pa) for facet normal velocities ``v_fb`` (m/s), shape (K,)."""
        return self.g - self.K * v_fb

    def velocity(self, p: Array) -> Array:
        """Facet normal velocity (m/s) at which the facet pressure is ``p`` (Pa); a facet
        that no particle sees (``K = 0``) gets zero."""
        safe = jnp.where(self.K > 0.0, self.K, 1.0)
        return jnp.where(self.K > 0.0, (self.g - p) / safe, 0.0)


def normal_velocity(v: Array, geom: SlotGeometry) -> Array:
    """``v_i . n_k`` per slot, (S_w, R), for the wall rows' velocities ``v`` (R, d)."""
    return sum(v[None, :, a] * geom.n[a] for a in range(v.shape[1]))


def wall_relation(
    w: Array,
    geom: SlotGeometry,
    slots: FacetSlots,
    omega: Array,
    p: Array,
    z: Array,
    v: Array,
    n_facets: int,
    q: Array | None = None,
    b: Array | None = None,
    c: Array | None = None,
) -> WallRelation:
    """Assemble ``K_fc`` and ``g_f`` (seed eq. 3) from the particle fields.

    Shapes: ``w`` (S_w, R), ``omega, p, z`` (N,), ``v`` (N, d) (taken at the wall rows);
    ``q`` (S_w, R), Pa: an offset of each slot's left-state pressure (None: none); ``b``
    (R, d, d): ``B_i`` of the wall rows, and ``c`` (R, d, d): their near-wall correction
    ``C_i``, kept for the stage rates.
    """
    omega, p, z, v = slots.take(omega), slots.take(p), slots.take(z), slots.take(v)
    two_w = 2.0 * omega[None, :] * w
    k_fc = slots.facet_sum(two_w * z[None, :], n_facets)
    left = p[None, :] if q is None else p[None, :] + q
    g_f = slots.facet_sum(two_w * (left + z[None, :] * normal_velocity(v, geom)), n_facets)
    return WallRelation(w=w, slots=slots, geom=geom, K=k_fc, g=g_f, q=q, b=b, c=c)
