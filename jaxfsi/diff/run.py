"""A scene's run as a pure function of some of its physical parameters.

    run = ParametricRun("shock-1d", params, ["solid.E", "fluid.c0", "load.p0"])
    v = run.initial_values()                        # {"solid.E": 6.75e10, ...}
    J = lambda v: jnp.mean(run.series(v)["interface_displacement"])
    g = jax.grad(J)(v)                              # reverse mode, checkpointed chunks
    _, dJ = jax.jvp(J, (v,), (tangent,))            # forward mode

What is held fixed (structure, chosen on the host from ``params``): the scheme type, the
step ratio ``m``, the time steps ``dt_f, dt_s`` and the number of steps, the resolution, the
neighbour lists (a fixed 1-D stencil), every typed option. Gradients are therefore those of
the discrete run at fixed steps; docs/gradients.md lists the piecewise-smooth pieces
(limiters, compact kernel support, the wall weight's ``max(0, .)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax.numpy as jnp
from jax import Array

from ..coupling.schemes.base import AbstractScheme
from ..coupling.system import StepRecord
from . import scenes
from .checkpoint import AbstractCheckpoint, Chunked
from .rollout import record_dict, rollout


@dataclasses.dataclass(frozen=True)
class ParametricRun:
    """Scene ``scene`` with parameters ``params``, differentiable in ``names``.

    ``steps`` defaults to the scene's number of steps for ``params.t_end``. ``checkpoint``
    (default :class:`Chunked`) sets the reverse-mode memory. Values are passed as a dict
    ``{name: scalar}`` (a pytree: ``jax.grad`` returns a dict of the same names).
    """

    scene: str
    params: object
    names: tuple[str, ...]
    steps: int | None = None
    checkpoint: AbstractCheckpoint = dataclasses.field(default_factory=Chunked)

    def __post_init__(self):
        ds = scenes.get(self.scene)
        object.__setattr__(self, "names", scenes.check_names(ds, self.names))
        ds.validate(self.params)
        if self.steps is not None and (not isinstance(self.steps, int) or self.steps < 1):
            raise ValueError(f"steps must be an integer >= 1 (got {self.steps!r})")
        if self.steps is None:
            object.__setattr__(self, "steps", ds.scene.steps(self.params, self.scheme))

    @property
    def diff_scene(self) -> scenes.DiffScene:
        return scenes.get(self.scene)

    @property
    def scheme(self) -> AbstractScheme:
        """The coupling scheme, its time steps those of ``params`` (constants)."""
        return self.diff_scene.scheme(self.params)

    def initial_values(self) -> dict[str, Array]:
        """``{name: value}`` of ``params`` as float arrays of the run's precision."""
        dtype = jnp.float64 if self.diff_scene.scene.precision(self.params) == "float64" else jnp.float32
        return {n: jnp.asarray(scenes.get_value(self.params, n), dtype) for n in self.names}

    def _check(self, values: Mapping[str, Array]) -> None:
        if set(values) != set(self.names):
            raise ValueError(f"values must give exactly {', '.join(self.names)} (got {', '.join(values) or 'none'})")

    def records(self, values: Mapping[str, Array]) -> StepRecord:
        """The step records (``steps + 1`` rows, initial first) at parameter ``values``."""
        self._check(values)
        ds = self.diff_scene
        model, fluid0, solid0 = ds.assemble(scenes.set_values(self.params, values))
        _, rec = rollout(model, self.scheme, fluid0, solid0, self.steps, self.checkpoint)
        return rec

    def series(self, values: Mapping[str, Array]) -> dict[str, Array]:
        """The monitored series (the run file's ``/series/`` group, with ``t``), each
        ``(steps + 1,)``, at parameter ``values``. Only these leave the time loop."""
        self._check(values)
        model, fluid0, solid0 = self.diff_scene.assemble(scenes.set_values(self.params, values))
        _, out = rollout(model, self.scheme, fluid0, solid0, self.steps, self.checkpoint, self._observe)
        return out

    def _observe(self, rec: StepRecord) -> dict[str, Array]:
        """One step's monitored values: the scene's ``monitors`` on a one-row record."""
        one = {k: v[None] for k, v in record_dict(rec).items()}
        return {"t": rec.t, **{k: v[0] for k, v in self.diff_scene.scene.monitors(one).items()}}
