"""HDF5 run files: parameters as attributes, time series appended chunk by chunk (flushed,
so a file stays readable if a run stops early), energies, snapshots.

Layout::

    /                attrs: every parameter (dotted names), scene, scheme, m, dt_f, dt_s, precision
    /series/t        (n,) s, and one dataset per monitored quantity
    /energy/t        (n,) s, and fluid_kinetic, ..., total (J)
    /snapshots/t     (k,) s; /snapshots/<subdomain>/<field> (k, ...)
    /reference/...   exact solution on /series/t where the scene has one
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
    """Incremental writer. Use as a context manager; :meth:`append` and :meth:`snapshot` flush."""

    def __init__(self, path: str | Path, attrs: dict):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = h5py.File(self.path, "w")
        for k, v in attrs.items():
            self.file.attrs[k] = _attr(v)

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
