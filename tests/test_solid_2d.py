"""2-D plane-strain solid (Q9, SmallStrain / SVK, explicit Newmark) against exact facts.

References (beam theory, the elastica, Timoshenko frequencies) are computed here in NumPy,
independently of the solver. Meshes are those recommended for the scenes (docs/solid_2d.md):
plate 1.0 x 0.05 m with 40 x 2 Q9, obstacle 0.012 x 0.080 m with 2 x 13 Q9.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi import solid as so

PLATE = dict(E=67.5e9, nu=0.34, rho=2700.0, L=1.0, t=0.05, div=(40, 2))
OBSTACLE = dict(E=1e6, nu=0.0, rho=2500.0, L=0.080, t=0.012, div=(2, 13))
KAPPA = 5.0 / 6.0


def beam(p):
    """Plane-strain beam constants per unit depth: E'I, kappa G A, rho A, rho I."""
    Ep, G = p["E"] / (1 - p["nu"] ** 2), p["E"] / (2 * (1 + p["nu"]))
    t = p["t"]
    return Ep * t**3 / 12, KAPPA * G * t, p["rho"] * t, p["rho"] * t**3 / 12


def beam_along_x(p, element=None, material=so.SmallStrain, div=None):
    """Beam of length L along x, thickness t centred on y = 0 (the plate's section)."""
    mesh = so.rectangle((0.0, -p["t"] / 2), (p["L"], p["t"]), div or p["div"], element or so.Q9())
    return mesh, so.continuum(mesh, material(E=p["E"], nu=p["nu"], rho=p["rho"]))


def obstacle(material=so.SmallStrain):
    """The dam-break obstacle: 0.012 wide x 0.080 high at x = 0.292, base clamped."""
    p = OBSTACLE
    mesh = so.rectangle((0.292, 0.0), (p["t"], p["L"]), p["div"])
    return mesh, so.continuum(mesh, material(E=p["E"], nu=p["nu"], rho=p["rho"]))


def traction_load(mesh, c, edges, traction):
    """Consistent nodal forces (n, 2) of a uniform traction (2,) Pa on ``edges``: ``B^T S``."""
    ws = so.wet_surface(mesh, edges)
    _, _, s = ws.geometry(c.X)
    f = s[:, None, None] * ws.N[:, :, None] * jnp.asarray(traction)
    return jnp.zeros_like(c.X).at[ws.nodes].add(f)


@eqx.filter_jit
def energy_and_force(c, u):
    """``(Psi(u), f_int(u) = grad Psi)`` of a Continuum2D, jit-compiled."""
    return jax.value_and_grad(c.stored_energy)(u)


def node(mesh, *sets):
    return int(np.intersect1d(*[mesh.nodes(s) for s in sets])[0])


# ----------------------------------------------------------------------------- statics


@pytest.mark.parametrize("load", ["tip", "uniform"])
@pytest.mark.parametrize("case", ["plate", "obstacle"])
def test_cantilever_against_timoshenko(case, load):
    """Q9 cantilevers on the scene meshes within 3 % of Timoshenko (plane strain, kappa = 5/6)."""
    EI, kGA, _, _ = beam(PLATE if case == "plate" else OBSTACLE)
    if case == "plate":
        p = PLATE
        mesh, c = beam_along_x(p)
        tip, tip_edge, long_edge, down = node(mesh, "right", "mid_height"), "right", "top", np.array([0.0, -1.0])
        free = mesh.free("left")
    else:
        p = OBSTACLE
        mesh, c = obstacle()
        tip, tip_edge, long_edge, down = node(mesh, "top", "mid_span"), "top", "left", np.array([1.0, 0.0])
        free = mesh.free("bottom")
    P, L, t = 1e-6 * p["E"] * p["t"], p["L"], p["t"]
    if load == "tip":  # P per unit depth, uniform shear over the end section
        f = traction_load(mesh, c, mesh.edges(tip_edge), P / t * down)
        exact = P * L**3 / (3 * EI) + P * L / kGA
    else:  # q = P / L per unit length on a long side
        f = traction_load(mesh, c, mesh.edges(long_edge), P / L * down)
        exact = (P / L) * L**4 / (8 * EI) + (P / L) * L**2 / (2 * kGA)
    w = float(jnp.dot(so.solve_static(c, free, f)[tip], down))
    assert w / exact == pytest.approx(1.0, abs=0.03)  # measured: 0.9963/0.9955 plate, 0.9997/0.9996 obstacle
    assert w / exact == pytest.approx(1.0, abs=0.005)  # what Q9 actually achieves here


