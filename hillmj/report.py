"""What the commands on the core model write: a simulation's trajectory, set-up and figure
(``hillmj simulate``) and the Chapter 2 figures and tables (``hillmj stability``). The
numerics never write files; these functions write through :class:`hillmj.io.OutputDir`."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import stability as S
from .io import OutputDir
from .params import Muscle
from .plots import plot_equilibrium_map, plot_phi_curves, plot_simulation, plot_slope_fields
from .protocols import protocol_fields
from .simulate import SimulationResult

__all__ = ["write_simulation", "STABILITY_FIGURES", "STABILITY_TABLES", "write_stability"]


def write_simulation(out: OutputDir, name: str, result: SimulationResult) -> list[str]:
    """``<name>.csv`` (the trajectory), ``<name>.json`` (set-up, events, status, solver work)
    and ``<name>.png`` (:func:`~hillmj.plots.plot_simulation`) of a simulation by either
    engine (``hillmj simulate``). Returns the names written."""
    out.write_csv(f"{name}.csv", result.columns())
    out.write_json(
        f"{name}.json",
        {
            "engine": result.engine,
            "mode": result.protocol.mode,
            "protocol": protocol_fields(result.protocol),
            "stimulation": repr(result.protocol.get_stimulation()),
            "muscle": {
                "name": result.muscle.name,
                "variant": result.muscle.variant,
                "parameters": dict(zip(result.muscle.parameter_names, result.muscle.to_array().tolist())),
                "l_mtc_ref": result.muscle.l_mtc_ref,
            },  # fmt: skip
            "events": [dataclasses.asdict(e) for e in result.events],
            "status": result.status.value,
            "message": result.message,
            "stats": dataclasses.asdict(result.stats),
            **({"mujoco": _mujoco_setup(result)} if result.engine == "mujoco" else {}),
        },
    )
    out.write_figure(f"{name}.png", plot_simulation(result))
    return [f"{name}.csv", f"{name}.json", f"{name}.png"]


def _mujoco_setup(result) -> dict:
    """The rig, apparatus, timestep and integrator of a MuJoCo result (for the JSON)."""
    extra = result.extra
    app = extra.get("apparatus")
    return {
        "rig": extra.get("rig"),
        "apparatus": {"type": type(app).__name__, **dataclasses.asdict(app)} if app is not None else None,
        "timestep_s": extra.get("timestep_s"),
        "integrator": extra.get("integrator"),
    }


# ------------------------------------------------------------------------------------------
# hillmj stability

STABILITY_FIGURES = (
    "fig2_1_zajac_slope_field.png",
    "fig2_3_hatze_slope_field.png",
    "fig2_5_fold_bifurcation.png",
    "fig2_6_phi.png",
    "fig2_7_coupled_slope_fields.png",
    "fig2_8_equilibrium_map.png",
)
STABILITY_TABLES = (
    "activation_equilibria.csv",
    "equilibrium_map.csv",
    "coupled_stability.csv",
    "fold_equilibria.csv",
    "stability.md",
)


def write_stability(out: OutputDir, hatze: Muscle, zajac: Muscle, setup: str | None = None) -> list[str]:
    """The Chapter 2 figures (Figs 2.1, 2.3, 2.5-2.8) and tables (activation equilibria, the
    equilibrium map, the coupled model's eigenvalues, the fold equilibria; ``stability.md``) of
    a muscle with Hatze and with Zajac activation (``hillmj stability``); ``setup`` names the
    set-up in ``stability.md``. Returns the names written."""
    out.check(STABILITY_FIGURES + STABILITY_TABLES)
    out.write_figure(
        STABILITY_FIGURES[0], plot_slope_fields([S.zajac_slope_field()], "Fig 2.1: Zajac activation dynamics")
    )
    out.write_figure(
        STABILITY_FIGURES[1], plot_slope_fields([S.hatze_slope_field()], "Fig 2.3: Hatze activation dynamics")
    )
    f_max = hatze.ce.f_max
    fold = [S.fold_slope_field(hatze, k * f_max) for k in (0.4, 1.0, 2.0)]
    out.write_figure(
        STABILITY_FIGURES[2], plot_slope_fields(fold, "Fig 2.5: fold bifurcation of Eq 2.7 in F_CE (q = 1)")
    )
    out.write_figure(
        STABILITY_FIGURES[3], plot_phi_curves(S.phi_curves(hatze), hatze.ce.l_ce_opt, "Fig 2.6: Phi(l_CE), Hatze")
    )
    lengths = (0.9, 1.0, 1.1)
    coupled = [S.coupled_slope_field(hatze, r * hatze.l_mtc_ref, 1.0) for r in lengths]
    out.write_figure(
        STABILITY_FIGURES[4], plot_slope_fields(coupled, "Fig 2.7: complete contraction dynamics, sigma = 1")
    )
    emap = S.equilibrium_map({f"Hatze ({hatze.variant})": hatze, f"Zajac ({zajac.variant})": zajac})
    out.write_figure(STABILITY_FIGURES[5], plot_equilibrium_map(emap))

    # tables
    za = S.zajac_equilibrium(0.5, 0.8, 0.01, 1 / 40)
    ha = S.hatze_equilibria(0.1, 9.0, 3.0, 11.0, 0.001)
    rows = {"model": ["zajac (Fig 2.1)"] + ["hatze (Fig 2.3)"] * len(ha), "q": [za.q] + [e.q for e in ha],
            "slope_per_s": [za.slope] + [e.slope for e in ha]}  # fmt: skip
    kinds = [za.kind] + [e.kind for e in ha]
    out.write_csv(STABILITY_TABLES[0], {**rows, "kind": kinds})
    em_rows = emap.rows()
    out.write_csv(STABILITY_TABLES[1], {
        "activation": [r["activation"] for r in em_rows],
        "l_mtc_rel": np.array([r["l_mtc_rel"] for r in em_rows]),
        "sigma": np.array([r["sigma"] for r in em_rows]),
        "l_ce_rel": np.array([r["l_ce_rel"] for r in em_rows]),
    })  # fmt: skip
    cs_rows = []
    for name, m in (("hatze", hatze), ("zajac", zajac)):
        for r in (0.8, 0.9, 1.0, 1.1, 1.2):
            for s in (0.0, 0.5, 1.0):
                try:
                    cs = S.coupled_stability(m, r * m.l_mtc_ref, s)
                except ValueError:
                    continue
                cs_rows.append(
                    (
                        name,
                        r,
                        s,
                        cs.equilibrium.l_ce / m.ce.l_ce_opt,
                        cs.eigenvalues_concentric,
                        cs.eigenvalues_eccentric,
                        cs.stable,
                    )
                )
    out.write_csv(STABILITY_TABLES[2], {
        "activation": [r[0] for r in cs_rows],
        "l_mtc_rel": np.array([r[1] for r in cs_rows]),
        "sigma": np.array([r[2] for r in cs_rows]),
        "l_ce_rel": np.array([r[3] for r in cs_rows]),
        "eig_conc_1_re": np.array([r[4][0].real for r in cs_rows]),
        "eig_conc_2_re": np.array([r[4][1].real for r in cs_rows]),
        "eig_conc_im": np.array([abs(r[4][0].imag) for r in cs_rows]),
        "eig_ecc_1_re": np.array([r[5][0].real for r in cs_rows]),
        "eig_ecc_2_re": np.array([r[5][1].real for r in cs_rows]),
        "stable": np.array([r[6] for r in cs_rows], dtype=int),
    })  # fmt: skip
    fold_rows = [(k, e) for k in (0.4, 1.0, 2.0) for e in S.fold_equilibria(hatze, k * f_max)]
    out.write_csv(STABILITY_TABLES[3], {
        "f_ce_over_f_max": np.array([k for k, _ in fold_rows]),
        "l_ce_rel": np.array([e.l_ce / hatze.ce.l_ce_opt for _, e in fold_rows]),
        "slope_per_s": np.array([e.slope for _, e in fold_rows]),
    })  # fmt: skip
    md = ["# Stability (thesis Chapter 2)", "", f"Muscle: {hatze.name}, l_mtc_ref = {hatze.l_mtc_ref} m, l_see0 = {hatze.see.l_see0} m", "",
          *([f"Set-up: {setup}", ""] if setup else []),
          "## Activation equilibria", "", "| model | q* | slope [1/s] | kind |", "|---|---|---|---|"]  # fmt: skip
    for model, q, sl, kind in zip(rows["model"], rows["q"], rows["slope_per_s"], kinds):
        md.append(f"| {model} | {q:.6f} | {sl:.4g} | {kind} |")
    md += ["", "## Equilibrium CE lengths l_CE*/l_CE,opt (Fig 2.8)", ""]
    for name, arr in emap.l_ce_rel.items():
        md.append(f"**{name}**")
        md.append("")
        md.append("| l_MTC/l_ref | " + " | ".join(f"σ={s:g}" for s in emap.sigma) + " |")
        md.append("|---|" + "---|" * len(emap.sigma))
        for i, r in enumerate(emap.l_mtc_rel):
            md.append(f"| {r:g} | " + " | ".join("none" if not np.isfinite(v) else f"{v:.3f}" for v in arr[i]) + " |")
        md.append("")
    md += ["## Coupled model: eigenvalues at the equilibrium (concentric | eccentric side)", "",
           "| activation | l_MTC/l_ref | σ | l_CE*/l_opt | eigenvalues conc. | eigenvalues ecc. | stable |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, r, s, lrel, ec, ee, st in cs_rows:
        md.append(f"| {name} | {r:g} | {s:g} | {lrel:.3f} | {_fmt(ec)} | {_fmt(ee)} | {st} |")
    out.write_text(STABILITY_TABLES[4], "\n".join(md) + "\n")
    return list(STABILITY_FIGURES + STABILITY_TABLES)


def _fmt(ev) -> str:
    return ", ".join(f"{z.real:.3g}" + (f"{z.imag:+.3g}i" if abs(z.imag) > 1e-12 else "") for z in ev)
