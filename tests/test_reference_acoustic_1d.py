"""Tests of the exact 1-D fluid column / elastic bar acoustic reference solution."""

import dataclasses
import time

import numpy as np
import pytest

from jaxfsi.reference.acoustic_1d import (
    Acoustic1D,
    LoadKind,
    event_times,
    fluid_field,
    interface_history,
    solid_field,
    total_energy,
)

REL = 1e-12
UNIFORM = Acoustic1D()
HELD = Acoustic1D(load=LoadKind.HELD)
SOFT = Acoustic1D(E=1e8)
STIFF = Acoustic1D(E=2e11)
MATCHED = Acoustic1D(rho_s=1000.0, E=2.25e9)  # c_s = 1500, z_s = z_f
ALL = [
    UNIFORM,
    HELD,
    SOFT,
    STIFF,
    MATCHED,
    dataclasses.replace(SOFT, load=LoadKind.HELD),
    dataclasses.replace(STIFF, load=LoadKind.HELD),
    dataclasses.replace(MATCHED, load=LoadKind.HELD),
]


def test_properties():
    assert UNIFORM.c_s == pytest.approx(5000.0, rel=REL)
    assert UNIFORM.z_f == pytest.approx(1.5e6, rel=REL)
    assert UNIFORM.z_s == pytest.approx(13.5e6, rel=REL)
    assert UNIFORM.T_f == pytest.approx(1.0 / 1500.0, rel=REL)
    assert UNIFORM.T_s == pytest.approx(2e-4, rel=REL)
    assert MATCHED.z_s == pytest.approx(MATCHED.z_f, rel=REL)


def test_uniform_check_values():
    # intervals: [0,0.4) [0.4,0.8) [0.8,1.2) [1.2,1.333) [1.333,1.6) ms
    p, v, u = interface_history(UNIFORM, [-1e-4, 0.1e-3, 0.3e-3, 0.5e-3, 1.0e-3, 1.3e-3, 1.4e-3])
    p_exp = [20e6, 18e6, 18e6, 21.6e6, 18.72e6, 21.024e6, 17.424e6]
    # after 2 T_f: f = g(0+) = 8 MPa, g_s = f_s on [0.8, 1.2) = 15.12 MPa
    v_exp = [0.0, 4 / 3, 4 / 3, -16 / 15, 2 * (10 - 3.6) / 15, 2 * (10 - 15.12) / 15, 2 * (8 - 15.12) / 15]
    np.testing.assert_allclose(p, p_exp, rtol=REL)
    np.testing.assert_allclose(v, v_exp, rtol=REL, atol=0.0)
    assert v[3] < 0.0  # bar reflection reverses the interface velocity
    assert u[0] == 0.0
    assert u[2] == pytest.approx(4 / 3 * 0.3e-3, rel=REL)
    assert u[3] == pytest.approx(4 / 3 * 0.4e-3 - 16 / 15 * 0.1e-3, rel=REL)
    ev = event_times(UNIFORM, 1.5e-3)
    np.testing.assert_allclose(ev, [0.0, 0.4e-3, 0.8e-3, 1.2e-3, 2 / 1500], rtol=REL, atol=0.0)


def test_held_check_values():
    p, v, u = interface_history(HELD, [-1e-4, 0.0, 0.6e-3, 0.7e-3])
    np.testing.assert_array_equal(p[:3], 0.0)
    np.testing.assert_array_equal(v[:3], 0.0)
    np.testing.assert_array_equal(u[:3], 0.0)
    assert p[3] == pytest.approx(36e6, rel=REL)
    assert v[3] == pytest.approx(2 * 20e6 / 15e6, rel=REL)
    assert u[3] == pytest.approx(v[3] * (0.7e-3 - 1 / 1500), rel=REL)
    assert event_times(HELD, 1e-3)[0] == pytest.approx(1 / 1500, rel=REL)


def test_matched_impedance_no_reflection():
    # z_f = z_s: the interface is transparent, p_I = p0/2 until the first end reflection
    t_first = 2 * min(MATCHED.T_f, MATCHED.T_s)
    t = np.linspace(0.0, 0.999 * t_first, 50)
    p, v, _ = interface_history(MATCHED, t)
    np.testing.assert_allclose(p, 10e6, rtol=REL)
    np.testing.assert_allclose(v, 10e6 / 1.5e6, rtol=REL)
    # no reflected wave in the fluid: p = p0/2 where the interface wave has arrived
    pf, _ = fluid_field(MATCHED, -0.3, 0.5 * t_first)
    assert pf == pytest.approx(10e6, rel=REL)
    pm, vm, _ = interface_history(dataclasses.replace(MATCHED, load=LoadKind.HELD), 1.2 * MATCHED.T_f)
    assert pm == pytest.approx(20e6, rel=REL)  # held shock is fully transmitted
    assert vm == pytest.approx(20e6 / 1.5e6, rel=REL)


@pytest.mark.parametrize("pr", ALL, ids=lambda p: f"{p.load.value}-E{p.E:g}-rho{p.rho_s:g}")
def test_displacement_is_integral_of_velocity(pr):
    t = np.linspace(0.0, 5e-3, 200_001)
    dt = t[1] - t[0]
    _, v, u = interface_history(pr, t)
    u_trap = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
    # trapezoid error: at most |jump| * dt / 2 per jump of v_I, summed up to 5 ms
    tol = dt * np.sum(np.abs(np.diff(v))) + 1e-15
    np.testing.assert_allclose(u, u_trap, rtol=0.0, atol=tol)
    assert np.max(np.abs(u)) > 100 * tol


