"""Gradients of coupled 1-D runs: reverse mode (checkpointed or not) and forward mode
against central finite differences, for every coupling scheme (docs/gradients.md)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.diff import Chunked, NoCheckpoint, ParametricRun, rollout
from jaxfsi.scenes import shock_1d as sc
from jaxfsi.simulate import simulate

NAMES = ("solid.E", "fluid.c0", "load.p0")


def small(reconstruction=sc.ReconstructionKind.FIRST, **kw):
    """100 particles, 10 elements, 0.3 ms (60 fluid steps of 5 us): the bar's first
    reflection has not returned, but E, c0 and p0 all set the interface response."""
    p = sc.Shock1DParams(snapshots=0, t_end=3e-4, **kw)
    return dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=100, reconstruction=reconstruction),
        solid=dataclasses.replace(p.solid, elements=10),
    )


def objective(run):
    """Time mean of the interface displacement (m) plus that of the pressure (scaled to
    the same order): a scalar of the monitored series."""

    def J(v):
        s = run.series(v)
        return jnp.mean(s["interface_displacement"]) + 1e-10 * jnp.mean(s["interface_pressure"])

    return J


def central_difference(f, v, name, rel):
    """Fourth-order central difference ``(8 (f+1 - f-1) - (f+2 - f-2)) / 12h``, ``h = rel |v|``."""
    x = float(v[name])
    h = rel * abs(x)

    def at(k):
        return float(f({**v, name: jnp.full_like(v[name], x + k * h)}))  # same aval: no recompile

    return (8.0 * (at(1) - at(-1)) - (at(2) - at(-2))) / (12.0 * h)


SCHEMES = [
    (sc.SchemeKind.SAME_STEP, None),
    (sc.SchemeKind.MGC, 2),
    (sc.SchemeKind.GC, 2),
    (sc.SchemeKind.FLUID_SUBCYCLE, 2),
    (sc.SchemeKind.FLUID_GC, 2),
]


@pytest.mark.parametrize("kind,m", SCHEMES, ids=[k.value for k, _ in SCHEMES])
def test_gradient_matches_finite_differences(kind, m):
    """Reverse mode vs 4th-order central differences (h = 1e-4 relative): relative error
    < 1e-6 for E, c0 and p0 (first-order fluxes: the run is smooth in its parameters);
    forward mode (jvp) equals the reverse-mode directional derivative to 1e-10.

    Same-step runs the checkpointed loop (10 chunks of 6 steps, a checkpoint on each step;
    the shorter last chunk is tested on the pendulums below: its own chunk program would
    double this test's compile time); the other schemes a plain scan (the same gradient,
    half the compile time)."""
    ck = Chunked(chunk=6) if kind is sc.SchemeKind.SAME_STEP else NoCheckpoint()
    run = ParametricRun("shock-1d", small(scheme=kind, m=m), NAMES, checkpoint=ck)
    v = run.initial_values()
    J = objective(run)
    grad = jax.jit(jax.grad(J))(v)
    tangent = {n: 1e-3 * v[n] for n in NAMES}  # a 0.1 % change of every parameter at once
    J_plain = objective(dataclasses.replace(run, checkpoint=NoCheckpoint()))  # checkpoints: reverse mode only
    jvp = jax.jit(lambda v: jax.jvp(J_plain, (v,), (tangent,)))
    for n in NAMES:
        fd = central_difference(lambda v: jvp(v)[0], v, n, 1e-4)
        assert abs(float(grad[n]) - fd) <= 1e-6 * abs(fd), (n, float(grad[n]), fd)
    directional = sum(float(grad[n]) * float(tangent[n]) for n in NAMES)
    assert abs(float(jvp(v)[1]) - directional) <= 1e-10 * abs(directional)


def test_forward_mode_muscl():
    """Default MUSCL fluxes, same-step, forward mode: dJ/dE and dJ/dp0 match central
    differences (h = 1e-5 relative) to 1e-6. (dJ/dc0 does not, to ~1e-4: minmod's kinks sit
    at round-off ties, docs/gradients.md.)"""
    p = small(reconstruction=sc.ReconstructionKind.MUSCL)
    run = ParametricRun("shock-1d", p, NAMES, checkpoint=NoCheckpoint())
    v = run.initial_values()
    J = objective(run)
    jvp = jax.jit(lambda v, t: jax.jvp(J, (v,), (t,)))
    unit = {n: jnp.zeros_like(v[n]) for n in NAMES}

    def primal(v):
        return jvp(v, unit)[0]

    for n in ("solid.E", "load.p0"):
        fd = central_difference(primal, v, n, 1e-5)
        d = float(jvp(v, {**unit, n: jnp.ones_like(v[n])})[1])
        assert abs(d - fd) <= 1e-6 * abs(fd), (n, d, fd)


def test_rollout_is_the_simulation():
    """The differentiable rollout gives simulate()'s records (interface displacement and
    pressure) to 1e-12 relative, initial record first."""
    p = small(scheme=sc.SchemeKind.MGC, m=2)
    model, scheme, f0, s0 = sc.build(p)
    ref = simulate(model, scheme, f0, s0, 30, progress=False).records
    _, rec = jax.jit(lambda m: rollout(m, scheme, f0, s0, 30, NoCheckpoint()))(model)
    for name in ("u_interface", "p_interface"):
        a, b = np.asarray(getattr(rec, name)), ref[name]
        assert a.shape == b.shape == (31, 1)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), name


def test_chunked_scan_gradient_and_memory():
    """Checkpointed chunks on a nonlinear map (100 pendulums, 10^4 steps): the gradient is
    the plain scan's to 1e-12 relative, with the default chunks (100 of 100 steps) and with
    chunks of 7 (1428 and a last one of 4), and reverse mode's XLA temporary buffers are
    below 1/20 of the plain scan's (O(sqrt(n)) against O(n))."""
    n, dt = 10_000, 1e-3

    def J(theta, checkpoint):
        def step(c):
            x, v = c
            v = v - dt * theta * jnp.sin(x)
            x = x + dt * v
            return (x, v), jnp.mean(x**2)

        x0 = jnp.linspace(0.1, 1.0, 100)
        _, ys = checkpoint.scan(step, (x0, jnp.zeros_like(x0)), n)
        return jnp.mean(ys)

    grads, temp = [], []
    for ck in (NoCheckpoint(), Chunked(), Chunked(chunk=7)):
        g = jax.jit(jax.grad(J), static_argnums=1).lower(2.0, ck).compile()
        grads.append(float(g(2.0)))
        temp.append(g.memory_analysis().temp_size_in_bytes)
    assert Chunked().chunk_for(n) == 100 and n % 7 == 4
    for k in (1, 2):
        assert abs(grads[k] - grads[0]) <= 1e-12 * abs(grads[0]), (k, grads)
    assert temp[1] < temp[0] / 20, temp


def test_structure_is_not_differentiable():
    """Only physical float parameters can be traced; the error names the parameter and the
    allowed ones. Bad values of the run's own options are errors too."""
    with pytest.raises(ValueError, match=r"fluid\.particles.*allowed: fluid\.rho0"):
        ParametricRun("shock-1d", small(), ("fluid.particles",))
    with pytest.raises(ValueError, match="given more than once"):
        ParametricRun("shock-1d", small(), ("solid.E", "solid.E"))
    with pytest.raises(ValueError, match="cannot be differentiated"):
        ParametricRun("no-such-scene", small(), ("solid.E",))
    with pytest.raises(ValueError, match="steps must be"):
        ParametricRun("shock-1d", small(), ("solid.E",), steps=0)
    with pytest.raises(ValueError, match="chunk must be"):
        Chunked(chunk=0)
    run = ParametricRun("shock-1d", small(), ("solid.E",), steps=3)
    with pytest.raises(ValueError, match="values must give exactly solid.E"):
        run.series({"fluid.c0": 1.0})
