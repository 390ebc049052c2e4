"""Several starts of one identification as one batch: K Gauss-Newton fits whose run
evaluations go together through one vmapped program, the starts' axis sharded over the
visible devices (:mod:`jaxfsi.sweep.devices`).

1. Starting points (:func:`start_points`): start 0 is the first guess (``z = 0``), the others
   a low-discrepancy sequence in the box of the bounds (in the fitted coordinates ``z``).
2. Each round, every start that is still running proposes one point exactly as
   :func:`jaxfsi.diff.solvers.gauss_newton` would (its own damping, its own rejections), and
   the proposals are evaluated in one call of :func:`residuals_and_jacobians` (``jax.vmap``
   of the residuals and their forward-mode Jacobian). A start's trajectory therefore is the
   one its own serial fit takes; finished starts re-evaluate their last point (padding).
3. :func:`spread`: the best fit (lowest loss) and where the others ended.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..sweep.devices import batch_mesh, padded_size, shard
from .solvers import _iterate


def _generalised_golden(d: int) -> float:
    """The root ``phi_d > 1`` of ``x^(d+1) = x + 1`` (the golden ratio for d = 1)."""
    x = 2.0
    for _ in range(60):
        x = (1.0 + x) ** (1.0 / (d + 1))
    return x


def start_points(z_lower: np.ndarray, z_upper: np.ndarray, starts: int) -> np.ndarray:
    """``(starts, k)`` starting coordinates: row 0 the first guess (0), row ``i`` the point
    ``frac(1/2 + i alpha)`` of the box ``[z_lower, z_upper]`` (the R_k low-discrepancy
    sequence, ``alpha_j = phi_k^-(j+1)``, started from the box's centre; it never returns to
    the centre, where a default log box has the first guess)."""
    z_lower, z_upper = np.asarray(z_lower, np.float64), np.asarray(z_upper, np.float64)
    k = z_lower.size
    alpha = _generalised_golden(k) ** -np.arange(1, k + 1)
    z = np.zeros((starts, k))
    for i in range(1, starts):
        z[i] = z_lower + (z_upper - z_lower) * np.mod(0.5 + i * alpha, 1.0)
    return z


@functools.partial(jax.jit, static_argnums=0)
def residuals_and_jacobians(model, z, t, y, sigma):
    """Residuals (K, n) and Jacobians ``dr/dz`` (K, n, k) at the K rows of ``z`` (K, k):
    ``jax.vmap`` of :func:`jaxfsi.diff.identify.residuals_and_jacobian`'s computation."""

    def one(zi):
        return model.residuals(zi, t, y, sigma), jax.jacfwd(model.residuals)(zi, t, y, sigma)

    return jax.vmap(one)(z)


class BatchEvaluator:
    """``Z (K, k) -> (r (K, n), J (K, n, k))`` for ``problem``, the rows padded to a multiple
    of the devices and sharded over them (one compile per fit structure and batch size)."""

    def __init__(self, problem, starts: int, devices=None):
        self.problem = problem
        self.mesh = batch_mesh(devices)
        self.size = padded_size(starts, self.mesh)
        self.evaluations = 0  # batched calls

    def __call__(self, z: np.ndarray):
        k = z.shape[0]
        padded = np.concatenate([z, np.repeat(z[-1:], self.size - k, axis=0)]) if self.size > k else z
        zs = shard(jnp.asarray(padded, self.problem._data[0].dtype), self.mesh)
        r, J = residuals_and_jacobians(self.problem.model, zs, *self.problem._data)
        self.evaluations += 1
        return np.asarray(r)[:k], np.asarray(J)[:k]


