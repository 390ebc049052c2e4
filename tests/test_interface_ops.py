"""The interface operators that GC's micro-steps use (jaxfsi/coupling/interface.py), against
the nodal forms they replace, on the 2-D plate's wet surface (40 Q9 facets, 405 nodes)."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.coupling.interface import multiplier_solve, solve_multiplier
from jaxfsi.scenes import hydrostatic_plate as hp
from jaxfsi.scenes.params import Precision


@pytest.fixture(scope="module")
def plate():
    p = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=0.1), t_end=1e-3, snapshots=0)
    model, scheme, f0, s0 = hp.build(dataclasses.replace(p, precision=Precision.FLOAT64))
    return model, s0


def test_facet_node_load_is_the_nodal_load(plate):
    """``InterfaceLoad.accel`` equals ``a + free M^-1 L_p lam`` and ``force`` the sum of
    ``L_p lam`` over the nodes (1e-12 relative), for random facet pressures."""
    model, s0 = plate
    itf, solid = model.interface, model.solid
    n = s0.u.shape[0]
    lam = jnp.asarray(np.random.default_rng(0).normal(size=itf.count)) * 1e4
    a = jnp.asarray(np.random.default_rng(1).normal(size=s0.u.shape))
    f = itf.Lp(lam, n)
    load = itf.load(solid.free, solid.mass())
    want = a + solid.free * f / solid.mass()
    np.testing.assert_allclose(load.accel(a, lam), want, rtol=1e-12, atol=1e-12 * float(jnp.max(jnp.abs(want))))
    np.testing.assert_allclose(load.force(lam), jnp.sum(f, axis=0), rtol=1e-12, atol=1e-9)


def test_multiplier_solves_the_interface_equations(plate):
    """``multiplier_solve(K, C)(g, v)`` (and ``solve_multiplier``) satisfy the fluid relation,
    the solid relation and continuity together, ``(I + diag(K) C) Lambda = g - K v``, to
    1e-12 of the right-hand side (NumPy's residual), for a 40 x 40 operator (LU) and for one
    facet (a division); the one-shot and the factorised forms agree to 1e-14."""
    model, _ = plate
    rng = np.random.default_rng(2)
    k = model.interface.count
    C = rng.normal(size=(k, k)) * 1e-7 + np.eye(k) * 1e-6
    K = rng.uniform(1e5, 2e5, size=k)
    g, v = rng.normal(size=k) * 1e4, rng.normal(size=k)
    for sl in (slice(None), slice(0, 1)):
        Ks, Cs, gs, vs = K[sl], C[sl, sl], g[sl], v[sl]
        lam = np.asarray(multiplier_solve(jnp.asarray(Ks), jnp.asarray(Cs))(jnp.asarray(gs), jnp.asarray(vs)))
        rhs = gs - Ks * vs
        residual = (np.eye(len(Ks)) + Ks[:, None] * Cs) @ lam - rhs
        assert np.max(np.abs(residual)) <= 1e-12 * np.max(np.abs(rhs))
        once = np.asarray(solve_multiplier(*(jnp.asarray(a) for a in (Ks, gs, vs, Cs))))
        np.testing.assert_allclose(once, lam, rtol=1e-14, atol=1e-14 * np.max(np.abs(lam)))


def test_plate_structure_inside_a_trace_equals_the_one_outside():
    """The plate's host-built structure (lattice, walls, interface, the fixed lists and wall
    rows) built inside a ``jax.jit`` trace (in ``jax.ensure_compile_time_eval``: concrete
    arrays) equals, array for array, the one built outside a trace, where that context is
    left off (it made the jitted list build's constants compile one program each)."""
    import jax

    from jaxfsi.scenes.hydrostatic_plate import model as hm

    p = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=0.1), snapshots=0)
    hm._structure.cache_clear()
    try:
        outside = hm.structure(p)
        hm._structure.cache_clear()
        box = {}

        def traced(x):
            box["inside"] = hm.structure(p)
            return x

        jax.jit(traced)(1.0)
        inside = box["inside"]
    finally:
        hm._structure.cache_clear()
    fields = [f.name for f in dataclasses.fields(outside)]
    assert "neighbours" in fields and "facet_slots" in fields
    for name in fields:
        a, b = jax.tree.leaves(getattr(outside, name)), jax.tree.leaves(getattr(inside, name))
        assert len(a) == len(b), name
        for u, w in zip(a, b, strict=True):
            assert not isinstance(w, jax.core.Tracer), name
            np.testing.assert_array_equal(np.asarray(u), np.asarray(w), err_msg=name)
