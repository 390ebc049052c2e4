"""One run in slabs over devices (jaxfsi/fluid/slabs.py, jaxfsi/simulate_slabs.py): on four
forced host devices the dam break split into slabs with halo exchange equals the
one-device run; a halo narrower than two supports does not; a resumed slab run equals the
uninterrupted one; buffers too small at the start are grown. Bad layouts are a ValueError
before anything is compiled."""

import dataclasses
import textwrap

import numpy as np
import pytest
from conftest import run_on_forced_devices

from jaxfsi.fluid import slabs
from jaxfsi.partition import Decomposition
from jaxfsi.scenes import dam_break as db
from jaxfsi.simulate import simulate_flow

#: slabs against one device (float32), relative to each field's largest value
TOL = 1e-5

CHILD = textwrap.dedent(
    """
    import dataclasses, json, os, shutil, sys, tempfile
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import h5py
    import numpy as np
    from jaxfsi.fluid import slabs
    from jaxfsi.partition import Decomposition
    from jaxfsi.runner import resume_scene, run_scene
    from jaxfsi.scenes import dam_break as db
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate_flow

    SLABS = Decomposition.SLABS
    p = db.DamBreakParams(t_end=0.03, snapshots=0)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.005))
    model, cfg, f0 = db.build(p)
    steps, monitor = db.steps(p, model), get("dam-break").monitor(p)  # run_scene's monitor
    kw = dict(monitor=monitor, progress=False)
    one = simulate_flow(model, cfg, f0, steps, **kw)

    def rel(a, b):
        return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(a))))

    def compare(out):
        state = getattr(out, "state", out)
        return {k: rel(getattr(one.state.fluid, k), getattr(state.fluid, k)) for k in ("x", "v", "mass", "omega")}

    real_plan = slabs.plan
    plan = real_plan(cfg, np.asarray(f0.x), 4, axis=0)  # cut along x at every regroup
    slabs.plan = lambda *a, **k: plan
    four = simulate_flow(model, cfg, f0, steps, devices=4, decomposition=SLABS, **kw)
    # the same buffers with a halo of one support: the same compiled programs
    slabs.plan = lambda *a, **k: dataclasses.replace(plan, halo=np.float64(cfg.support + cfg.skin))
    narrow = simulate_flow(model, cfg, f0, steps, devices=4, decomposition=SLABS, **kw)
    # the default cut (its axis chosen at every regroup), from buffers too small for the
    # start: grown before the first chunk
    auto = real_plan(cfg, np.asarray(f0.x), 4)
    slabs.plan = lambda *a, **k: dataclasses.replace(auto, capacity=128, halo_capacity=8)
    small = simulate_flow(model, cfg, f0, steps, devices=4, decomposition=SLABS, **kw)
    slabs.plan = real_plan
    # a chunk re-run after an overflow: regrouped from the chunk's start with stale lists
    from jaxfsi.simulate_slabs import SlabFlowProgram
    prog = SlabFlowProgram(model, cfg, f0, monitor, 100.0, 4)
    s, _ = prog.start()
    s, _ = prog.chunk(s, 180, 256)
    s = prog.regrow(s, prog.lists(s))
    s, _ = prog.chunk(s, steps - 180, 256)
    regrown = prog.exported(s)
    # an inner slab that became narrower than the halo: no buffer size cures it
    status = prog.lists(s)
    thin = dataclasses.replace(status, slab=dataclasses.replace(status.slab, thin=np.True_, overflow=np.True_))
    errors = []
    for call in (lambda: prog.grow(thin), lambda: prog.regrow(s, thin)):
        try:
            call()
            errors.append(None)
        except Exception as e:
            errors.append(f"{type(e).__name__}: {e}")

    tmp = tempfile.mkdtemp()
    opts = dict(progress=False, plots=False)
    whole = run_scene("dam-break", dataclasses.replace(p, devices=4), f"{tmp}/a", **opts)
    run_scene("dam-break", dataclasses.replace(p, devices=4, t_end=0.015), f"{tmp}/b", **opts)
    resumed = resume_scene("dam-break", f"{tmp}/b", ["t_end=0.03"], **opts)

    def final(path):
        with h5py.File(path) as f:
            slots = [k for k in f["checkpoint"] if k.isdigit()]
            last = f["checkpoint"][max(slots, key=lambda k: int(f["checkpoint"][k]["n"][()]))]
            out = {k: last[k][()] for k in ("fluid.x", "fluid.v", "fluid.mass", "fluid.omega", "lists.x_ref", "n")}
            for g in ("series", "energy", "momentum"):
                out.update({f"{g}/{k}": f[g][k][()] for k in f[g]})
            return out

    a, b = final(f"{tmp}/a/run.h5"), final(f"{tmp}/b/run.h5")
    print("RESULT " + json.dumps({
        "dtype": str(f0.x.dtype),
        "steps": steps,
        "moved": float(np.max(np.abs(np.asarray(one.state.fluid.v)))),
        "builds": [one.builds, four.builds],
        "diff": compare(four),
        "records": {k: rel(one.records[k], four.records[k]) for k in ("kinetic", "internal", "potential", "max_speed")},
        "monitors": {k: rel(one.records[k], four.records[k]) for k in ("front_position", "water_height_at_wall")},
        "narrow": compare(narrow),
        "small": compare(small),
        "small_reallocations": small.reallocations,
        "regrown": compare(regrown),
        "regrown_t": [prog.time(s), float(one.state.t)],
        "thin_errors": errors,
        "small_capacity": [auto.capacity, auto.halo_capacity],
        "auto_axes": np.asarray(s.axis).tolist(),
        "resume_differs": sorted(k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)),
        "resume_steps": int(a["n"]),
        "summary_devices": whole["devices"],
        "summary_compiles": whole["backend_compiles"],
        "resumed_steps": resumed["steps"],
    }))
    shutil.rmtree(tmp)
    """
)