def gauss_newton_starts(problem, method, z0: np.ndarray, devices=None, callback=None):
    """The fits of :func:`jaxfsi.diff.solvers.gauss_newton` from each row of ``z0`` (K, k),
    evaluated together. Returns one ``(z, history, info)`` per start, as the serial solver
    does; ``callback(start, iterate)`` with each accepted iterate."""
    K = z0.shape[0]
    evaluate = BatchEvaluator(problem, K, devices)
    loss_of = problem.loss
    r, J = evaluate(z0)
    runs = []
    for s in range(K):
        L = float(loss_of(jnp.asarray(r[s])))
        runs.append(
            {
                "z": z0[s].copy(),
                "r": r[s],
                "J": J[s],
                "r0": r[s],
                "L": L,
                "lam": method.damping,
                "it": 1,
                "tries": 0,
                "evals": 1,
                "done": False,
                "converged": False,
                "message": "maximum number of iterations reached",
                "history": [_iterate(problem, 0, z0[s], L, 1)],
            }
        )
    while not all(run["done"] for run in runs):
        proposals = np.stack([_proposal(problem, run) if not run["done"] else run["z"] for run in runs])
        r_new, J_new = evaluate(proposals)
        for s, run in enumerate(runs):
            if run["done"]:
                continue
            _advance(problem, method, run, proposals[s], r_new[s], J_new[s], s, callback)
    return [
        (
            run["z"],
            run["history"],
            {
                "evaluations": run["evals"],
                "converged": run["converged"],
                "message": run["message"],
                "jacobian": run["J"],
                "residuals": run["r"],
                "residuals0": run["r0"],
            },
        )
        for run in runs
    ]


def _proposal(problem, run) -> np.ndarray:
    """The damped step of one start from its current point (its current damping)."""
    r, J = run["r"], run["J"]
    w = np.sqrt(np.asarray(problem.loss.weights(jnp.asarray(r))))
    Jw, rw = J * w[:, None], r * w
    A, g = Jw.T @ Jw, Jw.T @ rw
    diag = np.diag(A).copy()
    diag[diag <= 0] = 1.0
    delta = -np.linalg.solve(A + run["lam"] * np.diag(diag), g)
    return problem.project(run["z"] + delta)


def _advance(problem, method, run, z_new, r_new, J_new, s: int, callback) -> None:
    """Accept or reject one start's proposal, as one try of the serial solver's loop."""
    run["evals"] += 1
    L_new = float(problem.loss(jnp.asarray(r_new)))
    if not (np.isfinite(L_new) and L_new <= run["L"]):
        run["lam"] *= 10.0
        run["tries"] += 1
        if run["tries"] > method.max_rejections:
            run["done"], run["converged"] = True, True
            run["message"] = "no damped step lowers the loss (at a minimum to round-off)"
        return
    step = float(np.max(np.abs(z_new - run["z"])))
    decrease = (run["L"] - L_new) / max(run["L"], 1e-300)
    run.update(z=z_new, r=r_new, J=J_new, L=L_new, lam=max(run["lam"] / 10.0, 1e-12), tries=0)
    run["history"].append(_iterate(problem, run["it"], z_new, L_new, run["evals"], step))
    if callback:
        callback(s, run["history"][-1])
    if step < method.xtol:
        run["done"], run["converged"], run["message"] = True, True, f"step below xtol = {method.xtol:g}"
    elif decrease < method.ftol:
        run["done"], run["converged"] = True, True
        run["message"] = f"relative loss decrease below ftol = {method.ftol:g}"
    else:
        run["it"] += 1
        if run["it"] > method.max_iterations:
            run["done"] = True


def spread(results: list, agree: float = 1e-3) -> dict:
    """The starts' outcomes as plain JSON: each start's first guess, fit, misfit, iterations;
    ``best`` the index of the lowest misfit; per parameter the fitted values' ``min``,
    ``max`` and ``relative_range`` ((max - min) / |best|); ``agreeing``: how many starts end
    within ``agree`` (relative) of the best in every parameter."""
    best = int(np.argmin([r.misfit if math.isfinite(r.misfit) else math.inf for r in results]))
    names = results[best].names
    b = results[best].values
    fits = [
        {
            "initial": {n: r.history[0].values[n] for n in names},
            "fitted": dict(r.values),
            "misfit": r.misfit,
            "iterations": r.iterations,
            "converged": r.converged,
        }
        for r in results
    ]
    per = {}
    for n in names:
        v = np.array([r.values[n] for r in results])
        per[n] = {
            "min": float(v.min()),
            "max": float(v.max()),
            "relative_range": float((v.max() - v.min()) / abs(b[n])),
        }
    agreeing = sum(all(abs(r.values[n] / b[n] - 1.0) <= agree for n in names) for r in results)
    return {
        "count": len(results),
        "best": best,
        "agreeing": int(agreeing),
        "tolerance": agree,
        "spread": per,
        "fits": fits,
    }
