"""SPH-ALE rates (physics.md §2), written for one pair and one facet, lifted over the
slot-major neighbour list.

    dx_i/dt      = v_i
    domega_i/dt  = omega_i [ sum_j omega_j (v_j - v_i) . grad_i W_ij + sum_k s_k 2 w_ik (v_fb,k - v_i . n_k) ]
    dm_i/dt      = - omega_i sum_j omega_j 2 rho_E (u_E - u_bar) (e_ij . grad_i W_ij)
    d(m v)_i/dt  = - omega_i sum_j omega_j 2 [rho_E v_E (u_E - u_bar) + p_E e_ij] (e_ij . grad_i W_ij)
                   - omega_i sum_k s_k 2 w_ik p_E,ik n_k + m_i g

with ``grad_i W_ij = W'(r) (x_i - x_j)/r / beta = G(r) (x_j - x_i)``. A stage is split in two so that the
coupling can solve for the wall between them: :func:`particle_fields` +
:func:`facet_relation` (no wall velocity needed), then :func:`stage_rates` for given facet normal
velocities.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from ..profiling import part
from . import correction
from .model import SPHALE
from .neighbours import Neighbours
from .riemann import acoustic, wall_pressure
from .state import FluidState, WallFacets
from .vec import computed_once, run_time_one, slot_sum
from .walls import FacetSlots, WallRelation, dense_slots, normal_velocity, slot_geometry, wall_relation


class ParticleFields(eqx.Module):
    """Per-particle quantities of one stage (shapes: N particles, d dimensions)."""

    rho: Array  # (N,) kg/m^3
    p: Array  # (N,) Pa
    z: Array  # (N,) impedance rho c, Pa s/m
    grad_p: Array  # (N, d) Pa/m
    grad_v: Array  # (N, d, d) grad_v[i, a, b] = d v_a / d x_b, 1/s
    deficit: Array  # (N, d) kernel deficit sum_j omega_j grad_i W_ij, 1/m
    tensor: Array | None  # (N, d, d) B_i = sum_j omega_j grad_i W_ij (x) (x_j - x_i), if needed everywhere


class Rates(eqx.Module):
    """Time derivatives of the fluid state."""

    x: Array  # (N, d) m/s
    mv: Array  # (N, d) momentum rate, N
    omega: Array  # (N,) m^d/s
    mass: Array  # (N,) kg/s
    wall_x: Array  # (P, d) velocity of the pressure facets, m/s


def _columns(a: Array) -> list[Array]:
    """The components of (N, d) as ``d`` arrays (N,): the pair passes gather each field
    from its own 1-D array (the layout the performance notes measured fastest)."""
    return [a[:, k] for k in range(a.shape[1])]


def _slot_pair(model: SPHALE, xc: list[Array], nbr: Neighbours, s):
    """Pair geometry of neighbour slot ``s``: ``j`` (N,), ``rel = x_j - x_i`` (d x (N,)),
    ``r``, ``1/r`` (0 at r = 0) (N,) and ``G = -W'(r)/(r beta)`` (N,) >= 0 (zero where the slot is empty), so that
    ``grad_i W_ij = G rel`` and ``e_ij . grad_i W_ij = G r``."""
    j = nbr.idx[s]
    rel = [c[j] - c for c in xc]
    sq = sum(c * c for c in rel)
    inv_r = jnp.where(sq > 0.0, jax.lax.rsqrt(jnp.where(sq > 0.0, sq, 1.0)), 0.0)  # no division
    r = sq * inv_r
    g = jnp.where(nbr.mask[s], model.kernel.g(r, model.h) * (1.0 / model.beta), 0.0)
    return j, rel, r, inv_r, g


def _over_slots(nbr: Neighbours, terms, init):
    """``init + sum_s terms(s)`` over the neighbour slots (``terms(s)``: a pytree like ``init``).

    A loop over slots keeps every temporary at (N,) and lets XLA fuse one slot's whole pair
    physics; the vectorised (S, N) form was 2x slower in 1-D (XLA duplicated the face
    reconstruction into each consumer) and falls out of cache in 2-D (performance notes).

    ``terms`` is rematerialised in reverse mode (``jax.checkpoint``): the loop saves the slot
    index only, not the dozens of (N,) intermediates of every slot's pair physics, and the
    backward pass recomputes them. No effect on a forward or ``jvp`` program. Measured,
    reverse mode through one RK2 step of the dam break at dx = 0.02 m (float64, with the
    stage rematerialised too, :func:`jaxfsi.fluid.boundary.rk2_step`): XLA temporaries
    14.3 -> 0.86 MB, 19.6 -> 17.4 ms per gradient, the same compile time (docs/gradients.md).
    """
    terms = jax.checkpoint(terms)

    def body(s, acc):
        return jax.tree.map(jnp.add, acc, terms(s))

    return jax.lax.fori_loop(0, nbr.slots, body, init)


@part("fields")
def particle_fields(model: SPHALE, state: FluidState, nbr: Neighbours) -> ParticleFields:
    """First pass of a stage: EOS, SPH gradients of ``p`` and ``v`` and the kernel deficit.

    A zero-volume entry (inert padding, :mod:`jaxfsi.fluid.padding`) gets the reference
    density, so that its pressure and impedance, and every pair term it meets, stay finite."""
    rho = jnp.where(state.omega > 0.0, state.rho, model.eos.rho0)
    p = model.eos.pressure(rho)
    z = rho * model.eos.sound_speed(rho)
    n, d = state.x.shape
    xc, vc, omega = _columns(state.x), _columns(state.v), state.omega

    # B_i everywhere only for what acts everywhere; the wall rows' B_i is computed on the
    # rows (:func:`_rows_tensor`)
    slope = model.reconstruction.slope_correction()
    tensor = (model.correction.needs_tensor and model.correction.everywhere) or (
        slope.needs_tensor and slope.everywhere
    )
    pairs_ab = [(a, b) for a in range(d) for b in range(a, d)]

    def terms(s):
        j, rel, _, _, g = _slot_pair(model, xc, nbr, s)
        wg = omega[j] * g
        gw = [wg * c for c in rel]  # omega_j grad_i W_ij (points to j)
        dp = p[j] - p
        dv = [vc[a][j] - vc[a] for a in range(d)]
        b_sym = tuple(gw[a] * rel[b] for a, b in pairs_ab) if tensor else ()
        return tuple(gw), tuple(dp * c for c in gw), tuple(dv[a] * gw[b] for a in range(d) for b in range(d)), b_sym

    zero = jnp.zeros(n, dtype=state.x.dtype)
    init = ((zero,) * d, (zero,) * d, (zero,) * (d * d), (zero,) * (len(pairs_ab) if tensor else 0))
    deficit, grad_p, grad_v, b_sym = _over_slots(nbr, terms, init)
    grad_p = jnp.stack(grad_p, axis=1)
    grad_v = jnp.stack(grad_v, axis=1).reshape(n, d, d)
    b = None
    if tensor:
        entry = dict(zip(pairs_ab, b_sym))
        b = jnp.stack([jnp.stack([entry[min(a, b), max(a, b)] for b in range(d)], -1) for a in range(d)], -2)
    return ParticleFields(
        rho=rho,
        p=p,
        z=z,
        grad_p=grad_p,
        grad_v=grad_v,
        deficit=jnp.stack(deficit, axis=1),
        tensor=b,
    )


@part("relation")
def facet_relation(
    model: SPHALE,
    state: FluidState,
    fields: ParticleFields,
    facets: WallFacets,
    slots: FacetSlots | None = None,
    nbr: Neighbours | None = None,
) -> WallRelation:
    """The fluid's facet relation (seed eq. 3) for the current particles and facets.

    ``slots`` lists the facets each particle sees; ``None`` means all of them (1-D). ``nbr``:
    the neighbour lists, needed by a wall state that uses ``B_i`` of the wall rows."""
    if slots is None:
        slots = dense_slots(state.x.shape[0], facets.count)
    geom = slot_geometry(state.x, facets, slots, run_time_one(state.x))
    # B_i and the neighbours' fill of the wall rows, in one pass over their neighbours; B_i
    # is kept in the relation for the stage rates' corrections
    b, fill = _rows_sums(model, state, nbr, fields, slots, _rows_need_tensor(model), model.wall_weight.needs_fill)
    w = model.wall_weight(model.kernel, model.h, geom, slots.take(fields.deficit), fill)
    if not model.wall_state.needs_tensor:
        return wall_relation(w, geom, slots, state.omega, fields.p, fields.z, state.v, facets.count, b=b)
    c = _rows_correction(model, b, geom, w)  # kept: the stage rates apply the same C_i
    q = model.wall_state.offset(b, c, slots.take(fields.grad_p), geom, w)
    if q is not None and fill is not None:
        # the wall state makes a linear pressure an equilibrium of a lattice's wall rows; a
        # nearly empty support (phi_i > 0) has no such gradient and takes its own pressure
        q = q * (1.0 - model.wall_weight.sparse_share(fill))[None, :]
    return wall_relation(w, geom, slots, state.omega, fields.p, fields.z, state.v, facets.count, q, b, c)


def _rows_need_tensor(model: SPHALE) -> bool:
    """Whether anything reads ``B_i`` of the wall rows: the wall state, or a near-wall
    correction or slope renormalisation that acts on the wall rows only."""
    on_rows = [o for o in (model.correction, model.reconstruction.slope_correction()) if o.needs_tensor]
    return model.wall_state.needs_tensor or any(not o.everywhere for o in on_rows)


def _rows_tensor(model: SPHALE, state: FluidState, nbr: Neighbours, fields: ParticleFields, slots: FacetSlots):
    """``B_i`` (R, d, d) of the wall rows: taken from the particle fields where they hold it
    for every particle, else summed over the rows' neighbours."""
    return _rows_sums(model, state, nbr, fields, slots, True, False)[0]


