"""2-D fluid runs as users run them: list reuse and reallocation against rebuilding every
step, the still tank for one second (with and without the wall-tangent correction), and the
dam-break front against Martin & Moyce. (Own file: these runs are the longest of the 2-D
fluid tests, and the test workers take whole files.)"""

import dataclasses

import jax.numpy as jnp
import numpy as np

from jaxfsi.scenes import dam_break, still_tank
from jaxfsi.scenes.params import Precision
from jaxfsi.scenes.tank_2d import CorrectionKind
from jaxfsi.simulate import simulate_flow


def _run(params, cfg_change=None, steps=60):
    model, cfg, f0 = still_tank.build(params)
    if cfg_change:
        cfg = cfg_change(cfg)
    return simulate_flow(model, cfg, f0, steps, chunk=30, progress=False)


def test_list_reuse_and_reallocation_change_nothing():
    """A Verlet skin (lists reused) gives the same particles as rebuilding every step from
    buffers too small at the start (the run started again with grown buffers), float64. (One
    reference run covers both the every-step rebuild and the reallocation: two chunk
    compiles.)"""
    base = still_tank.StillTankParams(precision=Precision.FLOAT64, t_end=1.0)
    moving = dataclasses.replace(base, depth=0.2, fluid=dataclasses.replace(base.fluid, dx=0.02, g=9.81))
    every = dataclasses.replace(moving, fluid=dataclasses.replace(moving.fluid, skin=0.0))
    a = _run(every, lambda cfg: dataclasses.replace(cfg, capacity=8, facet_capacity=2))
    b = _run(moving)
    assert a.builds == 60 and b.builds < a.builds  # one per step: the run starts from stale lists
    assert a.reallocations >= 1 and a.cfg.capacity > 8
    assert b.reallocations == 0
    np.testing.assert_allclose(np.asarray(b.state.fluid.x), np.asarray(a.state.fluid.x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(b.state.fluid.v), np.asarray(a.state.fluid.v), rtol=0, atol=1e-10)


def test_still_tank_stays_hydrostatic_for_one_second():
    """The scene as users run it (float32, dx = 1 cm, 1 s): pressure within 0.6 % of
    rho g (H - y) below the surface layer (99th percentile, and everywhere away from the
    walls; 0.8 % everywhere), max |v| < 0.2 % of sqrt(g H) at the end and < 0.6 % over the
    run, no particle outside the tank. Measured: p99 0.36 %, away from walls 0.34 %, max
    0.40 %, |v| 0.072 % (0.36 % at the start's transient). The seed's wall state and raw
    slopes (docs/theory.md §1.11) gave p99 1.1 %, max 2.4 % (bottom corners), |v| 0.56 %."""
    p = still_tank.StillTankParams()
    model, cfg, f0 = still_tank.build(p)
    out = simulate_flow(model, cfg, f0, still_tank.steps(p, model), chunk=400, progress=False)
    assert out.state.fluid.x.dtype == jnp.float32
    res = still_tank.check(p, model, out.state.fluid)
    assert res["pressure_error_p99"] < 0.006
    assert res["pressure_error_max_away_from_walls"] < 0.006
    assert res["pressure_error_max"] < 0.008
    assert res["max_speed_over_sqrt_gH"] < 0.002
    assert res["particles_outside"] == 0
    assert np.max(out.records["max_speed"]) < 0.006 * np.sqrt(9.81 * p.depth)


def test_still_tank_slides_along_walls_without_the_correction():
    """Why the wall-tangent correction is the 2-D default: without it the halved
    hydrostatic gradient along a side wall lets the water there sink (> 3 % of sqrt(gH)
    within 0.3 s at dx = 1 cm)."""
    p = still_tank.StillTankParams(t_end=0.3)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, correction=CorrectionKind.NONE))
    model, cfg, f0 = still_tank.build(p)
    out = simulate_flow(model, cfg, f0, still_tank.steps(p, model), chunk=400, progress=False)
    assert np.max(out.records["max_speed"]) > 0.03 * np.sqrt(9.81 * p.depth)


def test_dam_break_front_against_martin_moyce():
    """Surge front within 10 % of Martin & Moyce (1952) for T <= 3 (dx = 1 cm, float32).
    Measured: 2.8 % at dx = 1 cm, 11.6 % at 5 mm (the front runs faster as dx falls; the
    seed's wall state and raw slopes: 3.7 % and 9.4 %, docs/theory.md §1.11)."""
    p = dam_break.DamBreakParams(t_end=0.26)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.01))
    model, cfg, f0 = dam_break.build(p)
    out = simulate_flow(
        model, cfg, f0, dam_break.steps(p, model), chunk=500, monitor=dam_break.monitor_fn(p), progress=False
    )
    r = out.records
    err = dam_break.errors(p, r, None, r["t"])
    assert err["front_points_compared"] == 4
    assert err["front_error_max_T_le_3"] < 0.10
    e = r["kinetic"] + r["internal"] + r["potential"]
    assert np.max(e - e[0]) <= 1e-4 * abs(e[0])  # never above the initial energy (Riemann dissipation)
