"""HDF5 run files: parameters as attributes, time series appended chunk by chunk (flushed,
so a file stays readable if a run stops early), energies, snapshots.

Layout::

    /                attrs: every parameter (dotted names), scene, scheme, m, dt_f, dt_s, precision
    /series/t        (n,) s, and one dataset per monitored quantity
    /energy/t        (n,) s, and fluid_kinetic, ..., total (J)
    /snapshots/t     (k,) s; /snapshots/<subdomain>/<field> (k, ...)
    /reference/...   exact solution on /series/t where the scene has one
    /checkpoint/...  the last complete state, for resuming (:mod:`jaxfsi.io.checkpoint`)
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np


def _attr(value):
    if isinstance(value, (bool, int, float, str, np.integer, np.floating)):
        return value
    return json.dumps(value)


class RunWriter:
    """Incremental writer. Use as a context manager; :meth:`append` and :meth:`snapshot` flush.
    ``mode="w"`` starts a new file; ``"r+"`` goes on with an existing one (a resumed run:
    ``attrs`` updates its attributes)."""

    def __init__(self, path: str | Path, attrs: dict, mode: str = "w"):
        if mode not in ("w", "r+"):
            raise ValueError(f"mode must be 'w' or 'r+' (got {mode!r})")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = h5py.File(self.path, mode)
        for k, v in attrs.items():
            self.file.attrs[k] = _attr(v)
        # rows of every appended dataset (kept here: a checkpoint asks for them every time)
        self.lengths = {name: int(ds.shape[0]) for name, ds in self._appended().items()}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self.file.id.valid:
            self.file.flush()
            self.file.close()

    def _append(self, group: str, name: str, data: np.ndarray):
        data = np.asarray(data)
        g = self.file.require_group(group)
        if name not in g:
            g.create_dataset(name, data=data, maxshape=(None,) + data.shape[1:], chunks=True)
        else:
            ds = g[name]
            n = ds.shape[0]
            ds.resize(n + data.shape[0], axis=0)
            ds[n:] = data
        self.lengths[f"{group}/{name}"] = int(g[name].shape[0])

    def append(self, group: str, columns: dict[str, np.ndarray]) -> None:
        """Append rows to every dataset of ``group`` (all columns of equal length)."""
        for name, data in columns.items():
            self._append(group, name, data)
        self.file.flush()

    def snapshot(self, t: float, fields: dict[str, dict[str, np.ndarray]]) -> None:
        """Append one snapshot: ``fields[subdomain][name]`` arrays."""
        self._append("snapshots", "t", np.asarray([t]))
        for sub, group in fields.items():
            for name, data in group.items():
                self._append(f"snapshots/{sub}", name, np.asarray(data)[None])
        self.file.flush()

    def _appended(self) -> dict[str, h5py.Dataset]:
        """Every dataset written by :meth:`append` or :meth:`snapshot` (growable along axis 0)."""
        found = {}

        def visit(name, obj):
            if name.startswith("checkpoint/") or not isinstance(obj, h5py.Dataset):
                return
            if obj.maxshape and obj.maxshape[0] is None:
                found[name] = obj

        self.file.visititems(visit)
        return found

    def rows(self) -> dict[str, int]:
        """Rows of every appended dataset now (what a checkpoint records)."""
        return dict(self.lengths)

    def truncate(self, rows: dict[str, int]) -> None:
        """Back to ``rows`` (from :meth:`rows`): rows appended later are dropped, datasets
        created later deleted."""
        for name, ds in self._appended().items():
            if name in rows:
                ds.resize(rows[name], axis=0)
            else:
                del self.file[name]
        self.lengths = {name: int(ds.shape[0]) for name, ds in self._appended().items()}
        self.file.flush()

    def write(self, group: str, columns: dict[str, np.ndarray], attrs: dict | None = None) -> None:
        g = self.file.require_group(group)
        for name, data in columns.items():
            if name in g:
                del g[name]
            g.create_dataset(name, data=np.asarray(data))
        for k, v in (attrs or {}).items():
            g.attrs[k] = _attr(v)
        self.file.flush()


def read_group(path: str | Path, group: str) -> dict[str, np.ndarray]:
    """All datasets of one group as NumPy arrays."""
    with h5py.File(path, "r") as f:
        return {k: np.asarray(v) for k, v in f[group].items() if isinstance(v, h5py.Dataset)}


def read_attrs(path: str | Path) -> dict:
    with h5py.File(path, "r") as f:
        return dict(f.attrs)