def test_q4_locks_where_q9_does_not():
    """Same 40 x 2 mesh of the plate cantilever: full-integration Q4 is 15 % too stiff."""
    EI, kGA, _, _ = beam(PLATE)
    P, L = 1e-6 * PLATE["E"] * PLATE["t"], PLATE["L"]
    ratio = {}
    for el in (so.Q4(), so.Q9()):
        mesh, c = beam_along_x(PLATE, el)
        f = traction_load(mesh, c, mesh.edges("right"), np.array([0.0, -P / PLATE["t"]]))
        u = so.solve_static(c, mesh.free("left"), f)
        ratio[type(el).__name__] = -float(u[node(mesh, "right", "mid_height"), 1]) / (P * L**3 / (3 * EI) + P * L / kGA)
    assert ratio["Q4"] == pytest.approx(0.848, abs=0.005)
    assert ratio["Q9"] == pytest.approx(0.996, abs=0.003)


def test_clamped_plate_under_water_and_self_weight():
    """physics §6.2: 2 m of water on the clamped-clamped plate plus its weight; mid-span
    deflection within 3 % of Timoshenko -q L^4/(384 E'I) - q L^2/(8 kGA) = -7.11e-5 m."""
    p = PLATE
    mesh = so.rectangle((0.0, -p["t"]), (p["L"], p["t"]), p["div"])
    c = so.continuum(mesh, so.SmallStrain(E=p["E"], nu=p["nu"], rho=p["rho"]))
    f = traction_load(mesh, c, mesh.edges("top"), [0.0, -1000.0 * 9.81 * 2.0]) + c.gravity([0.0, -9.81])
    assert float(jnp.sum(c.gravity([0.0, -9.81])[:, 1])) == pytest.approx(-9.81 * p["rho"] * p["t"], rel=1e-13)
    u = so.solve_static(c, mesh.free("left", "right"), f)
    EI, kGA, _, _ = beam(p)
    q = 9.81 * (1000.0 * 2.0 + p["rho"] * p["t"])
    exact = -q * p["L"] ** 4 / (384 * EI) - q * p["L"] ** 2 / (8 * kGA)
    w = float(u[mesh.nodes("centre")[0], 1])
    assert exact == pytest.approx(-7.11e-5, rel=1e-3)
    assert w / exact == pytest.approx(1.0, abs=0.03)  # measured 0.990 (-7.04e-5 m)


def test_patch_test_linear_field_and_constant_stress():
    """Distorted Q9 and Q4 patches: a linear field prescribed on the boundary is reproduced
    inside to round-off, with constant stress; SVK: a homogeneous finite deformation is in
    equilibrium (zero interior force) with constant stress."""
    rng = np.random.default_rng(1)
    A = np.array([[1e-3, -4e-4], [2.5e-4, 7e-4]])
    for el in (so.Q9(), so.Q4()):
        mesh = so.rectangle((0.0, 0.0), (1.0, 1.0), (3, 3), el)
        inner = np.setdiff1d(np.arange(mesh.n_nodes), mesh.nodes("left", "right", "bottom", "top"))
        X = mesh.X.copy()
        X[inner] += rng.uniform(-0.06, 0.06, size=(inner.size, 2))
        mesh = eqx.tree_at(lambda m: m.X, mesh, X)
        c = so.continuum(mesh, so.SmallStrain(E=2e11, nu=0.3, rho=7800.0))
        u_exact = jnp.asarray(X @ A.T + np.array([1e-4, -2e-4]))
        fr = np.zeros((mesh.n_nodes, 2), bool)
        fr[inner] = True
        fr = fr.reshape(-1)
        K = np.asarray(c.stiffness())
        ue = np.asarray(u_exact).reshape(-1)
        u_in = np.linalg.solve(K[np.ix_(fr, fr)], -K[np.ix_(fr, ~fr)] @ ue[~fr])
        assert np.max(np.abs(u_in - ue[fr])) < 1e-12 * np.max(np.abs(ue))  # measured 3e-15 (Q9), 2e-16 (Q4)
        sig = np.asarray(c.cauchy_stress(u_exact)).reshape(-1, 4)
        eps = 0.5 * (A + A.T)
        lam, mu = 2e11 * 0.3 / (1.3 * 0.4), 2e11 / 2.6
        exact = (lam * np.trace(eps) * np.eye(2) + 2 * mu * eps).reshape(-1)
        assert np.max(np.abs(sig - exact)) < 1e-12 * np.max(np.abs(exact))  # measured 3e-14

        svk = eqx.tree_at(lambda c: c.material, c, so.SaintVenantKirchhoff(E=2e11, nu=0.3, rho=7800.0))
        F = np.array([[1.2, 0.3], [-0.1, 0.9]])
        u_big = jnp.asarray(X @ (F - np.eye(2)).T)
        f_int = np.asarray(energy_and_force(svk, u_big)[1])
        scale = np.max(np.abs(f_int))
        assert np.max(np.abs(f_int[inner])) < 1e-12 * scale  # measured 6e-14
        sig = np.asarray(svk.cauchy_stress(u_big)).reshape(-1, 4)
        assert np.max(np.abs(sig - sig[0])) < 1e-12 * np.max(np.abs(sig[0]))  # measured 7e-14