def _rows_sums(
    model: SPHALE,
    state: FluidState,
    nbr: Neighbours,
    fields: ParticleFields,
    slots: FacetSlots,
    tensor: bool,
    fill: bool,
) -> tuple[Array | None, Array | None]:
    """What the wall rows need from their neighbours, summed in one pass: ``B_i = sum_j
    omega_j grad_i W_ij (x) (x_j - x_i)`` (R, d, d) if ``tensor`` (taken from the particle
    fields where they hold it for every particle), and the neighbours' fill ``nu_i = sum_{j
    != i} omega_j W_ij`` (R,) if ``fill`` (the lists hold no particle as its own
    neighbour); None for what is not asked."""
    b = None
    if tensor and fields.tensor is not None:
        b, tensor = slots.take(fields.tensor), False
    if not (tensor or fill):
        return b, None
    rows = slots.rows if slots.rows is not None else jnp.arange(state.x.shape[0], dtype=jnp.int32)
    summed, nu = _sums(model, state, nbr, rows, tensor, fill)
    return (summed if b is None else b), nu


def _sums(model: SPHALE, state: FluidState, nbr: Neighbours, rows: Array, tensor: bool, fill: bool):
    """``(B_i or None, nu_i or None)`` of the particles ``rows`` (:func:`_rows_sums`)."""
    d = state.x.shape[1]
    sub = Neighbours(idx=nbr.idx[:, rows], mask=nbr.mask[:, rows])
    xc = _columns(state.x)
    xr = [c[rows] for c in xc]
    pairs_ab = [(a, b) for a in range(d) for b in range(a, d)] if tensor else []

    def terms(s):
        j = sub.idx[s]
        rel = [xc[a][j] - xr[a] for a in range(d)]
        sq = sum(c * c for c in rel)
        r = jnp.where(sq > 0.0, jnp.sqrt(jnp.where(sq > 0.0, sq, 1.0)), 0.0)  # NaN-safe at r = 0
        out = ()
        if tensor:
            g = jnp.where(sub.mask[s], model.kernel.g(r, model.h) * (1.0 / model.beta), 0.0) * state.omega[j]
            out = tuple(g * rel[a] * rel[b] for a, b in pairs_ab)
        if fill:
            out += (jnp.where(sub.mask[s], model.kernel.w(r, model.h) * state.omega[j], 0.0),)
        return out

    zero = jnp.zeros(rows.shape[0], state.x.dtype)
    acc = _over_slots(sub, terms, (zero,) * (len(pairs_ab) + int(fill)))
    b = None
    if tensor:
        entry = dict(zip(pairs_ab, acc))
        b = jnp.stack([jnp.stack([entry[min(a, e), max(a, e)] for e in range(d)], -1) for a in range(d)], -2)
    return b, (acc[-1] if fill else None)


