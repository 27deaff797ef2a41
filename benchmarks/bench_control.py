"""Control benchmark: stimulation reconstruction by the adjoint method, CasADi/IPOPT collocation
and aggressive space mapping (thesis Ch 7-9), plus the Ch 6 toy optima and Ex 9.1.9.

The reconstruction case of the issue: one isometric contraction (ICE), 1.6 s at 500 Hz,
synthetic recording from the reference model with σ̄ = 1 on [0.1, 1.1) s and 0.05 N noise
(MODEL.md §5), α = 0.1, σ0 = 0.5. Both optimal-control methods are timed in the same run and
their σ are replayed on the same reference model, so J (Eq 7.18, integral form) is comparable.
Targets: adjoint < 1 s and at most half the direct method's wall time at a J within 1 %.

Usage: ``python benchmarks/run.py bench_control`` (or ``python benchmarks/bench_control.py``).
"""

from __future__ import annotations

import statistics

import numpy as np
from timing import median_wall

import hillmj
from hillmj.control.ocp import trapezoid_weights
from hillmj.examples import toy
from hillmj.examples.linear_system import linear_system_example
from hillmj.protocols import ISOMETRIC_LENGTHS
from hillmj.reconstruction import ReferenceForwardModel, reconstruct_asm, reconstruct_direct, reconstruct_ocp
from hillmj.reconstruction.problem import evaluate_truth
from hillmj.targets import synthesize

ALPHA = 0.1


def _ice(variant: str, rel: float = 1.0, seed: int = 1):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    proto = hillmj.Isometric(l_mtc_rel=rel)
    return m, proto, synthesize(m, proto, seed, force_noise=0.05)


