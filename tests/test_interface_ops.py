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


def test_factorised_solve_is_the_solve(plate):
    """``multiplier_solve(K, C)(g, v)`` equals ``solve_multiplier(K, g, v, C)`` to 1e-12
    relative for a 40 x 40 operator (LU) and for one facet (a division)."""
    model, _ = plate
    rng = np.random.default_rng(2)
    k = model.interface.count
    C = jnp.asarray(rng.normal(size=(k, k)) * 1e-7 + np.eye(k) * 1e-6)
    K = jnp.asarray(rng.uniform(1e5, 2e5, size=k))
    g, v = jnp.asarray(rng.normal(size=k) * 1e4), jnp.asarray(rng.normal(size=k))
    for sl in (slice(None), slice(0, 1)):
        want = solve_multiplier(K[sl], g[sl], v[sl], C[sl, sl])
        got = multiplier_solve(K[sl], C[sl, sl])(g[sl], v[sl])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * float(jnp.max(jnp.abs(want))))
