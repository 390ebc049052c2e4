"""MGC coupling (Mahjoubi, Gravouil, Combescure 2011; seed §3.1), solid finer:
``dt_f = m dt_s``, one interface pressure ``Lambda`` per macro step.

Macro step ``[t^n, t^{n+1}]``:

1. fluid predictor to ``Y^{n+1/2}`` with the wall velocity ``B v^n``;
2. fluid relation at ``Y^{n+1/2}`` (wall at ``x^n + dt_f/2 v^n``): ``K V + Lambda = g``;
3. the solid's ``m`` micro-steps under the constant load ``L_p Lambda`` (``a^n`` re-based on it)
   are affine in ``Lambda``: ``u^{n+1} = u_free + H Lambda``;
4. weak continuity over the macro step, ``V = B (u^{n+1} - u^n)/dt_f``, gives
   ``(I + K B H / dt_f) Lambda = g - K B (u_free - u^n)/dt_f``;
5. the solid state is ``free + G Lambda``; the fluid's corrector uses ``V``, so its facet
   pressure is exactly ``Lambda``.

The fluid's interface work ``dt_f S Lambda V`` and the solid's
``(u^{n+1} - u^n) . L_p Lambda`` are then the same number for every ``m`` (docs/theory.md §4).
For a linear solid, ``G`` (the micro-step scan's response to a unit ``Lambda``, ``H = G_u``) does
not depend on the state: it is computed once in :meth:`MGC.prepare` by forward-mode
differentiation of the scan, and a macro step costs ``m`` micro-steps, no more. With
``reuse_response=False`` it is linearised at every macro step (nonlinear solids).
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
from ..system import CoupledModel, CoupledState, fluid_rates, interface_pressure, stage_cache
from .base import SolidFinerScheme


def micro_steps(model: CoupledModel, s: SolidState, lam: Array, dt_s, m: int | Array) -> SolidState:
    """``m`` explicit Newmark micro-steps under the constant interface load ``L_p lam``, with
    ``a`` re-based on that load first. A loop of :func:`newmark.leapfrog` steps: under
    a load that is constant over the scan, explicit Newmark is the leapfrog recursion on
    ``(u, w = v + dt/2 a)``, the same algorithm with one array fewer to update per micro-step
    (docs/performance.md §4)."""
    solid = model.solid
    f = model.interface.Lp(lam, s.u.shape[0])
    return newmark.leapfrog(solid, SolidState(u=s.u, v=s.v, a=solid.accel(s.u, f)), dt_s, f, m)


class MGCAux(eqx.Module):
    G: SolidState | None  # response of (u, v, a) after m micro-steps to unit Lambda, leaves (n, d, K)
    C: Array | None = None  # (K, K) the solid's condensed operator B G_u / dt_f, s/kg m^2 (Pa -> m/s)


class MGC(SolidFinerScheme):
    """MGC with fluid step ``dt`` (s) and ``m`` solid micro-steps of ``dt/m`` per macro step."""

    reuse_response: bool = eqx.field(static=True, default=True)
    name: ClassVar[str] = "mgc"

    def _response(self, model: CoupledModel, s: SolidState):
        def run(lam):
            return micro_steps(model, s, lam, self.dt_s, self.m)

        zero = jnp.zeros(model.n_interface, dtype=s.u.dtype)
        free, lin = jax.linearize(run, zero)
        G = jax.vmap(lin, in_axes=1, out_axes=-1)(jnp.eye(model.n_interface, dtype=s.u.dtype))
        return free, G

    def prepare(self, model: CoupledModel) -> MGCAux:
        if not self.reuse_response:
            return MGCAux(G=None)
        X = model.solid.mesh.X
        zero = SolidState(u=jnp.zeros_like(X), v=jnp.zeros_like(X), a=jnp.zeros_like(X))
        _, G = self._response(model, zero)
        return MGCAux(G=G, C=self._condensed(model, G))

    def _condensed(self, model: CoupledModel, G: SolidState) -> Array:
        """``C = B G_u / dt`` (K, K): the interface velocity over the macro step per unit
        ``Lambda``."""
        return jax.vmap(model.interface.B, in_axes=-1, out_axes=1)(G.u) / self.dt

    def step(self, model: CoupledModel, aux: MGCAux, st: CoupledState):
        dt, itf = self.dt, model.interface
        n_nodes = st.solid.u.shape[0]
        iface, _, _ = model.slices()
        r0, _, _ = fluid_rates(model, st.fluid, st.cache, itf.B(st.solid.v))
        y_half = fr.advance(st.fluid, r0, 0.5 * dt)
        c_half = stage_cache(model, y_half, st.solid.u + 0.5 * dt * st.solid.v)
        zero = jnp.zeros(model.n_interface, dtype=st.solid.u.dtype)
        if self.reuse_response:  # G and C computed once (prepare): a linear solid
            free, G, C = micro_steps(model, st.solid, zero, self.dt_s, self.m), aux.G, aux.C
        else:
            free, G = self._response(model, st.solid)
            C = self._condensed(model, G)
        v_free = itf.B(free.u - st.solid.u) / dt
        lam = solve_multiplier(c_half.relation.K[iface], c_half.relation.g[iface], v_free, C)
        solid1 = jax.tree.map(lambda a, g: a + g @ lam, free, G)
        V = itf.B(solid1.u - st.solid.u) / dt
        r1, p_h, v_fb_h = fluid_rates(model, y_half, c_half, V)
        fluid1 = fr.advance(st.fluid, r1, dt)
        c1 = stage_cache(model, fluid1, solid1.u)

        # explicit Newmark's algorithmic term before/after re-basing a^n on Lambda
        f = itf.Lp(lam, n_nodes)
        mass = model.solid.mass()
        a_rebased = model.solid.accel(st.solid.u, f)
        rebase = -(self.dt_s**2) / 8.0 * (jnp.sum(mass * a_rebased**2) - jnp.sum(mass * st.solid.a**2))
        new = CoupledState(fluid=fluid1, solid=solid1, t=st.t + dt, n=st.n + 1, cache=c1, lam=lam)
        rec = self.record(
            model,
            st,
            new,
            c_half,
            p_h,
            v_fb_h,
            dt,
            lam=lam,
            p_end=interface_pressure(model, c1, itf.B(solid1.v)),
            work_solid=jnp.sum((solid1.u - st.solid.u) * f),
            impulse_solid=dt * jnp.sum(f, axis=0),
            rebase=rebase,
        )
        return new, rec