def _headline(rows: list[str]) -> None:
    rows += [
        "### One isometric reconstruction at l_ref (1.6 s at 500 Hz, 801 samples, α = 0.1, σ0 = 0.5)",
        "",
        "| activation | method | wall time (median) | J (replayed) | J rel. to adjoint | σ RMSE vs truth | iterations | status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for variant in ("start", "ch7_zajac"):
        m, proto, rec = _ice(variant)
        reconstruct_ocp(m, proto, rec)  # compile / warm caches
        t_adj, adj = median_wall(lambda m=m, proto=proto, rec=rec: reconstruct_ocp(m, proto, rec), 5)
        t_dir, dr = median_wall(lambda m=m, proto=proto, rec=rec: reconstruct_direct(m, proto, rec), 2)
        t_asm, asm = median_wall(lambda m=m, proto=proto, rec=rec: reconstruct_asm(m, proto, rec), 3)
        for name, t, r in (("adjoint (Gauss-Newton)", t_adj, adj), ("direct (CasADi/IPOPT)", t_dir, dr),
                           ("ASM (linear coarse model)", t_asm, asm)):  # fmt: skip
            rel = r.objective.total / adj.objective.total - 1.0
            rows.append(
                f"| {variant} | {name} | {t * 1e3:.0f} ms | {r.objective.total:.5g} | {rel:+.2%} | {r.sigma_rmse:.3f} "
                f"| {r.iterations} | {r.status} |"
            )
        ok = t_adj < 1.0 and t_adj <= 0.5 * t_dir and abs(dr.objective.total / adj.objective.total - 1) <= 0.01
        verdicts.append(
            f"{variant}: adjoint {t_adj:.2f} s vs direct {t_dir:.2f} s ({t_dir / t_adj:.1f}× faster), "
            f"J within {abs(dr.objective.total / adj.objective.total - 1):.2%}: **{'target met' if ok else 'target MISSED'}**"
        )
    rows += ["", "Targets (< 1 s, at most half the direct time, J within 1 %): " + "; ".join(verdicts) + ".", ""]


def _table_7_1(rows: list[str], variant: str) -> None:
    rows += [
        f"### Table 7.1 layout, {variant}: the ten thesis lengths (one run each)",
        "",
        "| l_MTC/l_ref | adjoint J | direct J | ½‖F*−F_P‖² + α/2‖σ*−σ_P‖² | direct output J(σ̄) | σ RMSE adjoint / direct "
        "| adjoint time | direct time | ASM J | ASM time |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    sums = np.zeros(7)
    for rel in ISOMETRIC_LENGTHS:
        m, proto, rec = _ice(variant, rel)
        adj = reconstruct_ocp(m, proto, rec)
        dr = reconstruct_direct(m, proto, rec)
        asm = reconstruct_asm(m, proto, rec)
        w = trapezoid_weights(rec.t)
        diff = 0.5 * float(np.sum(w * (adj.output - dr.output) ** 2)) + 0.5 * ALPHA * float(
            np.sum(w * (adj.sigma - dr.sigma) ** 2)
        )
        _, true_terms = evaluate_truth(ReferenceForwardModel(m, proto, rec.t), rec, rec.force, ALPHA, 1.0)
        rows.append(
            f"| {rel:g} | {adj.objective.total:.5g} | {dr.objective.total:.5g} | {diff:.3g} | {true_terms.total:.5g} "
            f"| {adj.sigma_rmse:.3f} / {dr.sigma_rmse:.3f} | {adj.wall_time_s:.2f} s | {dr.wall_time_s:.2f} s "
            f"| {asm.objective.total:.5g} | {asm.wall_time_s:.2f} s |"
        )
        sums += [adj.objective.total, dr.objective.total, diff, true_terms.total, adj.wall_time_s, dr.wall_time_s,
                 asm.wall_time_s]  # fmt: skip
    rows.append(
        f"| Σ | {sums[0]:.5g} | {sums[1]:.5g} | {sums[2]:.3g} | {sums[3]:.5g} | | {sums[4]:.2f} s | {sums[5]:.2f} s "
        f"| | {sums[6]:.2f} s |"
    )
    rows.append("")


def _asm_cases(rows: list[str]) -> None:
    rows += ["### ASM per contraction (Ch 9; thesis: 22 s / 10 iterations isometric, 6 s / 8 concentric, MATLAB)", "",
             "| case | coarse model | iterations | fine evaluations | wall time | output RMSE | L2 misfit ‖F(σ*)−ȳ‖ "
             "| σ RMSE |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    cases = []
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    cases.append(("isometric l_ref, Zajac", m, proto, synthesize(m, proto, 1, force_noise=0.05), {}))
    conc = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
    for variant in ("start", "ch7_zajac"):
        mm = hillmj.load_muscle("piglet_soleus", activation=variant)
        rec = synthesize(mm, conc, length_noise=0.0)
        cases.append((f"concentric 100 g from 0.97 l_ref, {variant}", mm, conc, rec, {}))
        cases.append((f"concentric 100 g, {variant}, thesis coarse model (δ = 0)", mm, conc, rec,
                      {"concentric_delay": 0.0}))  # fmt: skip
    for name, mm, pr, rec, kw in cases:
        t, r = median_wall(lambda mm=mm, pr=pr, rec=rec, kw=kw: reconstruct_asm(mm, pr, rec, **kw), 3)
        unit, sc = ("N", 1.0) if r.output_name == "force_N" else ("mm", 1e3)
        rows.append(f"| {name} | {r.details['coarse_model']} | {r.iterations} | {r.n_model_evaluations} "
                    f"| {t * 1e3:.0f} ms | {r.output_rmse * sc:.3g} {unit} | {r.details['fine_l2_misfit']:.3g} "
                    f"| {r.sigma_rmse:.3f} |")  # fmt: skip
    rows.append("")


def _linear(rows: list[str]) -> None:
    rows += ["### Example 9.1.9: random linear systems (ε = 1e-2)", "",
             "| n | seeds | median iterations | range | median wall time |", "|---|---|---|---|---|"]  # fmt: skip
    for n, seeds in ((10, 20), (100, 20)):
        res = [linear_system_example(n, s)[0] for s in range(seeds)]
        its = [r.iterations for r in res]
        rows.append(f"| {n} | {seeds} | {np.median(its):g} | {min(its)}-{max(its)} | "
                    f"{statistics.median(r.wall_time_s for r in res) * 1e3:.2f} ms |")  # fmt: skip
    rows.append("")


def _toys(rows: list[str]) -> None:
    toy.solve_example_6_2_2(1.0, 20)  # compile the generic sweep before timing
    rows += ["### Chapter 6 toy problems (J as integrals)", "",
             "| example | ω | J | method | time |", "|---|---|---|---|---|"]  # fmt: skip
    for om in toy.EXAMPLE_6_2_2_OMEGAS:
        ex = toy.example_6_2_2_exact(om)
        ad = toy.solve_example_6_2_2(om, 2000)
        rows.append(f"| 6.2.2 | {om:g} | {ex.objective:.6g} | exact | {ex.wall_time_s * 1e3:.1f} ms |")
        rows.append(f"| 6.2.2 | {om:g} | {ad.objective:.6g} | adjoint, RK4 2000 steps ({ad.solution.iterations} it.) "
                    f"| {ad.wall_time_s * 1e3:.1f} ms |")  # fmt: skip
    for om in toy.EXAMPLE_6_2_3_OMEGAS:
        for meth in ("shooting", "centred", "solve_bvp"):
            s = toy.solve_example_6_2_3(om, meth)
            rows.append(f"| 6.2.3 | {om:g} | {s.objective:.6g} | {meth} | {s.wall_time_s * 1e3:.1f} ms |")
    rows.append("")


def run() -> list[str]:
    rows: list[str] = []
    _headline(rows)
    for variant in ("ch7_zajac", "start"):
        _table_7_1(rows, variant)
    _asm_cases(rows)
    _linear(rows)
    _toys(rows)
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