def _rows_correction(model: SPHALE, b: Array, geom, w: Array) -> Array | None:
    """The near-wall correction ``C_i`` (R, d, d) of the wall rows from their ``B_i`` (R, d, d)
    and the tensor of the walls they see, ``sum_k s_k w_ik n_k n_k^T`` (None: identity).

    With the hydrostatic wall state the tensor is that of the wall weights ``w_ik`` (a
    facet whose weight the clamp zeroes carries nothing, so the correction must cover its
    tangent); else that of the kernel, ``M_i = sum_k s_k W_ik n_k n_k^T``."""
    if not model.correction.needs_tensor:
        return None
    d = len(geom.n)
    if model.wall_state.needs_tensor:
        sw = geom.s * w
    else:
        sw = geom.s * jnp.where(geom.mask, model.kernel.w(geom.r, model.h), 0.0)
    wall_m = jnp.stack([jnp.stack([slot_sum(sw * geom.n[a] * geom.n[e]) for e in range(d)], -1) for a in range(d)], -2)
    return computed_once(model.correction.matrix(b, computed_once(wall_m, geom.one)), geom.one)


def _correction(
    model: SPHALE, state: FluidState, nbr: Neighbours, fields: ParticleFields, relation: WallRelation
) -> Array | None:
    """The model's gradient correction ``C_i`` (R, d, d) on the wall rows (elsewhere the
    identity), or (N, d, d) for a correction that acts everywhere, or None."""
    if not model.correction.needs_tensor:
        return None
    if model.correction.everywhere:
        return model.correction.matrix(fields.tensor, None)
    if relation.c is not None:  # computed with the relation (a wall state that needs it)
        return relation.c
    b = relation.b if relation.b is not None else _rows_tensor(model, state, nbr, fields, relation.slots)
    return _rows_correction(model, b, relation.geom, relation.w)


