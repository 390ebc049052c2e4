"""Truss solid and explicit Newmark against exact facts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi import solid as so


def bar(n=50, E=67.5e9, rho=2700.0):
    return so.uniform_bar(1.0, n, 0.01, so.LinearElastic(E=E, rho=rho), jnp.float64)


def test_closed_form_force_is_the_energy_gradient():
    b = bar()
    u = jnp.asarray(np.random.default_rng(0).normal(size=(51, 1))) * 1e-4
    np.testing.assert_allclose(b.internal_force(u), jax.grad(b.stored_energy)(u), rtol=1e-12, atol=1e-6)


def test_lumped_mass_and_limit():
    b = bar()
    assert float(jnp.sum(b.lumped_mass())) == pytest.approx(2700 * 0.01 * 1.0, rel=1e-14)
    assert float(b.critical_time_step()) == pytest.approx(0.02 / 5000.0, rel=1e-12)


def _free_vibration(dt_factor, steps):
    b = bar(n=20)
    free = jnp.ones((21, 1)).at[-1].set(0.0)
    model = so.SolidModel(mesh=b, free=free, f_body=jnp.zeros((21, 1)))
    x = np.asarray(b.X[:, 0])
    u0 = jnp.asarray(1e-4 * np.cos(np.pi * x / 2.0))[:, None]  # first mode of a free-clamped bar
    s = so.SolidState(u=u0, v=jnp.zeros_like(u0), a=model.accel(u0, jnp.zeros_like(u0)))
    dt = dt_factor * float(b.critical_time_step())
    zero = jnp.zeros_like(u0)

    def body(c, _):
        c = so.step(model, c, dt, zero)
        e = model.energy(c, dt)
        return c, (c.u[0, 0], e[0] + e[1] + e[2])

    _, (u_tip, energy) = jax.lax.scan(body, s, None, length=steps)
    e0 = sum(model.energy(s, dt))
    return np.asarray(u_tip), np.asarray(energy), float(e0), dt


def test_newmark_conserves_its_algorithmic_energy():
    _, energy, e0, _ = _free_vibration(0.9, 2000)
    assert np.max(np.abs(energy - e0)) < 1e-12 * e0


def test_leapfrog_form_is_newmark():
    """``newmark.leapfrog`` (the micro-steps' form, on ``w = v + dt/2 a``) gives the states of
    ``m`` Newmark steps under a constant load: 300 steps at 0.9 of the limit from a random
    state under an end load, u, v and a within 1e-11 of their scale (measured 1.0e-14,
    3.1e-14, 2.8e-14: round-off of the two orders of operations)."""
    from jaxfsi.solid import newmark

    b = bar(n=40)
    free = jnp.ones((41, 1)).at[0].set(0.0)
    model = so.SolidModel(mesh=b, free=free, f_body=jnp.zeros((41, 1)))
    rng = np.random.default_rng(1)
    u0 = jnp.asarray(rng.normal(size=(41, 1))) * 1e-5 * free
    v0 = jnp.asarray(rng.normal(size=(41, 1))) * 1e-2 * free
    f = jnp.zeros((41, 1)).at[-1].set(1e4)
    s = so.SolidState(u=u0, v=v0, a=model.accel(u0, f))
    dt = 0.9 * float(b.critical_time_step())
    ref = jax.lax.scan(lambda c, _: (so.step(model, c, dt, f), None), s, None, length=300)[0]
    got = newmark.leapfrog(model, s, dt, f, 300)
    for name in ("u", "v", "a"):
        r, g = np.asarray(getattr(ref, name)), np.asarray(getattr(got, name))
        assert np.max(np.abs(g - r)) < 1e-11 * np.max(np.abs(r)), name


def test_free_vibration_frequency_of_the_first_mode():
    """Free-clamped bar, first mode omega = pi c / (2 L): the discrete frequency within 0.5 %."""
    u, _, _, dt = _free_vibration(0.5, 4000)
    crossings = np.nonzero(np.diff(np.sign(u)) != 0)[0]
    period = 2.0 * np.mean(np.diff(crossings)) * dt
    exact = 2.0 * np.pi / (np.pi * 5000.0 / 2.0)
    assert period == pytest.approx(exact, rel=5e-3)


def test_time_step_above_the_limit_is_unstable():
    """Just above l_e/c_s the explicit scheme grows without bound (the limit is sharp)."""
    u, _, _, _ = _free_vibration(1.02, 3000)
    assert not np.all(np.isfinite(u)) or np.max(np.abs(u)) > 1.0


def test_chain_numbering_gives_the_general_passes():
    """The bar's slice passes (``chain``) equal the gather/scatter passes of the general
    element list: on the same bar with ``chain`` off to round-off, and on the bar with its
    elements listed in reverse order and each element's ends swapped (lengths by |dx|)."""
    import dataclasses

    b = bar()
    general = dataclasses.replace(b, chain=False)
    reordered = dataclasses.replace(general, elements=b.elements[::-1, ::-1])
    u = jnp.asarray(np.random.default_rng(1).normal(size=(51, 1))) * 1e-4
    for other in (general, reordered):
        np.testing.assert_allclose(b.internal_force(u), other.internal_force(u), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(b.lumped_mass(), other.lumped_mass(), rtol=1e-14)
        assert float(b.stored_energy(u)) == pytest.approx(float(other.stored_energy(u)), rel=1e-12)
    np.testing.assert_allclose(b.element_stress(u), general.element_stress(u), rtol=1e-14)
    np.testing.assert_allclose(b.element_stress(u), -reordered.element_stress(u)[::-1], rtol=1e-12)


def test_chain_numbering_is_checked():
    b = bar()
    with pytest.raises(ValueError, match="chain"):
        so.Truss1D(X=b.X, elements=b.elements[::-1], area=0.01, material=b.material, chain=True)