# ------------------------------------------------------------------- large deformation


def test_svk_rigid_rotation_stores_no_energy():
    """Rigid rotation by 90 deg plus translation: SVK energy and force vanish to round-off
    (small strain: a spurious 960 J/m)."""
    mesh, c = obstacle(so.SaintVenantKirchhoff)
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    u = jnp.asarray(mesh.X @ R.T - mesh.X + np.array([0.1, -0.3]))
    lin = eqx.tree_at(lambda c: c.material, c, so.SmallStrain(E=1e6, nu=0.0, rho=2500.0))
    e_lin, f_lin = energy_and_force(lin, u)
    e_svk, f_svk = energy_and_force(c, u)
    assert float(e_lin) > 10.0
    assert abs(float(e_svk)) < 1e-14 * float(e_lin)  # measured 4e-25 J/m
    assert float(jnp.max(jnp.abs(f_svk))) < 1e-12 * float(jnp.max(jnp.abs(f_lin)))  # measured 9e-14


def elastica_tip(alpha, n=400):
    """Inextensible cantilever (L = 1) under a dead tip load normal to its axis, alpha =
    P L^2/EI: EI theta'' = -P cos(theta), theta(0) = theta'(1) = 0, by shooting (RK4) and
    bisection. Returns the tip's (axial shortening, transverse deflection) / L."""

    def shoot(k0):
        h, y = 1.0 / n, np.array([0.0, k0, 0.0, 0.0])  # theta, theta', x, z

        def f(y):
            return np.array([y[1], -alpha * np.cos(y[0]), np.cos(y[0]), np.sin(y[0])])

        for _ in range(n):
            k1 = f(y)
            k2 = f(y + h / 2 * k1)
            k3 = f(y + h / 2 * k2)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(y + h * k3))
        return y

    a, b = 0.0, alpha
    for _ in range(45):
        a, b = ((a + b) / 2, b) if shoot((a + b) / 2)[1] < 0 else (a, (a + b) / 2)
    y = shoot((a + b) / 2)
    return 1.0 - y[2], y[3]


