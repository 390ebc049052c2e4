"""The optimisation loops behind :func:`jaxfsi.diff.identify.identify` (host loops over
jit-compiled evaluations; one compilation per fit)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .methods import LBFGS, Adam, GaussNewton
from .result import Iterate


def _iterate(problem, it: int, z, loss: float, evaluations: int, step_norm: float = float("nan")) -> Iterate:
    values = {c.name: float(c.value(float(z[i]))) for i, c in enumerate(problem.coords)}
    return Iterate(iteration=it, loss=float(loss), values=values, step=step_norm, evaluations=evaluations)


def gauss_newton(problem, method: GaussNewton, callback=None):
    """Projected Levenberg-Marquardt with IRLS weights; the Jacobian ``dr/dz`` (n, k) by
    forward mode (``jax.jacfwd``: k tangents, no tape). Returns ``(z, history, info)``."""
    k = problem.k
    rj = problem.residuals_and_jacobian
    z = np.zeros(k)
    r, J = (np.asarray(a) for a in rj(jnp.asarray(z)))
    r0 = r
    evals = 1
    loss_of = problem.loss
    L = float(loss_of(jnp.asarray(r)))
    history = [_iterate(problem, 0, z, L, evals)]
    lam = method.damping
    converged, message = False, "maximum number of iterations reached"
    for it in range(1, method.max_iterations + 1):
        w = np.sqrt(np.asarray(problem.loss.weights(jnp.asarray(r))))
        Jw, rw = J * w[:, None], r * w
        A, g = Jw.T @ Jw, Jw.T @ rw
        diag = np.diag(A).copy()
        diag[diag <= 0] = 1.0
        accepted = False
        for _ in range(method.max_rejections + 1):
            delta = -np.linalg.solve(A + lam * np.diag(diag), g)
            z_new = problem.project(z + delta)
            r_new, J_new = (np.asarray(a) for a in rj(jnp.asarray(z_new)))
            evals += 1
            L_new = float(loss_of(jnp.asarray(r_new)))
            if np.isfinite(L_new) and L_new <= L:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged, message = True, "no damped step lowers the loss (at a minimum to round-off)"
            break
        step = float(np.max(np.abs(z_new - z)))
        decrease = (L - L_new) / max(L, 1e-300)
        z, r, J, L = z_new, r_new, J_new, L_new
        lam = max(lam / 10.0, 1e-12)
        history.append(_iterate(problem, it, z, L, evals, step))
        if callback:
            callback(history[-1])
        if step < method.xtol:
            converged, message = True, f"step below xtol = {method.xtol:g}"
            break
        if decrease < method.ftol:
            converged, message = True, f"relative loss decrease below ftol = {method.ftol:g}"
            break
    info = {"evaluations": evals, "converged": converged, "message": message, "jacobian": J}
    return z, history, {**info, "residuals": r, "residuals0": r0}


def optax_descent(problem, method: LBFGS | Adam, callback=None):
    """``optax.lbfgs`` or ``optax.adam`` on the loss, gradients by (checkpointed) reverse
    mode, projected onto the bounds after each update. Returns ``(z, history, info)``."""
    objective = problem.objective
    lo, hi = jnp.asarray(problem.z_lower), jnp.asarray(problem.z_upper)
    if isinstance(method, LBFGS):
        opt = optax.lbfgs(memory_size=method.memory_size)
        value_and_grad = optax.value_and_grad_from_state(objective)

        def update(z, state):
            value, grad = value_and_grad(z, state=state)
            updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=objective)
            return jnp.clip(optax.apply_updates(z, updates), lo, hi), state, value, grad

    else:
        opt = optax.adam(method.learning_rate)
        vg = jax.value_and_grad(objective)

        def update(z, state):
            value, grad = vg(z)
            updates, state = opt.update(grad, state, z)
            return jnp.clip(optax.apply_updates(z, updates), lo, hi), state, value, grad

    update = jax.jit(update)
    z = jnp.zeros(problem.k)
    state = opt.init(z)
    history: list[Iterate] = []
    z_prev = None
    converged, message = False, "maximum number of iterations reached"
    for it in range(method.max_iterations + 1):
        z_new, state_new, value, grad = update(z, state)
        step = float("nan") if z_prev is None else float(jnp.max(jnp.abs(z - z_prev)))
        history.append(_iterate(problem, it, np.asarray(z), float(value), it + 1, step))
        if callback and it:
            callback(history[-1])
        if not np.isfinite(float(value)):
            message = "the loss is not finite"
            break
        if float(jnp.max(jnp.abs(grad))) < method.gtol:
            converged, message = True, f"gradient below gtol = {method.gtol:g}"
            break
        if it == method.max_iterations:
            break
        z_prev, z, state = z, z_new, state_new
    return np.asarray(z), history, {"evaluations": len(history), "converged": converged, "message": message}
