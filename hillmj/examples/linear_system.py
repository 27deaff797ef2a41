"""Example 9.1.7/9.1.9 of the thesis: aggressive space mapping on a random linear system, the
test of :func:`hillmj.control.asm.aggressive_space_mapping` with a known answer."""

from __future__ import annotations

import numpy as np

from ..control.asm import ASMSolution, aggressive_space_mapping

__all__ = ["linear_system_example"]


def linear_system_example(
    n: int, seed: int, *, tol: float = 1e-2, max_iterations: int = 5000, variant: str = "corrected"
) -> tuple[ASMSolution, np.ndarray]:
    """Example 9.1.7/9.1.9: fine model A x, coarse model D x̂ with D = diag(A).

    A ~ U[-50, 50]^(n×n), y ~ U[-5, 5]^n (the thesis' set-up; it gives no seed). P(x) =
    D⁻¹A x, x̂* = D⁻¹y. Returns (solution, exact A⁻¹y).
    """
    rng = np.random.default_rng(seed)
    A = rng.uniform(-50.0, 50.0, (n, n))
    y = rng.uniform(-5.0, 5.0, n)
    d = np.diag(A).copy()
    sol = aggressive_space_mapping(lambda x: A @ x, lambda v: v / d, y, tol=tol, max_iterations=max_iterations,
                                   variant=variant)  # fmt: skip
    return sol, np.linalg.solve(A, y)