def centreline_length(mesh, x):
    """Length of the mid-height line, quadratic on each Q9 element (5-point Gauss)."""
    line = x[mesh.nodes("mid_height")]
    g, w = np.polynomial.legendre.leggauss(5)
    total = 0.0
    for e in range((line.shape[0] - 1) // 2):
        p = line[2 * e : 2 * e + 3]
        d = np.outer(g - 0.5, p[0]) - np.outer(2 * g, p[1]) + np.outer(g + 0.5, p[2])
        total += np.sum(w * np.linalg.norm(d, axis=1))
    return total


def test_svk_large_deflection_matches_the_elastica_and_keeps_its_length():
    """Plate-section cantilever (L/t = 20), dead tip load P L^2/(E'I) = 2: tip displacements
    within 5e-5 and 3e-4 of the elastica (0.1606 L, 0.4935 L; measured 1.7e-5 and 1.0e-4),
    centreline length kept to 2e-4 (it stretches 7.5e-5 under the axial part of the load);
    small strain stretches it 23 %."""
    EI, _, _, _ = beam(PLATE)
    P = 2.0 * EI / PLATE["L"] ** 2
    mesh, svk = beam_along_x(PLATE, material=so.SaintVenantKirchhoff)
    f = traction_load(mesh, svk, mesh.edges("right"), [0.0, -P / PLATE["t"]])
    u = so.solve_static(svk, mesh.free("left"), f, load_steps=4)
    tip = node(mesh, "right", "mid_height")
    du, dw = elastica_tip(2.0)
    assert (du, dw) == pytest.approx((0.16064, 0.49346), abs=5e-5)
    assert -float(u[tip, 0]) == pytest.approx(du, rel=5e-5)  # measured 1.71e-5
    assert -float(u[tip, 1]) == pytest.approx(dw, rel=3e-4)  # measured 1.01e-4
    assert centreline_length(mesh, np.asarray(svk.X + u)) == pytest.approx(1.0, abs=2e-4)  # measured 7.5e-5
    _, lin = beam_along_x(PLATE)
    u_lin = so.solve_static(lin, mesh.free("left"), f)
    assert centreline_length(mesh, np.asarray(lin.X + u_lin)) > 1.2


# ------------------------------------------------------------------ dynamics, stability


def timoshenko_omega1(p, ends, n=200):
    """First circular frequency (rad/s) of the plane-strain Timoshenko beam (shear and rotary
    inertia) by shooting (RK4 on w, w', psi, psi') and bisection on the end determinant."""
    EI, kGA, rhoA, rhoI = beam(p)

    def det(om):
        h, w2 = p["L"] / n, om**2
        Y = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # clamped: w'(0), psi'(0) free

        def f(Y):
            w, dw, psi, dpsi = Y
            return np.array([dw, dpsi - rhoA * w2 * w / kGA, dpsi, -(kGA * (dw - psi) + rhoI * w2 * psi) / EI])

        for _ in range(n):
            k1 = f(Y)
            k2 = f(Y + h / 2 * k1)
            k3 = f(Y + h / 2 * k2)
            Y = Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(Y + h * k3))
        # clamped-free: moment and shear vanish; clamped-clamped: w = psi = 0
        return np.linalg.det(np.array([Y[3], Y[1] - Y[2]]) if ends == "clamped-free" else np.array([Y[0], Y[2]]))

    beta = 1.8751040687 if ends == "clamped-free" else 4.7300407449
    om_eb = beta**2 / p["L"] ** 2 * np.sqrt(EI / rhoA)
    a, b = 0.8 * om_eb, 1.0 * om_eb
    da = det(a)
    assert np.sign(da) != np.sign(det(b))
    for _ in range(35):
        c = 0.5 * (a + b)
        dc = det(c)
        a, b, da = (c, b, dc) if np.sign(dc) == np.sign(da) else (a, c, da)
    return 0.5 * (a + b), om_eb


@eqx.filter_jit
def newmark_run(model, s, dt, steps, monitor):
    """``steps`` explicit Newmark steps without load; returns the monitored dof and E_alg."""
    zero = jnp.zeros_like(s.u)

    def body(c, _):
        c = so.step(model, c, dt, zero)
        kin, strain, alg = model.energy(c, dt)
        return c, (c.u[monitor], kin + strain + alg)

    return jax.lax.scan(body, s, None, length=steps)[1]


def start(model, u0):
    return so.SolidState(u=u0, v=jnp.zeros_like(u0), a=model.accel(u0, jnp.zeros_like(u0)))


def period(y, dt):
    """Mean period from the linearly interpolated zero crossings of ``y``."""
    i = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    tc = (i + y[i] / (y[i] - y[i + 1])) * dt
    return 2.0 * (tc[-1] - tc[0]) / (len(tc) - 1)


@pytest.fixture(scope="module")
def obstacle_vibration():
    """Obstacle released from its static shape under a tip load, 0.9 x the limit, 3 periods."""
    mesh, c = obstacle()
    model = so.SolidModel(mesh=c, free=mesh.free("bottom"), f_body=jnp.zeros_like(c.X))
    f = traction_load(mesh, c, mesh.edges("top"), [1.0, 0.0])
    u0 = so.solve_static(c, model.free, f)
    u0 = u0 * (1e-3 / float(jnp.max(jnp.abs(u0))))
    dt = 0.9 * float(so.critical_time_step(model))
    omega, _ = timoshenko_omega1(OBSTACLE, "clamped-free")
    steps = int(3.2 * 2 * np.pi / omega / dt)
    tip = node(mesh, "top", "top_left")
    y, e = newmark_run(model, start(model, u0), dt, steps, (tip, 0))
    return np.asarray(y), np.asarray(e), float(sum(model.energy(start(model, u0), dt))), dt, omega


