"""Explicit Newmark (beta = 0, gamma = 1/2) with the mid-point stage (seed eqs. 7-9).

    u^{n+1} = u^n + dt v^n + dt^2/2 a^n
    a^{n+1} = M^-1 (f_ext^{n+1} - f_int(u^{n+1}))
    v^{n+1} = v^n + dt/2 (a^n + a^{n+1})

The mid-point stage is the same formulas with ``dt/2``. Because ``u`` is explicit, the only
unknown of a stage is the external load; for an interface load ``f_ext = L_p Lambda`` the
stage velocity is affine in ``Lambda``:  ``v = v_free + (gamma dt) M^-1 L_p Lambda`` with
``gamma dt = dt/2`` (seed eq. 9). :func:`predict` returns ``u`` and ``v_free``;
:func:`correct` finishes the stage with the load.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from ..profiling import part
from .state import SolidState


class SolidModel(eqx.Module):
    """An FE discretisation with lumped mass and fixed (clamped) degrees of freedom.

    ``mesh`` provides ``stored_energy(u)`` and ``lumped_mass()``; ``free`` (n_nodes, d) is 1.0
    for a free degree of freedom and 0.0 for a clamped one; ``f_body`` (n_nodes, d) N is a
    constant body load (gravity), zero if absent.
    """

    mesh: eqx.Module
    free: Array
    f_body: Array

    def mass(self) -> Array:
        return self.mesh.lumped_mass()

    def internal_force(self, u: Array) -> Array:
        """``f_int = dPsi/du`` (n_nodes, d), N: the mesh's closed form if it has one, else
        ``jax.grad`` of its stored energy."""
        closed = getattr(self.mesh, "internal_force", None)
        return closed(u) if closed is not None else jax.grad(self.mesh.stored_energy)(u)

    def accel(self, u: Array, f_ext: Array) -> Array:
        """``M^-1 (f_ext + f_body - f_int(u))`` on the free dofs."""
        return self.free * (f_ext + self.f_body - self.internal_force(u)) / self.mass()

    def energy(self, s: SolidState, dt) -> tuple[Array, Array, Array]:
        """Kinetic ``v'Mv/2``, strain ``Psi(u)`` and the algorithmic term ``-dt^2/8 a'Ma`` (J).

        Explicit Newmark conserves ``E_alg = kinetic + strain + algorithmic`` exactly for a
        linear solid: ``E_alg^{n+1} - E_alg^n = (u^{n+1} - u^n) . (f^n + f^{n+1})/2``.
        """
        m = self.mass()
        kin = 0.5 * jnp.sum(m * s.v**2)
        alg = -(dt**2) / 8.0 * jnp.sum(m * s.a**2)
        return kin, self.mesh.stored_energy(s.u), alg


class Stage(eqx.Module):
    """A Newmark stage before its load is known: ``u`` and the load-free acceleration."""

    u: Array  # (n_nodes, d) m
    a_free: Array  # (n_nodes, d) M^-1 (f_body - f_int(u)), m/s^2
    v_free: Array  # (n_nodes, d) v^n + dt/2 (a^n + a_free), m/s


@part("solid_micro")
def predict(model: SolidModel, s: SolidState, dt) -> Stage:
    """Explicit part of a Newmark stage of length ``dt``.

    ``u = u^n + dt v^n + dt^2/2 a^n`` and ``v_free = v^n + dt/2 (a^n + M^-1 (f_body - f_int(u)))``.
    """
    u = s.u + dt * s.v + 0.5 * dt**2 * s.a
    a_free = model.accel(u, jnp.zeros_like(u))
    return Stage(u=u, a_free=a_free, v_free=s.v + 0.5 * dt * (s.a + a_free))


@part("solid_micro")
def correct(model: SolidModel, s: SolidState, stage: Stage, dt, f_ext: Array) -> SolidState:
    """Finish a Newmark stage of length ``dt`` from ``s`` with the load ``f_ext`` at its end."""
    return finish(s, stage, dt, stage.a_free + model.free * f_ext / model.mass())


def finish(s: SolidState, stage: Stage, dt, a: Array) -> SolidState:
    """Finish a Newmark stage of length ``dt`` from ``s`` with its end acceleration ``a``
    (n_nodes, d), m/s^2, already loaded: ``v = v^n + dt/2 (a^n + a)``."""
    return SolidState(u=stage.u, v=s.v + 0.5 * dt * (s.a + a), a=a)


def step(model: SolidModel, s: SolidState, dt, f_ext: Array) -> SolidState:
    """One full explicit Newmark step with the end-of-step load ``f_ext``."""
    return correct(model, s, predict(model, s, dt), dt, f_ext)


@part("solid_micro")
def leapfrog(model: SolidModel, s: SolidState, dt, f_ext: Array, m: int | Array) -> SolidState:
    """``m`` explicit Newmark steps of length ``dt`` under the constant load ``f_ext``.

    With ``w = v + dt/2 a`` a Newmark step is ``u' = u + dt w``, ``a' = M^-1 (f - f_int(u'))``,
    ``w' = w + dt a'``: exact algebra, so the same states as ``m`` calls of :func:`step` up to
    round-off (``v = w - dt/2 a`` at the end). ``s.a`` must already be the acceleration under
    ``f_ext`` at ``s.u``. ``m`` a Python int: a scan (reverse-mode differentiable); a traced
    integer: a while loop (forward mode only).
    """

    def body(_, c):
        u, w = c
        u1 = u + dt * w
        return u1, w + dt * model.accel(u1, f_ext)

    u, w = jax.lax.fori_loop(0, m, body, (s.u, s.v + 0.5 * dt * s.a))
    a = model.accel(u, f_ext)
    return SolidState(u=u, v=w - 0.5 * dt * a, a=a)
