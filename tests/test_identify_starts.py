"""Batched identification: ``identify(..., starts=K)`` fits K starts as one batch, each start
on its serial trajectory, the best fit reported with the spread of the others; the vmapped
residuals and Jacobians equal the per-member ones."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.diff import FitParameter, IdentificationProblem, NoCheckpoint, Observation, identify
from jaxfsi.diff.starts import BatchEvaluator, start_points
from jaxfsi.scenes import shock_1d as sc

E_TRUE = 67.5e9
#: batched against per-member evaluations (float64), relative to the largest entry
TOL = 1e-10


def small() -> sc.Shock1DParams:
    """100 particles, 10 elements, 1 ms (as test_identify)."""
    p = sc.Shock1DParams(snapshots=0, t_end=1e-3)
    return dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=100), solid=dataclasses.replace(p.solid, elements=10)
    )


FIT = [FitParameter("solid.E", initial=0.5 * E_TRUE, lower=1e10, upper=3e11)]
#: the run's samples: 1 ms at the fit's step (5 us, fluid-limited at every E of the bounds)
T_OBS = np.linspace(0.0, 1e-3, 201)


@pytest.fixture(scope="module")
def observation():
    """The model's own interface displacement at E_TRUE (the serial residuals of a zero
    observation: the program the serial fit compiles), 1 % Gaussian noise (seed 0)."""
    zero = Observation(T_OBS, np.zeros_like(T_OBS), noise=1.0)
    problem = IdentificationProblem("shock-1d", small(), FIT, zero, checkpoint=NoCheckpoint())
    y, _ = problem.residuals_and_jacobian(jnp.asarray([np.log(2.0)]))
    y = np.asarray(y)
    sigma = 0.01 * float(np.max(np.abs(y)))
    return Observation(T_OBS, y + sigma * np.random.default_rng(0).standard_normal(y.shape))


def test_starts_as_one_batch(observation):
    """Three starts (E/2, 15 GPa and 122 GPa) as one batch: the best recovers E within 5e-5
    (measured -1.97e-5; the data are the model's own); start 0 follows the serial fit from
    the same guess (E within 1e-8 relative, measured 0; the same 6 iterations); the summary
    gives the spread (measured 9.9e-11: all three starts agree) and how many starts agree
    with the best. The batched residuals and forward-mode Jacobians (the compiled programs
    of both fits) equal the per-point ones within 1e-10 relative (measured: residuals 0,
    Jacobians <= 9.0e-16)."""
    res = identify("shock-1d", small(), FIT, observation, starts=3)
    serial = identify("shock-1d", small(), FIT, observation)
    s = res.starts
    assert s["count"] == 3 and len(s["fits"]) == 3
    best_e = res.values["solid.E"]
    assert abs(best_e / E_TRUE - 1.0) < 5e-5, best_e / E_TRUE - 1.0
    first = s["fits"][0]
    assert first["initial"]["solid.E"] == pytest.approx(0.5 * E_TRUE, rel=1e-12)
    assert abs(first["fitted"]["solid.E"] / serial.values["solid.E"] - 1.0) < 1e-8
    assert first["iterations"] == serial.iterations
    assert s["fits"][s["best"]]["misfit"] == pytest.approx(res.misfit, rel=1e-12)
    assert s["agreeing"] >= 1 and s["spread"]["solid.E"]["relative_range"] >= 0.0
    assert "starts" in res.to_json()

    problem = IdentificationProblem("shock-1d", small(), FIT, observation, checkpoint=NoCheckpoint())
    z = start_points(problem.z_lower, problem.z_upper, 3)
    r_b, J_b = BatchEvaluator(problem, 3)(z)  # as the batched fit calls it (its compiled program)
    for i in range(3):
        r, J = problem.residuals_and_jacobian(z[i])
        dr = float(jnp.max(jnp.abs(r_b[i] - r)) / jnp.max(jnp.abs(r)))
        dJ = float(jnp.max(jnp.abs(J_b[i] - J)) / jnp.max(jnp.abs(J)))
        assert max(dr, dJ) <= TOL, (i, dr, dJ)


def test_start_points_and_checks(observation):
    """Start 0 is the guess, the others inside the bounds and distinct (to 1e-12); bad
    ``starts`` values are ValueErrors naming it."""
    z = start_points(np.array([-1.0, -2.0]), np.array([1.0, 3.0]), 6)
    assert np.all(z[0] == 0) and np.all(z >= [-1.0, -2.0]) and np.all(z <= [1.0, 3.0])
    assert min(np.linalg.norm(z[i] - z[j]) for i in range(6) for j in range(i)) > 1e-12
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="starts must be an integer >= 1"):
            identify("shock-1d", small(), FIT, observation, starts=bad)