def _apply_correction(c: Array | None, slots: FacetSlots, v: Array, full: bool) -> Array:
    """``C_i v_i`` for ``v`` (N, d): ``c`` holds ``C_i`` of the wall rows (or of every
    particle when ``full``); elsewhere ``C_i = I``."""
    if c is None:
        return v
    if full or slots.rows is None:
        return correction.apply(c, v)
    vr = slots.take(v)
    return v + slots.put(correction.apply(c, vr) - vr, v.shape[0])


def _pair_flux(model: SPHALE, state: FluidState, fields: ParticleFields, nbr: Neighbours, fix, fix_slope):
    """Interior fluxes: the mass and momentum rates (N,), (N, d).

    MUSCL reconstructs ``p`` and ``v`` at the pair midpoint; the acoustic solver uses the
    particles' impedances, and the star density of the mass flux is the pair's linearised
    EOS ``rho_E = rho_bar + (p_E - p_bar)/(c_i c_j)`` (exact for the linear EOS), so no EOS
    call is made per pair.
    """
    rec = model.reconstruction
    n, d = state.x.shape
    xc, vc, omega = _columns(state.x), _columns(state.v), state.omega
    rho, p, z = fields.rho, fields.p, fields.z
    q = rho / z  # 1/c per particle: the pair's linearised EOS needs no division
    grad_p, grad_v = fields.grad_p, fields.grad_v
    # corrected gradients for the reconstruction (``fix_slope``, see :func:`_slope_fix`)
    grad_p = fix_slope(grad_p)
    grad_v = jnp.stack([fix_slope(grad_v[:, a, :]) for a in range(d)], axis=1)
    gp = _columns(grad_p)
    gv = [[grad_v[:, a, b] for b in range(d)] for a in range(d)]

    def terms(s):
        j, rel, r, inv_r, g = _slot_pair(model, xc, nbr, s)
        v_j = [c[j] for c in vc]
        p_j, z_j = p[j], z[j]
        if rec.needs_gradients:
            slope_i = sum(gp[a] * rel[a] for a in range(d))
            slope_j = sum(gp[a][j] * rel[a] for a in range(d))
            p_l, p_r = rec.faces(p, slope_i, p_j, slope_j)
            v_l, v_r = [], []
            for a in range(d):
                si = sum(gv[a][b] * rel[b] for b in range(d))
                sj = sum(gv[a][b][j] * rel[b] for b in range(d))
                vl, vr = rec.faces(vc[a], si, v_j[a], sj)
                v_l.append(vl)
                v_r.append(vr)
        else:
            p_l, p_r, v_l, v_r = p, p_j, vc, v_j
        e = [c * inv_r for c in rel]
        u_l = sum(v_l[a] * e[a] for a in range(d))
        u_r = sum(v_r[a] * e[a] for a in range(d))
        u_e, p_e = acoustic(z, u_l, p_l, z_j, u_r, p_r)
        w2 = 2.0 * omega * omega[j] * g  # 2 omega_i omega_j G_ij
        mom = [(p_e - p) * c for c in rel]  # (p_E - p_i) e_ij (e_ij . grad W) / G; p_i d_i apart
        if model.mass_flux:
            rho_j = rho[j]
            u_bar = 0.5 * sum((vc[a] + v_j[a]) * e[a] for a in range(d))
            v_mean = [0.5 * (v_l[a] + v_r[a]) for a in range(d)]
            u_mean = sum(v_mean[a] * e[a] for a in range(d))
            rho_e = 0.5 * (rho + rho_j) + (p_e - 0.5 * (p + p_j)) * (q * q[j])  # q = 1/c
            flux = rho_e * (u_e - u_bar) * r  # rho_E (u_E - u_bar) (e . grad W)/G
            mom = [mom[a] + flux * ((u_e - u_mean) * e[a] + v_mean[a]) for a in range(d)]
            dmass = -w2 * flux
        else:
            dmass = jnp.zeros_like(w2)
        return dmass, tuple(-w2 * mom[a] for a in range(d))

    zero = jnp.zeros(n, dtype=state.x.dtype)
    dmass, dmv = _over_slots(nbr, terms, (zero, (zero,) * d))
    # sum_j omega_j 2 p_E grad W = 2 p_i d_i + sum_j omega_j 2 (p_E - p_i) grad W: the
    # correction acts on the gradient part only (jaxfsi/fluid/correction.py)
    dmv = fix(jnp.stack(dmv, axis=1))
    return dmass, dmv - (2.0 * omega * p)[:, None] * fields.deficit