@pytest.fixture(scope="module")
def four_devices():
    return run_on_forced_devices(CHILD, 4)


def test_dam_break_in_four_slabs_equals_one_device(four_devices):
    """The dam break at dx = 5 mm (1,682 particles, float32) cut along x, 30 ms (214 steps, 9
    list builds with regrouping): every field of the final state within 1e-5 relative of the one-device
    run (measured: bitwise the same), the records' energies within 1e-5 (sums in another
    order: measured 1e-7 .. 3e-7), the scene's monitors (maxima over each device's own
    particles, then over the devices: no gathered fluid) exactly, the same list builds."""
    r = four_devices
    assert r["dtype"] == "float32" and r["steps"] > 200 and r["moved"] > 0.2
    assert max(r["diff"].values()) <= TOL, r["diff"]
    assert max(r["records"].values()) <= TOL, r["records"]
    assert max(r["monitors"].values()) == 0.0, r["monitors"]  # maxima over the devices: exact
    assert r["builds"][0] == r["builds"][1] > 3


def test_a_halo_of_one_support_is_not_enough(four_devices):
    """The halo's width is what makes the split run exact: with one kernel support (plus the
    skin) instead of two, the owned particles miss neighbours of their neighbours and the
    state departs from the one-device run (measured: 1.7e-3 relative in v, 1.8e-4 in the
    volumes, over the same 214 steps)."""
    assert four_devices["narrow"]["v"] > 1e-4, four_devices["narrow"]


def test_buffers_too_small_at_the_start_are_grown(four_devices):
    """The default cut (its axis chosen at every regroup: along y for the tall column, the
    whole run) from slab buffers of 128 entries and halo exchanges of 8 (the start needs
    812 and 203): grown once before the first chunk (the needs are counted on the
    whole fluid, not on the cut buffers) to the plan's 1,024 and 254, and the run is the
    one-device run."""
    r = four_devices
    assert r["small_reallocations"] == 1 and r["small_capacity"] == [1024, 254]
    assert r["auto_axes"] == [1, 1, 1, 1]
    assert max(r["small"].values()) <= TOL, r["small"]


def test_a_chunk_run_again_after_an_overflow_goes_on(four_devices):
    """The re-run of a chunk whose buffers overflowed (regrouped from the chunk's start, its
    lists stale: the first step builds them), here after 180 of the 214 steps: the final
    state within 1e-5 of the one-device run, whose lists were not rebuilt there (the extra
    build changes which pairs beyond 2h are listed and the order of the sums, not the
    physics; float32 round-off then grows: 8e-6 in v when the re-run came after 100 steps)."""
    r = four_devices
    assert max(r["regrown"].values()) <= TOL, r["regrown"]
    assert r["regrown_t"][0] == pytest.approx(r["regrown_t"][1], rel=1e-6)