def test_free_vibration_cantilever_obstacle(obstacle_vibration):
    """Clamped-free obstacle (L/t = 6.7): first frequency within 5e-4 of Timoshenko's
    (37.51 rad/s; measured -1.7e-4; Euler-Bernoulli 38.06 would be 1.5 % off)."""
    y, _, _, dt, omega = obstacle_vibration
    measured = 2 * np.pi / period(y, dt)
    assert measured / omega == pytest.approx(1.0, abs=5e-4)  # measured -1.7e-4


def test_free_vibration_clamped_plate():
    """Clamped-clamped plate (40 x 2 Q9): first frequency within 1.2 % of Timoshenko's
    (measured +0.44 %)."""
    p = PLATE
    mesh, c = beam_along_x(p)
    model = so.SolidModel(mesh=c, free=mesh.free("left", "right"), f_body=jnp.zeros_like(c.X))
    u0 = so.solve_static(c, model.free, c.gravity([0.0, -9.81]))
    dt = 0.9 * float(so.critical_time_step(model))
    omega, _ = timoshenko_omega1(p, "clamped-clamped")
    steps = int(2.2 * 2 * np.pi / omega / dt)
    y, _ = newmark_run(model, start(model, u0), dt, steps, (mesh.nodes("centre")[0], 1))
    measured = 2 * np.pi / period(np.asarray(y), dt)
    assert measured / omega == pytest.approx(1.0, abs=0.012)  # measured +0.44 % (1691 vs 1684 rad/s)


def test_newmark_conserves_its_algorithmic_energy(obstacle_vibration):
    """Linear solid, no load: E_alg = kin + strain - dt^2/8 a'Ma constant to round-off."""
    _, e, e0, _, _ = obstacle_vibration
    assert np.max(np.abs(e - e0)) < 1e-12 * e0  # measured 7.8e-15 over 5086 steps (2.5e-15 with jax.grad)


def test_lanczos_limit_is_sharp_and_the_element_bound_conservative():
    """Lanczos 2/omega_max on the obstacle equals the dense eigenvalue one to 1e-9 (safe
    side); the element bound is below it; the 1-D bar's limit is l_e/c_s."""
    mesh, c = obstacle()
    model = so.SolidModel(mesh=c, free=mesh.free("bottom"), f_body=jnp.zeros_like(c.X))
    K, m = np.asarray(c.stiffness()), np.asarray(c.lumped_mass()).reshape(-1)
    fr = np.asarray(model.free).reshape(-1) > 0
    lam = np.linalg.eigvalsh(K[np.ix_(fr, fr)] / np.sqrt(np.outer(m[fr], m[fr])))
    exact = 2.0 / np.sqrt(lam[-1])
    lanczos = float(so.critical_time_step(model))
    assert lanczos <= exact * (1 + 1e-12)
    assert lanczos == pytest.approx(exact, rel=1e-9)  # measured -4e-12
    bound = float(so.critical_time_step(model, method=so.ElementBound()))
    assert 0.9 * exact < bound <= exact  # measured 0.967
    bar = so.uniform_bar(1.0, 20, 0.01, so.LinearElastic(E=67.5e9, rho=2700.0), jnp.float64)
    bar_model = so.SolidModel(mesh=bar, free=jnp.ones((21, 1)).at[-1].set(0.0), f_body=jnp.zeros((21, 1)))
    assert float(so.critical_time_step(bar_model)) == pytest.approx(float(bar.critical_time_step()), rel=0.01)


@pytest.mark.parametrize("factor, grows", [(1.01, True), (0.95, False)])
def test_time_step_limit_is_sharp(factor, grows):
    """From a random displacement: at 1.01 x the computed limit the run grows by > 1e6 in
    600 steps, at 0.95 x it stays bounded (< 10 x its start)."""
    mesh, c = obstacle()
    model = so.SolidModel(mesh=c, free=mesh.free("bottom"), f_body=jnp.zeros_like(c.X))
    u0 = model.free * jnp.asarray(np.random.default_rng(3).normal(size=c.X.shape)) * 1e-6
    dt = factor * float(so.critical_time_step(model))
    y, _ = newmark_run(model, start(model, u0), dt, 600, (node(mesh, "top", "top_left"), 0))
    amp = np.max(np.abs(np.nan_to_num(np.asarray(y), nan=np.inf))) / 1e-6
    assert (amp > 1e6) if grows else (amp < 10.0)  # measured 4e72 and 4.2


def test_check_time_step_names_dt_s_and_the_limit():
    so.check_time_step(1e-6, 2e-6)
    with pytest.raises(ValueError, match=r"dt_s must be in \(0, 2e-06\] s.*got 3e-06"):
        so.check_time_step(3e-6, 2e-6)
    with pytest.raises(ValueError, match="dt_s"):
        so.check_time_step(0.0, 2e-6)