#: distance from a flat wall (in h) from which on a particle sees a whole wall (presence 1)
PRESENCE_DISTANCE = 1.5


def wall_presence(model: SPHALE, geom) -> Array:
    """How much of a wall a wall row sees, in [0, 1] (R,): ``sum_k s_k W_ik`` over its
    slots divided by its value at ``PRESENCE_DISTANCE h`` from a flat wall (1 nearer,
    -> 0 smoothly as the walls leave the support ``2h``; facets beyond ``2h``, which a
    Verlet skin lists, weigh nothing, so the lists' make-up changes nothing)."""
    sigma = slot_sum(geom.s * jnp.where(geom.mask, model.kernel.w(geom.r, model.h), 0.0))
    flat = _flat_wall_sum(model.kernel, PRESENCE_DISTANCE, bool(jax.config.jax_enable_x64))
    return jnp.minimum(sigma * model.h / flat, 1.0)


@functools.lru_cache(maxsize=16)
def _flat_wall_sum(kernel, y: float, x64: bool) -> float:
    """``h sum_k s_k W_ik`` of a particle at distance ``y h`` from an infinite flat wall
    (``h int W(h sqrt(y^2 + t^2), h) dt``, independent of ``h`` in 2-D; 1-D: ``h W(y h, h)``).
    Cached per kernel (hashable: its dimension), distance and precision (``x64``: whether
    ``jax_enable_x64`` is on, in which the kernel is evaluated): a constant, evaluated once
    per process and precision as one compiled program, not a dozen eager ops at every trace."""
    with jax.ensure_compile_time_eval():  # a constant of the kernel, also inside a trace
        w = jax.jit(kernel.w)
        if kernel.dim == 1:
            return float(w(jnp.asarray(y), 1.0))
        t = np.linspace(-np.sqrt(4.0 - y * y), np.sqrt(4.0 - y * y), 2001)  # the support: y^2 + t^2 <= 4
        return float(np.trapezoid(np.asarray(w(jnp.asarray(np.sqrt(y * y + t * t)), 1.0)), t))


