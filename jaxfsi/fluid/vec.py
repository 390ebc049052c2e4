"""Small-vector helpers over a trailing space axis of length ``d`` (1 or 2), unrolled.

XLA on CPU turns a reduction over a trailing axis of length 1 or 2 inside a fusion into a
slow loop (measured: 10x the cost of the whole pair pass in 1-D); summing the components
explicitly keeps everything element-wise. The short slot axis is summed the same way
(:func:`slot_sum`), and :func:`computed_once` keeps XLA from recomputing a shared
intermediate in each of its consumers.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array


def dot(a: Array, b: Array) -> Array:
    """``sum_k a[..., k] b[..., k]`` (broadcasting)."""
    d = max(a.shape[-1], b.shape[-1])
    out = a[..., 0] * b[..., 0]
    for k in range(1, d):
        out = out + a[..., k] * b[..., k]
    return out


def norm(a: Array) -> Array:
    """NaN-safe Euclidean norm over the last axis (zero, with a zero gradient, at 0)."""
    sq = dot(a, a)
    safe = jnp.where(sq > 0.0, sq, 1.0)
    return jnp.where(sq > 0.0, jnp.sqrt(safe), 0.0)


def matvec(m: Array, v: Array) -> Array:
    """``m[..., a, b] v[..., b]`` (broadcasting), shape ``(..., d)``."""
    return jnp.stack([dot(m[..., a, :], v) for a in range(m.shape[-2])], axis=-1)


def pairwise(a: Array, op) -> Array:
    """``a[0] op a[1] op ... op a[S-1]`` over the (short) leading axis of ``(S, ...)``, as a
    pairwise tree of element-wise ``op`` on halves: ``ceil(log2 S)`` levels, each one slice
    pair and one ``op`` (plus one carried row when a level is odd).

    XLA on CPU reduces a leading axis of length ~10-40 some 20x slower than element-wise
    sums of its rows (measured: 6 ms against 0.3 ms for (17, 42632) float32); the tree keeps
    the element-wise form (one loop fusion) with O(log S) operations in the program instead
    of the O(S) of a row-by-row sum (a smaller program compiles faster).
    """
    carry = None
    while a.shape[0] > 1:
        if a.shape[0] % 2:
            last = a[-1]
            carry = last if carry is None else op(carry, last)
            a = a[:-1]
        h = a.shape[0] // 2
        a = op(a[:h], a[h:])
    return a[0] if carry is None else op(a[0], carry)


def run_time_one(x: Array) -> Array:
    """A scalar that is exactly 1 at run time but unknown to the compiler, of ``x``'s dtype:
    ``a / a`` with ``a = 1 + |x.flat[0]|`` (``x``: an array the program computes, such as the
    particle positions; NaN if that entry is). No gradient flows through it. The divisor of
    :func:`computed_once` (a constant divisor would be folded away)."""
    a = 1.0 + jnp.abs(jnp.ravel(x)[0])
    return jax.lax.stop_gradient(a / a)


def computed_once(a, one):
    """``a`` itself, bitwise (``a / one`` with ``one`` exactly 1: :func:`run_time_one`),
    computed once and stored, not recomputed inside each of its consumers.

    XLA on CPU has no multi-output loop fusion: it fuses a cheap element-wise producer into
    every consumer, so a wall weight read by five slot sums is compiled, and evaluated, five
    times. A division is an operation XLA does not duplicate, so it ends a fusion whose
    stored result the consumers read. Measured on the facet relation and the stage's wall
    terms (``benchmarks/computed_once.py``): the plate's and the dam break's chunks and the
    plate's differentiated run compile in 0.83-0.85 of the time and step in 0.72-0.97 of it,
    results bitwise equal (docs/compilation.md).

    ``a``: an array or a pytree of arrays; ``one``: a scalar (1.0, a constant, computes
    nothing once)."""
    return jax.tree.map(lambda x: x / one, a)


def slot_sum(a: Array) -> Array:
    """``sum_s a[s]`` over the short leading slot axis of ``(S, N)`` (:func:`pairwise`)."""
    return pairwise(a, jnp.add)


def slot_any(mask: Array) -> Array:
    """``any_s mask[s]`` over the short leading slot axis of ``(S, N)`` (:func:`pairwise`)."""
    return pairwise(mask, jnp.logical_or)
