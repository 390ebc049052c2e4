"""Scene dam-break-elastic-wall (physics.md §6.3) and the moving-interface wrapper that it
needs (jaxfsi.coupling.moving): neighbour lists that follow the flow, interface facets that
follow the deforming obstacle.

The short runs here (float64, dx = 5 mm, 30 ms: the column's first collapse, before the surge
reaches the obstacle) test the machinery. The comparison of the whole 0.4 s against the
published curves is not a test: it is benchmarks/dam_break_elastic_wall.py (all schemes, wall
times; its smoke mode runs in tests/test_benchmarks_smoke.py).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.hostloop import CHUNK_ROWS
from jaxfsi.runner import energy_series
from jaxfsi.scenes import dam_break_elastic_wall as dbw
from jaxfsi.scenes.params import Precision
from jaxfsi.simulate import _coupled_chunk, simulate

COARSE = dbw.DamBreakElasticWallParams(
    fluid=dbw.WallFluidParams(dx=0.005), precision=Precision.FLOAT64, t_end=0.03, snapshots=0
)


def _run(p, grow=None, chunks=1):
    model, scheme, f0, s0 = dbw.build(p)
    if grow:
        scheme = dataclasses.replace(scheme, search=grow(scheme.search))
    steps = dbw.steps(p, scheme)
    out = simulate(model, scheme, f0, s0, steps, chunk=-(-steps // chunks), progress=False)
    return model, scheme, out


@pytest.fixture(scope="module")
def reused():
    """The default Verlet skin (lists reused across steps)."""
    return _run(COARSE)


def test_interface_follows_a_rigid_rotation():
    """Rotating the obstacle rigidly about its foot by 0.4 rad rotates the interface normals
    and facet centres by the same angle and keeps the facet lengths (to round-off)."""
    model, scheme, f0, _ = dbw.build(COARSE)
    X = np.asarray(model.solid.mesh.X)
    s = COARSE.obstacle
    pivot = np.array([s.x0 + 0.5 * s.width, 0.0])
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    u = jnp.asarray((X - pivot) @ R.T + pivot - X)
    now = scheme.current(model, u, scheme.build_lists(model, f0, u))
    K = model.interface.count
    np.testing.assert_allclose(now.interface.normals, np.asarray(model.interface.normals) @ R.T, atol=1e-12)
    np.testing.assert_allclose(now.interface.S, model.interface.S, rtol=1e-12)
    c0 = np.asarray(scheme.facet_centres(model, f0, jnp.zeros_like(u))[:K])
    np.testing.assert_allclose(scheme.facet_centres(model, f0, u)[:K], (c0 - pivot) @ R.T + pivot, atol=1e-12)
    # the rigid facets stay where they were
    np.testing.assert_array_equal(scheme.facet_centres(model, f0, u)[K:], model.walls.rigid.x)


def test_list_reuse_and_regrowth_change_nothing(reused):
    """Rebuilding every step (skin 0) from buffers too small at the start (the run started
    again with grown capacities; the re-run of a chunk that overflows later is
    tests/test_hostloop.py's) gives the same particles and obstacle as the reused lists
    (float64)."""
    every = dataclasses.replace(COARSE, fluid=dataclasses.replace(COARSE.fluid, skin=0.0))
    _, _, a = _run(every, lambda cfg: dataclasses.replace(cfg, capacity=8, facet_capacity=2), chunks=4)
    _, _, b = reused
    assert a.builds == a.steps and b.builds < a.builds / 3
    assert a.reallocations >= 1 and a.scheme.search.capacity > 8
    np.testing.assert_allclose(np.asarray(b.state.fluid.x), np.asarray(a.state.fluid.x), rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.asarray(b.state.fluid.v), np.asarray(a.state.fluid.v), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(b.state.solid.u), np.asarray(a.state.solid.u), rtol=0, atol=1e-13)


def test_collapse_dissipates_and_the_interface_never_injects(reused):
    """The first 30 ms: the total energy (fluid kinetic + internal + potential, obstacle with
    GC's accounting and its weight) never rises, GC's interface work balance is never an
    injection, and no particle enters the obstacle."""
    model, _, out = reused
    e = energy_series(out.records)
    scale = float(np.max(np.abs(e["fluid_potential"])))
    assert np.max(np.diff(e["total"])) <= 1e-9 * scale
    assert e["total"][-1] < e["total"][0]  # the Riemann fluxes dissipate
    assert np.max(e["interface"]) <= 1e-12 * scale
    assert dbw.check(COARSE, model, out.state)["particles_inside_obstacle"] == 0


def test_start_cache_reuses_the_fields_only_where_the_lists_were_kept(reused):
    """The cache a macro step leaves for the next one (its lists refreshed, the facet part
    with the new normals, the particle fields taken from the inner scheme's end-of-step
    cache where the lists were kept) equals :func:`stage_cache` of the state's geometry to
    1e-12 of each field's largest value; the last record's interface pressure is that
    cache's pressure at the obstacle's final velocity."""
    from jaxfsi.coupling.system import interface_pressure, stage_cache

    model, scheme, out = reused
    st = out.state
    now = scheme.model_at(model, st)
    fresh = stage_cache(now, st.fluid, st.solid.u)
    for a, b in zip(jax.tree.leaves(st.cache), jax.tree.leaves(fresh), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        if not np.issubdtype(b.dtype, np.floating):
            np.testing.assert_array_equal(a, b)
        elif b.size:  # two programs fuse the same sums differently: round-off (measured 1.3e-13)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * float(np.max(np.abs(b))))
    p_end = np.asarray(interface_pressure(now, fresh, now.interface.B(st.solid.v)))
    scale = max(float(np.max(np.abs(p_end))), 1.0)  # Pa (0 before the surge arrives)
    np.testing.assert_allclose(out.records["p_interface"][-1], p_end, rtol=0, atol=1e-10 * scale)


def test_refresh_at_the_step_end_equals_a_refresh_at_the_step_start(reused):
    """A macro step refreshes the lists, the geometry and the stage cache for the step after
    it (and so drops the inner scheme's own end-of-step relation). Three steps of that equal
    three steps written the other way round, refresh first and then the inner step, from
    the same state (float64, relative to each field's largest value; measured 1e-14 over
    1,500 steps at this spacing)."""
    model, _, out = reused
    scheme = out.scheme  # the capacities the state's lists were built with

    @jax.jit
    def start_first(st):
        lists = scheme.refreshed(model, st)
        now = scheme.current(model, st.solid.u, lists)
        start = dataclasses.replace(st, cache=scheme.start_cache(now, st, lists), lists=lists)
        new, _ = scheme.inner.step(now, scheme.inner.prepare(now), start)
        return dataclasses.replace(new, lists=lists)

    # the other way is the run's own compiled chunk (three rows of it): nothing to compile
    b = _coupled_chunk(model, scheme.traced_ratio(), None, out.state, jnp.int32(3), length=CHUNK_ROWS)[0]
    assert int(b.n) == int(out.state.n) + 3
    a = out.state
    for _ in range(3):
        a = start_first(a)
    for get in (lambda s: s.fluid.x, lambda s: s.fluid.v, lambda s: s.fluid.omega, lambda s: s.solid.u):
        x, y = np.asarray(get(a)), np.asarray(get(b))
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12 * float(np.max(np.abs(x))))


def test_bad_inputs_name_the_parameter():
    base = dbw.DamBreakElasticWallParams()
    cases = {
        "obstacle.E": dataclasses.replace(base, obstacle=dataclasses.replace(base.obstacle, E=-1.0)),
        "obstacle.width": dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=0.008)),
        "fluid.c0": dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, c0=10.0)),
        "dt_f/dt_s": dataclasses.replace(base, dt_f=1e-4, dt_s=3e-5),
        "dt_s": dataclasses.replace(base, scheme=dbw.SchemeKind.GC, dt_s=2e-4, m=1),
        "obstacle.x0": dataclasses.replace(base, obstacle=dataclasses.replace(base.obstacle, x0=0.1)),
    }
    for name, p in cases.items():
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            dbw.validate(p)
    # the width rule names both ways out: at dx = 6 mm, h / dx below (0.012 + 0.006) / 0.012
    with pytest.raises(ValueError, match=r"lower fluid\.h_factor below 1\.5"):
        dbw.validate(dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=0.006)))
    dbw.validate(dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=0.006, h_factor=1.4)))


def test_seed_ratio_and_auto_steps():
    """Automatic steps: dt_f = cfl h/(c0 + sqrt(g H)), m from both limits (2 at the defaults);
    the seed's GC ratio m = 10 keeps dt_f and divides it."""
    base = dbw.DamBreakElasticWallParams()
    dt_f, dt_s, m = dbw.time_steps(base)
    assert m == 2 and dt_f == pytest.approx(0.5 * 0.006 / (25.0 + np.sqrt(9.81 * 0.292)), rel=1e-12)
    assert dt_s <= 0.9 * dbw.solid_limit(base)
    f10, s10, m10 = dbw.time_steps(dataclasses.replace(base, m=10))
    assert m10 == 10 and f10 == pytest.approx(dt_f) and s10 == pytest.approx(dt_f / 10)
