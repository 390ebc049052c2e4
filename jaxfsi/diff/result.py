"""The outcome of an identification: fitted values, history, misfit; JSON and figures."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class Iterate:
    """One accepted iterate: ``loss`` (dimensionless, :mod:`jaxfsi.diff.losses`) at
    ``values``; ``step`` the largest change of a fitted coordinate from the previous iterate
    (log units for log fits); ``evaluations`` the run evaluations so far."""

    iteration: int
    loss: float
    values: dict[str, float]
    step: float
    evaluations: int


@dataclasses.dataclass(frozen=True)
class IdentificationResult:
    """Fitted ``values`` (the parameters' own units) from the ``initial`` guess within
    ``bounds``; ``relative_std``: one-standard-deviation relative uncertainty from the
    Gauss-Newton Hessian scaled by the reduced chi^2 (None for the other methods).

    ``misfit``: final loss; ``rms_residual``: RMS of ``predicted - observed`` (units of the
    series); ``reduced_chi2``: ``sum r^2 / (n - k)`` (about 1 when the fit reaches the noise);
    ``noise``: the sigma that normalised the residuals. Series ``t``, ``observed``,
    ``predicted`` (final) and ``predicted_initial`` (first guess), all (n,).
    """

    scene: str
    names: tuple[str, ...]
    method: str
    loss: str
    initial: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    log: dict[str, bool]
    values: dict[str, float]
    relative_std: dict[str, float] | None
    misfit: float
    rms_residual: float
    reduced_chi2: float
    noise: float
    noise_estimated: bool
    iterations: int
    evaluations: int
    converged: bool
    message: str
    history: list[Iterate]
    series: str
    t: np.ndarray
    observed: np.ndarray
    predicted: np.ndarray
    predicted_initial: np.ndarray
    dt_f: float
    dt_s: float
    steps: int
    #: several starts (``identify(..., starts=K)``): the outcome of each, the best's index and
    #: the spread of the fitted values (:func:`jaxfsi.diff.starts.spread`); None for one start
    starts: dict | None = None

    def to_json(self) -> dict:
        """Everything but the series, as plain JSON types."""
        return {
            "scene": self.scene,
            "series": self.series,
            "method": self.method,
            "loss": self.loss,
            "parameters": {
                n: {
                    "initial": self.initial[n],
                    "fitted": self.values[n],
                    "lower": self.bounds[n][0],
                    "upper": self.bounds[n][1],
                    "log": self.log[n],
                    "relative_std": None if self.relative_std is None else self.relative_std[n],
                }
                for n in self.names
            },
            "misfit": self.misfit,
            "rms_residual": self.rms_residual,
            "reduced_chi2": self.reduced_chi2,
            "noise": self.noise,
            "noise_estimated": self.noise_estimated,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "converged": self.converged,
            "message": self.message,
            "samples": int(self.t.size),
            "run": {"dt_f": self.dt_f, "dt_s": self.dt_s, "steps": self.steps},
            "history": [dataclasses.asdict(h) for h in self.history],
            **({} if self.starts is None else {"starts": self.starts}),
        }

    def save(self, out: str | Path, plots: bool = True) -> list[Path]:
        """Write ``identify.json`` (and ``fit.png``, ``misfit.png``) into ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "identify.json"]
        paths[0].write_text(json.dumps(_plain(self.to_json()), indent=2))
        if plots:
            from .report import plot_fit, plot_misfit

            paths.append(plot_fit(self, out / "fit.png"))
            paths.append(plot_misfit(self, out / "misfit.png"))
        return paths


def _plain(obj):
    """NaN -> None so the file is strict JSON."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj
