"""GC coupling (Gravouil-Combescure; seed §3.1), solid finer: ``dt_f = m dt_s``, the
interface solved at every solid micro-step.

:class:`GC` is the *impedance* form (physics.md §5, docs/theory.md §5): the fluid's facet
relation at the corrector stage, ``p = g - K V`` (``K, g`` from ``Y^{n+1/2}`` with the wall
at ``x^n + dt_f/2 v^n``), is held over the macro step as an impedance for the solid. At each
micro-step ``j`` the solid solves the same-step operator with ``dt_s``,

    (I + K B (dt_s/2) M^-1 L_p) Lambda^j = g - K B v_free^j,

and updates with ``Lambda^j``; the fluid's corrector then uses the mean micro wall velocity
``V_bar = (1/m) sum_j B v^j``, for which its facet pressure is exactly the mean of the
``Lambda^j``. With the solid's energy counted as ``E+ = E_alg + f . (u^{j+1} - u^j)/2``,

    W_s+ - W_f = - dt_s sum_j (B v^j - V_bar)' S K (B v^j - V_bar) <= 0

for every macro step and every ``m`` (zero for ``m = 1``): the interface never injects
energy, and the impulse is exchanged exactly.

:class:`GCInterpolated` is the literal reading that the notes found to fail, kept to show
why: the fluid's wall velocity is extrapolated to ``v^{n+1} = 2 v^{n+1/2} - v^n`` from the
last interface pressure and imposed on the solid, interpolated linearly over the micro-steps;
the fluid is then given the last micro-step's ``Lambda``. It is an explicit
Dirichlet-Neumann staggering without the fluid's impedance in the solid's solve.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from ...fluid import rates as fr
from ...profiling import part
from ...solid import newmark
from ...solid.state import SolidState
from ..interface import multiplier_solve
from ..system import CoupledModel, CoupledState, fluid_rates, interface_pressure, newmark_operator, stage_cache
from .base import SolidFinerScheme


class GCAux(eqx.Module):
    C: Array  # (K, K) B (dt_s/2) M^-1 L_p


class _SolidFinerBase(SolidFinerScheme):
    def prepare(self, model: CoupledModel) -> GCAux:
        return GCAux(C=newmark_operator(model, self.dt_s))

    def _predictor(self, model: CoupledModel, st: CoupledState):
        """Fluid predictor with the wall velocity ``B v^n``; the relation at ``Y^{n+1/2}``."""
        r0, _, _ = fluid_rates(model, st.fluid, st.cache, model.interface.B(st.solid.v))
        y_half = fr.advance(st.fluid, r0, 0.5 * self.dt)
        return y_half, stage_cache(model, y_half, st.solid.u + 0.5 * self.dt * st.solid.v)


class GC(_SolidFinerBase):
    """Impedance GC: fluid step ``dt`` (s), ``m`` solid micro-steps, a solve at each."""

    name: ClassVar[str] = "gc"

    def solid_energy(self, model: CoupledModel, solid: SolidState):
        """``E+ = E_alg + f . du_next / 2`` with ``du_next = dt_s v + dt_s^2/2 a`` and the load
        ``f = M a + f_int(u) - f_body`` on the free dofs (docs/theory.md §5)."""
        sk, ss, sa = super().solid_energy(model, solid)
        sm, dt = model.solid, self.dt_s
        f = sm.free * (sm.mass() * solid.a + sm.internal_force(solid.u) - sm.f_body)
        return sk, ss, sa + 0.5 * jnp.sum(f * (dt * solid.v + 0.5 * dt**2 * solid.a))

    def micro_steps(self, model: CoupledModel, aux: GCAux, solid0: SolidState, lam0: Array, K: Array, g: Array):
        """The macro step's ``m`` solid micro-steps from ``solid0`` (``lam0`` (k,): the carry's
        first multiplier) with the fluid's impedance ``p = g - K V`` (``K, g`` (k,)) held:
        ``(solid_m, Lambda_m, (V_sum, Lambda_sum, work, impulse))``, the solid state at the
        macro step's end and the sums the macro step records.

        Newmark in leapfrog form (newmark.leapfrog): a micro-step is ``u' = u + dt_s w``;
        ``a' = a_free(u') + M^-1 L_p Lambda`` with ``Lambda`` from the solve on ``v_free = w +
        dt_s/2 a_free``; ``w' = w + dt_s a'``. The records the macro step needs (the mean wall
        velocity and pressure, the interface work and impulse) are summed in the carry instead
        of stacked per micro-step."""
        itf, solid, dt_s = model.interface, model.solid, self.dt_s
        # fixed over the micro-steps: the factorised solve and the load's action on a
        solve, load = multiplier_solve(K, aux.C), itf.load(solid.free, solid.mass())
        zero = jnp.zeros_like(solid0.u)

        def micro(_, c):
            u, w, _, sums = c
            u1 = u + dt_s * w
            a_free = solid.accel(u1, zero)
            lam = solve(g, itf.B(w + 0.5 * dt_s * a_free))
            a1 = load.accel(a_free, lam)
            V = itf.B(w + 0.5 * dt_s * a1)
            step = (V, lam, dt_s * jnp.sum(itf.S * lam * V), dt_s * load.force(lam))
            return u1, w + dt_s * a1, lam, jax.tree.map(jnp.add, sums, step)

        sums = (jnp.zeros_like(g), jnp.zeros_like(g), jnp.zeros((), g.dtype), jnp.zeros(zero.shape[1], g.dtype))
        w0 = solid0.v + 0.5 * dt_s * solid0.a
        carry = part("solid_micro")(jax.lax.fori_loop)(0, self.m, micro, (solid0.u, w0, lam0, sums))
        u_m, w_m, lam_m, sums = carry
        a_m = load.accel(solid.accel(u_m, zero), lam_m)
        return SolidState(u=u_m, v=w_m - 0.5 * dt_s * a_m, a=a_m), lam_m, sums

    def step(self, model: CoupledModel, aux: GCAux, st: CoupledState):
        itf, m = model.interface, self.m
        iface, _, _ = model.slices()
        y_half, c_half = self._predictor(model, st)
        K, g = c_half.relation.K[iface], c_half.relation.g[iface]
        solid1, lam_last, (V_sum, lam_sum, w_sum, imp_sum) = self.micro_steps(model, aux, st.solid, st.lam, K, g)
        V_bar = V_sum / m
        r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, V_bar)
        fluid1 = fr.advance(st.fluid, r1, self.dt)
        c1 = stage_cache(model, fluid1, solid1.u)
        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + self.dt, n=st.n + 1, cache=c1, lam=lam_last)
        rec = self.record(
            model,
            st,
            new,
            c_half,
            p_h,
            v_fb_h,
            self.dt,
            lam=lam_sum / m,
            p_end=interface_pressure(model, c1, itf.B(solid1.v)),
            work_solid=w_sum,
            impulse_solid=imp_sum,
        )
        return new, rec


class GCInterpolated(_SolidFinerBase):
    """The literal GC reading (unstable or rigid-wall; kept as a counter-example)."""

    name: ClassVar[str] = "gc-interpolated"

    def step(self, model: CoupledModel, aux: GCAux, st: CoupledState):
        itf, solid, dt_s, m = model.interface, model.solid, self.dt_s, self.m
        n_nodes = st.solid.u.shape[0]
        iface, _, _ = model.slices()
        y_half, c_half = self._predictor(model, st)
        rel = c_half.relation
        v0 = itf.B(st.solid.v)
        v_half = (rel.g[iface] - st.lam) / rel.K[iface]  # fluid wall velocity under the last pressure
        v_end = 2.0 * v_half - v0
        C_inv = jnp.linalg.inv(aux.C)

        def micro(j, c):
            s, _, w, imp = c
            pre = newmark.predict(solid, s, dt_s)
            target = v0 + (j + 1).astype(v0.dtype) / m * (v_end - v0)
            lam = C_inv @ (target - itf.B(pre.v_free))
            f = itf.Lp(lam, n_nodes)
            s1 = newmark.correct(solid, s, pre, dt_s, f)
            return s1, lam, w + dt_s * jnp.sum(itf.S * lam * itf.B(s1.v)), imp + dt_s * jnp.sum(f, axis=0)

        zero, zd = jnp.zeros((), v0.dtype), jnp.zeros(st.solid.u.shape[1], v0.dtype)
        solid1, lam_last, w, imp = jax.lax.fori_loop(0, m, micro, (st.solid, st.lam, zero, zd))
        V = (rel.g[iface] - lam_last) / rel.K[iface]  # the fluid is given the last micro-step's pressure
        r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, V)
        fluid1 = fr.advance(st.fluid, r1, self.dt)
        c1 = stage_cache(model, fluid1, solid1.u)
        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + self.dt, n=st.n + 1, cache=c1, lam=lam_last)
        rec = self.record(
            model,
            st,
            new,
            c_half,
            p_h,
            v_fb_h,
            self.dt,
            lam=lam_last,
            p_end=interface_pressure(model, c1, itf.B(solid1.v)),
            work_solid=w,
            impulse_solid=imp,
        )
        return new, rec
