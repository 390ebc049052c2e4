"""Parameter identification: the bar's E from a noisy interface history (Gauss-Newton),
the CLI on a run file, and the input checks."""

import dataclasses
import json

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.cli import main
from jaxfsi.diff import FitParameter, GaussNewton, Huber, Observation, estimate_noise, identify
from jaxfsi.scenes import shock_1d as sc

E_TRUE = 67.5e9


def small(**kw):
    """100 particles, 10 elements, 1 ms: the bar's first two reflections (0.4, 0.8 ms)."""
    p = sc.Shock1DParams(snapshots=0, t_end=1e-3, **kw)
    return dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=100), solid=dataclasses.replace(p.solid, elements=10)
    )


def noisy(y, level=0.01, seed=0):
    """``y`` plus Gaussian noise of standard deviation ``level x max|y|``."""
    sigma = level * float(np.max(np.abs(y)))
    return y + sigma * np.random.default_rng(seed).standard_normal(y.shape), sigma


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """`jaxfsi run` writes a run file (100 particles, 10 elements, 1 ms); 1 % Gaussian noise
    is added to its /series/interface_displacement; `jaxfsi identify` fits E from E/2."""
    tmp = tmp_path_factory.mktemp("identify")
    sets = ["fluid.particles=100", "solid.elements=10", "t_end=1e-3", "snapshots=0"]
    argv = ["run", "shock-1d", *sum((["--set", s] for s in sets), []), "--out", str(tmp / "run")]
    assert main([*argv, "--no-plots", "--no-progress"]) == 0
    with h5py.File(tmp / "run" / "run.h5", "r+") as f:
        ds = f["series/interface_displacement"]
        y, sigma = noisy(np.asarray(ds))
        ds[...] = y
    argv = ["identify", "shock-1d", "--data", str(tmp / "run" / "run.h5"), "--fit", f"solid.E={0.5 * E_TRUE}"]
    assert main([*argv, "--bounds", "solid.E=1e10:3e11", "--out", str(tmp / "fit")]) == 0
    return tmp, json.loads((tmp / "fit" / "identify.json").read_text()), sigma


def test_recovers_E_from_noisy_displacement(fitted):
    """1 % Gaussian noise, first guess E/2: E within 5e-5 (measured: -1.97e-5 with this seed;
    0.03 and 0.10 % with two other noise seeds: the data are the fitted model's own, so this
    is the optimiser's accuracy, not an identification's) in at most 12 Gauss-Newton
    iterations (measured: 6); the error is within 3 reported standard deviations (1 sigma =
    0.083 %). The noise estimate from 201 samples scatters by ~8 % (one sigma), so it must be
    within 25 % of the true noise, and the reduced chi^2 (its inverse square) within 0.5 of
    1; the misfit never rises."""
    _, res, sigma = fitted
    e = res["parameters"]["solid.E"]
    err = e["fitted"] / E_TRUE - 1.0
    assert abs(err) < 5e-5  # measured -1.97e-5 (this noise seed)
    assert res["converged"] and res["iterations"] <= 12  # measured 6
    assert abs(res["reduced_chi2"] - 1.0) < 0.5
    assert abs(res["noise"] / sigma - 1.0) < 0.25
    assert abs(err) < 3.0 * e["relative_std"]
    losses = [h["loss"] for h in res["history"]]
    assert all(b <= a for a, b in zip(losses, losses[1:], strict=False))


