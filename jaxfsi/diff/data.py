"""Observations from a run file (``run.h5``, written by ``jaxfsi run``): its ``/series/``
group and the parameters stored as attributes."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from ..scenes.params import flatten, unflatten
from .identify import Observation

#: attributes of a run file that are step sizes chosen for that run: an identification
#: chooses its own (stable over the bounds), keeping the scheme and ``m``.
_RUN_STEPS = ("dt_f", "dt_s")


def _open(path: str | Path) -> h5py.File:
    """``path`` opened for reading; a :class:`ValueError` (one line) if it is missing or not
    an HDF5 file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"data file {path} does not exist")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise ValueError(f"data file {path} is not an HDF5 file (a run file written by `jaxfsi run` is)") from None


def read_observation(
    path: str | Path, series: str = "interface_displacement", noise: float | None = None, scene: str | None = None
) -> Observation:
    """``/series/t`` and ``/series/<series>`` of a run file as an :class:`Observation`.

    A :class:`ValueError` with one line says what is wrong: the file is missing or not HDF5,
    has no ``/series/t``, lacks ``series``, or (``scene`` given) its ``scene`` attribute names
    another scene."""
    path = Path(path)
    with _open(path) as f:
        written = f.attrs.get("scene")
        written = written.decode() if isinstance(written, bytes) else written
        if scene is not None and written is not None and str(written) != scene:
            raise ValueError(f"data file {path} was written by scene {written}, not {scene}")
        if "series" not in f or not isinstance(f["series"], h5py.Group) or "t" not in f["series"]:
            raise ValueError(f"{path} has no /series/t (a run file written by `jaxfsi run` has)")
        g = f["series"]
        names = sorted(k for k in g if k != "t")
        if series not in g:
            raise ValueError(f"series must be one of {', '.join(names) or '(none)'} (got {series!r})")
        t, y = np.asarray(g["t"]), np.asarray(g[series])
    return Observation(t=t, y=y, series=series, noise=noise)


def read_params(path: str | Path, cls):
    """Scene parameters of type ``cls`` from a run file's attributes (defaults for what the
    file lacks), with its step sizes reset to automatic."""
    with _open(path) as f:
        attrs = dict(f.attrs)
    known = flatten(cls())
    flat = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in attrs.items() if k in known}
    for k in _RUN_STEPS:
        if k in flat:
            flat[k] = "auto"
    return unflatten(cls, flat)
