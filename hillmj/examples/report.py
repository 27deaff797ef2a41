"""What ``hillmj ocp --examples`` and ``hillmj asm --linear-example`` write: the thesis' worked
examples solved by the general solvers, with their tables and figures."""

from __future__ import annotations

import numpy as np

from ..io import OutputDir
from . import dengue, toy
from .linear_system import linear_system_example
from .plots import plot_dengue, plot_toy_solutions

__all__ = ["CHAPTER_EXAMPLE_FILES", "write_chapter_examples", "write_linear_system_study"]

CHAPTER_EXAMPLE_FILES = ("example_6_2_2.png", "example_6_2_3.png", "dengue.png", "examples.md", "examples.json")
"""What :func:`write_chapter_examples` writes."""


def write_chapter_examples(out: OutputDir) -> tuple[list[str], str]:
    """``hillmj ocp --examples``: the Ch 6 toy problems (Examples 6.2.2, 6.2.3) and the Ch 8
    dengue trade-off solved, plotted and tabulated (``examples.md``, ``examples.json``), J as
    integrals (the thesis printed Ex 6.2.3's as grid sums, MODEL.md §4M; of Ex 6.2.2's only ω = 10's).

    Returns:
        (the names written, the Markdown tables).
    """
    names = list(CHAPTER_EXAMPLE_FILES)
    out.check(names)
    ex622 = [toy.example_6_2_2_exact(om) for om in toy.EXAMPLE_6_2_2_OMEGAS]
    adj622 = [toy.solve_example_6_2_2(om, 2000) for om in toy.EXAMPLE_6_2_2_OMEGAS]
    out.write_figure("example_6_2_2.png", plot_toy_solutions(adj622, toy.example_6_2_2_target, exact=ex622,
                     title="Example 6.2.2 (x' = -x + σ): adjoint solver (circles) and exact optimum (red)"))  # fmt: skip
    sol623 = {m: [toy.solve_example_6_2_3(om, m) for om in toy.EXAMPLE_6_2_3_OMEGAS]
              for m in ("shooting", "centred", "solve_bvp")}  # fmt: skip
    out.write_figure("example_6_2_3.png", plot_toy_solutions(sol623["solve_bvp"], toy.example_6_2_3_target,
                     title="Example 6.2.3 (x'' = -x + σ, x(0) = x(2) = 0): solve_bvp; σ* -> -δ(t - 1)"))  # fmt: skip
    den = [dengue.solve_dengue(om) for om in dengue.DENGUE_OMEGAS]
    out.write_figure("dengue.png", plot_dengue(den))
    lines = ["# Thesis Ch 6 and Ch 8 examples (J as integrals, thesis values beside them; MODEL.md §4M)", ""]
    lines += ["## Example 6.2.2", "",
              "| ω | exact J | adjoint J (RK4, 2000 steps) | iterations | exact J / 0.004 (grid-sum convention) "
              "| thesis printed |", "|---|---|---|---|---|---|"]  # fmt: skip
    for e, a in zip(ex622, adj622):
        lines.append(f"| {e.omega:g} | {e.objective:.6g} | {a.objective:.6g} | {a.solution.iterations} "
                     f"| {e.thesis_grid_sum:.3g} | {toy.EXAMPLE_6_2_2_PRINTED[e.omega]} |")  # fmt: skip
    lines += ["", "Only ω = 10's printed J is the grid sum of the optimum; 20.4 and 4.4 are not (see the column "
              "before them), so they are the thesis' numbers, unexplained."]  # fmt: skip
    lines += ["", "## Example 6.2.3", "", "| ω | shooting | centred differences | solve_bvp | ×250 (thesis convention) |",
              "|---|---|---|---|---|"]  # fmt: skip
    for i, om in enumerate(toy.EXAMPLE_6_2_3_OMEGAS):
        s, c, b = (sol623[m][i] for m in ("shooting", "centred", "solve_bvp"))
        lines.append(
            f"| {om:g} | {s.objective:.6g} | {c.objective:.6g} | {b.objective:.6g} | {b.thesis_grid_sum:.4g} |"
        )
    lines += ["", "## Dengue (Ch 8, Tables 8.1/8.2, T = 10 months)", "",
              f"Uncontrolled J^x = {den[0].j_x_uncontrolled:.5g}.", "",
              "| ω | J^x | J^u | J | ‖u‖² | iterations |", "|---|---|---|---|---|---|"]  # fmt: skip
    for d in den:
        lines.append(f"| {d.omega:.0e} | {d.j_x:.5g} | {d.j_u:.5g} | {d.objective:.5g} | {2 * d.j_u / d.omega:.4g} "
                     f"| {d.solution.iterations} |")  # fmt: skip
    out.write_text("examples.md", "\n".join(lines) + "\n")
    out.write_json(
        "examples.json",
        {
            "example_6_2_2": [
                {"omega": e.omega, "J_exact": e.objective, "J_adjoint": a.objective} for e, a in zip(ex622, adj622)
            ],
            "example_6_2_3": {m: [{"omega": s.omega, "J": s.objective} for s in v] for m, v in sol623.items()},
            "dengue": [{"omega": d.omega, "J_x": d.j_x, "J_u": d.j_u} for d in den],
        },
    )
    return names, "\n".join(lines)


def write_linear_system_study(out: OutputDir, seeds: int) -> tuple[list[str], str]:
    """``hillmj asm --linear-example``: ASM's iteration counts on Example 9.1.9's random linear
    systems (n = 10 and 100, ``seeds`` seeds each) against the exact A⁻¹y
    (``linear_system.md``, ``linear_system.csv``).

    Returns:
        (the names written, the Markdown table).
    """
    if seeds < 1:
        raise ValueError(f"--seeds {seeds} is invalid: expected at least 1")
    names = ["linear_system.md", "linear_system.csv"]
    out.check(names)
    cols: dict[str, list] = {"n": [], "seed": [], "iterations": [], "converged": [], "max_error": [], "wall_time_s": []}
    lines = ["# Example 9.1.9: ASM on A x = y (A ~ U[-50, 50], y ~ U[-5, 5], ε = 1e-2)", "",
             "| n | seeds | median iterations | range | all converged | max abs error vs A⁻¹y | median time |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for n in (10, 100):
        its, errs, times, conv = [], [], [], []
        for seed in range(seeds):
            sol, exact = linear_system_example(n, seed)
            its.append(sol.iterations)
            errs.append(float(np.abs(sol.x - exact).max()))
            times.append(sol.wall_time_s)
            conv.append(sol.converged)
            for k, v in zip(cols, (n, seed, sol.iterations, int(sol.converged), errs[-1], sol.wall_time_s)):
                cols[k].append(v)
        lines.append(f"| {n} | {seeds} | {np.median(its):g} | {min(its)}-{max(its)} | {all(conv)} | {max(errs):.2g} "
                     f"| {np.median(times) * 1e3:.2f} ms |")  # fmt: skip
    lines += ["", "Thesis (one unseeded run): 16 and 102 iterations. Algorithm 3 as printed (unit step +h/‖h‖, h = B⁻¹f) does "
              "not converge; see hillmj.control.asm."]  # fmt: skip
    out.write_text("linear_system.md", "\n".join(lines) + "\n")
    out.write_csv("linear_system.csv", cols)
    return names, "\n".join(lines)
