"""A coupled run as one pure, differentiable function: ``prepare``, ``init`` and the time
loop of a scheme, with the initial record first (like :func:`jaxfsi.simulate.simulate`,
which runs the same steps in host-checked chunks and is not differentiable)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from ..coupling.schemes.base import AbstractScheme
from ..coupling.system import CoupledModel, CoupledState, StepRecord
from .checkpoint import AbstractCheckpoint, Chunked


def rollout(
    model: CoupledModel,
    scheme: AbstractScheme,
    fluid0,
    solid0,
    steps: int,
    checkpoint: AbstractCheckpoint | None = None,
    observe: Callable[[StepRecord], Any] | None = None,
) -> tuple[CoupledState, Any]:
    """Run ``steps`` macro steps; returns the final state and ``observe(record)`` of every
    step stacked along a leading axis of ``steps + 1`` rows (the initial state first).
    ``observe`` defaults to the whole :class:`StepRecord`.

    Pure and traceable: ``jax.grad``, ``jax.jvp``, ``jax.vmap`` and ``jax.jit`` apply to
    any of ``model``, ``scheme`` (its step sizes) and the initial states. ``checkpoint``
    (default :class:`Chunked`, chunks of ``ceil(sqrt(steps))``) sets the reverse-mode memory.
    Observing only what the objective needs keeps the rest of the record out of the
    differentiated loop (measured: 40 % off a reverse-mode sweep in 1-D).
    """
    checkpoint = Chunked() if checkpoint is None else checkpoint
    observe = observe or (lambda rec: rec)
    aux = scheme.prepare(model)
    state = scheme.init(model, fluid0, solid0)
    out0 = observe(scheme.initial_record(model, state))

    def step(c):
        new, rec = scheme.step(model, aux, c)
        return new, observe(rec)

    final, outs = checkpoint.scan(step, state, steps)
    return final, jax.tree.map(lambda a, b: jnp.concatenate([a[None], b], axis=0), out0, outs)


def record_dict(records: StepRecord) -> dict[str, Array]:
    """The record fields by name (the layout of :attr:`jaxfsi.simulate.RunOutput.records`)."""
    return {f.name: getattr(records, f.name) for f in dataclasses.fields(records)}
