"""Fluid sub-cycling (seed §3.2), fluid finer: ``dt_s = m dt_f``.

Macro step ``[t^n, t^{n+1}]`` of the solid's step ``dt``: the fluid takes ``m`` RK2
micro-steps against a wall whose motion is predicted from the macro step's start,

- :class:`HeldWall` (the seed): position ``x^n`` and normal velocity ``B v^n``;
- :class:`ExtrapolatedWall` (seed eq. 21): ``u(tau) = u^n + tau v^n + tau^2/2 a^n``,
  ``V(tau) = B (v^n + tau a^n)``;

then the solid takes one explicit Newmark step loaded by the mean of the fluid's corrector
facet pressures, ``f^{n+1} = L_p p_bar``. No multiplier is solved: the wall is given to the
fluid, the pressure to the solid. :class:`ImpedanceWall` reverses the order: the solid
steps first against the fluid's facet relation at ``t^n`` (a multiplier solve), the fluid
then follows the solid's step. The interface energy is not zero (docs/theory.md §6):
the fluid's work ``sum_j dt_f S p^{j+1/2} V(tau^{j+1/2})`` and the solid's trapezoidal
``du . L_p (p_bar^{n-1} + p_bar^n)/2`` differ; it is measured and reported.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from ...fluid import rates as fr
from ...solid import newmark
from ..interface import solve_multiplier
from ..system import (
    CoupledModel,
    CoupledState,
    fluid_rates,
    interface_pressure,
    newmark_operator,
    stage_cache,
)
from .base import FluidFinerScheme, fluid_side, no_fluid_side, summed


class AbstractWallPrediction(eqx.Module):
    """How the fluid's micro-steps see the wall over the macro step."""

    solid_first: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def __call__(self, s0, s1, tau, dt):
        """Nodal displacement and velocity (n_nodes, d) at ``tau`` (s) after ``t^n``, from the
        solid state at the macro step's start ``s0`` (and its end ``s1`` if solved first)."""


class HeldWall(AbstractWallPrediction):
    """The wall of the macro step's start: position ``u^n``, velocity ``v^n`` (the seed)."""

    solid_first: ClassVar[bool] = False

    def __call__(self, s0, s1, tau, dt):
        return s0.u, s0.v


class ExtrapolatedWall(AbstractWallPrediction):
    """Seed eq. (21): ``u^n + tau v^n + tau^2/2 a^n`` and ``v^n + tau a^n``."""

    solid_first: ClassVar[bool] = False

    def __call__(self, s0, s1, tau, dt):
        return s0.u + tau * s0.v + 0.5 * tau**2 * s0.a, s0.v + tau * s0.a


class ImpedanceWall(AbstractWallPrediction):
    """Solid first, against the fluid's impedance: the solid's Newmark step solves the
    multiplier with the fluid's facet relation at ``t^n`` (``K^n, g^n``; the same-step
    operator with ``dt_s``), then the fluid sub-cycles with the wall on that step's
    trajectory, ``u^n + tau v^n + tau^2/2 a^n`` and velocity linear from ``v^n`` to
    ``v^{n+1}`` (docs/theory.md §6). Not in the seed: it keeps the fluid's impedance in the
    solid's update, which the explicit staggering lacks (it blows up on a light bar)."""

    solid_first: ClassVar[bool] = True

    def __call__(self, s0, s1, tau, dt):
        return s0.u + tau * s0.v + 0.5 * tau**2 * s0.a, s0.v + (tau / dt) * (s1.v - s0.v)


class SubcycleAux(eqx.Module):
    C: Array  # (K, K) B (dt_s/2) M^-1 L_p, used by the solid-first impedance variant


class FluidSubcycle(FluidFinerScheme):
    """Solid step ``dt`` (s), ``m`` fluid RK2 micro-steps of ``dt/m`` per solid step."""

    wall: AbstractWallPrediction = HeldWall()
    name: ClassVar[str] = "fluid-subcycle"

    def prepare(self, model: CoupledModel) -> SubcycleAux:
        return SubcycleAux(C=newmark_operator(model, self.dt))

    def step(self, model: CoupledModel, aux: SubcycleAux, st: CoupledState):
        itf, solid = model.interface, model.solid
        n_nodes = st.solid.u.shape[0]
        iface, _, _ = model.slices()
        dt_f = self.dt_f
        s0 = st.solid

        if self.wall.solid_first:
            K, g = st.cache.relation.K[iface], st.cache.relation.g[iface]
            pre = newmark.predict(solid, s0, self.dt)
            lam1 = solve_multiplier(K, g, itf.B(pre.v_free), aux.C)
            s_end = newmark.correct(solid, s0, pre, self.dt, itf.Lp(lam1, n_nodes))
        else:
            s_end = s0

        def wall(tau):
            return self.wall(s0, s_end, tau, self.dt)

        def micro(j, carry):
            y, cache, total = carry
            tau = j.astype(s0.u.dtype) * dt_f
            _, w0 = wall(tau)
            r0, _, _ = fluid_rates(model, y, cache, itf.B(w0))
            y_half = fr.advance(y, r0, 0.5 * dt_f)
            u_h, v_h = wall(tau + 0.5 * dt_f)
            c_half = stage_cache(model, y_half, u_h)
            r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, itf.B(v_h))
            y1 = fr.advance(y, r1, dt_f)
            u_1, _ = wall(tau + dt_f)
            out = fluid_side(model, c_half.facets, p_h, v_fb_h, dt_f)
            return y1, stage_cache(model, y1, u_1), jax.tree.map(jnp.add, total, out)

        # summed in the carry over the micro-steps (a traced m: no stacked outputs)
        zero = no_fluid_side(model.n_interface, st.fluid.x.shape[1], s0.u.dtype)
        fluid1, _, total = jax.lax.fori_loop(0, self.m, micro, (st.fluid, st.cache, zero))
        out = summed(total, self.m)
        p_bar = out["p"]
        if self.wall.solid_first:
            lam_s, solid1 = lam1, s_end
        else:
            lam_s = p_bar
            solid1 = newmark.step(solid, s0, self.dt, itf.Lp(p_bar, n_nodes))
        f0, f1 = itf.Lp(st.lam, n_nodes), itf.Lp(lam_s, n_nodes)
        c1 = stage_cache(model, fluid1, solid1.u)
        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + self.dt, n=st.n + 1, cache=c1, lam=lam_s)
        rec = self.record_from(
            model,
            new,
            out,
            lam=p_bar,
            p_end=interface_pressure(model, c1, itf.B(solid1.v)),
            work_solid=jnp.sum((solid1.u - s0.u) * 0.5 * (f0 + f1)),
            impulse_solid=0.5 * self.dt * jnp.sum(f0 + f1, axis=0),
        )
        return new, rec