# ------------------------------------------------------- mesh, mass, facets, interface


def test_q9_row_sum_mass_is_positive_and_consistent():
    """Row-sum lumped Q9 mass: 1/36, 4/36, 16/36 of a rectangle element's mass on corner,
    mid-edge and centre nodes (all positive; Q8 would put -1/12 on its corners), total
    rho x area; gravity is m g."""
    mesh = so.rectangle((0.0, 0.0), (0.3, 0.2), (1, 1))
    c = so.continuum(mesh, so.SmallStrain(E=1e6, nu=0.2, rho=2000.0))
    m = np.asarray(c.lumped_mass())
    me = 2000.0 * 0.06
    np.testing.assert_allclose(m[c.elements[0], 0], me * np.array([1, 1, 1, 1, 4, 4, 4, 4, 16]) / 36, rtol=1e-13)
    mesh, c = obstacle()
    m = np.asarray(c.lumped_mass())
    assert np.all(m > 0) and m.sum() / 2 == pytest.approx(2500 * 0.012 * 0.08, rel=1e-13)


def test_wet_surface_geometry_in_the_current_configuration():
    """Facets on the obstacle's left, top and right sides: lengths sum to the wet perimeter,
    normals point out of the solid; on the closed boundary of a deformed configuration
    sum s n = 0 and sum s (x . n) = 2 x deformed area (exact for Q9 with Gauss facets)."""
    mesh, c = obstacle()
    wet = so.wet_surface(mesh, mesh.edges("left", "top", "right"))
    assert wet.count == 2 * (13 + 2 + 13)
    x, n, s = (np.asarray(a) for a in wet.geometry(c.X))
    assert s.sum() == pytest.approx(2 * 0.080 + 0.012, rel=1e-13)
    np.testing.assert_allclose(
        n[:26], np.tile([-1.0, 0.0], (26, 1)), atol=1e-13
    )  # mesh coordinates carry 1e-17 m round-off
    np.testing.assert_allclose(n[26:30], np.tile([0.0, 1.0], (4, 1)), atol=1e-13)
    np.testing.assert_allclose(
        n[30:], np.tile([1.0, 0.0], (26, 1)), atol=1e-13
    )  # mesh coordinates carry 1e-17 m round-off
    assert np.all(np.diff(x[:26, 1]) < 0) and np.all(np.diff(x[30:, 1]) > 0)  # counter-clockwise order

    X = np.asarray(c.X)
    u = jnp.asarray(np.stack([0.02 * np.sin(40 * X[:, 1]) - 0.01 * X[:, 1], 0.3 * (X[:, 0] - 0.29) ** 2], axis=1))
    sides = mesh.edges("bottom", "right", "top", "left")
    assert {tuple(e) for e in mesh.boundary()} == {tuple(e) for e in sides}  # boundary() finds the same edges
    closed = so.wet_surface(mesh, sides)
    x, n, s = closed.geometry(c.X + u)
    assert float(jnp.max(jnp.abs(jnp.sum(s[:, None] * n, axis=0)))) < 1e-16
    area = jnp.sum(c.dV * jax.vmap(jax.vmap(lambda H: jnp.linalg.det(jnp.eye(2) + H)))(c.gradients(u)))
    assert float(jnp.sum(s * jnp.sum(x * n, axis=1))) == pytest.approx(2 * float(area), rel=1e-12)


def test_wet_surface_B_rows_and_consistent_pressure_load():
    """``B`` of a uniform velocity is ``v . n``; ``L_p = B^T S`` of a uniform pressure on a
    straight Q9 edge is the consistent load (1/6, 4/6, 1/6) p l per edge."""
    mesh, c = obstacle()
    wet = so.wet_surface(mesh, mesh.edges("left"))
    v = jnp.tile(jnp.array([0.7, -0.2]), (mesh.n_nodes, 1))
    np.testing.assert_allclose(wet.B(c.X, v), -0.7, rtol=1e-14)
    rows, (_, _, s) = wet.B_rows(c.X), wet.geometry(c.X)
    f = jnp.zeros_like(c.X).at[wet.nodes].add((s * 2.0)[:, None, None] * rows)  # p = 2 Pa
    edge, le = mesh.edges("left")[0], 0.080 / 13
    np.testing.assert_allclose(f[edge[1], 0], -2.0 * le * 4 / 6, rtol=1e-13)
    np.testing.assert_allclose(f[mesh.nodes("top_left")[0], 0], -2.0 * le / 6, rtol=1e-13)
    assert float(jnp.sum(f[:, 0])) == pytest.approx(-2.0 * 0.080, rel=1e-13)
    mid = so.wet_surface(mesh, mesh.edges("left"), so.MidpointFacets(4))
    assert float(jnp.sum(mid.geometry(c.X)[2])) == pytest.approx(0.080, rel=1e-13)


