"""Scene hydrostatic-plate (physics.md §6.2): a 2 m water column on a clamped elastic plate.

Coarse fluid (dx = 0.1 m: 200 particles) and short runs; benchmarks/speed_vs_error_2d.py has
the longer measurements. The reference of the time mean is the static FE solution of the same
Q9 40 x 2 mesh under rho g H + self-weight (-7.037e-5 m); the continuum values (plate theory
-6.86e-5, Timoshenko -7.11e-5) differ from it by the mesh and the beam-theory assumptions.
"""

import dataclasses

import numpy as np
import pytest

from jaxfsi.runner import energy_series
from jaxfsi.scenes import hydrostatic_plate as hp
from jaxfsi.scenes.tank_2d import SlopeKind, WallStateKind
from jaxfsi.simulate import simulate

#: coarse fluid for the tests
COARSE = hp.FluidParams(dx=0.1)
#: the same with the seed's near-wall options (before docs/theory.md §1.13)
SEED_NEAR_WALL = dataclasses.replace(COARSE, wall_state=WallStateKind.PARTICLE, slopes=SlopeKind.RAW)
#: the window of the scheme comparison (same-step at dt_s = 1.4e-6 s is the expensive run:
#: 1422 steps). Measured at 2 ms / 4 ms: time means 0.12 % / 0.07 % apart, series 2.3e-5 /
#: 3.7e-5 apart, the same energy figures (they are set in the first steps)
T_COMPARE = 0.002


@pytest.fixture(scope="module")
def coarse():
    """The model at t = 0 (shared by every run: it does not depend on the scheme)."""
    return hp.assemble(hp.HydrostaticPlateParams(fluid=COARSE))


def run(coarse, params):
    hp.validate(params)
    model, f0, s0 = coarse
    scheme = hp.scheme(params)
    n = int(round(params.t_end / float(scheme.dt_macro)))
    out = simulate(model, scheme, f0, s0, n, progress=False)
    return out, model, scheme


@pytest.fixture(scope="module")
def long_mgc(coarse):
    """MGC with m from both stability limits (m ~ 1000 at dx = 0.1), 1 s: six of the
    column's acoustic periods 4H/c0 = 0.16 s, so that the time mean over its second half is a
    mean over the column's oscillation (a window of a few ms is not: it samples it)."""
    p = hp.HydrostaticPlateParams(fluid=COARSE, t_end=1.0, snapshots=0)
    out, model, scheme = run(coarse, p)
    return p, out, model, scheme


@pytest.fixture(scope="module")
def pair():
    """Same-step and MGC m = 20 at the same solid step over the same short window, with the
    seed's near-wall options (particle wall state, raw slopes): these tests are of the
    coupling schemes' energy, and the tanks' hydrostatic wall state does work of its own
    (docs/theory.md §1.11: with it the same-step total less its interface energy rises by
    1.46e-4 J at step 68, with the wall-rows slopes alone by 0; the 1 s MGC run of
    ``long_mgc``, with the scene's defaults, never rises)."""
    base = hp.HydrostaticPlateParams(fluid=SEED_NEAR_WALL, t_end=T_COMPARE, mean_from=0.0)
    model = hp.assemble(base)
    ss = run(model, dataclasses.replace(base, scheme=hp.SchemeKind.SAME_STEP))
    mgc = run(model, dataclasses.replace(base, scheme=hp.SchemeKind.MGC, m=20, dt_s=float(ss[2].dt_s)))
    return base, ss, mgc


def test_static_reference_is_the_continuum_value():
    """The static FE solution of the scene's mesh is the 2-D continuum value of docs/solid_2d.md
    (-7.037e-5 m), 1 % below Timoshenko and 2.6 % beyond plate theory."""
    p = hp.HydrostaticPlateParams()
    fe, top = hp.static_deflection(p)
    eb, timo = hp.plate_theory(p)
    assert fe == pytest.approx(-7.037e-5, rel=1e-3)
    assert eb == pytest.approx(hp.PLATE_THEORY, rel=1e-3)
    assert timo == pytest.approx(hp.TIMOSHENKO, rel=1e-3)
    # the wet top surface sags 0.24 % less than the mid-surface: at mid-span the top fibre is
    # compressed along x and (plane strain, Poisson) thickens, which outweighs the pressure's
    # through-thickness compression (~ p t / E' = 1.3e-8 m)
    assert 0.0 < top - fe < 0.005 * abs(fe)