def _slope_fix(model: SPHALE, state: FluidState, nbr: Neighbours, fields: ParticleFields, relation: WallRelation, fix):
    """``v -> C v`` for the gradients behind the MUSCL slopes: the reconstruction's own
    renormalisation if it has one (``B_i^-1`` everywhere, or on the wall rows blended in
    by :func:`wall_presence`: ``I + a (B_i^-1 - I)``), else the momentum's near-wall
    correction ``fix``."""
    slope = model.reconstruction.slope_correction()
    if not slope.needs_tensor:
        return fix
    if slope.everywhere:
        c_all = slope.matrix(fields.tensor, None)
        return lambda v: correction.apply(c_all, v)
    slots = relation.slots
    b = relation.b if relation.b is not None else _rows_tensor(model, state, nbr, fields, slots)
    a = wall_presence(model, relation.geom)[:, None, None]
    eye = jnp.eye(b.shape[-1], dtype=b.dtype)
    c_rows = eye + a * (slope.matrix(b, None) - eye)
    c_rows = computed_once(c_rows, relation.geom.one)  # read by each of the d + 1 gradients
    return lambda v: _apply_correction(c_rows, slots, v, False)


@part("fluid_stage")
def stage_rates(
    model: SPHALE,
    state: FluidState,
    nbr: Neighbours,
    fields: ParticleFields,
    facets: WallFacets,
    relation: WallRelation,
    v_fb: Array,
    pressure_facets: slice,
) -> tuple[Rates, Array]:
    """Second pass of a stage: the rates for given facet normal velocities ``v_fb`` (K,).

    ``pressure_facets`` is the slice of ``facets`` that are the fluid's own pressure facets
    (their velocity is the rate of ``state.wall_x``). Returns the rates and the facet
    pressures ``p_k`` (K,), Pa; the force of the fluid on facet ``k`` is ``p_k s_k n_k``.
    """
    n, d = state.x.shape
    w, geom, slots = relation.w, relation.geom, relation.slots
    c = _correction(model, state, nbr, fields, relation)
    full = model.correction.everywhere
    fix = lambda v: _apply_correction(c, slots, v, full)  # noqa: E731
    dmass, dmv = _pair_flux(model, state, fields, nbr, fix, _slope_fix(model, state, nbr, fields, relation, fix))
    # wall terms on the wall rows (S_w, R), spread back to the particles
    omega_r, p_r, z_r = slots.take(state.omega), slots.take(fields.p), slots.take(fields.z)
    u_n = normal_velocity(slots.take(state.v), geom)
    v_slot = slots.gather(v_fb)
    left = p_r[None, :] if relation.q is None else p_r[None, :] + relation.q  # jaxfsi/fluid/wall_state.py
    u_n, p_e = computed_once((u_n, wall_pressure(left, z_r[None, :], u_n, v_slot)), geom.one)
    sw = 2.0 * w * geom.s
    div_v = sum(fields.grad_v[:, a, a] for a in range(d))
    wall_div = slots.put(slot_sum(sw * (v_slot - u_n)), n)
    domega = state.omega * (div_v + wall_div)
    wall_force = slots.put(jnp.stack([omega_r * slot_sum(sw * p_e * geom.n[a]) for a in range(d)], axis=1), n)
    dmv = dmv - wall_force + state.mass[:, None] * model.gravity
    p_k = slots.facet_sum(2.0 * omega_r[None, :] * w * p_e, facets.count)
    wall_v = v_fb[pressure_facets, None] * facets.n[pressure_facets]
    return Rates(x=state.v, mv=dmv, omega=domega, mass=dmass, wall_x=wall_v), p_k


def advance(state: FluidState, r: Rates, dt) -> FluidState:
    """``Y + dt F``: explicit update of the conserved variables (momentum, volume, mass)."""
    mass = state.mass + dt * r.mass
    mv = state.mass[:, None] * state.v + dt * r.mv
    return FluidState(
        x=state.x + dt * r.x,
        v=mv / jnp.where(mass > 0.0, mass, 1.0)[:, None],  # zero-mass padding keeps v = 0
        omega=state.omega + dt * r.omega,
        mass=mass,
        wall_x=state.wall_x + dt * r.wall_x,
    )


def momentum(state: FluidState) -> Array:
    """Total fluid momentum (d,), kg m/s (per unit section in 1-D)."""
    return jnp.stack([jnp.sum(state.mass * state.v[:, a]) for a in range(state.v.shape[1])])


def energy(model: SPHALE, state: FluidState) -> tuple[Array, Array]:
    """Kinetic and internal energy (J; per unit section in 1-D)."""
    kin = 0.5 * jnp.sum(state.mass * jnp.sum(state.v**2, axis=-1))
    internal = jnp.sum(state.mass * model.eos.internal_energy(state.rho))
    return kin, internal
