"""Fluid-finer GC (``dt_s = m dt_f``): the solid acts as an impedance for the fluid's
micro-steps. Not in the seed; the mirror of impedance GC (docs/theory.md §6).

Over the macro step the solid is loaded by one constant interface pressure ``p_bar`` (its
acceleration re-based on it, as in MGC); its mean interface velocity over the step is then
affine in that pressure, ``B (u^{n+1} - u^n)/dt_s = V0 + A p_bar`` with
``V0 = B [v^n + dt_s/2 M^-1 (f_body - f_int(u^n))]`` and ``A = B (dt_s/2) M^-1 L_p``.
At each fluid micro-step ``j`` the corrector stage's facet relation ``p = g_j - K_j V`` is
solved together with that impedance taken at the micro-step's own pressure,
``V_j = V0 + A p_j``:

    (I + K_j A) p_j = g_j - K_j V0,

and the corrector runs with ``V_j`` (so its facet pressure is ``p_j``). The solid then takes
``p_bar = mean_j p_j``; by linearity its mean velocity is exactly ``V_bar = mean_j V_j``, and

    W_f - W_s = dt_f sum_j (p_j - p_bar)' S A (p_j - p_bar) >= 0:

the interface never injects energy (zero for m = 1), and the impulse is exchanged exactly.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from ...fluid import rates as fr
from ...solid import newmark
from ...solid.state import SolidState
from ..interface import solve_multiplier
from ..system import CoupledModel, CoupledState, fluid_rates, interface_pressure, newmark_operator, stage_cache
from .base import FluidFinerScheme, fluid_side, no_fluid_side, summed


class FluidGCAux(eqx.Module):
    A: Array  # (K, K) B (dt_s/2) M^-1 L_p


class FluidGC(FluidFinerScheme):
    """Solid step ``dt`` (s), ``m`` fluid micro-steps of ``dt/m``, a solve at each."""

    name: ClassVar[str] = "fluid-gc"

    def prepare(self, model: CoupledModel) -> FluidGCAux:
        return FluidGCAux(A=newmark_operator(model, self.dt))

    def step(self, model: CoupledModel, aux: FluidGCAux, st: CoupledState):
        itf, solid = model.interface, model.solid
        n_nodes = st.solid.u.shape[0]
        iface, _, _ = model.slices()
        dt_f, s0 = self.dt_f, st.solid
        a_free = solid.accel(s0.u, jnp.zeros_like(s0.u))
        V0 = itf.B(s0.v + 0.5 * self.dt * a_free)

        def micro(j, carry):
            y, cache, v_prev, total = carry
            tau = j.astype(s0.u.dtype) * dt_f
            r0, _, _ = fluid_rates(model, y, cache, v_prev)
            y_half = fr.advance(y, r0, 0.5 * dt_f)
            c_half = stage_cache(model, y_half, s0.u + (tau + 0.5 * dt_f) * s0.v)
            rel = c_half.relation
            p_j = solve_multiplier(rel.K[iface], rel.g[iface], V0, aux.A)
            V_j = V0 + aux.A @ p_j
            r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, V_j)
            y1 = fr.advance(y, r1, dt_f)
            out = fluid_side(model, c_half.facets, p_h, v_fb_h, dt_f)
            cache1 = stage_cache(model, y1, s0.u + (tau + dt_f) * s0.v)
            return y1, cache1, V_j, jax.tree.map(jnp.add, total, out)

        # summed in the carry over the micro-steps (a traced m: no stacked outputs)
        zero = no_fluid_side(model.n_interface, st.fluid.x.shape[1], s0.u.dtype)
        fluid1, _, _, total = jax.lax.fori_loop(0, self.m, micro, (st.fluid, st.cache, itf.B(s0.v), zero))
        out = summed(total, self.m)
        p_bar = out["p"]
        f = itf.Lp(p_bar, n_nodes)
        rebased = SolidState(u=s0.u, v=s0.v, a=solid.accel(s0.u, f))
        solid1 = newmark.step(solid, rebased, self.dt, f)
        mass = solid.mass()
        rebase = -(self.dt**2) / 8.0 * (jnp.sum(mass * rebased.a**2) - jnp.sum(mass * s0.a**2))
        c1 = stage_cache(model, fluid1, solid1.u)
        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + self.dt, n=st.n + 1, cache=c1, lam=p_bar)
        rec = self.record_from(
            model,
            new,
            out,
            lam=p_bar,
            p_end=interface_pressure(model, c1, itf.B(solid1.v)),
            work_solid=jnp.sum((solid1.u - s0.u) * f),
            impulse_solid=self.dt * jnp.sum(f, axis=0),
            rebase=rebase,
        )
        return new, rec
