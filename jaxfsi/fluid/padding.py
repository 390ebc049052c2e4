"""Inert padding of the per-particle axis of the pair passes (docs/performance.md §1).

XLA's CPU backend splits a large element-wise loop into equal parts, one per thread; when
the particle count ``N`` is not a multiple of the number of parts, every element carries
a bounds check, LLVM does not vectorise the loop and the 2-D pair passes run 3-4x slower
(measured at N = 29,403 against 29,402 on 2 cores). The pair passes therefore run on a
*padded* particle axis of ``N_p = padded_size(N, pad_multiple)`` entries.

This module owns the padding; nothing outside the step sees it:

- the neighbour lists are built for the ``N`` real particles and carry ``N_p`` columns
  (:func:`pad_neighbours`, applied by :func:`jaxfsi.fluid.verlet.build` when
  ``SearchConfig.pad_multiple > 1``): a padding column lists only itself, masked, and no
  real particle lists a padding entry;
- a step pads the state on entry (:func:`pad_state`: zero mass, zero volume, zero
  velocity, at the origin) and trims it on exit (:func:`trim_state`), so every reduction,
  monitor and output sees the ``N`` real particles only.

A padding entry is inert twice over: its list is empty and every pair and wall term is
weighted by the neighbour's volume, which is zero. Its own values stay finite, so that no
NaN reaches a cotangent in reverse mode: ``FluidState.rho`` is 0 for a zero volume, the
pair passes give it the reference density (:func:`jaxfsi.fluid.rates.particle_fields`) and
:func:`~jaxfsi.fluid.rates.advance` keeps its velocity at 0. Its rates are dropped.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from .neighbours import Neighbours
from .state import FluidState

#: default multiple of the padded particle axis of the 2-D fluid scenes. Any multiple of the
#: CPU's thread count removes the cliff; 128 covers power-of-two thread counts up to 128 and
#: is the usual block multiple on a GPU (costs at most 127 inert entries, 1.3 % at 10k).
PAD_MULTIPLE = 128


def padded_size(n: int, multiple: int) -> int:
    """Smallest multiple of ``multiple`` (>= 1) that is >= ``n``."""
    if multiple < 1:
        raise ValueError(f"pad_multiple must be >= 1 (got {multiple})")
    return -(-n // multiple) * multiple


def pad_neighbours(nbr: Neighbours, width: int) -> Neighbours:
    """Lists ``(S, N)`` extended to ``(S, width)``: padding column ``i`` holds ``i``, masked."""
    s, n = nbr.idx.shape
    if width == n:
        return nbr
    if width < n:
        raise ValueError(f"cannot pad {n} list columns to {width}")
    own = jnp.broadcast_to(jnp.arange(n, width, dtype=nbr.idx.dtype)[None, :], (s, width - n))
    return Neighbours(
        idx=jnp.concatenate([nbr.idx, own], axis=1),
        mask=jnp.concatenate([nbr.mask, jnp.zeros((s, width - n), bool)], axis=1),
    )


def _pad_rows(a: Array, width: int) -> Array:
    return jnp.pad(a, [(0, width - a.shape[0])] + [(0, 0)] * (a.ndim - 1))


def pad_state(state: FluidState, width: int) -> FluidState:
    """``state`` with ``width - N`` inert entries appended (zero position, velocity, volume
    and mass); the pressure facets ``wall_x`` are not particles and stay as they are."""
    n = state.x.shape[0]
    if width == n:
        return state
    if width < n:
        raise ValueError(f"cannot pad {n} particles to {width}")
    return FluidState(
        x=_pad_rows(state.x, width),
        v=_pad_rows(state.v, width),
        omega=_pad_rows(state.omega, width),
        mass=_pad_rows(state.mass, width),
        wall_x=state.wall_x,
    )


def trim_state(state: FluidState, n: int) -> FluidState:
    """The first ``n`` (real) particles of a padded state."""
    if state.x.shape[0] == n:
        return state
    return FluidState(x=state.x[:n], v=state.v[:n], omega=state.omega[:n], mass=state.mass[:n], wall_x=state.wall_x)


def width(nbr: Neighbours) -> int:
    """Length of the (padded) particle axis the lists ``nbr`` were built for."""
    return nbr.idx.shape[1]
