"""The default ASM against OCP on every bundled clean, pattern and concentric recording.

Each recording as ``hillmj reconstruct --method ocp,asm`` runs it: α by the discrepancy principle
(OCP's wall time includes that search), ASM with the job's defaults (the reference model on a 2×
coarser grid as coarse model, the recording's own grid where that level stalls, the stop at 1.4 ×
the estimated noise). The bar it is held to: output RMSE ≤ 1.5 × the noise, σ RMSE within 0.05 of
OCP's, wall time ≤ OCP's. About 2 minutes on one core.

Usage: ``python benchmarks/run.py bench_asm_bundled`` (or run this file).
"""

from __future__ import annotations

from hillmj.reconstruction import reconstruct, setup_for
from hillmj.recordings import bundled_recordings, read_recording

SETS = ("clean", "pattern", "concentric")


def run() -> list[str]:
    rows = [
        "### ASM (default) against OCP on the 14 clean, pattern and concentric recordings (bar: ≤ 1.5 × noise, σ RMSE within 0.05 of OCP's, wall time ≤ OCP's)",
        "",
        "| recording | σ RMSE ocp / asm | output RMSE / estimated noise ocp / asm | / true noise asm | "
        "estimated / true noise | Broyden steps | levels: grid (fine misfit / estimated noise) | "
        "wall time ocp / asm | bar |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    met = total = 0
    for name in SETS:
        for path in bundled_recordings(name):
            rec = read_recording(path)
            ocp, asm = reconstruct(rec, setup_for(rec), ["ocp", "asm"]).results
            true_noise = (rec.truth or {}).get("noise", {})
            true_noise = next(iter(true_noise.values()), None) if isinstance(true_noise, dict) else None
            ok = (asm.output_rmse <= 1.5 * asm.noise_std and abs(asm.sigma_rmse - ocp.sigma_rmse) <= 0.05
                  and asm.wall_time_s <= ocp.wall_time_s)  # fmt: skip
            met += ok
            total += 1
            levels = asm.details["levels"]
            grid = " → ".join(
                f"{lv['grid_factor']}" + (f" ({lv['fine_misfit'] / asm.noise_std:.2f})" if "fine_misfit" in lv else "")
                for lv in levels
            )
            vs_true = f"{asm.output_rmse / true_noise:.2f}" if true_noise else "–"
            noise = f"{asm.noise_std:.3g} / {true_noise:.3g}" if true_noise else f"{asm.noise_std:.3g} / –"
            rows.append(
                f"| {path.stem} | {ocp.sigma_rmse:.3f} / {asm.sigma_rmse:.3f} | "
                f"{ocp.output_rmse / ocp.noise_std:.2f} / {asm.output_rmse / asm.noise_std:.2f} | {vs_true} | "
                f"{noise} | {asm.iterations} | every {grid} | {ocp.wall_time_s:.1f} s / {asm.wall_time_s:.1f} s | "
                f"{'met' if ok else 'missed'} |"
            )
    rows += ["", f"Bar met on {met} of {total} recordings."]
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
