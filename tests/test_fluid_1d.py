"""1-D SPH-ALE fluid on its own: still water stays still, momentum is conserved, waves run at c0."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi import fluid as fl


def column(n=200, p0=2e7, wall_weight=None, beta=True, v0=None):
    """Water column [-1, 0] between two rigid walls, uniform pressure p0, velocity v0(x)."""
    dx = 1.0 / n
    h_f = 1.5
    k = fl.WendlandC2(dim=1)
    model = fl.SPHALE(
        eos=fl.LinearEOS(rho0=1000.0, c0=1500.0, p_ref=p0),
        kernel=k,
        h=h_f * dx,
        beta=fl.lattice_beta(k, h_f) if beta else 1.0,
        gravity=jnp.zeros(1),
        wall_weight=wall_weight or fl.LatticeWallWeight(),
    )
    x = -1.0 + (np.arange(n) + 0.5) * dx
    v = np.zeros(n) if v0 is None else v0(x)
    state = fl.FluidState(
        x=jnp.asarray(x[:, None]),
        v=jnp.asarray(v[:, None]),
        omega=jnp.full(n, dx),
        mass=jnp.full(n, 1000.0 * dx),
        wall_x=jnp.zeros((0, 1)),
    )
    walls = fl.FluidWalls(
        rigid=fl.WallFacets(x=jnp.asarray([[-1.0], [0.0]]), n=jnp.asarray([[-1.0], [1.0]]), s=jnp.ones(2)),
        pressure_n=jnp.zeros((0, 1)),
        pressure_s=jnp.zeros(0),
        pressure_p=jnp.zeros(0),
    )
    nbr = fl.stencil_1d(n, fl.stencil_half_width(h_f))
    dt = 0.5 * h_f * dx / 1500.0
    return model, nbr, walls, state, dt


def run(model, nbr, walls, state, dt, steps):
    def body(s, _):
        return fl.rk2_step(model, nbr, walls, s, dt), None

    return jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps)[0])(state)


def test_still_fluid_stays_still():
    """|v| < 1e-10 m/s after 1000 steps at 20 MPa against rigid walls (lattice wall weight)."""
    model, nbr, walls, state, dt = column()
    out = run(model, nbr, walls, state, dt, 1000)
    assert float(jnp.max(jnp.abs(out.v))) < 1e-10


def test_seed_wall_weight_accelerates_a_still_fluid():
    """With the seed's W_ik the wall identity fails by ~2 % and the still fluid moves (why the
    lattice-consistent weight is the default): > 1e-2 m/s after 1000 steps."""
    model, nbr, walls, state, dt = column(wall_weight=fl.KernelWallWeight())
    out = run(model, nbr, walls, state, dt, 1000)
    assert float(jnp.max(jnp.abs(out.v))) > 1e-2


def test_wall_identity_is_exact_with_lattice_weights():
    """sum_j omega_j grad_i W_ij + sum_k s_k w_ik n_k = 0 for every particle (round-off)."""
    model, nbr, walls, state, _ = column()
    c = fl.boundary.stage(model, nbr, walls, state)
    g = c.relation.geom  # per slot (S_w, N)
    resid = c.fields.deficit[:, 0] + jnp.sum(c.relation.w * g.s * g.n[0], axis=0)
    assert float(jnp.max(jnp.abs(resid))) < 1e-9 * float(jnp.max(jnp.abs(c.fields.deficit)))
    # and the wall's facet relation reproduces the pressure of a uniform fluid at rest
    np.testing.assert_allclose(c.relation.g, 2e7, rtol=1e-12)


def test_momentum_change_equals_wall_impulse():
    """A moving column: the fluid's momentum changes exactly by the impulse of the wall
    pressures its update used (interior fluxes are antisymmetric)."""
    model, nbr, walls, state, dt = column(v0=lambda x: 2.0 * np.sin(np.pi * (x + 1.0)) ** 2)
    _, _, prs = walls.slices(0)

    def step(s):
        c0 = fl.boundary.stage(model, nbr, walls, s)
        v0 = fl.boundary.facet_velocities(walls, c0.relation, jnp.zeros(0))
        r0, _ = fl.stage_rates(model, s, nbr, c0.fields, c0.facets, c0.relation, v0, prs)
        half = fl.advance(s, r0, 0.5 * dt)
        c1 = fl.boundary.stage(model, nbr, walls, half)
        v1 = fl.boundary.facet_velocities(walls, c1.relation, jnp.zeros(0))
        r1, p_k = fl.stage_rates(model, half, nbr, c1.fields, c1.facets, c1.relation, v1, prs)
        new = fl.advance(s, r1, dt)
        return new, dt * jnp.sum(p_k[:, None] * c1.facets.s[:, None] * c1.facets.n, axis=0)

    s = state
    for _ in range(20):
        new, impulse = jax.jit(step)(s)
        dP = fl.momentum(new) - fl.momentum(s)
        scale = float(dt * 2e7)
        assert float(jnp.abs(dP + impulse)[0]) < 1e-10 * scale
        s = new
    assert float(jnp.max(jnp.abs(s.v))) > 0.1  # it did move


@pytest.mark.parametrize("beta, expect_slow", [(True, False), (False, True)])
def test_wave_speed_is_c0_with_lattice_beta(beta, expect_slow):
    """A pressure pulse's arrival time at the far wall: c0 with grad W / beta, beta c0 without."""
    n = 400
    model, nbr, walls, state, dt = column(n=n, p0=0.0, beta=beta)
    x = np.asarray(state.x[:, 0])
    rho = 1000.0 * (1.0 + 1e-4 * np.exp(-(((x + 0.8) / 0.02) ** 2)))
    state = eqx.tree_at(lambda s: s.mass, state, jnp.asarray(rho) * state.omega)
    # the right-going half of the pulse: track its peak over 0.4 ms
    t_end = 4e-4
    steps = int(round(t_end / dt))
    out = run(model, nbr, walls, state, dt, steps)
    p = np.asarray(model.eos.pressure(out.mass / out.omega))
    xs = np.asarray(out.x[:, 0])
    right = xs > -0.8
    i = np.argmax(np.where(right, p, -np.inf))
    # sub-cell peak by a parabola through the three samples
    a, b, c = p[i - 1], p[i], p[i + 1]
    x_peak = xs[i] + 0.5 * (a - c) / (a - 2 * b + c) * (xs[i + 1] - xs[i])
    speed = (x_peak + 0.8) / (steps * dt)
    if expect_slow:
        assert speed < 1500.0 * 0.995
    else:
        assert speed == pytest.approx(1500.0, rel=2e-3)
