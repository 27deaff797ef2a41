"""The general adjoint solver on problems with known answers (thesis Ch 6 and 8, MODEL.md §4M).

Every reduced gradient is checked against central differences of the *discretised*
objective; the optima against the closed forms and the corrected thesis values.
"""

import numpy as np
import pytest

from hillmj.control import ocp
from hillmj.control.errors import InvalidRegularisationError
from hillmj.examples import dengue, toy


def _central_difference(problem, U, i, c, eps=1e-6):
    Up, Um = U.copy(), U.copy()
    Up[i, c] += eps
    Um[i, c] -= eps
    return (problem.evaluate(Up, False).objective - problem.evaluate(Um, False).objective) / (2 * eps)


# ------------------------------------------------------------------------------------------
# discrete adjoint


def test_gradient_matches_central_differences_of_discretised_objective_toy():
    system, target = toy.example_6_2_2_system(200)
    problem = ocp.TrackingProblem(system, target, alpha=0.1)
    U = np.sin(np.linspace(0, 7, 201))[:, None]
    G = problem.evaluate(U).G
    for i in (0, 1, 57, 100, 150, 199, 200):
        fd = _central_difference(problem, U, i, 0)
        assert G[i, 0] == pytest.approx(fd, rel=1e-6, abs=1e-10)


def test_gradient_matches_central_differences_dengue_two_controls():
    system = dengue.dengue_system(n_intervals=300)
    problem = ocp.TrackingProblem(system, np.zeros((301, 2)), alpha=1e6, lower=0, upper=1)
    U = np.random.default_rng(1).uniform(0.1, 0.7, (301, 2))
    G = problem.evaluate(U).G
    for i, c in ((0, 0), (30, 1), (150, 0), (299, 1), (300, 0)):
        assert G[i, c] == pytest.approx(_central_difference(problem, U, i, c, 1e-5), rel=1e-6)


def test_tangent_and_adjoint_sweeps_are_transposes():
    system = dengue.dengue_system(n_intervals=100)
    rng = np.random.default_rng(2)
    bufs = system.linearise(rng.uniform(0, 1, (101, 2)))
    dU = rng.standard_normal((101, 2))
    R = rng.standard_normal((101, 2))
    dY = system.tangent(bufs, dU)
    G, _ = system.adjoint(bufs, R)
    assert np.sum(dY * R) == pytest.approx(np.sum(G * dU), rel=1e-12)


def test_tangent_sweep_matches_directional_finite_difference():
    system = dengue.dengue_system(n_intervals=100)
    rng = np.random.default_rng(3)
    U = rng.uniform(0.2, 0.6, (101, 2))
    dU = rng.standard_normal((101, 2))
    dY = system.tangent(system.linearise(U), dU)
    eps = 1e-6
    fd = (system.simulate(U + eps * dU)[1] - system.simulate(U - eps * dU)[1]) / (2 * eps)
    np.testing.assert_allclose(dY, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_dengue_gradient_does_not_depend_on_how_n_h_is_written():
    # N_h = S_h + I_h + R_h is conserved: writing it as the sum or as the constant N_h(0)
    # changes the adjoint state but not the reduced gradient (the thesis' Eq 8.8/8.9 mix both)
    U = np.random.default_rng(4).uniform(0, 1, (201, 2))
    grads, adjoints = [], []
    for n_h in ("sum", "constant"):
        system = dengue.dengue_system(n_intervals=200, n_h=n_h)
        ev = ocp.TrackingProblem(system, np.zeros((201, 2)), alpha=1e6, lower=0, upper=1).evaluate(U)
        grads.append(ev.G)
        adjoints.append(ev.P)
    np.testing.assert_allclose(grads[0], grads[1], rtol=1e-9, atol=1e-9 * np.abs(grads[0]).max())
    # z_3 (adjoint of R_h) vanishes when N_h is a constant, not when it is the sum
    assert np.abs(adjoints[1][:, 2]).max() < 1e-12 < 1e-3 < np.abs(adjoints[0][:, 2]).max()


def test_alpha_must_be_positive():
    system, target = toy.example_6_2_2_system(20)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InvalidRegularisationError, match="alpha"):
            ocp.TrackingProblem(system, target, alpha=bad)


# ------------------------------------------------------------------------------------------
# Example 6.2.2


@pytest.mark.parametrize("omega, J", [(10.0, 0.11229), (0.1, 0.066386), (1e-3, 0.0078934)])
def test_example_6_2_2_exact_optimum_matches_corrected_values(omega, J):
    ex = toy.example_6_2_2_exact(omega)
    assert ex.objective == pytest.approx(J, rel=5e-5)
    # the optimality system with the corrected co-state sign: ωσ = λ, λ(2) = 0, x(0) = 1
    np.testing.assert_allclose(omega * ex.sigma, ex.costate)
    assert ex.costate[-1] == pytest.approx(0.0, abs=1e-12)
    assert ex.x[0] == pytest.approx(1.0)


def test_only_the_first_printed_example_6_2_2_value_is_a_grid_sum():
    """README, docs/control.md: the optimum's J/0.004 is 28.1 / 16.6 / 1.97; printed 28.6 / 20.4 / 4.4."""
    sums = {om: toy.example_6_2_2_exact(om).thesis_grid_sum for om in toy.EXAMPLE_6_2_2_PRINTED}
    assert (sums[10.0], sums[0.1], sums[1e-3]) == (pytest.approx(28.1, abs=0.05), pytest.approx(16.6, abs=0.05),
                                                   pytest.approx(1.97, abs=0.005))  # fmt: skip
    rel = {om: abs(sums[om] / printed - 1) for om, printed in toy.EXAMPLE_6_2_2_PRINTED.items()}
    assert rel[10.0] < 0.02 and rel[0.1] > 0.15 and rel[1e-3] > 0.5


