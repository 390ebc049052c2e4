"""One run split over devices (jaxfsi/partition.py): on four forced host devices the dam
break's particle axis is split over the mesh and the run equals the one-device run; a bad
device count is a ValueError before anything is compiled."""

import textwrap

import numpy as np
import pytest
from conftest import run_on_forced_devices

from jaxfsi import partition
from jaxfsi.scenes import dam_break_elastic_wall as dbw
from jaxfsi.scenes.params import Precision
from jaxfsi.simulate import simulate
from jaxfsi.sweep import sweep

#: partitioned against one device, relative to each field's largest value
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
    # a coupled scene: the elastic wall (its default scheme), the solid replicated, in
    # float64; its one-device run is the test process's (WALL below)
    jax.config.update("jax_enable_x64", True)
    from jaxfsi.scenes import dam_break_elastic_wall as dbw
    from jaxfsi.scenes.params import Precision
    from jaxfsi.simulate import simulate
    pw = dbw.DamBreakElasticWallParams(
        fluid=dbw.WallFluidParams(dx=0.005), precision=Precision.FLOAT64, t_end=0.01, snapshots=0
    )
    wmodel, scheme, wf0, ws0 = dbw.build(pw)
    wsteps = dbw.steps(pw, scheme)
    w4 = simulate(wmodel, scheme, wf0, ws0, wsteps, progress=False, devices=4).state
    np.savez("@WALL@", x=w4.fluid.x, v=w4.fluid.v, mass=w4.fluid.mass, u=w4.solid.u)
    print("RESULT " + json.dumps({
        "wall_steps": wsteps,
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


#: the coupled scene of the child (the same parameters), float64: the size of test_compile_once and
#: test_dam_break_elastic_wall (dx = 5 mm), whose one-device programs the session's
#: compilation cache holds (a one-device program compiled in a process of four devices is
#: another cache entry: the reference runs here, in the test process)
WALL = dbw.DamBreakElasticWallParams(
    fluid=dbw.WallFluidParams(dx=0.005), precision=Precision.FLOAT64, t_end=0.01, snapshots=0
)


@pytest.fixture(scope="module")
def four_devices(tmp_path_factory):
    path = tmp_path_factory.mktemp("partition") / "wall.npz"
    r = run_on_forced_devices(CHILD.replace("@WALL@", str(path)), 4)
    with np.load(path) as f:
        r["wall_state"] = {k: f[k] for k in f.files}
    return r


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
    """The dam break on the elastic wall (dx = 5 mm, float64, its default scheme), 10 ms, on
    four devices by the partitioner (the solid replicated): the fluid's positions,
    velocities and masses and the wall's displacements within 1e-5 relative of the
    one-device run of this process (measured: 0, 72 steps; 4e-7 in the velocities while a
    float32 lattice beta, cached before the child switched float64 on, was reused), the
    wall having moved (0.14 mm)."""
    r = four_devices
    model, scheme, f0, s0 = dbw.build(WALL)
    steps = dbw.steps(WALL, scheme)
    one = simulate(model, scheme, f0, s0, steps, progress=False).state
    ref = {"x": one.fluid.x, "v": one.fluid.v, "mass": one.fluid.mass, "u": one.solid.u}
    four = r["wall_state"]
    diff = {k: float(np.max(np.abs(np.asarray(a) - four[k])) / np.max(np.abs(np.asarray(a)))) for k, a in ref.items()}
    assert r["wall_dtype"] == "float64" and four["x"].dtype == np.float64
    assert r["wall_steps"] == steps > 10 and float(np.max(np.abs(np.asarray(one.solid.u)))) > 1e-5
    assert max(diff.values()) <= TOL, diff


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
