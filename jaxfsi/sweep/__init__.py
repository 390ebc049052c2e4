"""Parameter sweeps: many runs of one coupled scene, differing only in physical parameters,
as one compiled program (``jax.vmap`` over the members, the batch axis sharded over the
visible devices).

    import jaxfsi
    from jaxfsi.sweep import Range, Values

    res = jaxfsi.sweep("shock-1d", params, [Range("solid.E", 3e10, 1.2e11, 5, log=True)], out="runs/E")
    res.series["interface_displacement"]      # (5, T) m; res.t (T,) s; res.values["solid.E"] (5,)

- :mod:`jaxfsi.sweep.grid`    the varied parameters (:class:`Range`, :class:`Values`), the grid,
  the members' parameters and their shared time axis;
- :mod:`jaxfsi.sweep.batch`   the structure check, stacking, and :class:`BatchedProgram` (the
  members' chunk under ``vmap``, run by the one host loop);
- :mod:`jaxfsi.sweep.devices` the batch axis over the devices (mesh, sharding, padding);
- :mod:`jaxfsi.sweep.run`     :func:`sweep` and :class:`SweepResult`;
- :mod:`jaxfsi.sweep.output`  ``sweep.h5``, ``summary.json``, ``sweep.png``.

``jaxfsi.sweep`` is this module and, called, :func:`sweep` (``jaxfsi.sweep(...)``).
"""

import sys
import types

from .batch import BatchedProgram, StructureMismatch, stack
from .grid import Range, Values
from .run import SweepResult, runs_per_second, sweep

__all__ = ["BatchedProgram", "Range", "StructureMismatch", "SweepResult", "Values", "runs_per_second", "stack", "sweep"]


class _CallableModule(types.ModuleType):
    """``jaxfsi.sweep(...)`` is :func:`jaxfsi.sweep.run.sweep`."""

    def __call__(self, *args, **kwargs):
        return sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