def test_example_6_2_2_exact_solution_satisfies_the_corrected_costate_equation():
    ex = toy.example_6_2_2_exact(0.1, t=np.linspace(0, 2, 20001))
    t, lam, x = ex.t, ex.costate, ex.x
    xbar = toy.example_6_2_2_target(t)
    dlam = np.gradient(lam, t)
    inner = (np.abs(t - 1) > 0.01) & (t > 0.01) & (t < 1.99)
    # λ' = +λ + (x - x̄) holds; the thesis' printed λ' = -λ + (x - x̄) does not
    np.testing.assert_allclose(dlam[inner], (lam + x - xbar)[inner], atol=1e-5)
    assert np.abs(dlam[inner] - (-lam + x - xbar)[inner]).max() > 0.1


@pytest.mark.parametrize("method", ocp.METHODS)
@pytest.mark.parametrize("omega", toy.EXAMPLE_6_2_2_OMEGAS)
def test_example_6_2_2_adjoint_solver_converges_to_the_continuous_optimum(method, omega):
    exact = toy.example_6_2_2_exact(omega)
    # the thesis' gradient update needs ~200 iterations for ω = 1e-3, Gauss-Newton about 6
    sol = toy.solve_example_6_2_2(omega, 2000, method=method, max_iterations=1000)
    assert sol.solution.converged
    # RK4 and trapezoidal rule: second order; h = 1e-3 gives these relative errors
    rel = {10.0: 1e-6, 0.1: 1e-5, 1e-3: 5e-4}[omega]
    assert sol.objective == pytest.approx(exact.objective, rel=rel)
    # the co-state (thesis sign) and the control agree with the exact solution
    ex = toy.example_6_2_2_exact(omega, t=sol.t)
    # (the discrete adjoint is O(h) off next to the jump of x̄ and at t = T)
    tol = {10.0: 5e-3, 0.1: 5e-3, 1e-3: 2e-2}[omega]
    np.testing.assert_allclose(sol.costate, ex.costate, atol=tol * np.abs(ex.costate).max())
    J = np.array([r.objective for r in sol.solution.log])
    assert np.all(np.diff(J) <= 1e-15 * abs(J[0]))


def test_example_6_2_2_discretisation_error_is_second_order():
    exact = toy.example_6_2_2_exact(0.1).objective
    e1 = abs(toy.solve_example_6_2_2(0.1, 250).objective - exact)
    e2 = abs(toy.solve_example_6_2_2(0.1, 500).objective - exact)
    assert 3.0 < e1 / e2 < 5.0


# ------------------------------------------------------------------------------------------
# Example 6.2.3


@pytest.mark.parametrize("omega, J", [(1.0, 0.15987), (0.1, 0.042425), (1e-3, 1.0088e-3), (1e-6, 5.59e-6)])
@pytest.mark.parametrize("method", ("shooting", "centred", "solve_bvp"))
def test_example_6_2_3_three_methods_reach_the_corrected_optimum(method, omega, J):
    sol = toy.solve_example_6_2_3(omega, method)
    assert sol.objective == pytest.approx(J, rel=1e-3 if omega > 1e-6 else 2e-3)
    # boundary conditions and ωσ = λ
    assert abs(sol.x[0]) < 1e-9 and abs(sol.x[-1]) < 1e-6
    np.testing.assert_allclose(omega * sol.sigma, sol.costate)


def test_example_6_2_3_thesis_values_are_grid_sums():
    # the thesis' 10.6, 0.25, 0.0014 are 250× the integrals (plain sums on a 0.004 s grid)
    for omega, printed in ((0.1, 10.6), (1e-3, 0.25), (1e-6, 0.0014)):
        assert toy.solve_example_6_2_3(omega, "centred").thesis_grid_sum == pytest.approx(printed, rel=0.02)


def test_example_6_2_3_control_tends_to_minus_delta():
    # σ* -> -δ(t - 1): for small ω the control is a large negative spike at t = 1 of unit area
    sol = toy.solve_example_6_2_3(1e-6, "solve_bvp")
    i = np.argmin(sol.sigma)
    assert sol.t[i] == pytest.approx(1.0, abs=0.02)
    near = np.abs(sol.t - 1.0) < 0.3
    assert np.trapezoid(sol.sigma[near], sol.t[near]) == pytest.approx(-1.0, abs=0.05)


# ------------------------------------------------------------------------------------------
# Chapter 8 dengue model


def test_dengue_trade_off_over_omega():
    sols = [dengue.solve_dengue(om, n_intervals=400) for om in dengue.DENGUE_OMEGAS]
    jx = np.array([s.j_x for s in sols])
    norm_u = np.array([2 * s.j_u / s.omega for s in sols])
    assert all(s.solution.converged for s in sols)
    # optimal trade-off: infections grow and control effort shrinks with ω
    assert np.all(np.diff(jx) > 0) and np.all(np.diff(norm_u) < 0)
    # any control helps: every optimum beats u = 0, and ω = 1e9 is close to it
    assert np.all(np.array([s.objective for s in sols]) < sols[0].j_x_uncontrolled)
    assert jx[-1] > 0.95 * sols[-1].j_x_uncontrolled
    # the fogging bound u_2 <= 1 is active for the cheapest control
    assert sols[0].solution.controls[:, 1].max() == pytest.approx(1.0)
