"""One run split over devices (jaxfsi/partition.py): on four forced host devices the dam
break's particle axis is split over the mesh and the run equals the one-device run; a bad
device count is a ValueError before anything is compiled."""

import textwrap

import pytest
from conftest import run_on_forced_devices

from jaxfsi import partition
from jaxfsi.scenes import dam_break_elastic_wall as dbw
from jaxfsi.sweep import sweep

#: partitioned against one device (float32), relative to each field's largest value
TOL = 1e-5

CHILD = textwrap.dedent(
    """
    import dataclasses, json, os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import jax
    import numpy as np
    from jaxfsi import partition
    from jaxfsi.partition import Decomposition
    from jaxfsi.runner import run_scene
    from jaxfsi.scenes import dam_break as db
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate_flow
    p = db.DamBreakParams(t_end=0.02, snapshots=0)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.02))
    model, cfg, f0 = db.build(p)
    steps, monitor = db.steps(p, model), get("dam-break").monitor(p)  # run_scene's monitor
    one = simulate_flow(model, cfg, f0, steps, monitor=monitor, progress=False, devices=1)
    four = simulate_flow(
        model, cfg, f0, steps, monitor=monitor, progress=False, devices=4, decomposition=Decomposition.PARTITIONER
    )
    diff = {}
    for k in ("x", "v", "mass", "omega"):
        a, b = np.asarray(getattr(one.state.fluid, k)), np.asarray(getattr(four.state.fluid, k))
        diff[k] = float(np.max(np.abs(a - b)) / np.max(np.abs(a)))
    p4 = dataclasses.replace(p, devices=4, decomposition=Decomposition.PARTITIONER)
    summary = run_scene("dam-break", p4, None, progress=False, plots=False)
    width = four.state.lists.pairs.idx.shape[1]
    placed = partition.place(four.state, partition.particle_mesh(4), f0.x.shape[0], width)
    # a coupled scene: the elastic wall (its default scheme), the solid replicated
    from jaxfsi.scenes import dam_break_elastic_wall as dbw
    from jaxfsi.simulate import simulate
    pw = dbw.DamBreakElasticWallParams(t_end=0.01, snapshots=0)
    pw = dataclasses.replace(pw, fluid=dataclasses.replace(pw.fluid, dx=0.005))
    wmodel, scheme, wf0, ws0 = dbw.build(pw)
    wsteps = dbw.steps(pw, scheme)
    w1 = simulate(wmodel, scheme, wf0, ws0, wsteps, progress=False, devices=1).state
    w4 = simulate(wmodel, scheme, wf0, ws0, wsteps, progress=False, devices=4).state
    pairs = [(w1.fluid.x, w4.fluid.x), (w1.fluid.v, w4.fluid.v), (w1.fluid.mass, w4.fluid.mass)]
    pairs.append((w1.solid.u, w4.solid.u))
    wall = [float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(a)))) for a, b in pairs]
    print("RESULT " + json.dumps({
        "wall": dict(zip(["x", "v", "mass", "u"], wall)),
        "wall_steps": wsteps,
        "wall_moved": float(np.max(np.abs(np.asarray(w1.solid.u)))),
        "wall_dtype": str(wf0.x.dtype),
        "diff": diff,
        "steps": steps,
        "dtype": str(f0.x.dtype),
        "ran_on": len(four.state.fluid.x.sharding.device_set),
        "lists": str(placed.lists.pairs.idx.sharding),
        "moved": float(np.max(np.abs(np.asarray(four.state.fluid.v)))),
        "summary_devices": summary["devices"],
        "summary_compiles": summary["backend_compiles"],
    }))
    """
)


@pytest.fixture(scope="module")
def four_devices():
    return run_on_forced_devices(CHILD, 4)


def test_dam_break_on_four_devices_equals_one(four_devices):
    """The dam break at dx = 2 cm (98 particles, float32), 20 ms: every field of the final
    state within 1e-5 relative of the one-device run (measured: 0); the pair lists are split
    along the particle axis where a chunk starts; run_scene with ``devices = 4`` runs the same
    compiled programs."""
    r = four_devices
    assert r["dtype"] == "float32" and r["steps"] > 10 and r["moved"] > 0.05
    assert max(r["diff"].values()) <= TOL, r["diff"]
    assert r["ran_on"] == 4 and "spec=P(None, 'particles')" in r["lists"]
    assert r["summary_devices"] == 4 and r["summary_compiles"] == 0


def test_a_coupled_scene_on_four_devices_equals_one(four_devices):
    """The dam break on the elastic wall (dx = 5 mm, float32, its default scheme), 10 ms, on
    four devices by the partitioner (the solid replicated): the fluid's positions,
    velocities and masses and the wall's displacements within 1e-5 relative of the
    one-device run (measured: 0, 72 steps), the wall having moved (0.14 mm)."""
    r = four_devices
    assert r["wall_dtype"] == "float32" and r["wall_steps"] > 10 and r["wall_moved"] > 1e-5
    assert max(r["wall"].values()) <= TOL, r["wall"]


def test_device_counts_checked_before_compiling():
    """0 is automatic (one device on the CPU, and below the size threshold); a count above the
    visible devices or a negative one is a ValueError naming ``devices``."""
    assert partition.resolve(0, 10 * partition.AUTO_MIN_PARTICLES) == 1  # the CPU: one device
    assert partition.resolve(1, 10) == 1 and partition.particle_mesh(1) is None
    for bad in (-1, 2, 1.5, True):
        with pytest.raises(ValueError, match=r"devices must be"):
            partition.resolve(bad, 100)
    # a sweep splits its batch, not a member's particles
    wall = dbw.DamBreakElasticWallParams(devices=2)
    with pytest.raises(ValueError, match=r"devices must be 1 in a sweep"):
        sweep("dam-break-elastic-wall", wall, {"obstacle.E": [1e6, 2e6]})
