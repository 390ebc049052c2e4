"""2-D SPH-ALE: kernel identities on a lattice, the truncated-kernel wall identity (with
corners) and exact momentum exchange with the walls (the long runs: test_fluid_2d_runs.py)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi import fluid as fl
from jaxfsi.fluid import boundary, verlet
from jaxfsi.fluid import correction as fc
from jaxfsi.fluid import rates as fr
from jaxfsi.fluid.cells import make_grid
from jaxfsi.fluid.geometry import hydrostatic_state, lattice_block, polyline_facets, rectangle_outline
from jaxfsi.profiling import fusion_instructions


def lattice_sums(h_over_dx):
    """Kernel sums of the centre particle of a full lattice (dx = 1)."""
    kernel = fl.WendlandC2(2)
    n = 6
    k = np.arange(-n, n + 1, dtype=np.float64)
    gx, gy = np.meshgrid(k, k, indexing="ij")
    rel = np.stack([gx.ravel(), gy.ravel()], 1)  # x_j - x_i
    r = np.hypot(rel[:, 0], rel[:, 1])
    w = np.asarray(kernel.w(jnp.asarray(r), h_over_dx))
    g = np.asarray(kernel.g(jnp.asarray(r), h_over_dx))  # grad_i W_ij = g rel
    return kernel, rel, r, w, g


@pytest.mark.parametrize(("h_over_dx", "quadrature"), [(1.2, 0.02), (1.5, 0.006), (2.0, 0.0015)])
def test_kernel_normalisation_and_gradient_identities_2d(h_over_dx, quadrature):
    """On a full lattice: sum omega W = 1 (to the lattice's quadrature error), sum omega
    grad W = 0 exactly, and sum omega (x_j - x_i) (x) grad_i W / beta = I exactly."""
    kernel, rel, r, w, g = lattice_sums(h_over_dx)
    assert abs(w.sum() - 1.0) < quadrature  # measured: 1.8 %, 0.51 %, 0.12 % (falls with h/dx)
    grad = g[:, None] * rel
    assert np.max(np.abs(grad.sum(0))) < 1e-12
    beta = fl.lattice_beta(kernel, h_over_dx)
    tensor = np.einsum("pa,pb->ab", rel, grad) / beta
    np.testing.assert_allclose(tensor, np.eye(2), atol=1e-12)
    # G(r) = -W'(r)/r, the form the pair passes use
    keep = r > 0
    dw = np.asarray(kernel.dw(jnp.asarray(r[keep]), h_over_dx))
    np.testing.assert_allclose(g[keep], -dw / r[keep], rtol=1e-12)


def tank(dx=0.02, width=0.4, height=0.4, depth=0.3, correction=None, g=9.81, c0=20.0):
    """A water block at rest in a closed tank, float64, with its lists built."""
    h = 1.5 * dx
    kernel = fl.WendlandC2(2)
    model = fl.SPHALE(
        eos=fl.TaitEOS(rho0=1000.0, c0=c0),
        kernel=kernel,
        h=h,
        beta=fl.lattice_beta(kernel, 1.5),
        gravity=jnp.array([0.0, -g]),
        correction=correction or fc.NoCorrection(),
    )
    facets = polyline_facets(rectangle_outline(width, height), dx)
    walls = fl.FluidWalls(rigid=facets, pressure_n=jnp.zeros((0, 2)), pressure_s=jnp.zeros(0), pressure_p=jnp.zeros(0))
    x = lattice_block([0.0, 0.0], [width, depth], dx)
    state = hydrostatic_state(x, dx, model.eos, g, depth, jnp.float64)
    grid = make_grid([-2 * h, -2 * h], [width + 2 * h, height + 2 * h], 2 * h)
    cfg = verlet.SearchConfig(grid, 2 * h, 0.0, 40, 16, 16, 8, row_capacity=state.x.shape[0])
    lists = verlet.build(cfg, state.x, facets.x)
    assert not bool(lists.overflow)
    return model, walls, state, lists, cfg


def test_wall_identity_2d_with_corners():
    """sum_j omega_j grad_i W_ij + sum_k s_k w_ik n_k = 0 for every particle of a tank below
    the free-surface layer (whose deficit is not the walls'), with the lattice-consistent
    weight: round-off next to flat walls, < 1e-5 of the deficit at the corners (the smooth
    pseudo-inverse, RANK_TOLERANCE); the seed's W_ik misses it by percents."""
    model, walls, state, lists, _ = tank()
    c = boundary.stage(model, lists.pairs, walls, state, lists.facets)
    g = c.relation.geom
    n = state.x.shape[0]
    wall_sum = lists.facets.put(jnp.stack([jnp.sum(c.relation.w * g.s * g.n[a], axis=0) for a in range(2)], 1), n)
    x = np.asarray(state.x)
    support = 2 * 1.5 * 0.02
    below = x[:, 1] < 0.3 - support
    corner = ((x[:, 0] < support) | (x[:, 0] > 0.4 - support)) & (x[:, 1] < support)
    resid = np.abs(np.asarray(c.fields.deficit + wall_sum))
    scale = float(jnp.max(jnp.abs(c.fields.deficit)))
    assert np.max(resid[below & ~corner]) < 1e-12 * scale
    assert np.max(resid[corner]) < 1e-5 * scale
    near_wall = below & ((x[:, 0] < support) | (x[:, 0] > 0.4 - support) | (x[:, 1] < support))
    seed = dataclasses.replace(model, wall_weight=fl.KernelWallWeight())
    c_seed = boundary.stage(seed, lists.pairs, walls, state, lists.facets)
    seed_sum = lists.facets.put(jnp.stack([jnp.sum(c_seed.relation.w * g.s * g.n[a], axis=0) for a in range(2)], 1), n)
    assert np.max(np.abs(np.asarray(c.fields.deficit + seed_sum)[near_wall])) > 1e-2 * scale


def test_momentum_exchange_with_walls_is_exact_2d():
    """Without gravity or correction the interior forces are antisymmetric: per RK2 step the
    fluid's momentum changes by minus the impulse of its facet pressures (round-off)."""
    model, walls, state, lists, _ = tank(g=0.0)
    rng = np.random.default_rng(0)
    state = dataclasses.replace(state, v=jnp.asarray(rng.normal(0.0, 0.5, state.v.shape)))
    dt = 0.25 * model.h / 20.0

    @jax.jit
    def step(s):
        r0, _, _ = boundary.stage_rates(model, lists.pairs, walls, s, lists.facets)
        half = fr.advance(s, r0, 0.5 * dt)
        r1, c1, p_k = boundary.stage_rates(model, lists.pairs, walls, half, lists.facets)
        impulse = dt * jnp.sum(p_k[:, None] * c1.facets.s[:, None] * c1.facets.n, axis=0)
        return fr.advance(s, r1, dt), impulse

    s = state
    for _ in range(5):
        new, impulse = step(s)
        dp = fr.momentum(new) - fr.momentum(s)
        scale = float(jnp.sum(new.mass) * 0.5)
        assert float(jnp.max(jnp.abs(dp + impulse))) < 1e-11 * scale
        s = new


def test_shared_wall_terms_are_computed_once_and_change_no_number(monkeypatch):
    """The facet relation and the stage's wall terms store their shared intermediates (wall
    weights, slot sums, solves, wall pressures) by dividing them by a one that XLA cannot fold
    (``vec.computed_once``): the compiled stage has fewer fusion instructions than with a
    constant one (XLA recomputes a cheap producer in each consumer), and its rates and facet
    pressures are bitwise the same (measured: 3,647 fusion instructions against 4,889). With
    the 2-D scenes' options (wall-tangent correction, hydrostatic wall state, sparse fill)."""
    from jaxfsi.fluid.wall_state import HydrostaticWallState

    model, walls, state, lists, _ = tank(dx=0.04, correction=fc.WallTangentRenormalisation())
    model = dataclasses.replace(
        model, wall_state=HydrostaticWallState(), wall_weight=fl.LatticeWallWeight(sparse_fill=0.28)
    )

    def compiled():
        fn = jax.jit(lambda s: boundary.stage_rates(model, lists.pairs, walls, s, lists.facets))
        exe = fn.lower(state).compile()
        rates, _, p_k = exe(state)
        return fusion_instructions(exe.as_text()), jax.tree.leaves((rates, p_k))

    size_once, out_once = compiled()
    monkeypatch.setattr(fr, "run_time_one", lambda x: jnp.ones((), x.dtype))  # folded away
    size_folded, out_folded = compiled()
    for a, b in zip(out_once, out_folded):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert size_once < 0.9 * size_folded, (size_once, size_folded)
