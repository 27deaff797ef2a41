"""Aggressive space mapping (Ch 9, Algorithm 3 with the corrections of MODEL.md §4N)."""

import numpy as np
import pytest

from hillmj.control import aggressive_space_mapping
from hillmj.examples.linear_system import linear_system_example


def _random_linear(seed: int, n: int = 6):
    """Example 9.1.9's set-up: A ~ U[-50, 50]^(n×n), y ~ U[-5, 5]^n, coarse model diag(A)."""
    rng = np.random.default_rng(seed)
    A = rng.uniform(-50, 50, (n, n))
    return A, rng.uniform(-5, 5, n), np.diag(A).copy()


def test_sherman_morrison_inverse_equals_the_inverse_of_the_broyden_matrix():
    # run Broyden with an explicit B next to ASM's inverse and compare after each step
    n = 6
    A, y, d = _random_linear(0, n)
    xs = y / d
    x, B, f = xs.copy(), np.eye(n), A @ xs / d - xs
    xs_iter = []
    for _ in range(8):
        h = -np.linalg.solve(B, f)
        x_new = x + h
        f_new = A @ x_new / d - xs
        B = B + np.outer(f_new - f - B @ h, h) / (h @ h)
        x, f = x_new, f_new
        xs_iter.append(x.copy())
    sol = aggressive_space_mapping(lambda v: A @ v, lambda v: v / d, y, tol=1e-300, max_iterations=8)
    np.testing.assert_allclose(sol.x, xs_iter[-1], rtol=1e-8)


@pytest.mark.parametrize("n, median, lo, hi", [(10, 17, 12, 24), (100, 198, 180, 215)])
def test_random_linear_system_iteration_counts(n, median, lo, hi):
    counts, errors = [], []
    for seed in range(20 if n == 10 else 8):
        sol, exact = linear_system_example(n, seed)
        assert sol.converged
        counts.append(sol.iterations)
        errors.append(np.abs(sol.x - exact).max())
    # MODEL.md §4N: median 17 (14-20) for n = 10, about 198 (187-205, near the 2n bound) for n = 100
    assert lo <= np.median(counts) <= hi
    assert max(counts) <= 2 * n + 2
    assert max(errors) < 0.02


def test_algorithm_3_as_printed_does_not_converge():
    # the thesis' x_{k+1} = x_k + h/‖h‖ with h = +B⁻¹(P(x_k) - x̂*)
    results = [linear_system_example(10, seed, max_iterations=2000, variant="thesis")[0] for seed in range(5)]
    assert not any(r.converged for r in results)


def test_linear_iterates_residual_reported_in_log():
    sol, _ = linear_system_example(10, 0)
    assert sol.log[0].iteration == 0 and sol.log[-1].residual_norm <= 1e-2
    assert len(sol.log) == sol.iterations + 1 == sol.n_fine_evaluations


def test_fine_tol_stops_on_the_fine_misfit_not_the_coarse_residual():
    A, y, d = _random_linear(3)
    fine, extract = (lambda v: A @ v), (lambda v: v / d)
    full = aggressive_space_mapping(fine, extract, y, tol=1e-12, max_iterations=60)
    costs = [e.fine_cost for e in full.log]
    bar = 0.05 * costs[0]
    first = next(k for k, c in enumerate(costs) if c <= bar)
    sol = aggressive_space_mapping(fine, extract, y, tol=1e-12, max_iterations=60, fine_tol=bar)
    # the same iterates, stopped at the first one whose fine misfit is below the bar
    assert sol.converged and sol.iterations == first < full.iterations
    assert sol.fine_cost <= bar < costs[first - 1]
    assert "F(x_k) - y" in sol.message
    # a coarse residual below ε no longer counts as convergence while the fine misfit is above the bar
    loose = aggressive_space_mapping(fine, extract, y, tol=1e3, max_iterations=3, fine_tol=1e-9)
    assert not loose.converged and loose.iterations == 3 and "> 1e-09" in loose.message
    with pytest.raises(ValueError, match="fine_tol = -1"):
        aggressive_space_mapping(fine, extract, y, fine_tol=-1.0)