def test_internal_force_is_the_energy_gradient_and_differentiable_in_E():
    """``f_int = grad Psi = K u`` (linear); the static deflection is differentiable in E
    (w ~ 1/E) and in nu (central difference)."""
    mesh, c = obstacle()
    u = jnp.asarray(np.random.default_rng(0).normal(size=c.X.shape)) * 1e-4
    ku = (c.stiffness() @ u.reshape(-1)).reshape(u.shape)
    np.testing.assert_allclose(energy_and_force(c, u)[1], ku, rtol=1e-10, atol=1e-12 * np.abs(ku).max())
    f = traction_load(mesh, c, mesh.edges("top"), [1.0, 0.0])
    fd = np.flatnonzero(np.asarray(mesh.free("bottom")).reshape(-1) > 0)
    tip = 2 * node(mesh, "top", "top_left")

    @jax.jit
    def tip_deflection(E, nu):
        m = eqx.tree_at(lambda m: (m.material.E, m.material.nu), c, (E, nu))
        K = m.stiffness()[np.ix_(fd, fd)]
        return jnp.zeros(u.size).at[fd].set(jnp.linalg.solve(K, f.reshape(-1)[fd]))[tip]

    E, nu = jnp.asarray(1e6), jnp.asarray(0.1)
    w = tip_deflection(E, nu)
    dE, dnu = jax.grad(tip_deflection, argnums=(0, 1))(E, nu)
    assert float(dE) == pytest.approx(-float(w) / 1e6, rel=1e-10)
    fd_nu = (tip_deflection(E, nu + 1e-5) - tip_deflection(E, nu - 1e-5)) / 2e-5
    assert float(dnu) == pytest.approx(float(fd_nu), rel=1e-6)


@pytest.mark.parametrize("element", [so.Q9(), so.Q4()], ids=["Q9", "Q4"])
def test_small_strain_force_from_element_stiffnesses(element):
    """The small-strain ``internal_force`` (``(lambda K_lambda + mu K_mu) u_e`` with the rigid
    part of ``u_e`` taken out) equals ``jax.grad`` of the stored energy on a distorted mesh;
    a rigid translation plus an infinitesimal rotation adds nothing to it; its derivative in
    E is ``f/E`` (``f`` is linear in E at fixed nu)."""
    mesh = so.rectangle((0.0, 0.0), (0.3, 0.05), (5, 2), element)
    X = mesh.X + np.stack([0.02 * np.sin(20 * mesh.X[:, 1]), 0.3 * mesh.X[:, 0] * mesh.X[:, 1]], axis=1)
    mesh = so.Mesh2D(X=X, elements=mesh.elements, element=element, node_sets=mesh.node_sets, edge_sets=mesh.edge_sets)
    c = so.continuum(mesh, so.SmallStrain(E=2e9, nu=0.3, rho=1000.0))
    assert c.K_lambda.shape == (10, 2 * element.nodes_per_element, 2 * element.nodes_per_element)
    u = jnp.asarray(np.random.default_rng(1).normal(size=c.X.shape)) * 1e-4
    rigid = jnp.asarray([3e-3, -1e-3]) + 2e-4 * jnp.stack([-c.X[:, 1], c.X[:, 0]], axis=1)
    svk = eqx.tree_at(lambda m: m.material, c, so.SaintVenantKirchhoff(E=2e9, nu=0.3, rho=1000.0))

    @eqx.filter_jit  # one program (eagerly the checks are ~100 small compiles)
    def forces(c, svk, u):
        with_E = lambda E: eqx.tree_at(lambda m: m.material.E, c, E).internal_force(u)  # noqa: E731
        return (
            c.internal_force(u),
            jax.grad(c.stored_energy)(u),
            c.internal_force(u + rigid),
            jax.jacfwd(with_E)(c.material.E),
            svk.internal_force(u),
            jax.grad(svk.stored_energy)(u),
        )

    f, g, f_rigid, dfdE, f_svk, g_svk = forces(c, svk, u)
    scale = float(jnp.max(jnp.abs(g)))
    np.testing.assert_allclose(f, g, rtol=0, atol=1e-13 * scale)  # measured 2e-16
    np.testing.assert_allclose(f_rigid, f, rtol=0, atol=1e-12 * scale)  # measured 1e-15
    E0 = float(c.material.E)
    np.testing.assert_allclose(dfdE, f / E0, rtol=0, atol=1e-12 * scale / E0)
    # another material on the same mesh falls back to the gradient of its energy
    np.testing.assert_allclose(f_svk, g_svk, rtol=1e-12)