@pytest.mark.parametrize("pr", ALL, ids=lambda p: f"{p.load.value}-E{p.E:g}-rho{p.rho_s:g}")
def test_energy_conserved(pr):
    e0 = total_energy(pr, 0.0, n=4000)
    uniform = pr.load is LoadKind.UNIFORM
    if uniform:
        assert e0 == pytest.approx(pr.area * pr.L_f * pr.p0**2 / (2 * pr.rho_f * pr.c_f**2), rel=1e-9)
    else:
        assert e0 == 0.0
    for t in [1e-4, 0.37e-3, 0.9e-3, 1.5e-3, 2.2e-3, 3.3e-3, 5e-3]:
        e = total_energy(pr, t, n=4000)
        # HELD: compare against the work done so far (p0^2 A t / z_f until the first return)
        scale = abs(e0) if uniform else pr.p0**2 * pr.area * min(t, pr.T_f) / pr.z_f
        assert abs(e - e0) <= 1e-6 * scale, (t, e, e0)


@pytest.mark.parametrize("pr", ALL, ids=lambda p: f"{p.load.value}-E{p.E:g}-rho{p.rho_s:g}")
def test_fields_match_interface_and_boundaries(pr):
    t = np.linspace(0.0123e-3, 4.9e-3, 397)  # generic times, away from jumps
    p_i, v_i, _ = interface_history(pr, t)
    pf, vf = fluid_field(pr, 0.0, t)
    sig, vs = solid_field(pr, 0.0, t)
    np.testing.assert_allclose(pf, p_i, rtol=REL, atol=REL * pr.p0)
    np.testing.assert_allclose(-sig, p_i, rtol=REL, atol=REL * pr.p0)
    vscale = REL * pr.p0 / min(pr.z_f, pr.z_s)
    np.testing.assert_allclose(vf, v_i, rtol=REL, atol=vscale)
    np.testing.assert_allclose(vs, v_i, rtol=REL, atol=vscale)
    _, v_clamp = solid_field(pr, pr.L_s, t)
    np.testing.assert_allclose(v_clamp, 0.0, rtol=0.0, atol=vscale)
    p_end, v_end = fluid_field(pr, -pr.L_f, t)
    if pr.load is LoadKind.UNIFORM:
        np.testing.assert_allclose(v_end, 0.0, rtol=0.0, atol=vscale)
    else:
        np.testing.assert_allclose(p_end, pr.p0, rtol=REL)
    # broadcasting: x column against t row
    x = np.linspace(-pr.L_f, 0.0, 7)[:, None]
    pg, vg = fluid_field(pr, x, t[None, :])
    assert pg.shape == vg.shape == (7, t.size)


def test_fields_initial_state_and_held_front():
    x = np.linspace(-1.0, 0.0, 11)
    p, v = fluid_field(UNIFORM, x, -1e-3)
    np.testing.assert_array_equal(p, 20e6)
    np.testing.assert_array_equal(v, 0.0)
    s, vs = solid_field(UNIFORM, np.linspace(0.0, 1.0, 11), -1e-3)
    np.testing.assert_array_equal(s, 0.0)
    np.testing.assert_array_equal(vs, 0.0)
    # held shock front at x = -L_f + c_f t: p0 behind, 0 ahead, v = p0 / z_f behind
    t = 0.3e-3
    p, v = fluid_field(HELD, np.array([-0.8, -0.4]), t)
    np.testing.assert_allclose(p, [20e6, 0.0], rtol=REL)
    np.testing.assert_allclose(v, [20e6 / 1.5e6, 0.0], rtol=REL)
    # bar wave front at x = c_s t after the UNIFORM load: sigma = -18 MPa behind
    s, vs = solid_field(UNIFORM, np.array([0.4, 0.6]), 0.1e-3)
    np.testing.assert_allclose(s, [-18e6, 0.0], rtol=REL)
    np.testing.assert_allclose(vs, [4 / 3, 0.0], rtol=REL)
    with pytest.raises(ValueError):
        fluid_field(UNIFORM, 0.5, 1e-3)
    with pytest.raises(ValueError):
        solid_field(UNIFORM, -0.5, 1e-3)


def test_fast_long_history():
    t = np.linspace(0.0, 20e-3, 10_000)
    for pr in (UNIFORM, HELD, STIFF):
        start = time.perf_counter()
        fresh = dataclasses.replace(pr, L_f=pr.L_f * (1 + 1e-9))  # not in the cache yet
        p, v, u = interface_history(fresh, t)
        assert time.perf_counter() - start < 1.0
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(u))
    assert event_times(STIFF, 20e-3).size > 50


@pytest.mark.parametrize("name", ["rho_f", "c_f", "L_f", "rho_s", "E", "L_s", "area"])
@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_invalid_parameters(name, bad):
    with pytest.raises(ValueError, match=name):
        Acoustic1D(**{name: bad})


def test_p0_any_real():
    pr = Acoustic1D(p0=-5e6)
    p, _, _ = interface_history(pr, 0.1e-3)
    assert p == pytest.approx(-4.5e6, rel=REL)
    assert Acoustic1D(load="held").load is LoadKind.HELD
