"""Stability limit of explicit Newmark (central difference): ``dt_s <= 2 / omega_max``.

``omega_max^2`` is the largest eigenvalue of ``M^-1 K`` on the free dofs (``K`` the tangent
stiffness at ``u``, ``M`` the lumped mass), i.e. of the symmetric operator
``A = P M^-1/2 K M^-1/2 P`` (``P`` the ``free`` mask). Two ways to get it:

* :class:`Lanczos` (default): ``steps`` Lanczos iterations with full re-orthogonalisation on
  ``A``, applied matrix-free as a Jacobian-vector product of ``f_int`` (any ``SolidModel``,
  1-D or 2-D). The returned ``omega_max^2`` is the top Ritz value plus its residual norm
  ``beta_k |s_k|`` (an eigenvalue of ``A`` lies within it): sharp to the residual and on the
  safe side of the Ritz value.
* :class:`ElementBound`: ``max_e omega_max,e`` of each element's ``K_e phi = omega^2 M_e phi``
  with its lumped ``M_e``; never below the assembled ``omega_max`` (the element eigenvalue
  theorem), so the limit it gives is conservative (``Continuum2D`` meshes only).

For a large-deformation (SVK) run the tangent changes with ``u``; the limit at ``u = 0`` is
that of the undeformed solid, so keep a margin.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from .newmark import SolidModel


class LimitMethod(eqx.Module):
    """How :func:`max_frequency` estimates ``omega_max``."""

    @abc.abstractmethod
    def omega_max_sq(self, model: SolidModel, u: Array) -> Array: ...


class Lanczos(LimitMethod):
    """``steps`` Lanczos iterations (capped at the number of dofs) from a fixed random start."""

    steps: int = eqx.field(static=True, default=150)
    seed: int = eqx.field(static=True, default=0)

    def omega_max_sq(self, model, u):
        m = model.mass() * jnp.ones_like(u)
        scale = model.free * jax.lax.rsqrt(m)

        def op(x):
            return scale * jax.jvp(model.internal_force, (u,), (scale * x,))[1]

        k = min(self.steps, u.size)
        q0 = scale * jax.random.normal(jax.random.PRNGKey(self.seed), u.shape, u.dtype)
        q0 = q0 / jnp.linalg.norm(q0)
        Q = jnp.zeros((k + 1, *u.shape), u.dtype).at[0].set(q0)

        def body(j, c):
            Q, alpha, beta = c
            w = op(Q[j])
            a = jnp.vdot(w, Q[j])
            w = w - a * Q[j] - jnp.where(j > 0, beta[j - 1], 0.0) * Q[j - 1]
            for _ in range(2):  # full re-orthogonalisation, twice
                w = w - jnp.tensordot(jnp.tensordot(Q, w, axes=w.ndim), Q, axes=1)
            b = jnp.linalg.norm(w)
            q = jnp.where(b > 1e-13 * jnp.abs(a), w / jnp.where(b > 0, b, 1.0), 0.0)  # breakdown: invariant subspace
            b = jnp.where(b > 1e-13 * jnp.abs(a), b, 0.0)
            return Q.at[j + 1].set(q), alpha.at[j].set(a), beta.at[j].set(b)

        init = (Q, jnp.zeros(k, u.dtype), jnp.zeros(k, u.dtype))
        _, alpha, beta = jax.lax.fori_loop(0, k, body, init)
        T = jnp.diag(alpha) + jnp.diag(beta[:-1], 1) + jnp.diag(beta[:-1], -1)
        theta, S = jnp.linalg.eigh(T)
        return theta[-1] + jnp.abs(beta[-1] * S[-1, -1])


class ElementBound(LimitMethod):
    """``max_e`` of the element eigenvalues with lumped element masses (conservative)."""

    def omega_max_sq(self, model, u):
        mesh = model.mesh
        Ke = mesh.element_stiffness(u)
        me = jnp.repeat(mesh.element_masses(), 2, axis=1)  # (n_el, 2 n_en), dofs (x, y) per node
        s = jax.lax.rsqrt(me)
        lam = jnp.linalg.eigvalsh(s[:, :, None] * Ke * s[:, None, :])
        return jnp.max(lam)


@eqx.filter_jit
def max_frequency(model: SolidModel, u: Array | None = None, method: LimitMethod | None = None) -> Array:
    """Highest circular frequency ``omega_max`` (rad/s) of the free dofs at ``u`` (default 0),
    by ``method`` (default :class:`Lanczos`)."""
    method = Lanczos() if method is None else method
    u = jnp.zeros_like(model.mesh.X) if u is None else u
    return jnp.sqrt(method.omega_max_sq(model, u))


def critical_time_step(model: SolidModel, u: Array | None = None, method: LimitMethod | None = None) -> Array:
    """Stability limit of explicit Newmark ``2 / omega_max`` (s) at ``u`` (default 0)."""
    return 2.0 / max_frequency(model, u, method)


def check_time_step(dt_s, limit) -> None:
    """Raise ``ValueError`` naming ``dt_s`` and the limit when ``dt_s`` is not in ``(0, limit]``."""
    dt, lim = float(dt_s), float(limit)
    if not (dt > 0.0 and dt <= lim):
        raise ValueError(f"dt_s must be in (0, {lim:.6g}] s, the solid's stability limit 2/omega_max (got {dt:.6g} s)")