def test_first_piola_field_is_the_energy_gradient_at_large_strain():
    """``first_piola_field`` (SVK in components; small strain by the mapped gradient) equals
    ``jax.grad`` of the energy density at displacement gradients of size 0.3, and
    ``internal_force`` equals ``jax.grad`` of the stored energy at strains of about 30 %."""
    rng = np.random.default_rng(2)
    H = jnp.asarray(0.3 * rng.normal(size=(7, 9, 2, 2)))
    mesh = so.rectangle((0.0, 0.0), (0.3, 0.05), (5, 2))
    u = jnp.asarray(0.01 * rng.normal(size=mesh.X.shape))
    for kind in (so.SaintVenantKirchhoff, so.SmallStrain):
        mat = kind(E=2e9, nu=0.3, rho=1000.0)
        c = so.continuum(mesh, mat)

        @eqx.filter_jit
        def both(mat, c, H, u):
            grad = jax.vmap(jax.vmap(jax.grad(mat.energy_density)))(H)
            return mat.first_piola_field(H), grad, c.internal_force(u), jax.grad(c.stored_energy)(u)

        P, P_grad, f, g = both(mat, c, H, u)
        np.testing.assert_allclose(P, P_grad, rtol=0, atol=1e-13 * float(jnp.max(jnp.abs(P_grad))))  # measured 3e-16
        np.testing.assert_allclose(f, g, rtol=0, atol=1e-13 * float(jnp.max(jnp.abs(g))))  # measured 2e-16


# -------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(E=0.0), r"E must be in \(0"),
        (dict(E=-1e6), r"E must be in \(0"),
        (dict(rho=0.0), r"rho must be in \(0"),
        (dict(nu=0.5), r"nu must be in \(-1, 0.5\)"),
        (dict(nu=-1.0), r"nu must be in \(-1, 0.5\)"),
    ],
)
def test_material_rejects_bad_parameters(kw, match):
    args = dict(E=1e6, nu=0.3, rho=1000.0) | kw
    for cls in (so.SmallStrain, so.SaintVenantKirchhoff):
        with pytest.raises(ValueError, match=match):
            cls(**args)


def test_mesh_rejects_bad_geometry():
    with pytest.raises(ValueError, match=r"height must be in \(0, inf\)"):
        so.rectangle((0.0, 0.0), (1.0, 0.0), (4, 1))  # zero thickness
    with pytest.raises(ValueError, match=r"width must be in \(0, inf\)"):
        so.rectangle((0.0, 0.0), (-1.0, 0.05), (4, 1))
    with pytest.raises(ValueError, match="ny must be an integer >= 1"):
        so.rectangle((0.0, 0.0), (1.0, 0.05), (4, 0))
    mesh = so.rectangle((0.0, 0.0), (1.0, 1.0), (2, 2))
    mat = so.SmallStrain(E=1e6, nu=0.3, rho=1000.0)
    flipped = eqx.tree_at(lambda m: m.elements, mesh, mesh.elements[:, [3, 2, 1, 0, 6, 5, 4, 7, 8]])
    with pytest.raises(ValueError, match="degenerate or inverted"):
        so.continuum(flipped, mat)
    collapsed = mesh.X.copy()
    collapsed[mesh.elements[0, 2]] = collapsed[mesh.elements[0, 1]]  # a corner onto another
    with pytest.raises(ValueError, match="degenerate or inverted"):
        so.continuum(eqx.tree_at(lambda m: m.X, mesh, collapsed), mat)
    repeated = mesh.elements.copy()
    repeated[0, 1] = repeated[0, 0]
    with pytest.raises(ValueError, match="repeats a node"):
        so.Mesh2D(X=mesh.X, elements=repeated, element=so.Q9(), node_sets={}, edge_sets={})
    with pytest.raises(ValueError, match="unknown node set 'base'"):
        mesh.free("base")
