"""Parameter identification: fit some physical parameters of a scene to an observed series.

    fit = [FitParameter("solid.E", initial=3.4e10, lower=1e10, upper=2e11)]
    obs = Observation(t, u_noisy, series="interface_displacement")
    result = identify("shock-1d", params, fit, obs)          # Gauss-Newton by default
    result.values["solid.E"], result.iterations, result.misfit

Each parameter is fitted in an unconstrained coordinate ``z``: ``z = log(v / v0)`` (the
default, ``log=True``: E is fitted as log E) or ``z = (v - v0)/|v0|``, with ``v0`` the first
guess; bounds become a box on ``z``, enforced by projection. The run's time steps are
structure: they are chosen once, stable at every corner of the bounds (so a wide upper
bound on E or c0 costs smaller steps), and held fixed through the fit. The prediction is the
simulated series linearly interpolated at the observed times.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from . import scenes
from .checkpoint import AbstractCheckpoint, Chunked, NoCheckpoint
from .losses import AbstractLoss, LeastSquares, estimate_noise
from .methods import LBFGS, AbstractMethod, Adam, GaussNewton
from .result import IdentificationResult, Iterate
from .run import ParametricRun

#: default bounds of a log-fitted parameter without bounds: this factor either side of the guess
DEFAULT_RANGE = 10.0


@dataclasses.dataclass(frozen=True)
class FitParameter:
    """One fitted parameter (a dotted name of the scene's parameters).

    ``initial``: first guess (default: the value in the scene parameters). ``lower``,
    ``upper``: bounds (default for ``log=True``: ``initial / 10`` and ``initial * 10``; a
    linear parameter needs both). ``log``: fit ``log(v)`` (needs ``0 < lower``).
    """

    name: str
    initial: float | None = None
    lower: float | None = None
    upper: float | None = None
    log: bool = True


@dataclasses.dataclass(frozen=True)
class Observation:
    """An observed series: times ``t`` (n,) s, increasing, and values ``y`` (n,) of the
    scene's monitored quantity ``series``; ``noise`` its standard deviation (units of
    ``y``), or ``None`` to estimate it from the data (:func:`estimate_noise`)."""

    t: np.ndarray
    y: np.ndarray
    series: str = "interface_displacement"
    noise: float | None = None

    def __post_init__(self):
        t, y = np.asarray(self.t, np.float64), np.asarray(self.y, np.float64)
        if t.ndim != 1 or t.shape != y.shape or t.size < 2:
            raise ValueError(f"observation t and y must be 1-D of one length >= 2 (got {t.shape} and {y.shape})")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ValueError("observation t and y must be finite")
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            raise ValueError("observation times must be >= 0 and strictly increasing")
        if self.noise is not None and not (0 < self.noise < math.inf):
            raise ValueError(f"observation noise must be finite and > 0 (got {self.noise!r})")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "y", y)


@dataclasses.dataclass(frozen=True)
class _Coordinate:
    """Map between a parameter value ``v`` and its fitted coordinate ``z``."""

    name: str
    v0: float
    lower: float
    upper: float
    log: bool

    def value(self, z):
        return self.v0 * jnp.exp(z) if self.log else self.v0 + abs(self.v0) * z

    def z_of(self, v: float) -> float:
        return math.log(v / self.v0) if self.log else (v - self.v0) / abs(self.v0)


def _coordinate(p: FitParameter, params) -> _Coordinate:
    v0 = float(scenes.get_value(params, p.name) if p.initial is None else p.initial)
    if not math.isfinite(v0):
        raise ValueError(f"initial value of {p.name} must be finite (got {v0!r})")
    if p.log:
        if v0 <= 0:
            raise ValueError(f"initial value of {p.name} must be > 0 for a log fit (got {v0!r}); use log=False")
        lo = v0 / DEFAULT_RANGE if p.lower is None else float(p.lower)
        hi = v0 * DEFAULT_RANGE if p.upper is None else float(p.upper)
        if lo <= 0:
            raise ValueError(f"lower bound of {p.name} must be > 0 for a log fit (got {lo!r})")
    else:
        if p.lower is None or p.upper is None or v0 == 0:
            raise ValueError(f"a linear fit of {p.name} needs both bounds and a non-zero initial value")
        lo, hi = float(p.lower), float(p.upper)
    if not (lo <= v0 <= hi) or not (lo < hi):
        raise ValueError(
            f"bounds of {p.name} must satisfy lower < upper and lower <= initial <= upper "
            f"(got {lo!r} <= {v0!r} <= {hi!r})"
        )
    return _Coordinate(p.name, v0, lo, hi, p.log)


@dataclasses.dataclass(frozen=True)
class FitModel:
    """The hashable, data-free part of a fit: the run, the coordinates, the fitted series and
    the loss. The compiled residual functions below take it as a static argument and the data
    as traced ones, so fits of the same structure to other data do not recompile."""

    run: ParametricRun
    coords: tuple[_Coordinate, ...]
    series: str
    loss: AbstractLoss

    def values(self, z) -> dict[str, Array]:
        """Parameter values ``{name: v}`` at coordinates ``z`` (k,)."""
        return {c.name: c.value(z[i]) for i, c in enumerate(self.coords)}

    def predict(self, z, t) -> Array:
        """The simulated series at times ``t`` (n,), linearly interpolated."""
        s = self.run.series(self.values(z))
        return jnp.interp(t, s["t"], s[self.series])

    def residuals(self, z, t, y, sigma) -> Array:
        """``(y_pred - y) / sigma`` (n,)."""
        return (self.predict(z, t) - y) / sigma


@functools.partial(jax.jit, static_argnums=0)
def residuals_and_jacobian(model: FitModel, z, t, y, sigma):
    """Residuals (n,) and their Jacobian ``dr/dz`` (n, k) by forward mode (``jax.jacfwd``)."""
    r = model.residuals(z, t, y, sigma)
    return r, jax.jacfwd(model.residuals)(z, t, y, sigma)


@functools.partial(jax.jit, static_argnums=0)
def predict(model: FitModel, z, t):
    return model.predict(z, t)


class IdentificationProblem:
    """The residual function of a fit: ``z (k,) -> r (n,)`` (normalised by the noise).

    Builds the :class:`ParametricRun` once (time steps stable over the bounds, the run
    long enough to cover the observation), and the noise level.
    """

    def __init__(
        self,
        scene: str,
        params,
        fit: Sequence[FitParameter],
        observation: Observation,
        loss: AbstractLoss | None = None,
        checkpoint: AbstractCheckpoint | None = None,
    ):
        ds = scenes.get(scene)
        fit = tuple(fit)
        names = scenes.check_names(ds, [f.name for f in fit])
        coords = tuple(_coordinate(f, params) for f in fit)
        base = scenes.set_values(params, {c.name: c.v0 for c in coords})
        base = dataclasses.replace(base, t_end=float(observation.t[-1])) if hasattr(base, "t_end") else base
        base = scenes.stable_steps(ds, base, {c.name: (c.lower, c.upper) for c in coords})
        self.scene, self.names, self.coords = scene, names, coords
        self.observation, self.loss = observation, loss or LeastSquares()
        self.run = ParametricRun(scene, base, names, checkpoint=checkpoint or Chunked())
        # only the names are used: rows of (1, 2, 2) fit any scene's indexing (1-D and 2-D probes)
        available = ds.scene.monitors({k: np.zeros((1, 2, 2)) for k in _record_names()})
        if observation.series not in available:
            raise ValueError(f"series must be one of {', '.join(available)} (got {observation.series!r})")
        noise = observation.noise if observation.noise is not None else estimate_noise(observation.y)
        scale = float(np.max(np.abs(observation.y))) or 1.0
        self.noise = max(noise, 1e-12 * scale)
        self.noise_estimated = observation.noise is None
        self.z_lower = np.array([c.z_of(c.lower) for c in coords])
        self.z_upper = np.array([c.z_of(c.upper) for c in coords])
        self.model = FitModel(self.run, coords, observation.series, self.loss)
        dtype = self.run.initial_values()[names[0]].dtype
        self._data = tuple(jnp.asarray(a, dtype) for a in (observation.t, observation.y, self.noise))

    @property
    def k(self) -> int:
        return len(self.coords)

    def values(self, z) -> dict[str, Array]:
        """Parameter values ``{name: v}`` at coordinates ``z`` (k,)."""
        return self.model.values(z)

    def predict(self, z) -> Array:
        """The simulated series at the observed times (n,) (compiled)."""
        return predict(self.model, jnp.asarray(z), self._data[0])

    def residuals(self, z) -> Array:
        """``(y_pred - y_obs) / sigma`` (n,) (traceable)."""
        return self.model.residuals(z, *self._data)

    def residuals_and_jacobian(self, z):
        """``(r, dr/dz)`` at ``z`` (compiled once per fit structure)."""
        return residuals_and_jacobian(self.model, jnp.asarray(z), *self._data)

    def objective(self, z) -> Array:
        """The loss at ``z`` (traceable)."""
        return self.loss(self.residuals(z))

    def project(self, z: np.ndarray) -> np.ndarray:
        return np.clip(z, self.z_lower, self.z_upper)


def _record_names() -> tuple[str, ...]:
    from ..coupling.system import StepRecord

    return tuple(f.name for f in dataclasses.fields(StepRecord))


def identify(
    scene: str,
    params,
    fit: Sequence[FitParameter],
    observation: Observation,
    *,
    method: AbstractMethod | None = None,
    loss: AbstractLoss | None = None,
    checkpoint: AbstractCheckpoint | None = None,
    callback=None,
    starts: int = 1,
    devices=None,
) -> IdentificationResult:
    """Fit ``fit`` of scene ``scene`` (other parameters from ``params``) to ``observation``.

    ``method``: :class:`GaussNewton` (default), :class:`LBFGS` or :class:`Adam`; ``loss``:
    :class:`LeastSquares` (default) or :class:`Huber`; ``checkpoint``: default
    :class:`NoCheckpoint` for Gauss-Newton (forward mode keeps no tape), :class:`Chunked`
    for the reverse-mode methods. ``callback(iterate)`` is called with
    each accepted :class:`Iterate`. Raises ``ValueError`` for bad names, bounds or data.

    ``starts``: the number of starting points (Gauss-Newton only): the first guess and
    ``starts - 1`` points spread over the bounds (:func:`jaxfsi.diff.starts.start_points`),
    fitted as one batch (their evaluations vmapped, split over ``devices``: default every
    visible one). The result is the best fit (lowest loss), its ``starts`` field the
    spread of the others (:func:`jaxfsi.diff.starts.spread`); ``callback(start, iterate)``.
    """
    if not isinstance(starts, int) or isinstance(starts, bool) or starts < 1:
        raise ValueError(f"starts must be an integer >= 1 (got {starts!r})")
    method = method or GaussNewton()
    if starts > 1 and not isinstance(method, GaussNewton):
        raise ValueError(f"starts > 1 needs method GaussNewton (got {type(method).__name__}, starts = {starts})")
    if checkpoint is None:  # forward mode needs no tape; reverse mode gets checkpointed chunks
        checkpoint = NoCheckpoint() if isinstance(method, GaussNewton) else Chunked()
    problem = IdentificationProblem(scene, params, fit, observation, loss, checkpoint)
    if starts > 1:
        return _multi_start(problem, method, starts, devices, callback)
    if isinstance(method, GaussNewton):
        from .solvers import gauss_newton as solve
    elif isinstance(method, (LBFGS, Adam)):
        from .solvers import optax_descent as solve
    else:
        raise TypeError(f"unknown method {type(method).__name__}")
    z, history, info = solve(problem, method, callback)
    return _result(problem, method, z, history, info)


def _multi_start(problem: IdentificationProblem, method: GaussNewton, starts: int, devices, callback):
    """:func:`identify` with ``starts`` starting points fitted as one batch."""
    from .starts import gauss_newton_starts, spread, start_points

    z0 = start_points(problem.z_lower, problem.z_upper, starts)
    fits = gauss_newton_starts(problem, method, z0, devices, callback)
    results = [_result(problem, method, z, history, info) for z, history, info in fits]
    summary = spread(results)
    return dataclasses.replace(results[summary["best"]], starts=summary)


def _result(problem: IdentificationProblem, method, z, history: list[Iterate], info: dict) -> IdentificationResult:
    obs = problem.observation

    def prediction(key, at):  # from the solver's residuals where it kept them: no compile
        if info.get(key) is not None:
            return np.asarray(info[key]) * problem.noise + obs.y
        return np.asarray(problem.predict(at))

    y_fit, y_0 = prediction("residuals", z), prediction("residuals0", np.zeros(problem.k))
    r = (y_fit - problem.observation.y) / problem.noise
    n, k = r.size, problem.k
    values = {c.name: float(c.value(z[i])) for i, c in enumerate(problem.coords)}
    rel_std = None
    if info.get("jacobian") is not None:
        J = np.asarray(info["jacobian"])
        s2 = float(np.sum(r**2) / max(n - k, 1))
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            # z = log(v/v0): dz = dv/v; linear: dz = dv/|v0|
            rel_std = {
                c.name: float(math.sqrt(max(cov[i, i], 0.0)) * (1.0 if c.log else abs(c.v0) / abs(values[c.name])))
                for i, c in enumerate(problem.coords)
            }
        except np.linalg.LinAlgError:
            rel_std = None
    return IdentificationResult(
        scene=problem.scene,
        names=problem.names,
        method=type(method).__name__,
        loss=type(problem.loss).__name__,
        initial={c.name: c.v0 for c in problem.coords},
        bounds={c.name: (c.lower, c.upper) for c in problem.coords},
        log={c.name: c.log for c in problem.coords},
        values=values,
        relative_std=rel_std,
        misfit=float(problem.loss(jnp.asarray(r))),
        rms_residual=float(np.sqrt(np.mean((y_fit - problem.observation.y) ** 2))),
        reduced_chi2=float(np.sum(r**2) / max(n - k, 1)),
        noise=problem.noise,
        noise_estimated=problem.noise_estimated,
        iterations=len(history) - 1,
        evaluations=int(info.get("evaluations", 0)),
        converged=bool(info.get("converged", False)),
        message=str(info.get("message", "")),
        history=history,
        series=problem.observation.series,
        t=problem.observation.t,
        observed=problem.observation.y,
        predicted=y_fit,
        predicted_initial=y_0,
        dt_f=float(problem.run.scheme.dt_f),
        dt_s=float(problem.run.scheme.dt_s),
        steps=int(problem.run.steps),
    )
