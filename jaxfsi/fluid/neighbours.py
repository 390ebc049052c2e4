"""Neighbour lists in the slot-major layout ``(S, N)``: slot ``s`` of particle ``i`` holds a
neighbour index ``idx[s, i]`` and a validity flag ``mask[s, i]``.

The pair passes loop over the slots, gathering each field from its own array (the layout
the performance notes measured fastest on CPU). In 1-D the particles keep their order, so a
fixed index stencil is exact as long as the support stays within the stencil.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import Array


class Neighbours(eqx.Module):
    idx: Array  # (S, N) int32 neighbour index (a valid index even where masked)
    mask: Array  # (S, N) bool

    @property
    def slots(self) -> int:
        return self.idx.shape[0]


def stencil_1d(n: int, half_width: int) -> Neighbours:
    """Fixed 1-D stencil ``j = i +- 1 .. i +- half_width`` (masked outside ``[0, n)``)."""
    offsets = np.concatenate([np.arange(-half_width, 0), np.arange(1, half_width + 1)])
    i = np.arange(n)
    j = i[None, :] + offsets[:, None]
    mask = (j >= 0) & (j < n)
    return Neighbours(idx=jnp.asarray(np.clip(j, 0, n - 1), dtype=jnp.int32), mask=jnp.asarray(mask))


def stencil_half_width(h_over_dx: float, support: float = 2.0, margin: int = 1) -> int:
    """Slots on each side needed to cover the support ``support * h`` on a lattice, plus a
    margin for compression."""
    return int(math.ceil(support * h_over_dx)) + margin
