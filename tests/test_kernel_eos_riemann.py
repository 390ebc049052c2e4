"""Kernel, EOS and Riemann solver against identities they must satisfy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.fluid import LinearEOS, TaitEOS, WendlandC2, lattice_beta
from jaxfsi.fluid.riemann import acoustic, wall_pressure


@pytest.mark.parametrize("dim", [1, 2])
def test_kernel_integrates_to_one(dim):
    """Midpoint quadrature on a fine lattice (h/dx = 40): the kernel's integral is 1."""
    k = WendlandC2(dim=dim)
    h, dx = 1.0, 1.0 / 40
    g = (np.arange(-90, 90) + 0.5) * dx
    if dim == 1:
        total = float(jnp.sum(k.w(jnp.abs(jnp.asarray(g)), h))) * dx
    else:
        X, Y = np.meshgrid(g, g)
        total = float(jnp.sum(k.w(jnp.asarray(np.hypot(X, Y)), h))) * dx * dx
    assert abs(total - 1.0) < 1e-5


def test_lattice_partition_of_unity_error_shrinks_with_h():
    """On a unit lattice the sum of W is not exactly 1; its error falls as h/dx grows."""
    k = WendlandC2(dim=1)
    x = jnp.asarray(np.abs(np.arange(-20, 21) * 1.0))
    errs = [abs(float(jnp.sum(k.w(x, f))) - 1.0) for f in (1.5, 2.0, 3.0)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] < 4e-3


@pytest.mark.parametrize("dim", [1, 2])
def test_kernel_derivative_matches_finite_difference(dim):
    k = WendlandC2(dim=dim)
    r = jnp.linspace(0.05, 2.95, 40)
    h = 1.5
    dw_ad = jax.vmap(jax.grad(lambda rr: k.w(rr, h)))(r)
    np.testing.assert_allclose(k.dw(r, h), dw_ad, rtol=1e-12, atol=1e-14)
    assert float(k.dw(jnp.asarray(0.0), h)) == 0.0
    assert float(k.w(jnp.asarray(2 * h), h)) == 0.0


def test_lattice_beta_values_from_the_notes():
    k = WendlandC2(dim=1)
    assert lattice_beta(k, 1.5) == pytest.approx(0.9877, abs=1e-4)
    assert lattice_beta(k, 1.2) == pytest.approx(0.980, abs=1e-3)
    assert lattice_beta(k, 2.0) == pytest.approx(0.996, abs=1e-3)


def test_lattice_beta_is_cached_per_precision():
    """beta computed while float64 is off (float32 kernel values: 5e-8 off in 1-D, 1.4e-7 in
    2-D, measured) is not reused once float64 is on: in 1-D at h = 1.5 dx it is then 80/81
    to round-off. (A float32 value reused in float64 runs once put 4e-7 between the same
    run in two processes.)"""
    k = WendlandC2(dim=1)
    h_over_dx = 1.5 + 1e-12  # a ratio no other test has cached
    jax.config.update("jax_enable_x64", False)
    try:
        b32 = lattice_beta(k, h_over_dx)
    finally:
        jax.config.update("jax_enable_x64", True)
    b64 = lattice_beta(k, h_over_dx)
    assert b64 == pytest.approx(80.0 / 81.0, rel=1e-11)  # 1e-12 off 1.5: a 1e-12 shift at most
    assert abs(b32 - 80.0 / 81.0) > 1e-9  # the float32 value (5.2e-8 off)
    assert abs(b32 - b64) < 1e-6


@pytest.mark.parametrize(
    "eos",
    [LinearEOS(rho0=1000.0, c0=1500.0, p_ref=2e7), LinearEOS(rho0=1000.0, c0=1500.0), TaitEOS(rho0=1000.0, c0=50.0)],
)
def test_eos_inverse_energy_and_sound_speed(eos):
    rho = jnp.linspace(0.99, 1.01, 11) * 1000.0
    np.testing.assert_allclose(eos.density(eos.pressure(rho)), rho, rtol=1e-13)
    # de/drho = p / rho^2 and e = 0 at p = 0
    de = jax.vmap(jax.grad(eos.internal_energy))(rho)
    np.testing.assert_allclose(de, eos.pressure(rho) / rho**2, rtol=1e-7, atol=1e-9)
    assert abs(float(eos.internal_energy(eos.density(0.0)))) < 1e-9
    # c^2 = dp/drho
    dp = jax.vmap(jax.grad(eos.pressure))(rho)
    np.testing.assert_allclose(eos.sound_speed(rho) ** 2, dp, rtol=1e-12)


def test_acoustic_riemann_solver():
    z = 1.5e6
    # equal impedances: u_E = mean + dp/(2Z), p_E = mean + Z du/2
    u_e, p_e = acoustic(z, 1.0, 2e7, z, -1.0, 1e7)
    assert float(u_e) == pytest.approx(0.0 + (2e7 - 1e7) / (2 * z), rel=1e-14)
    assert float(p_e) == pytest.approx(1.5e7 + z * 2.0 / 2, rel=1e-14)
    # both characteristic relations hold for unequal impedances
    zl, zr, ul, ur, pl, pr = 1.5e6, 1.35e7, 0.3, -0.2, 2e7, 1.8e7
    u_e, p_e = acoustic(zl, ul, pl, zr, ur, pr)
    assert float(p_e + zl * u_e) == pytest.approx(pl + zl * ul, rel=1e-14)
    assert float(p_e - zr * u_e) == pytest.approx(pr - zr * ur, rel=1e-14)
    # mirror symmetry: swapping sides flips the velocity, keeps the pressure
    u2, p2 = acoustic(zr, -ur, pr, zl, -ul, pl)
    assert float(u2) == pytest.approx(-float(u_e), rel=1e-13)
    assert float(p2) == pytest.approx(float(p_e), rel=1e-13)


def test_wall_partial_riemann():
    # a wall moving into the fluid at the fluid's own velocity leaves the pressure unchanged
    assert float(wall_pressure(2e7, 1.5e6, 1.0, 1.0)) == 2e7
    # a rigid wall against fluid moving into it at 1 m/s: p + Z
    assert float(wall_pressure(2e7, 1.5e6, 1.0, 0.0)) == pytest.approx(2e7 + 1.5e6)