@pytest.fixture(scope="module")
def fitted_finer(tmp_path_factory):
    """Data the fitted model did not make: `jaxfsi run` at twice the resolution (200
    particles, 20 elements, so half the time step), 1 % Gaussian noise on its
    /series/interface_displacement; `jaxfsi identify` fits E from E/2 with the coarse model of
    :func:`fitted` (100 particles, 10 elements, set with --set)."""
    tmp = tmp_path_factory.mktemp("identify_finer")
    sets = ["fluid.particles=200", "solid.elements=20", "t_end=1e-3", "snapshots=0"]
    argv = ["run", "shock-1d", *sum((["--set", s] for s in sets), []), "--out", str(tmp / "run")]
    assert main([*argv, "--no-plots", "--no-progress"]) == 0
    with h5py.File(tmp / "run" / "run.h5", "r+") as f:
        ds = f["series/interface_displacement"]
        y, sigma = noisy(np.asarray(ds))
        ds[...] = y
    coarse = ["--set", "fluid.particles=100", "--set", "solid.elements=10"]
    argv = ["identify", "shock-1d", "--data", str(tmp / "run" / "run.h5"), "--fit", f"solid.E={0.5 * E_TRUE}"]
    argv += ["--bounds", "solid.E=1e10:3e11", *coarse, "--out", str(tmp / "fit"), "--no-plots"]
    assert main(argv) == 0
    return json.loads((tmp / "fit" / "identify.json").read_text()), sigma


def test_identifies_E_from_a_finer_run(fitted_finer):
    """Identification without the inverse crime: from the finer run's data the coarse model
    finds E biased by +0.32 % (measured; tolerance 0.9 %), four times the reported standard
    deviation (0.083 %, which counts the noise only), in 7 iterations. The coarse model's own
    discretisation error is what the fit absorbs into E, and it shows in the misfit: reduced
    chi^2 1.84 (measured) where the model's own data give 1.04, with the noise estimated
    right (measured 0.995 of the true one)."""
    res, sigma = fitted_finer
    e = res["parameters"]["solid.E"]
    err = e["fitted"] / E_TRUE - 1.0
    assert abs(err) < 9e-3  # measured +3.21e-3
    assert abs(err) > 2.0 * e["relative_std"]  # measured 3.9 sigma: the bias is the model's, not the noise's
    assert res["converged"] and res["iterations"] <= 14  # measured 7
    assert res["reduced_chi2"] > 1.3  # measured 1.84
    assert abs(res["noise"] / sigma - 1.0) < 0.25  # measured 0.995


def test_result_files(fitted, capsys):
    """identify.json records the guess, bounds and history; the two figures exist. A
    structural parameter is refused with exit status 2, naming it."""
    tmp, res, _ = fitted
    e = res["parameters"]["solid.E"]
    assert (e["initial"], e["lower"], e["upper"], e["log"]) == (0.5 * E_TRUE, 1e10, 3e11, True)
    assert len(res["history"]) == res["iterations"] + 1
    assert res["method"] == "GaussNewton" and res["series"] == "interface_displacement"
    assert (tmp / "fit" / "fit.png").stat().st_size > 0 and (tmp / "fit" / "misfit.png").stat().st_size > 0
    capsys.readouterr()
    argv = ["identify", "shock-1d", "--data", str(tmp / "run" / "run.h5"), "--fit", "fluid.particles"]
    assert main(argv) == 2
    assert "fluid.particles" in capsys.readouterr().err
    assert main([*argv[:4], "--fit", "solid.E", "--bounds", "solid.E=1e10"]) == 2
    assert "NAME=LO:HI" in capsys.readouterr().err


def test_input_checks():
    """Bad bounds, guesses and observations are ValueErrors naming what is wrong."""
    obs = Observation(t=np.linspace(0, 1e-4, 21), y=np.linspace(0, 1e-5, 21))
    p = small()
    with pytest.raises(ValueError, match="bounds of solid.E"):
        identify("shock-1d", p, [FitParameter("solid.E", initial=1e9, lower=1e10, upper=1e11)], obs)
    with pytest.raises(ValueError, match="lower bound of solid.E must be > 0"):
        identify("shock-1d", p, [FitParameter("solid.E", lower=-1.0, upper=1e12)], obs)
    with pytest.raises(ValueError, match="linear fit of load.p0 needs both bounds"):
        identify("shock-1d", p, [FitParameter("load.p0", log=False)], obs)
    with pytest.raises(ValueError, match="series must be one of"):
        identify("shock-1d", p, [FitParameter("solid.E")], dataclasses.replace(obs, series="stress"))
    with pytest.raises(ValueError, match="strictly increasing"):
        Observation(t=np.zeros(3), y=np.zeros(3))
    with pytest.raises(ValueError, match="noise must be finite and > 0"):
        Observation(t=np.arange(3.0), y=np.zeros(3), noise=0.0)
    with pytest.raises(ValueError, match="solid stability limit"):
        # an upper bound on E whose bar is unstable at the given dt_s
        identify("shock-1d", dataclasses.replace(p, dt_f=5e-6, dt_s=5e-6), [FitParameter("solid.E", upper=1e13)], obs)
    with pytest.raises(ValueError, match="max_iterations must be an integer >= 1"):
        GaussNewton(max_iterations=0)


