"""The seed's same-step coupling (Li et al. 2015; physics.md §4).

Per step, two interface solves: at ``t^{n+1/2}`` (the fluid's RK2 corrector stage, the
solid's Newmark mid-point stage with ``dt/2``) and at ``t^{n+1}`` (the full Newmark step):

    (I + K B (gamma dt_stage) M^-1 L_p) Lambda = g - K B v_free,    gamma dt_stage = dt/4, dt/2

The fluid's update uses ``Lambda^{n+1/2}``, the solid's ``(Lambda^n + Lambda^{n+1})/2``; the
interface energy of a step is therefore not zero but (docs/theory.md §3)

    W_s - W_f = S [ (Lambda_bar - Lambda^{n+1/2}) B du + Lambda^{n+1/2} dt^2/4 B (a^n - a^{n+1/2}) ],

first order in ``dt`` over a run. :class:`jaxfsi.coupling.schemes.mgc.MGC` with ``m = 1`` is
the exactly neutral same-step alternative.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from ...fluid import rates as fr
from ...solid import newmark
from ..interface import solve_multiplier
from ..system import CoupledModel, CoupledState, fluid_rates, newmark_operator, stage_cache
from .base import AbstractScheme


class SameStepAux(eqx.Module):
    C_half: Array  # (K, K) B (dt/4) M^-1 L_p
    C_full: Array  # (K, K) B (dt/2) M^-1 L_p


class SameStep(AbstractScheme):
    """Fluid and solid on one step ``dt`` (s); the seed's interface solves at n+1/2 and n+1."""

    dt: Array | float
    name: ClassVar[str] = "same-step"

    @property
    def dt_f(self):
        return self.dt

    @property
    def dt_s(self):
        return self.dt

    @property
    def m(self) -> int:
        return 1

    def prepare(self, model: CoupledModel) -> SameStepAux:
        return SameStepAux(C_half=newmark_operator(model, 0.5 * self.dt), C_full=newmark_operator(model, self.dt))

    def step(self, model: CoupledModel, aux: SameStepAux, st: CoupledState):
        dt, solid, itf = self.dt, model.solid, model.interface
        n_nodes = st.solid.u.shape[0]
        iface, _, _ = model.slices()
        # stage 1: fluid rates at t^n with the wall velocity B v^n (its pressure is Lambda^n)
        r0, p0, _ = fluid_rates(model, st.fluid, st.cache, itf.B(st.solid.v))
        y_half = fr.advance(st.fluid, r0, 0.5 * dt)
        # mid-point stage: Newmark with dt/2, interface solve at t^{n+1/2}
        sh = newmark.predict(solid, st.solid, 0.5 * dt)
        c_half = stage_cache(model, y_half, sh.u)
        lam_h = solve_multiplier(c_half.relation.K[iface], c_half.relation.g[iface], itf.B(sh.v_free), aux.C_half)
        s_half = newmark.correct(solid, st.solid, sh, 0.5 * dt, itf.Lp(lam_h, n_nodes))
        r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, itf.B(s_half.v))
        fluid1 = fr.advance(st.fluid, r1, dt)
        # full stage: Newmark with dt, interface solve at t^{n+1}
        s1p = newmark.predict(solid, st.solid, dt)
        c1 = stage_cache(model, fluid1, s1p.u)
        lam1 = solve_multiplier(c1.relation.K[iface], c1.relation.g[iface], itf.B(s1p.v_free), aux.C_full)
        f0, f1 = itf.Lp(p0[iface], n_nodes), itf.Lp(lam1, n_nodes)
        solid1 = newmark.correct(solid, st.solid, s1p, dt, f1)

        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + dt, n=st.n + 1, cache=c1, lam=lam1)
        rec = self.record(
            model,
            st,
            new,
            c_half,
            p_h,
            v_fb_h,
            dt,
            lam=lam_h,
            p_end=lam1,
            work_solid=jnp.sum((solid1.u - st.solid.u) * 0.5 * (f0 + f1)),
            impulse_solid=0.5 * dt * jnp.sum(f0 + f1, axis=0),
        )
        return new, rec
