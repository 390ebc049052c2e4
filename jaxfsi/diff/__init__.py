"""Differentiable runs and parameter identification.

- :class:`ParametricRun`: a scene's run as a pure function of some of its physical
  parameters (``jax.grad``, ``jax.jvp``, ``jax.jit``); :func:`rollout` the same for a built
  model; :class:`Chunked` / :class:`NoCheckpoint` the reverse-mode memory options.
- :func:`identify`: fit parameters to an observed series (:class:`FitParameter`,
  :class:`Observation`), with :class:`GaussNewton` (default), :class:`LBFGS` or
  :class:`Adam`, and a :class:`LeastSquares` or :class:`Huber` loss; returns an
  :class:`IdentificationResult`. :func:`read_observation` reads a run file's series.

docs/gradients.md: what is differentiated, what is held fixed, accuracy and cost.
"""

from .checkpoint import AbstractCheckpoint, Chunked, NoCheckpoint
from .data import read_observation, read_params
from .identify import FitParameter, IdentificationProblem, Observation, identify
from .losses import Huber, LeastSquares, estimate_noise
from .methods import LBFGS, Adam, GaussNewton
from .result import IdentificationResult, Iterate
from .rollout import record_dict, rollout
from .run import ParametricRun
from .scenes import DIFF_SCENES

__all__ = [
    "DIFF_SCENES",
    "LBFGS",
    "AbstractCheckpoint",
    "Adam",
    "Chunked",
    "FitParameter",
    "GaussNewton",
    "Huber",
    "IdentificationProblem",
    "IdentificationResult",
    "Iterate",
    "LeastSquares",
    "NoCheckpoint",
    "Observation",
    "ParametricRun",
    "estimate_noise",
    "identify",
    "read_observation",
    "read_params",
    "record_dict",
    "rollout",
]
