"""One run over several devices: the particle axis split over a one-axis device mesh.

The state of a 2-D run is placed with :class:`jax.sharding.NamedSharding` on a mesh whose
one axis is :data:`AXIS`, and the compiled chunk is partitioned by XLA from those input
shardings (automatic SPMD partitioning: nothing in the step functions changes). The rule,
applied to every array leaf of the state (:func:`place`):

- a leaf whose leading axis is the particle count ``N`` or the pair lists' padded width
  ``N_p`` (:mod:`jaxfsi.fluid.padding`) is split along that axis, where the device count
  divides it;
- a two-dimensional leaf whose second axis is ``N_p`` (the slot-major pair lists, (S, N_p))
  is split along its second axis;
- every other leaf (the solid, the facets, scalars) is replicated.

``N_p`` is a multiple of 128, so the pair lists always split evenly over 1, 2, 4, ... 128
devices; a particle count that the device count does not divide leaves the per-particle
fields replicated and only the pair passes split (each device computes the sums of its own
columns of the lists and the partitioner gathers the results).

The partitioned run computes what the single-device run computes (the same operations on
the same numbers; tested to 1e-5 relative in float32 on four forced host devices). What the
partitioner's gathers cost is measured by ``benchmarks/partition_2d.py`` (docs/performance.md).
On the CPU the devices forced with ``--xla_force_host_platform_device_count`` share the
machine's cores, so they show the communication's cost and never a speed-up.
"""

from __future__ import annotations

import enum

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

#: the mesh axis of the particles (that of the slabs too, :mod:`jaxfsi.fluid.slabs`)
AXIS = "particles"


class Decomposition(enum.Enum):
    """How a run of several devices is split.

    - ``SLABS``: spatial slabs with halo exchange (:mod:`jaxfsi.fluid.slabs`): each device
      steps its own particles; the whole state is gathered only at list builds. Fluid-only
      runs; the inner slabs must be at least as wide as the halo.
    - ``PARTITIONER``: XLA's automatic partitioning of the single-device program from the
      placements of this module (every neighbour pass gathers the particle fields).
    """

    SLABS = "slabs"
    PARTITIONER = "partitioner"


#: ``devices = 0`` (automatic) uses every visible accelerator for runs of at least this many
#: particles, one device below it and always on the CPU (forced host devices share the cores)
AUTO_MIN_PARTICLES = 500_000


def resolve(devices: int, particles: int) -> int:
    """The device count of a run: ``devices`` if >= 1 (``ValueError`` above the visible
    count), else (0: automatic) every visible device for a run of at least
    :data:`AUTO_MIN_PARTICLES` particles on an accelerator, otherwise 1."""
    visible = len(jax.devices())
    if not isinstance(devices, int) or isinstance(devices, bool) or devices < 0:
        raise ValueError(f"devices must be an integer in 0 .. {visible} (0: automatic; got {devices!r})")
    if devices > visible:
        raise ValueError(f"devices must be in 0 .. {visible} (the visible devices; got {devices})")
    if devices >= 1:
        return devices
    if jax.default_backend() != "cpu" and particles >= AUTO_MIN_PARTICLES:
        return visible
    return 1


def particle_mesh(devices: int) -> Mesh | None:
    """The mesh of the first ``devices`` visible devices (``None`` for one device: nothing is
    placed and the run is the single-device one)."""
    if devices <= 1:
        return None
    return Mesh(np.asarray(jax.devices()[:devices]), (AXIS,))


def place(tree, mesh: Mesh | None, n: int, width: int):
    """Every array leaf of ``tree`` put on ``mesh`` by the module's rule (``n`` particles,
    pair lists ``width`` columns wide); ``tree`` itself where ``mesh`` is ``None``."""
    if mesh is None:
        return tree
    d = mesh.devices.size
    split0 = NamedSharding(mesh, PartitionSpec(AXIS))
    split1 = NamedSharding(mesh, PartitionSpec(None, AXIS))
    whole = NamedSharding(mesh, PartitionSpec())

    def put(x):
        if not isinstance(x, jax.Array | np.ndarray):
            return x
        shape = np.shape(x)
        if len(shape) >= 1 and shape[0] in (n, width) and shape[0] % d == 0:
            return jax.device_put(x, split0)
        if len(shape) == 2 and shape[1] == width and width % d == 0:
            return jax.device_put(x, split1)
        return jax.device_put(x, whole)

    return jax.tree.map(put, tree)
