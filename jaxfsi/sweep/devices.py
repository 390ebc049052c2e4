"""The batch axis over the visible devices: a one-axis :class:`jax.sharding.Mesh` named
``"batch"``, member arrays placed with ``NamedSharding(mesh, P("batch"))`` (each device holds
``B / devices`` members), the batch padded to a multiple of the device count.

Members never talk to each other, so XLA partitions a vmapped program along this axis
without communication; the result equals the same batch on one device.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "batch"


def batch_mesh(devices: int | Sequence | None = None) -> Mesh:
    """A mesh over ``devices``: ``None`` every visible device, an int the first that many, or
    a list of devices. ``ValueError`` for a count outside ``1 .. len(jax.devices())``."""
    visible = jax.devices()
    if devices is None:
        chosen = visible
    elif isinstance(devices, int) and not isinstance(devices, bool):
        if not 1 <= devices <= len(visible):
            raise ValueError(f"devices must be in 1 .. {len(visible)} (the visible devices; got {devices})")
        chosen = visible[:devices]
    else:
        chosen = list(devices)
        if not chosen:
            raise ValueError("devices must name at least one device")
    return Mesh(np.asarray(chosen), (AXIS,))


def padded_size(b: int, mesh: Mesh) -> int:
    """``b`` rounded up to a multiple of the mesh's device count."""
    d = mesh.devices.size
    return d * math.ceil(b / d)


def shard(tree, mesh: Mesh):
    """Every array leaf of ``tree`` (leading axis the batch) split along that axis over
    ``mesh``; scalars and non-array leaves stay as they are (replicated constants)."""
    sharding = NamedSharding(mesh, PartitionSpec(AXIS))

    def put(x):
        if isinstance(x, jax.Array | np.ndarray) and np.ndim(x) >= 1:
            return jax.device_put(x, sharding)
        return x

    return jax.tree.map(put, tree)


def describe(mesh: Mesh) -> list[str]:
    """The mesh's devices as strings (for summaries)."""
    return [str(d) for d in mesh.devices.flat]
