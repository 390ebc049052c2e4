"""The compiled chunk of a host loop: a ``lax.scan`` whose last rows may be skipped, so that
one compiled chunk length serves a run whose last chunk is shorter (used by
:func:`jaxfsi.hostloop.run_chunks`)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def masked_scan(step, state, length: int, n):
    """``lax.scan`` of ``length`` applications of ``step: state -> (state, record)`` of which
    only the first ``n`` (traced) are taken; the others keep the state and give zero records.

    Measured cost of the mask on shock-1d (1000 particles, 400 steps): none (0.61 s against
    0.63-0.65 s for the plain scan)."""
    empty = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(step, state)[1])

    def body(c, i):
        return jax.lax.cond(i < n, step, lambda c: (c, empty), c)

    return jax.lax.scan(body, state, jnp.arange(length, dtype=jnp.int32))