def test_column_weight_is_the_compressed_lattice(coarse):
    """The modelled column (masses rho(rho0 g (H - y)) dx^2) weighs rho0 g H (1 + ~g H/(2 c0^2)):
    +0.386 % at c0 = 50 m/s (the estimate 0.392 % to 2 %; measured +0.3864 % at dx = 0.1 and 0.05),
    and the plate's static FE deflection under it is 0.36 % deeper than under rho0 g H."""
    p = hp.HydrostaticPlateParams(fluid=COARSE)
    q0 = p.fluid.rho0 * p.fluid.g * p.fluid.depth
    q = hp.column_pressure(p)
    assert q / q0 - 1.0 == pytest.approx(p.fluid.g * p.fluid.depth / (2.0 * p.fluid.c0**2), rel=0.02)
    _, f0, _ = coarse
    assert q == pytest.approx(p.fluid.g * float(np.sum(np.asarray(f0.mass))) / p.plate.span, rel=1e-12)
    fe, fe0 = hp.static_deflection(p, q)[0], hp.static_deflection(p)[0]
    self_weight = p.plate.rho * p.plate.thickness * p.fluid.g
    # linear in the load, to the static solve's tolerance (measured 2.5e-6 relative)
    assert fe / fe0 - 1.0 == pytest.approx((q + self_weight) / (q0 + self_weight) - 1.0, rel=1e-5)


def test_time_mean_deflection_matches_the_static_solution(long_mgc):
    """The mid-span deflection oscillates about the static value of the column's own weight;
    its time mean over [0.5, 1] s is within 2.5e-3 of that FE solution at this coarse
    spacing (measured +2.29e-3; +5.91e-3 of the nominal rho0 g H one; at dx = 0.05: -6.5e-4,
    docs/theory.md §1.13), and the oscillation about it (rms over that half) is 9.31e-7 m
    (to 5 %: a regression check of the ringing, which a change of scheme or fluxes moves)."""
    p, out, _, _ = long_mgc
    r = out.records
    errs = hp.errors(p, hp.monitors(r), hp.reference_series(p, r["t"]))
    assert abs(errs["mean_error_fe"]) < 2.5e-3  # measured 2.29e-3
    assert errs["oscillation_rms_m"] == pytest.approx(9.31e-7, rel=0.05)  # measured 9.31e-7 m


def test_fixed_neighbour_lists_stay_valid_for_one_second(long_mgc):
    """With the near-wall options of docs/theory.md §1.11 no particle creeps out of the
    default skin (0.3 h) in 1 s: the largest displacement is 4.4 mm against half the skin,
    22.5 mm (with the seed's options it was 24.2 mm: the lists were no longer valid)."""
    p, out, model, _ = long_mgc
    c = hp.check(p, model, out.state)
    assert c["neighbour_lists_valid"], c
    assert c["max_particle_displacement_m"] < 0.25 * c["skin_m"]  # measured 0.098 skin


def test_energy_never_rises_mgc(long_mgc):
    """Total energy (fluid kinetic + internal + gravity potential, solid E_alg + potential of
    its weight) never exceeds its initial value by more than 1e-12 of |E0| (round-off of the
    ~2e4 J/m potential); MGC's interface energy is zero to round-off every step."""
    _, out, _, _ = long_mgc
    e = energy_series(out.records)
    e0 = e["total"][0]
    rise = e["total"] - e0 - np.cumsum(out.records["solid_rebase"])
    assert rise.max() < 1e-12 * abs(e0)
    assert e["total"][-1] < e0  # the Riemann fluxes dissipate the released energy
    scale = np.abs(out.records["work_fluid"]).max()
    assert np.abs(e["interface"]).max() < 1e-9 * scale


