"""Checkpoints in ``run.h5``: the full state of a run (every array leaf of its pytree) and the
host loop's own values, so that ``jaxfsi run SCENE --resume DIR`` continues it.

Layout (inside the run file of :mod:`jaxfsi.io.hdf5`)::

    /checkpoint/       attrs: layout (:data:`LAYOUT`), current ("0" or "1": the complete slot)
    /checkpoint/0/     one dataset per state leaf, named by its tree path (``fluid.x``,
                       ``lists.pairs.idx``, ``solid.u``, ...); attrs: layout, scene, leaves
                       (their names, shapes, dtypes) and meta (JSON: steps done, t (s), the
                       program's host values, the run file's row counts at that moment, the
                       parameters as given and the steps per chunk)
    /checkpoint/1/     the other slot

A checkpoint is written into the slot that ``current`` does not name (in place where its
datasets keep their shapes), flushed, and only then does ``current`` move to it (flushed
again): a process killed while writing leaves the previous checkpoint complete and named.

Only values come from the file. The structure (the pytree's classes, static fields, which
leaves exist) comes from the code: :func:`restored` puts the saved leaves into the treedef
of a freshly built initial state, leaf by leaf, checking each one's shape and dtype.
"""

from __future__ import annotations

import dataclasses
import json

import h5py
import jax
import jax.numpy as jnp
import numpy as np

