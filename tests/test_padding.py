"""Inert padding of the particle axis (jaxfsi/fluid/padding.py): the padded step equals the
unpadded one, the padding never leaves the step, and gradients through it are finite."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.fluid import boundary, flow, padding, verlet
from jaxfsi.fluid import rates as fr
from jaxfsi.fluid.neighbours import Neighbours
from jaxfsi.scenes import dam_break
from jaxfsi.scenes.params import Precision


def test_padded_size_and_lists():
    assert [padding.padded_size(n, 8) for n in (1, 8, 9, 16)] == [8, 8, 16, 16]
    assert padding.padded_size(7, 1) == 7
    with pytest.raises(ValueError, match="pad_multiple"):
        padding.padded_size(7, 0)
    nbr = Neighbours(idx=jnp.array([[1, 0, 0], [2, 2, 1]], jnp.int32), mask=jnp.array([[1, 1, 0], [1, 1, 1]], bool))
    p = padding.pad_neighbours(nbr, 5)
    np.testing.assert_array_equal(p.idx[:, 3:], [[3, 4], [3, 4]])  # a padding column lists itself
    assert not bool(p.mask[:, 3:].any())
    np.testing.assert_array_equal(p.idx[:, :3], nbr.idx)


@pytest.fixture(scope="module")
def scene():
    p = dam_break.DamBreakParams(precision=Precision.FLOAT64)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=0.02))  # 98 particles
    model, cfg, f0 = dam_break.build(p)
    assert cfg.pad_multiple == padding.PAD_MULTIPLE
    return model, cfg, f0


def _run(model, cfg, f0, steps):
    s = flow.init(model, cfg, f0)
    return jax.lax.scan(lambda c, _: (flow.step(model, cfg, c), None), s, None, length=steps)[0]


def test_padded_steps_equal_unpadded(scene):
    """Same real particles, same lists: the padded run gives the unpadded run's state (to
    rounding), and its state holds the real particles only."""
    model, cfg, f0 = scene
    n = f0.x.shape[0]
    a = jax.jit(lambda f: _run(model, cfg, f, 20))(f0)
    b = jax.jit(lambda f: _run(model, dataclasses.replace(cfg, pad_multiple=1), f, 20))(f0)
    assert a.lists.pairs.idx.shape[1] == padding.padded_size(n, cfg.pad_multiple) > n
    assert b.lists.pairs.idx.shape[1] == n
    assert int(jnp.max(a.lists.pairs.idx[:, :n])) < n  # no real particle lists a padding entry
    for name in ("x", "v", "omega", "mass"):
        u, w = getattr(a.fluid, name), getattr(b.fluid, name)
        assert u.shape == w.shape and u.shape[0] == n
        np.testing.assert_allclose(u, w, rtol=1e-12, atol=1e-15)
    assert float(jnp.max(jnp.abs(a.fluid.v))) > 0.01  # the column has started to fall


def test_gradient_through_a_padded_step(scene):
    """Reverse mode through one padded RK2 step: finite and equal to the unpadded derivative
    (the zero-volume entries must not leak a NaN into the cotangents). The unpadded derivative
    is taken in forward mode (jax.jvp): the same number from a program that compiles in about
    a third of the reverse-mode one's time."""
    model, cfg, f0 = scene

    # the lists do not depend on c0: built once, outside the differentiated step (tracing
    # the list build through reverse mode only added compile time)
    padded = verlet.build(cfg, f0.x, model.walls.rigid.x)
    n = f0.x.shape[0]
    assert padded.pairs.idx.shape[1] > n and int(jnp.max(padded.pairs.idx[:, :n])) < n
    # the unpadded lists: the real columns (no real particle lists a padding entry)
    pairs = Neighbours(idx=padded.pairs.idx[:, :n], mask=padded.pairs.mask[:, :n])
    plain = eqx.tree_at(lambda t: t.pairs, padded, pairs)

    def energy_after_step(c0, lists):
        m = eqx.tree_at(lambda t: t.fluid.eos.c0, model, c0)
        out = boundary.rk2_step(m.fluid, lists.pairs, m.walls, f0, m.dt, lists.facets)
        assert out.x.shape == f0.x.shape
        kin, internal = fr.energy(m.fluid, out)
        return kin + internal

    c0 = model.fluid.eos.c0
    ga = jax.jit(jax.grad(energy_after_step))(c0, padded)
    _, gb = jax.jit(lambda c: jax.jvp(lambda c: energy_after_step(c, plain), (c,), (jnp.ones_like(c),)))(c0)
    assert bool(jnp.isfinite(ga)) and float(jnp.abs(ga)) > 0.0
    np.testing.assert_allclose(ga, gb, rtol=1e-9)


def test_padding_is_inert_and_finite(scene):
    """Zero-volume, zero-mass entries: finite fields, and trimming returns the real particles."""
    model, cfg, f0 = scene
    lists = verlet.build(cfg, f0.x, model.walls.rigid.x)
    width = padding.width(lists.pairs)
    padded = padding.pad_state(f0, width)
    assert padded.x.shape[0] == width and float(padded.rho[-1]) == 0.0
    fields = fr.particle_fields(model.fluid, padded, lists.pairs)
    for leaf in jax.tree.leaves(fields):
        assert bool(jnp.all(jnp.isfinite(leaf)))
    assert padding.trim_state(padded, f0.x.shape[0]).x.shape == f0.x.shape
