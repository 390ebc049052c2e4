"""Many coupled runs of one structure as one compiled program, through the one host loop.

:func:`stack` checks that the members' pytrees (model, scheme, initial states) have one
structure: the same tree definition (so the same static fields: ``m``, capacities, element
and kernel types), array leaves of the same shapes and dtypes (the same counts), and equal
Python scalars; it stacks the array leaves along a new leading batch axis (B, ...).

:class:`BatchedProgram` is a :class:`~jaxfsi.hostloop.ChunkProgram` that runs the
:mod:`jaxfsi.simulate` programs (``_coupled_start``, ``_coupled_chunk``,
``_coupled_rebuilt``) under ``jax.vmap``, the batch axis sharded over a device mesh
(:mod:`jaxfsi.sweep.devices`). :func:`jaxfsi.hostloop.run_chunks` runs it as it runs one
member, and the host rules stay those of each member's
:class:`~jaxfsi.simulate.CoupledProgram`:

- records flatten to rows first: ``t`` (rows,) (one time axis), every other field
  (rows, B, ...);
- a NaN or blow-up of any member stops the batch; the error names the member;
- a list overflow in any member grows the capacities of all (they are static, shared) and
  re-runs the chunk for all.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..coupling.system import CoupledState
from ..fluid import verlet
from ..hostloop import ChunkProgram, Failure
from ..simulate import (
    CoupledProgram,
    _coupled_chunk,
    _coupled_rebuilt,
    _coupled_start,
    energy_scale,
    records_to_numpy,
)
from .devices import padded_size, shard


class StructureMismatch(ValueError):
    """Member ``member`` does not have member 0's structure (``detail`` says where)."""

    def __init__(self, member: int, detail: str):
        super().__init__(f"member {member} differs from member 0 in its structure: {detail}")
        self.member, self.detail = member, detail


def _is_array(x) -> bool:
    return isinstance(x, jax.Array | np.ndarray)


def _columns(trees: Sequence):
    """Member 0's tree definition and, per leaf, the members' values, after the checks of
    :func:`stack`."""
    first, treedef = jax.tree_util.tree_flatten_with_path(trees[0])
    paths = [jax.tree_util.keystr(p) for p, _ in first]
    columns = [[leaf] for _, leaf in first]
    for i, tree in enumerate(trees[1:], 1):
        leaves, other = jax.tree.flatten(tree)
        if other != treedef:
            raise StructureMismatch(i, "its tree definition (static fields or types) differs")
        for col, leaf, path in zip(columns, leaves, paths, strict=True):
            ref = col[0]
            if _is_array(ref) != _is_array(leaf):
                raise StructureMismatch(i, f"{path} is an array in one member only")
            if _is_array(ref) and (np.shape(ref) != np.shape(leaf) or ref.dtype != leaf.dtype):
                raise StructureMismatch(
                    i, f"{path} is {leaf.dtype}{list(np.shape(leaf))}, member 0's {ref.dtype}{list(np.shape(ref))}"
                )
            col.append(leaf)
    return treedef, columns


def check_structure(trees: Sequence) -> None:
    """:class:`StructureMismatch` unless every member's pytree has member 0's structure: the
    same tree definition (static fields included), array leaves of the same shapes and
    dtypes. (Python scalars may differ: :func:`stack` then stacks them.)"""
    _columns(trees)


def stack(trees: Sequence):
    """The members' pytrees as one, array leaves stacked along a new leading axis (B, ...)
    after :func:`check_structure`. A Python scalar equal in every member stays a scalar (a
    traced constant, as in a single run); one that differs is stacked too."""
    treedef, columns = _columns(trees)
    out = []
    for col in columns:
        if _is_array(col[0]):
            out.append(jnp.stack(col))
        elif all(c == col[0] for c in col):
            out.append(col[0])
        else:
            out.append(jnp.stack([jnp.asarray(c) for c in col]))
    return jax.tree.unflatten(treedef, out)


def _vmap(f, *args):
    """``jax.vmap(f)(*args)`` over the leading axis of every leaf with one; 0-d leaves (the
    unbatched scalars: shared step sizes, the number of steps) are broadcast."""
    leaves, treedef = jax.tree.flatten(args)
    axes = tuple(None if jnp.ndim(x) == 0 else 0 for x in leaves)
    return jax.vmap(lambda *xs: f(*jax.tree.unflatten(treedef, xs)), in_axes=axes)(*leaves)


@jax.jit
def _batched_start(model, scheme, fluid0, solid0):
    return _vmap(_coupled_start, model, scheme, fluid0, solid0)


