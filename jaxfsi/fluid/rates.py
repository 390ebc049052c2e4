"""SPH-ALE rates (physics.md §2), written for one pair and one facet, lifted over the
slot-major neighbour list.

    dx_i/dt      = v_i
    domega_i/dt  = omega_i [ sum_j omega_j (v_j - v_i) . grad_i W_ij + sum_k s_k 2 w_ik (v_fb,k - v_i . n_k) ]
    dm_i/dt      = - omega_i sum_j omega_j 2 rho_E (u_E - u_bar) (e_ij . grad_i W_ij)
    d(m v)_i/dt  = - omega_i sum_j omega_j 2 [rho_E v_E (u_E - u_bar) + p_E e_ij] (e_ij . grad_i W_ij)
                   - omega_i sum_k s_k 2 w_ik p_E,ik n_k + m_i g

with ``grad_i W_ij = W'(r) (x_i - x_j)/r / beta``. A stage is split in two so that the
coupling can solve for the wall between them: :func:`particle_fields` +
:func:`facet_relation` (no wall velocity needed), then :func:`stage_rates` for given facet normal
velocities.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from .model import SPHALE
from .neighbours import Neighbours
from .riemann import acoustic, wall_pressure
from .state import FluidState, WallFacets
from .vec import dot, matvec, norm
from .walls import WallRelation, facet_distance, wall_relation


class ParticleFields(eqx.Module):
    """Per-particle quantities of one stage (shapes: N particles, d dimensions)."""

    rho: Array  # (N,) kg/m^3
    p: Array  # (N,) Pa
    z: Array  # (N,) impedance rho c, Pa s/m
    grad_rho: Array  # (N, d) kg/m^4
    grad_v: Array  # (N, d, d) grad_v[i, a, b] = d v_a / d x_b, 1/s
    deficit: Array  # (N, d) kernel deficit sum_j omega_j grad_i W_ij, 1/m


class Rates(eqx.Module):
    """Time derivatives of the fluid state."""

    x: Array  # (N, d) m/s
    mv: Array  # (N, d) momentum rate, N
    omega: Array  # (N,) m^d/s
    mass: Array  # (N,) kg/s
    wall_x: Array  # (P, d) velocity of the pressure facets, m/s


def _slot_pair(model: SPHALE, x: Array, nbr: Neighbours, s):
    """Pair geometry of neighbour slot ``s``: ``j`` (N,), ``rel = x_j - x_i`` (N, d),
    ``e_ij`` (N, d) and ``F = e_ij . grad_i W_ij`` (N,) >= 0 (zero where the slot is empty)."""
    j = nbr.idx[s]
    rel = x[j] - x
    r = norm(rel)
    e = rel / jnp.where(r > 0.0, r, 1.0)[:, None]
    f = jnp.where(nbr.mask[s], -model.kernel.dw(r, model.h) / model.beta, 0.0)
    return j, rel, e, f


def _over_slots(nbr: Neighbours, body, init):
    """Accumulate ``body(s, acc)`` over the neighbour slots.

    A loop over slots keeps every temporary at (N,) and lets XLA fuse one slot's whole pair
    physics; the vectorised (S, N) form was 2x slower in 1-D (XLA duplicated the face
    reconstruction into each consumer) and falls out of cache in 2-D (performance notes).
    """
    return jax.lax.fori_loop(0, nbr.slots, body, init)


def particle_fields(model: SPHALE, state: FluidState, nbr: Neighbours) -> ParticleFields:
    """First pass of a stage: EOS, SPH gradients and the kernel deficit."""
    rho = state.rho
    p = model.eos.pressure(rho)
    z = rho * model.eos.sound_speed(rho)
    n, d = state.x.shape

    def body(s, acc):
        deficit, grad_rho, grad_v = acc
        j, _, e, f = _slot_pair(model, state.x, nbr, s)
        grad_w = (state.omega[j] * f)[:, None] * e  # omega_j grad_i W_ij (points to j)
        deficit = deficit + grad_w
        grad_rho = grad_rho + (rho[j] - rho)[:, None] * grad_w
        grad_v = grad_v + (state.v[j] - state.v)[:, :, None] * grad_w[:, None, :]
        return deficit, grad_rho, grad_v

    zeros = jnp.zeros((n, d), dtype=state.x.dtype)
    deficit, grad_rho, grad_v = _over_slots(nbr, body, (zeros, zeros, jnp.zeros((n, d, d), dtype=state.x.dtype)))
    return ParticleFields(rho=rho, p=p, z=z, grad_rho=grad_rho, grad_v=grad_v, deficit=deficit)


def facet_relation(model: SPHALE, state: FluidState, fields: ParticleFields, facets: WallFacets) -> WallRelation:
    """The fluid's facet relation (seed eq. 3) for the current particles and facets."""
    r = facet_distance(state.x, facets)
    w = model.wall_weight(model.kernel, model.h, r, facets, fields.deficit)
    return wall_relation(w, state.omega, fields.p, fields.z, state.v, facets)


