"""How a rollout's time loop is stored for reverse mode: typed options.

Reverse-mode differentiation of a ``lax.scan`` over ``n`` steps keeps every step's
residuals (the intermediate values its backward pass needs): memory ``O(n)``. Cutting the
loop into chunks of ``c`` steps, scanning over the chunks and wrapping each chunk in
``jax.checkpoint`` keeps only the ``n/c`` chunk-boundary states on the forward sweep; the
backward sweep re-runs one chunk at a time (with its residuals) before differentiating it.
Memory is ``O(n/c + c)``, smallest for ``c ~ sqrt(n)``, for one extra forward evaluation.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax


class AbstractCheckpoint(eqx.Module):
    """A way of running ``steps`` applications of ``step: carry -> (carry, output)``."""

    @abc.abstractmethod
    def scan(self, step: Callable[[Any], tuple[Any, Any]], carry, steps: int):
        """``(final carry, outputs stacked along a new leading axis of length steps)``."""


class NoCheckpoint(AbstractCheckpoint):
    """One plain ``lax.scan``: fastest forward, reverse-mode memory ``O(steps)``."""

    def scan(self, step, carry, steps: int):
        _check_steps(steps)
        return jax.lax.scan(lambda c, _: step(c), carry, None, length=steps)


class Chunked(AbstractCheckpoint):
    """Nested scans with ``jax.checkpoint`` on each inner chunk of ``chunk`` steps.

    ``chunk=None`` picks ``ceil(sqrt(steps))``. Reverse-mode memory ``O(steps/chunk + chunk)``
    states and step residuals; the cost is one more forward evaluation of the loop. A last,
    shorter chunk takes the remainder when ``chunk`` does not divide ``steps``.

    ``per_step=True`` (default) also checkpoints each step inside a chunk: the chunk's
    re-run keeps only its states, and each step is re-run with its residuals just before its
    backward pass. One more forward evaluation again, but the residuals of one step stay
    small and hot instead of being stacked for the whole chunk; for the 1-D coupled step on
    CPU this is faster overall (benchmarks/gradients.py).
    """

    chunk: int | None = eqx.field(static=True, default=None)
    per_step: bool = eqx.field(static=True, default=True)

    def __check_init__(self):
        if self.chunk is not None and (not isinstance(self.chunk, int) or self.chunk < 1):
            raise ValueError(f"chunk must be an integer >= 1 or None (got {self.chunk!r})")

    def chunk_for(self, steps: int) -> int:
        """The chunk length used for ``steps`` steps."""
        c = self.chunk if self.chunk is not None else math.ceil(math.sqrt(steps))
        return max(1, min(c, steps))

    def scan(self, step, carry, steps: int):
        _check_steps(steps)
        chunk = self.chunk_for(steps)
        outer, rest = divmod(steps, chunk)

        one = jax.checkpoint(step, prevent_cse=False) if self.per_step else step

        def run(length):
            def inner(c):
                return jax.lax.scan(lambda c, _: one(c), c, None, length=length)

            # inside a scan, CSE across iterations cannot undo the rematerialisation
            return jax.checkpoint(inner, prevent_cse=False)

        full = run(chunk)
        carry, ys = jax.lax.scan(lambda c, _: full(c), carry, None, length=outer)
        ys = jax.tree.map(lambda a: a.reshape((outer * chunk,) + a.shape[2:]), ys)
        if rest:
            carry, tail = run(rest)(carry)
            ys = jax.tree.map(lambda a, b: jax.numpy.concatenate([a, b], axis=0), ys, tail)
        return carry, ys


def _check_steps(steps: int) -> None:
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