@functools.partial(jax.jit, static_argnames="length")
def _batched_chunk(model, scheme, aux, state, n, length: int):
    return _vmap(lambda *a: _coupled_chunk(*a, length=length), model, scheme, aux, state, n)


@jax.jit
def _batched_rebuilt(model, scheme, state):
    return _vmap(_coupled_rebuilt, model, scheme, state)


@jax.jit
def _batched_cleared(state):
    return eqx.tree_at(lambda s: s.lists, state, jax.vmap(verlet.clear_flags)(state.lists))


class BatchedState(eqx.Module):
    """The members' coupled states stacked (B, ...); ``t`` the shared time (s), as the host
    loop reads it."""

    members: CoupledState

    @property
    def t(self):
        return self.members.t[0]


#: how the members' list flags combine: any overflow, the largest counts
_ANY = ("overflow", "incomplete")
_MAX = (
    "outside",
    "max_count",
    "max_cell_count",
    "max_facet_count",
    "max_facet_cell_count",
    "max_rows",
    "builds",
)


class BatchedProgram(ChunkProgram):
    """``members`` (each a :class:`~jaxfsi.simulate.CoupledProgram` of one structure) as one
    vmapped program, the batch padded to ``pad_to`` members (default: its own size), rounded
    up to a multiple of the mesh's devices, with copies of the last member (never reported),
    and sharded over the mesh. ``labels[i]`` names member ``i`` in errors (default
    ``"member i"``; a sweep gives e.g. ``"member 2 (solid.E = 3e+10)"``)."""

    def __init__(
        self,
        members: Sequence[CoupledProgram],
        mesh,
        labels: Sequence[str] | None = None,
        pad_to: int | None = None,
    ):
        self.members = list(members)
        self.labels = list(labels) if labels is not None else [f"member {i}" for i in range(len(self.members))]
        b = len(self.members)
        size = padded_size(max(b, pad_to or b), mesh)
        fill = self.members + [self.members[-1]] * (size - b)
        trees = [(p.model, p.scheme, p.fluid0, p.solid0) for p in fill]
        self.model, self.scheme, self.fluid0, self.solid0 = shard(stack(trees), mesh)
        self.mesh, self.padded = mesh, len(fill)
        self.aux = None

    @property
    def size(self) -> int:
        return len(self.members)

    def _rows_first(self, flat: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """(B_padded, rows, ...) -> (rows, B, ...), the padding dropped; ``t`` (rows,)."""
        out = {k: np.moveaxis(v, 0, 1)[:, : self.size] for k, v in flat.items() if k != "t"}
        return {"t": flat["t"][0], **out}

    def _member(self, recs: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
        return {k: (v if k == "t" else v[:, i]) for k, v in recs.items()}

    def start(self):
        self.aux, state, rec = _batched_start(self.model, self.scheme, self.fluid0, self.solid0)
        flat = records_to_numpy(jax.device_get(rec))
        rec0 = self._rows_first({k: v[:, None] for k, v in flat.items()})
        for i, m in enumerate(self.members):
            m.scale = energy_scale(self._member(rec0, i))
        return BatchedState(state), rec0

    def chunk(self, state: BatchedState, n, length):
        new, rec = _batched_chunk(self.model, self.scheme, self.aux, state.members, jnp.int32(n), length=length)
        return BatchedState(new), rec

    def flatten(self, records):
        return self._rows_first(records_to_numpy(jax.device_get(records)))

    def first_failure(self, recs):
        worst = None
        for i, m in enumerate(self.members):
            f = m.first_failure(self._member(recs, i))
            if f is not None and (worst is None or f.row < worst.row):
                worst = Failure(f.row, f.kind, f"{f.where} of {self.labels[i]}")
        return worst

    def accepted(self, recs):
        for i, m in enumerate(self.members):
            m.accepted(self._member(recs, i))

    def lists(self, state: BatchedState):
        lists = state.members.lists
        if lists is None:
            return None
        flags = jax.device_get({k: getattr(lists, k) for k in (*_ANY, *_MAX)})
        combined = {k: np.any(flags[k]) for k in _ANY} | {k: np.max(flags[k]) for k in _MAX}
        return dataclasses.replace(lists, pairs=None, facets=None, x_ref=None, facet_ref=None, **combined)

    def cleared(self, state: BatchedState):
        return state if state.members.lists is None else BatchedState(_batched_cleared(state.members))

    def regrow(self, state: BatchedState, lists):
        self.scheme = self.scheme.grown(lists)
        return BatchedState(_batched_rebuilt(self.model, self.scheme, state.members))