def _pair_flux(model: SPHALE, state: FluidState, fields: ParticleFields, nbr: Neighbours):
    """Interior fluxes: the mass and momentum rates (N,), (N, d)."""
    eos, rec = model.eos, model.reconstruction

    def body(s, acc):
        dmass, dmv = acc
        j, rel, e, f = _slot_pair(model, state.x, nbr, s)
        v_i, v_j = state.v, state.v[j]
        if rec.needs_gradients:
            rho_l, rho_r = rec.faces(fields.rho, dot(fields.grad_rho, rel), fields.rho[j], dot(fields.grad_rho[j], rel))
            v_l, v_r = rec.faces(v_i, matvec(fields.grad_v, rel), v_j, matvec(fields.grad_v[j], rel))
        else:
            rho_l, rho_r, v_l, v_r = fields.rho, fields.rho[j], v_i, v_j
        p_l, p_r = eos.pressure(rho_l), eos.pressure(rho_r)
        z_l, z_r = rho_l * eos.sound_speed(rho_l), rho_r * eos.sound_speed(rho_r)
        u_e, p_e = acoustic(z_l, dot(v_l, e), p_l, z_r, dot(v_r, e), p_r)
        w2 = 2.0 * state.omega * state.omega[j] * f  # 2 omega_i omega_j F_ij
        mom = p_e[:, None] * e
        if model.mass_flux:
            u_bar = 0.5 * dot(v_i + v_j, e)
            v_mean = 0.5 * (v_l + v_r)
            v_e = (u_e - dot(v_mean, e))[:, None] * e + v_mean
            mass_flux = eos.density(p_e) * (u_e - u_bar)
            mom = mom + mass_flux[:, None] * v_e
            dmass = dmass - w2 * mass_flux
        return dmass, dmv - w2[:, None] * mom

    return _over_slots(nbr, body, (jnp.zeros_like(state.mass), jnp.zeros_like(state.v)))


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
    dmass, dmv = _pair_flux(model, state, fields, nbr)
    w = relation.w
    u_n = dot(state.v[:, None, :], facets.n[None, :, :])  # (N, K)
    p_e = wall_pressure(fields.p[:, None], fields.z[:, None], u_n, v_fb[None, :])
    sw = 2.0 * w * facets.s[None, :]
    div_v = sum(fields.grad_v[:, a, a] for a in range(state.x.shape[1]))
    domega = state.omega * (div_v + jnp.sum(sw * (v_fb[None, :] - u_n), axis=1))
    wall_force = jnp.sum((sw * p_e)[:, :, None] * facets.n[None, :, :], axis=1)
    dmv = dmv - state.omega[:, None] * wall_force + state.mass[:, None] * model.gravity
    p_k = jnp.sum(2.0 * state.omega[:, None] * w * p_e, axis=0)
    wall_v = v_fb[pressure_facets, None] * facets.n[pressure_facets]
    return Rates(x=state.v, mv=dmv, omega=domega, mass=dmass, wall_x=wall_v), p_k


def advance(state: FluidState, r: Rates, dt) -> FluidState:
    """``Y + dt F``: explicit update of the conserved variables (momentum, volume, mass)."""
    mass = state.mass + dt * r.mass
    mv = state.mass[:, None] * state.v + dt * r.mv
    return FluidState(
        x=state.x + dt * r.x,
        v=mv / mass[:, None],
        omega=state.omega + dt * r.omega,
        mass=mass,
        wall_x=state.wall_x + dt * r.wall_x,
    )


def momentum(state: FluidState) -> Array:
    """Total fluid momentum (d,), kg m/s (per unit section in 1-D)."""
    return jnp.sum(state.mass[:, None] * state.v, axis=0)


def energy(model: SPHALE, state: FluidState) -> tuple[Array, Array]:
    """Kinetic and internal energy (J; per unit section in 1-D)."""
    kin = 0.5 * jnp.sum(state.mass * jnp.sum(state.v**2, axis=-1))
    internal = jnp.sum(state.mass * model.eos.internal_energy(state.rho))
    return kin, internal