def test_a_slab_grown_thinner_than_the_halo_stops_the_run(four_devices):
    """A regroup whose inner slab is narrower than the halo (its halo would reach two slabs
    away) stops the run: a SimulationError naming the subdomain and the device count from
    the re-run, a ValueError from the start's growing (which would otherwise start again
    forever)."""
    grow, regrow = four_devices["thin_errors"]
    assert grow is not None and grow.startswith("ValueError") and "narrower than the halo" in grow
    assert regrow is not None and regrow.startswith("SimulationError") and "devices=4" in regrow
    assert "in the fluid" in regrow


def test_a_resumed_slab_run_equals_the_uninterrupted_one(four_devices):
    """run_scene with devices = 4 (slabs, the default decomposition) to 15 ms, resumed to
    30 ms: the last checkpoint's state and the positions of the last list build, and every
    series, bitwise those of the uninterrupted run; run_scene compiled nothing after
    simulate_flow compiled the same programs."""
    r = four_devices
    assert r["resume_differs"] == [], r["resume_differs"]
    assert r["resume_steps"] == r["steps"] and r["summary_devices"] == 4
    assert r["summary_compiles"] == 0


def test_slab_layouts_checked_before_compiling():
    """Inner slabs narrower than the halo (dx = 2 cm: a 14.6 x 29.2 cm column in four slabs,
    7.3 cm at best, against a halo of 2 x 6 cm + skin), one device, more devices than
    particles, and walls with pressure facets are each a ValueError naming the problem. At
    dx = 1 cm (a 6.45 cm halo) the column fits four slabs cut along y (7.3 cm), not along x
    (3.65 cm): the default cut takes y."""
    p = db.DamBreakParams(t_end=0.02, snapshots=0)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.02))
    model, cfg, f0 = db.build(p)
    x0 = np.asarray(f0.x)
    with pytest.raises(ValueError, match="as wide as the halo"):
        slabs.plan(cfg, x0, 4)
    with pytest.raises(ValueError, match="devices must be an integer >= 2"):
        slabs.plan(cfg, x0, 1)
    with pytest.raises(ValueError, match="cannot be split"):
        slabs.plan(cfg, x0[:3], 4)
    walls = dataclasses.replace(model.walls, pressure_n=np.zeros((1, 2)), pressure_s=np.ones(1), pressure_p=np.zeros(1))
    with pytest.raises(ValueError, match="pressure facets"):
        simulate_flow(dataclasses.replace(model, walls=walls), cfg, f0, 3, devices=2, decomposition=Decomposition.SLABS)
    p1 = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.01))
    _, cfg1, f1 = db.build(p1)
    assert slabs.plan(cfg1, np.asarray(f1.x), 4).axis is None  # along y at the start
    with pytest.raises(ValueError, match="cut along x"):
        slabs.plan(cfg1, np.asarray(f1.x), 4, axis=0)
    # two slabs have no inner slab: planned whatever their width
    two = slabs.plan(cfg, x0, 2)
    assert two.devices == 2 and two.capacity % cfg.pad_multiple == 0
    assert float(two.halo) == pytest.approx(slabs.HALO_SUPPORTS * cfg.support + cfg.skin)


@pytest.mark.parametrize("scene", ["dam-break", "still-tank"])
def test_the_scene_monitors_combine_over_any_split(scene):
    """The scenes' monitors are reductions (jaxfsi.fluid.flow.ReducedMonitor): their parts
    over two disjoint sets of particles, combined (largest of the maxima, sum of the sums),
    give the monitor of the whole fluid (float64, within 1e-12; the maxima exactly), as
    the slab run combines them over its devices."""
    from jaxfsi.scenes import still_tank as st
    from jaxfsi.scenes.registry import get

    mod = db if scene == "dam-break" else st
    p = mod.DamBreakParams() if scene == "dam-break" else mod.StillTankParams()
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.02), precision=db.Precision.FLOAT64)
    model, _, f0 = mod.build(p)
    monitor = get(scene).monitor(p)
    whole = monitor(model, f0)
    split = np.random.default_rng(0).uniform(size=f0.x.shape[0]) < 0.4
    a = monitor.parts(model, f0, split)
    b = monitor.parts(model, f0, ~split)
    assert {op for op, _ in a.values()} <= {"max", "sum"}
    parts = {k: (np.maximum if op == "max" else np.add)(float(v), float(b[k][1])) for k, (op, v) in a.items()}
    combined = monitor.combine(parts)
    assert set(combined) == set(whole)
    for k in whole:
        np.testing.assert_allclose(float(combined[k]), float(whole[k]), rtol=1e-12)
