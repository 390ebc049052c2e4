"""Gradients and identification in 2-D: the hydrostatic plate's E (docs/gradients.md §5).

Small runs (compile-bound on CPU): dx = 0.1 m (200 particles), a Q9 10 x 1 plate, MGC.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.diff import (
    FitParameter,
    GaussNewton,
    IdentificationProblem,
    NoCheckpoint,
    Observation,
    ParametricRun,
    identify,
)
from jaxfsi.scenes import hydrostatic_plate as hp

E_TRUE = 67.5e9
#: the plate mesh of these tests (elements along the span, through the thickness)
PLATE = hp.PlateParams(nx=10, ny=1)
#: step ratio of the gradient check: 40 macro steps of 50 micro-steps (dt_s = 0.9 x the solid
#: limit, 2.9 us; dt_f = 0.146 ms): 5.8 ms, about one period of the plate's oscillation
M_GRAD, STEPS_GRAD = 50, 40


def plate(reconstruction=hp.Reconstruction2D.MUSCL, **kw) -> hp.HydrostaticPlateParams:
    """The scene at dx = 0.1 m on the :data:`PLATE` mesh (other fields: ``kw``)."""
    fluid = hp.FluidParams(dx=0.1, reconstruction=reconstruction)
    return hp.HydrostaticPlateParams(fluid=fluid, plate=PLATE, snapshots=0, **kw)


def central_difference(f, v, name, rel):
    """Fourth-order central difference ``(8 (f+1 - f-1) - (f+2 - f-2)) / 12h``, ``h = rel |v|``."""
    x = float(v[name])
    h = rel * abs(x)

    def at(k):
        return float(f({**v, name: jnp.full_like(v[name], x + k * h)}))  # same aval: no recompile

    return (8.0 * (at(1) - at(-1)) - (at(2) - at(-2))) / (12.0 * h)


def test_gradient_E_matches_finite_differences():
    """dJ/dE of J = time mean of the mid-span deflection over 40 MGC macro steps (m = 50),
    first-order fluxes (smooth in E), by forward mode (jax.jvp, what Gauss-Newton uses):
    relative error against 4th-order central differences (h = 1e-4 relative, float64) below
    1.5e-7 (measured: 6.21e-8; 6.1e-10 at h = 1e-5). The differences are the primal output of
    the same compiled function (one compile)."""
    p = plate(hp.Reconstruction2D.FIRST_ORDER, m=M_GRAD)
    run = ParametricRun(hp.NAME, p, ("plate.E",), steps=STEPS_GRAD, checkpoint=NoCheckpoint())
    v = run.initial_values()

    def J(v):
        return jnp.mean(run.series(v)["midspan_deflection"])

    jvp = jax.jit(lambda v: jax.jvp(J, (v,), ({"plate.E": jnp.ones_like(v["plate.E"])},)))
    J0, dJ = (float(a) for a in jvp(v))
    fd = central_difference(lambda v: jvp(v)[0], v, "plate.E", 1e-4)
    assert J0 < 0.0 and dJ > 0.0  # the plate sags, and less when stiffer
    assert abs(dJ - fd) <= 1.5e-7 * abs(fd), (dJ, fd, abs(dJ - fd) / abs(fd))  # measured 6.21e-8


#: the identification: MGC m = 50, 8 ms (about 1.3 periods at the true E), 81 samples
#: (notebook 04 at CI size fits the same scene, mesh and samples: the session's compilation
#: cache serves both, so change them together)
M_FIT, T_FIT, N_SAMPLES = 50, 8e-3, 81
#: bounds of the fit (Pa): the time step is stable for every E in them
E_BOUNDS = (2e10, 2e11)


@pytest.fixture(scope="module")
def fitted():
    """Synthetic data: the mid-span deflection at the true E (default MUSCL fluxes) plus
    Gaussian noise of 1 % of its peak; Gauss-Newton on log E from E/2.

    The clean data come from the fit's own compiled residual function evaluated at the true
    E (an observation of zeros with unit noise: the residuals are the prediction), so the
    test compiles the run once: the fit then reuses that compilation."""
    p = plate(m=M_FIT)
    t = np.linspace(0.0, T_FIT, N_SAMPLES)
    guess = FitParameter("plate.E", initial=0.5 * E_TRUE, lower=E_BOUNDS[0], upper=E_BOUNDS[1])
    zero = Observation(t=t, y=np.zeros_like(t), series="midspan_deflection", noise=1.0)
    problem = IdentificationProblem(hp.NAME, p, [guess], zero, checkpoint=NoCheckpoint())
    clean, _ = problem.residuals_and_jacobian(np.array([np.log(2.0)]))
    clean = np.asarray(clean)
    sigma = 0.01 * float(np.max(np.abs(clean)))
    y = clean + sigma * np.random.default_rng(0).standard_normal(clean.shape)
    obs = Observation(t=t, y=y, series="midspan_deflection")  # noise estimated from the data
    result = identify(hp.NAME, p, [guess], obs, method=GaussNewton(max_iterations=30))
    return result, problem, sigma


def test_recovers_plate_E_from_noisy_deflection(fitted):
    """E within 1.5e-3 of the truth (measured: -5.48e-4, 1 sigma 0.12 %, 6 iterations; the
    data are the fitted model's own, so this is the optimiser's accuracy) and within 3 reported
    standard deviations, converged in at most 12 iterations; the loss never rises."""
    result, _, _ = fitted
    err = result.values["plate.E"] / E_TRUE - 1.0
    assert abs(err) < 1.5e-3, err  # measured -5.48e-4 (this noise seed)
    assert result.converged and result.iterations <= 12  # measured 6
    assert abs(err) < 3.0 * result.relative_std["plate.E"]
    losses = [h.loss for h in result.history]
    assert all(b <= a for a, b in zip(losses, losses[1:], strict=False))


def test_fit_steps_are_stable_over_the_bounds(fitted):
    """One time step for the whole fit, stable at both bounds: dt_s = 0.9 x the solid limit
    at the upper bound of E (the stiffest plate), dt_f = m dt_s; the run covers the data."""
    result, problem, _ = fitted
    stiff = dataclasses.replace(plate(), plate=dataclasses.replace(PLATE, E=E_BOUNDS[1]))
    assert result.dt_s == pytest.approx(PLATE.cfl * hp.solid_limit(stiff), rel=1e-12)
    assert result.dt_f == pytest.approx(M_FIT * result.dt_s, rel=1e-12)
    assert result.steps * result.dt_f >= T_FIT * (1 - 1e-12)
    assert problem.run.steps == result.steps


@pytest.fixture(scope="module")
def fitted_finer():
    """Data the fitted model did not make: the scene on a Q9 20 x 2 plate (4x the elements,
    so a smaller solid step and, at m = 50, a smaller fluid step) run forward to T_FIT and
    sampled at the fit's times, plus 1 % Gaussian noise; Gauss-Newton from E/2 with the
    10 x 1 model of :func:`fitted`.

    The forward run is the compiled series of a :class:`ParametricRun`, as notebook 04 makes
    its finer data (the same scene and mesh: the session's compilation cache serves both,
    ``tests/conftest.py`` schedules them in one worker; change them together)."""
    fine = dataclasses.replace(plate(m=M_FIT, t_end=T_FIT), plate=dataclasses.replace(PLATE, nx=20, ny=2))
    truth = ParametricRun(hp.NAME, fine, ["plate.E"])
    s = jax.jit(truth.series)(truth.initial_values())
    t = np.linspace(0.0, T_FIT, N_SAMPLES)
    clean = np.interp(t, np.asarray(s["t"]), np.asarray(s["midspan_deflection"]))
    sigma = 0.01 * float(np.max(np.abs(clean)))
    y = clean + sigma * np.random.default_rng(0).standard_normal(clean.shape)
    guess = FitParameter("plate.E", initial=0.5 * E_TRUE, lower=E_BOUNDS[0], upper=E_BOUNDS[1])
    obs = Observation(t=t, y=y, series="midspan_deflection")
    return identify(hp.NAME, plate(m=M_FIT), [guess], obs, method=GaussNewton(max_iterations=30))


def test_identifies_plate_E_from_a_finer_run(fitted_finer):
    """Identification without the inverse crime: from the 20 x 2 plate's data the 10 x 1 model
    finds E 2.38 % low (measured; tolerance 7 %), 18.5 times the reported standard deviation
    (0.129 %, the noise's only), in 6 iterations. The bias is the coarse mesh's stiffness:
    its static deflection is 2.31 % smaller than the fine mesh's (static FE, the deflection
    goes as 1/E), so the fit lowers E by as much (measured: 0.07 % apart; tolerance 0.2 %)."""
    result = fitted_finer
    err = result.values["plate.E"] / E_TRUE - 1.0
    assert abs(err) < 0.07, err  # measured -2.38e-2
    assert abs(err) > 3.0 * result.relative_std["plate.E"]  # measured 18.5 sigma
    assert result.converged and result.iterations <= 12  # measured 6
    coarse = plate()
    fine = dataclasses.replace(coarse, plate=dataclasses.replace(PLATE, nx=20, ny=2))
    stiffer = hp.static_deflection(coarse)[0] / hp.static_deflection(fine)[0] - 1.0  # -2.31e-2
    assert err == pytest.approx(stiffer, abs=2e-3)  # measured 7e-4 apart