def test_noise_estimate_and_huber():
    """The second-difference noise estimate of a smooth signal plus white noise is within
    5 % of the true sigma (10^4 samples); Huber is quadratic inside delta, linear outside."""
    t = np.linspace(0.0, 1.0, 10_000)
    y, sigma = noisy(np.sin(7 * t), level=0.01, seed=2)
    assert abs(estimate_noise(y) / sigma - 1.0) < 0.05
    h = Huber(delta=2.0)
    r = jnp.asarray([0.5, -1.0, 3.0, -4.0])
    np.testing.assert_allclose(np.asarray(h.rho(r)), [0.125, 0.5, 4.0, 6.0], rtol=1e-15)
    np.testing.assert_allclose(np.asarray(h.weights(r)), [1.0, 1.0, 2.0 / 3.0, 0.5], rtol=1e-15)


class _Exp:
    """A toy fit problem (the duck type the solvers use): ``y = A exp(-t/tau)`` with
    ``tau = tau0 exp(z)``, noise-free, so the minimiser is exact."""

    def __init__(self, tau_true=2.0, tau0=1.0, loss=None):
        from jaxfsi.diff import LeastSquares
        from jaxfsi.diff.identify import _Coordinate

        self.coords = (_Coordinate("tau", tau0, tau0 / 10, tau0 * 10, True),)
        self.t = jnp.linspace(0.0, 5.0, 50)
        self.y = jnp.exp(-self.t / tau_true)
        self.loss = loss or LeastSquares()
        self.k, self.z_lower, self.z_upper = 1, np.array([np.log(0.1)]), np.array([np.log(10.0)])

    def residuals(self, z):
        return (jnp.exp(-self.t / (self.coords[0].v0 * jnp.exp(z[0]))) - self.y) / 1e-3

    def residuals_and_jacobian(self, z):
        import jax

        return self.residuals(z), jax.jacfwd(self.residuals)(z)

    def objective(self, z):
        return self.loss(self.residuals(z))

    def project(self, z):
        return np.clip(z, self.z_lower, self.z_upper)


@pytest.mark.parametrize("method", ["gauss-newton", "huber", "lbfgs", "adam"])
def test_solvers_on_a_toy_problem(method):
    """Each optimiser loop finds tau = 2 from 1 (log-coordinate, noise-free): Gauss-Newton
    (least squares and Huber) to 1e-8 in <= 10 iterations, L-BFGS to 1e-6 in <= 30, Adam
    (learning rate 0.1) to 1e-3 in <= 300; the loss history never rises for Gauss-Newton."""
    from jaxfsi.diff import LBFGS, Adam
    from jaxfsi.diff.solvers import gauss_newton, optax_descent

    problem = _Exp(loss=Huber()) if method == "huber" else _Exp()
    if method == "lbfgs":
        z, hist, info = optax_descent(problem, LBFGS(max_iterations=30))
        tol, most = 1e-6, 30
    elif method == "adam":
        z, hist, info = optax_descent(problem, Adam(max_iterations=300, learning_rate=0.1))
        tol, most = 1e-3, 300
    else:
        z, hist, info = gauss_newton(problem, GaussNewton())
        tol, most = 1e-8, 10
        losses = [h.loss for h in hist]
        assert all(b <= a for a, b in zip(losses, losses[1:], strict=False))
    tau = float(problem.coords[0].value(z[0]))
    assert abs(tau / 2.0 - 1.0) < tol, (tau, info["message"])
    assert len(hist) - 1 <= most