def test_mgc_m20_matches_same_step(pair):
    """MGC with m = 20 against same-step at the same solid step over 2 ms: time means within
    0.3 % (measured 0.116 %), the series' relative L2 difference within 6e-5 (measured
    2.28e-5)."""
    base, (ss, _, _), (mg, _, _) = pair
    w_ss, w_mg = hp.monitors(ss.records)["midspan_deflection"], hp.monitors(mg.records)["midspan_deflection"]
    t_ss, t_mg = ss.records["t"], mg.records["t"]
    m_ss, m_mg = hp.time_mean(base, t_ss, w_ss), hp.time_mean(base, t_mg, w_mg)
    assert abs(m_mg - m_ss) < 3e-3 * abs(m_ss)  # measured 1.16e-3
    w_ss_on_mg = np.interp(t_mg, t_ss, w_ss)
    assert np.linalg.norm(w_mg - w_ss_on_mg) / np.linalg.norm(w_ss_on_mg) < 6e-5  # measured 2.28e-5


def test_energy_never_rises_same_step_and_mgc(pair):
    """No energy growth but the same-step interface injection, on the scale of the plate's
    static strain energy (0.395 J/m). MGC: the total never exceeds its initial value (1e-12 of
    |E0|, round-off). Same-step: the total minus its cumulative interface energy stays below
    its initial value but for a 9e-8 J blip in the impulsive start (steps 5-15: the fluid's RK2
    time error while nothing dissipates yet; 2.3e-7 of the strain energy, tolerance 1e-6);
    the total itself rises by at most its interface energy, 7.9e-6 J = 2e-5 of the strain
    energy, in the first steps (the seed's scheme is not neutral, physics.md §4; tolerance
    1e-4). MGC's interface energy is zero to round-off."""
    base, (ss, _, _), (mg, _, _) = pair
    e_ss, e_mg = energy_series(ss.records), energy_series(mg.records)
    scale = hp.static_strain_energy(base)
    rise_ss = e_ss["total"] - e_ss["total"][0]
    assert (rise_ss - e_ss["interface_cumulative"]).max() < 1e-6 * scale
    assert rise_ss.max() < 1e-4 * scale
    assert 0.0 < e_ss["interface_cumulative"][-1] < 1e-4 * scale
    rise_mg = e_mg["total"] - e_mg["total"][0] - np.cumsum(mg.records["solid_rebase"])
    assert rise_mg.max() < 1e-12 * abs(e_mg["total"][0])
    assert abs(e_mg["interface_cumulative"][-1]) < 1e-9 * np.abs(mg.records["work_fluid"]).max()


def test_bad_inputs_name_the_parameter():
    with pytest.raises(ValueError, match="fluid.c0"):
        hp.validate(hp.HydrostaticPlateParams(fluid=hp.FluidParams(c0=-1.0)))
    with pytest.raises(ValueError, match="dt_f/dt_s must be an integer"):
        hp.time_steps(hp.HydrostaticPlateParams(dt_f=1e-5, dt_s=0.3e-6))
    with pytest.raises(ValueError, match="dt_s must be in"):
        hp.time_steps(hp.HydrostaticPlateParams(scheme=hp.SchemeKind.MGC, dt_s=2e-6, m=20))
    with pytest.raises(ValueError, match="m must be 1"):
        hp.time_steps(hp.HydrostaticPlateParams(scheme=hp.SchemeKind.SAME_STEP, m=20))
    with pytest.raises(ValueError, match="plate.nu"):
        hp.validate(hp.HydrostaticPlateParams(plate=hp.PlateParams(nu=0.5)))


def test_seed_setting_steps():
    """The seed's setting: dt_f = 5e-7 s, the solid 20 x finer."""
    dt_f, dt_s, m = hp.time_steps(hp.HydrostaticPlateParams(dt_f=5e-7, m=20))
    assert (dt_f, m) == (5e-7, 20) and dt_s == pytest.approx(2.5e-8)
    # m alone: dt_f = min(fluid limit, 20 x solid limit)
    dt_f, dt_s, m = hp.time_steps(hp.HydrostaticPlateParams(m=20))
    assert m == 20 and dt_s <= hp.solid_limit(hp.HydrostaticPlateParams())