#: version of the checkpoint layout (bump when the saved leaves or their meaning change).
#: 2: a moving interface's saved lists and stage cache are those of the coming step
#: (refreshed at the end of the step before), no longer those of the step just taken;
#: 3: the stage cache's wall relation keeps the wall rows' near-wall correction (``c``)
LAYOUT = 3
GROUP = "checkpoint"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here (one line: the CLI prints it and exits 2)."""


@dataclasses.dataclass(frozen=True)
class Saved:
    """A checkpoint as read: ``leaves`` (tree path -> array), ``steps`` done, ``t`` (s),
    ``host`` (the program's host values), ``rows`` (dataset path -> rows at the time) and
    ``run`` (what the runner needs to go on: the parameters as given, steps per chunk)."""

    leaves: dict[str, np.ndarray]
    steps: int
    t: float
    host: dict
    rows: dict[str, int]
    run: dict


def leaf_name(path) -> str:
    """A leaf's tree path as a dataset name: ``fluid.x``, ``lists.pairs.idx``."""
    name = jax.tree_util.keystr(path).lstrip(".")
    return name.replace("/", "|")


def state_leaves(state) -> dict[str, np.ndarray]:
    """Every array leaf of ``state`` on the host, by tree path (a ``None`` field has none)."""
    flat, _ = jax.tree_util.tree_flatten_with_path(state)
    host = jax.device_get([leaf for _, leaf in flat])
    return {leaf_name(path): np.asarray(v) for (path, _), v in zip(flat, host)}


def restored(template, leaves: dict[str, np.ndarray]):
    """``template`` (a freshly built state of the same structure) with every leaf replaced by
    the saved one of the same tree path. A leaf missing from the file, one left over, or one
    of another shape or dtype is a :class:`CheckpointError` naming it."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(template)
    names = [leaf_name(p) for p, _ in flat]
    missing = [n for n in names if n not in leaves]
    extra = sorted(set(leaves) - set(names))
    if missing or extra:
        what = f"lacks {missing[0]}" if missing else f"has {extra[0]}, unknown to this version"
        raise CheckpointError(f"the checkpoint does not fit this build of the scene: it {what}")
    out = []
    for name, (_, leaf) in zip(names, flat):
        saved = leaves[name]
        dtype = leaf.dtype if hasattr(leaf, "dtype") else np.asarray(leaf).dtype
        if saved.shape != np.shape(leaf) or saved.dtype != dtype:
            raise CheckpointError(
                f"the checkpoint does not fit this build of the scene: {name} is {saved.dtype}{list(saved.shape)} "
                f"in the file, {dtype}{list(np.shape(leaf))} here"
            )
        out.append(_like(leaf, saved))
    return jax.tree_util.tree_unflatten(treedef, out)


def _like(leaf, saved: np.ndarray):
    """``saved`` as the kind of value ``leaf`` is: a device array (weakly typed where the
    leaf is, e.g. a step count: the compiled programs take it as they did), a NumPy array,
    a scalar."""
    if isinstance(leaf, jax.Array):
        if leaf.weak_type and saved.ndim == 0:
            return jax.lax.full_like(leaf, saved.item())
        return jnp.asarray(saved, dtype=leaf.dtype)
    if isinstance(leaf, np.ndarray):
        return saved.astype(leaf.dtype)
    return type(leaf)(saved.item())


def _signature(leaves: dict[str, np.ndarray]) -> str:
    """The names, shapes and dtypes of ``leaves``: a slot whose datasets have them is
    overwritten in place."""
    return json.dumps({k: [list(v.shape), v.dtype.str] for k, v in leaves.items()})


class Checkpoints:
    """The checkpoints of one run file open for writing, for one scene: :meth:`write` saves
    a state into the free slot, then names it. The slots' dataset handles stay open between
    checkpoints (a slot keeps its datasets while the leaves keep their shapes), so a
    checkpoint costs one write per leaf."""

    def __init__(self, file: h5py.File, scene: str):
        self.file, self.scene = file, scene
        self.top = file.require_group(GROUP)
        if self.top.attrs.get("layout") != LAYOUT:
            self.top.attrs["layout"] = LAYOUT
        self.handles: dict[str, dict[str, h5py.Dataset]] = {}

    def _slot(self, free: str, leaves: dict[str, np.ndarray]) -> dict[str, h5py.Dataset]:
        """The datasets of slot ``free``, made to fit ``leaves`` (recreated where they do not)."""
        signature = _signature(leaves)
        top = self.top
        if free in top and top[free].attrs.get("leaves") == signature:
            if free not in self.handles:
                self.handles[free] = {name: top[free][name] for name in leaves}
            return self.handles[free]
        if free in top:
            del top[free]
        slot = top.create_group(free)
        slot.attrs["layout"], slot.attrs["scene"] = LAYOUT, self.scene
        self.handles[free] = {
            name: slot.create_dataset(name, shape=v.shape, dtype=v.dtype) for name, v in leaves.items()
        }
        slot.attrs["leaves"] = signature
        return self.handles[free]

    def write(self, state, steps: int, host: dict, rows: dict[str, int], run: dict) -> None:
        """Save ``state`` after ``steps`` steps; ``host``, ``rows``, ``run``: JSON values kept
        with it (see :class:`Saved`). The slot is flushed before ``current`` names it."""
        free = "1" if self.top.attrs.get("current", "1") == "0" else "0"
        leaves = state_leaves(state)
        datasets = self._slot(free, leaves)
        for name, value in leaves.items():
            if value.size:
                datasets[name].write_direct(np.ascontiguousarray(value))
        meta = {"steps": int(steps), "t": float(np.asarray(state.t)), "host": host, "rows": rows, "run": run}
        self.top[free].attrs["meta"] = json.dumps(meta)
        self.file.flush()
        self.top.attrs["current"] = free
        self.file.flush()


def read(file: h5py.File, scene: str, where: str) -> Saved:
    """The complete checkpoint of an open run file; ``where`` names the file in messages.
    Another scene's run, another layout, or a damaged slot is a :class:`CheckpointError`."""
    ran = file.attrs.get("scene")
    ran = ran.decode() if isinstance(ran, bytes) else ran
    if ran != scene:
        raise CheckpointError(f"{where} is a run of {ran!r}, not of {scene!r}")
    if GROUP not in file or "current" not in file[GROUP].attrs:
        raise CheckpointError(f"{where} holds no checkpoint (run with checkpoint_every >= 1 to resume)")
    top = file[GROUP]
    layout = int(top.attrs.get("layout", -1))
    if layout != LAYOUT:
        raise CheckpointError(f"{where}: checkpoint layout {layout}, this version reads layout {LAYOUT}")
    try:
        slot = top[str(top.attrs["current"])]
        leaves = {k: np.asarray(v[()]) for k, v in slot.items()}
        if int(slot.attrs["layout"]) != LAYOUT or slot.attrs["scene"] != scene:
            raise CheckpointError(f"{where}: its checkpoint is of another scene or layout")
        meta = json.loads(slot.attrs["meta"])
        return Saved(
            leaves=leaves,
            steps=int(meta["steps"]),
            t=float(meta["t"]),
            host=meta["host"],
            rows={k: int(v) for k, v in meta["rows"].items()},
            run=meta["run"],
        )
    except CheckpointError:
        raise
    except Exception as err:  # h5py raises KeyError, OSError, RuntimeError on damaged objects
        detail = " ".join(str(err).split())
        raise CheckpointError(f"{where}: damaged checkpoint ({type(err).__name__}: {detail})") from None
