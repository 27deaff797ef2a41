"""Every figure function draws a figure a reader can read (issue 17): labels with units, every line
identified, legends beside the data, no two series alike (:mod:`figure_checks`), and the shared
style of :mod:`hillmj.plotstyle`. Results are small real runs where those take a second and
stand-ins with the result's attributes where the analysis takes minutes: the checks are on the
drawing, not on the numbers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from figure_checks import figure_problems, legend_styles
from matplotlib.figure import Figure

import hillmj
from hillmj import plots as PL
from hillmj import plotstyle as ST
from hillmj import stability as S
from hillmj.examples import plots as EP
from hillmj.params import HATZE_PARAMETER_NAMES, MTC_PARAMETER_NAMES
from hillmj.reconstruction import plots as RP
from hillmj.reconstruction.uncertainty import SigmaBand
from hillmj.sensitivity import activation as A
from hillmj.sensitivity import plots as P
from hillmj.sensitivity.estimation import SwitchingTimes
from hillmj.sensitivity.global_sa import SobolResult
from hillmj.sensitivity.local import LocalSensitivity
from hillmj.sensitivity.tables import SensitivityTable, TableComparison

NAMES = MTC_PARAMETER_NAMES + HATZE_PARAMETER_NAMES[1:]  # the 24 of a Hatze muscle, in to_array order


def _passes(fig: Figure) -> Figure:
    assert isinstance(fig, Figure)
    assert figure_problems(fig) == []
    return fig


def _labels(fig) -> set[str]:
    return {t.get_text() for lg in fig.legends + [a.get_legend() for a in fig.axes if a.get_legend()] for t in
            lg.get_texts()}  # fmt: skip


def _line_styles(fig, names) -> dict[str, tuple]:
    """name -> (colour, line style) of the lines labelled with a parameter name."""
    out = {}
    for ax in fig.axes:
        for ln in ax.get_lines():
            if ln.get_label() in names:
                out[ln.get_label()] = (ln.get_color(), ln.get_linestyle())
    return out


# ------------------------------------------------------------------------------------------
# the style


def test_every_parameter_has_its_own_style():
    styles = [tuple(sorted(ST.parameter_style(n).items())) for n in ST.PARAMETER_ORDER]
    assert len(set(styles)) == len(ST.PARAMETER_ORDER) == 30
    assert set(NAMES) <= set(ST.PARAMETER_ORDER)
    # the Ch 3 panels (Λ_Z, Λ_H) have one colour per parameter
    for names in (A.ZAJAC_NAMES, A.HATZE_NAMES):
        assert len({ST.parameter_style(n)["color"] for n in names}) == len(names)
    # unknown names take unused styles, known names keep theirs
    mixed = ST.parameter_styles(["x1", "l_see0", "x2"])
    assert mixed["l_see0"] == ST.parameter_style("l_see0")
    new = {tuple(sorted(mixed[n].items())) for n in ("x1", "x2")}
    assert len(new) == 2 and not new & set(styles)


def test_ranked_and_units():
    top, rest = ST.ranked(np.array([0.1, np.nan, 3.0, 2.0]), 2)
    assert top.tolist() == [2, 3] and rest.tolist() == [0, 1]
    assert ST.quantity_label("F_MTC") == "F_MTC [N]" and ST.unit_of("q") == "-"
    assert len({str(c) for c in ST.sequential_colors(10)}) == 10


# ------------------------------------------------------------------------------------------
# simulations and stability (hillmj simulate, hillmj stability, scripts/simulations.py)


@pytest.fixture(scope="module")
def piglet():
    return hillmj.load_muscle()


def test_simulation_figures(piglet):
    one = hillmj.simulate(piglet, "quick_release", dt=0.01)
    _passes(PL.plot_simulation(one))
    many = [hillmj.simulate(piglet, hillmj.Isometric(l_mtc_rel=r), dt=0.01) for r in (0.9, 0.95, 1.0, 1.05, 1.1)]
    fig = _passes(PL.plot_simulations(many, [f"{r:g} l_ref" for r in (0.9, 0.95, 1.0, 1.05, 1.1)], title="iso"))
    assert len(set(legend_styles(fig))) == 5


def test_stability_figures(piglet):
    _passes(PL.plot_slope_fields([S.zajac_slope_field(), S.hatze_slope_field()], "Figs 2.1/2.3"))
    _passes(PL.plot_phi_curves(S.phi_curves(piglet), piglet.ce.l_ce_opt))
    emap = S.equilibrium_map({"Hatze": piglet, "Zajac": hillmj.load_muscle(activation="ch7_zajac")},
                             l_mtc_rel=(0.7, 0.9, 1.0, 1.2), sigma=(0.0, 0.5, 1.0))  # fmt: skip
    fig = _passes(PL.plot_equilibrium_map(emap))
    # one legend for the lengths beside the panels, not numbers at the lines' ends (the old Fig 2.8)
    assert not [t for ax in fig.axes for t in ax.texts]
    assert {"0.9", "1", "1.2"} <= {lab.split(" ")[0] for lab in _labels(fig)}
    assert any("no equilibrium" in lab for lab in _labels(fig)) == bool(
        np.any(np.all(~np.isfinite(np.concatenate(list(emap.l_ce_rel.values()))), axis=1))
    )


# ------------------------------------------------------------------------------------------
# sensitivity (hillmj sensitivity local/global/activation/tables/portraits)


def _local(n_t=101, seed=0) -> LocalSensitivity:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.6, n_t)
    f = 1 + 17 * np.exp(-(((t - 0.6) / 0.4) ** 2))
    scales = np.logspace(-3, 1, len(NAMES))
    rng.shuffle(scales)
    sens = np.sin(np.outer(t, rng.uniform(1, 5, len(NAMES)))) * scales * f[:, None]
    return LocalSensitivity(t, NAMES, np.ones(len(NAMES)), {"F_MTC": f}, {"F_MTC": sens}, "forward", "equilibrium")


def test_local_sensitivity_top_k_rest_as_band():
    res = _local()
    fig = _passes(P.plot_local_sensitivity(res, title="isometric (l_MTC = 0.94 l_ref)"))
    linf = res.linf("F_MTC")
    top = [NAMES[j] for j in np.argsort(-linf)[: P.TOP_K]]
    styles = _line_styles(fig, NAMES)
    assert set(styles) == set(top)  # the six largest as lines, the others only in the band
    assert len(set(styles.values())) == P.TOP_K
    assert all(styles[n] == (ST.parameter_style(n)["color"], ST.parameter_style(n)["linestyle"]) for n in top)
    assert f"other {len(NAMES) - P.TOP_K} parameters (range)" in _labels(fig)
    assert fig.axes[0].get_ylabel() == "F_MTC [N]"
    # the ranked bar chart names all 24, largest first
    bars = fig.axes[2]
    assert [t.get_text() for t in bars.get_yticklabels()] == [NAMES[j] for j in np.argsort(-linf, kind="stable")]
    assert "isometric" in fig.get_suptitle()


def test_vbs_tsi_ranked_bars_and_labelled_sum():
    rng = np.random.default_rng(1)
    n_t, t = 31, np.linspace(0, 1.6, 31)
    first = rng.dirichlet(np.ones(len(NAMES)) * 0.3, n_t).T * 0.9
    total = first + rng.uniform(0, 0.05, first.shape)
    res = SobolResult(NAMES, first, total, np.full_like(first, np.nan), np.full_like(first, np.nan), np.ones(n_t),
                      64, 64, "thesis")  # fmt: skip
    fig = _passes(P.plot_vbs_tsi(res, t, "isometric: VBS/TSI of F_MTC"))
    assert any(lab.startswith("Σ_i VBS_i") for lab in _labels(fig))
    ax_vbs, ax_tsi, ax_bar = fig.axes[:3]
    assert ax_vbs.get_ylabel() == "VBS_i [-]" and ax_tsi.get_ylabel() == "TSI_i [-]"
    assert len(_line_styles(fig, NAMES)) <= 2 * P.TOP_K
    ranked = [t.get_text() for t in ax_bar.get_yticklabels()]
    assert sorted(ranked) == sorted(NAMES)
    mean_total = total.mean(axis=1)
    assert ranked[0] == NAMES[int(np.argmax(np.maximum(first.mean(axis=1), mean_total)))]
    # the same parameter has the same colour here as in the local figure
    loc = _line_styles(P.plot_local_sensitivity(_local()), NAMES)
    here = _line_styles(fig, NAMES)
    assert all(here[n] == loc[n] for n in set(here) & set(loc))


def test_activation_figures():
    _passes(P.plot_closed_forms(np.linspace(0, 0.15, 61), A.simplified_zajac(np.linspace(0, 0.15, 61), 1.0, 0.025,
                                                                               0.05), 0.025))  # fmt: skip
    t = np.linspace(0, 0.5, 21)
    panels = {}
    for var in ("nu=2", "nu=3"):
        panels[var] = [SimpleNamespace(t=t, S_rel=np.sin(np.outer(t, np.arange(1, 9)) * (r + 1)),
                                       parameter_names=A.HATZE_NAMES) for r in range(4)]  # fmt: skip
    fig = _passes(P.plot_activation_panels(panels, "hatze activation"))
    assert len(set(_line_styles(fig, A.HATZE_NAMES).values())) == len(A.HATZE_NAMES)


def test_table_figures():
    rng = np.random.default_rng(2)
    cols = (0.85, 0.94, 1.0, 1.1)
    vals = rng.uniform(1e-3, 10, (len(NAMES), len(cols)))
    tables = {m: SensitivityTable(m, cols, NAMES, vals, vals * 0, 0.0, "forward", "equilibrium")
              for m in ("isometric", "isotonic")}  # fmt: skip
    fig = _passes(P.plot_heatmap(tables))
    assert fig.axes[-1].get_ylabel().startswith("max_t")  # the colour bar says what the colours are
    comp = TableComparison("isometric", cols, NAMES, vals, vals * rng.uniform(0.8, 1.2, vals.shape), 0.1, 0.0)
    _passes(P.plot_comparison(comp, "Table 5.2: hillmj vs thesis"))


def test_phase_portraits(piglet):
    from hillmj.sensitivity.portraits import PortraitSet

    rels = (0.85, 0.94, 1.03, 1.1)
    results = tuple(hillmj.simulate(piglet, hillmj.Isometric(l_mtc_rel=r), dt=0.01) for r in rels)
    sets = {"isometric": PortraitSet("isometric", results, tuple(f"{r:.2f}" for r in rels))}
    for kind in ("force_length", "force_velocity", "force_see", "sde"):
        fig = _passes(P.plot_phase_portraits(sets, kind))
        assert fig.get_suptitle().startswith("Fig 5.")


# ------------------------------------------------------------------------------------------
# estimation and design (hillmj estimate ...)


def _recordings(n):
    t = np.linspace(0, 1.6, 81)
    return [SimpleNamespace(t=t, force=10 * np.exp(-((t - 0.6) / 0.3) ** 2), label=f"{0.85 + 0.03 * k:.2f}")
            for k in range(n)]  # fmt: skip


def test_recordings_figure_twin_layout():
    recs = _recordings(7)
    models = {
        f"model{k}": [r.force * (1 + 0.05 * i) for r in recs] for i, k in enumerate(("1", "2", "3", "4", "5a", "5b"))
    }
    fig = _passes(P.plot_recordings(recs, models, title="Twin experiment"))
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles[0] == "l_MTC = 0.85 l_ref"
    assert len(set(legend_styles(fig))) == len(models) + 1  # six models and the recording


def test_switching_and_se_design_figures():
    t = np.linspace(0, 1.6, 161)
    f = np.clip(np.sin(np.pi * (t - 0.1) / 1.1), 0, None) * 15
    st = SwitchingTimes(0.1, 1.2, 0.012, 0.03, 0.15)
    _passes(P.plot_switching_times(t, f, st, title="iso_clean_1.00.csv"))
    traces = {f"design {k}": (t, np.sin(t * (k + 1)) * 0.1, (np.sin(t * 6 * (k + 1)) > 0) * 0.5) for k in range(3)}
    _passes(P.plot_se_traces(traces))


# ------------------------------------------------------------------------------------------
# reconstruction and the worked examples (hillmj reconstruct/ocp/asm, the demo)


def _reconstruction(method, mode="isometric"):
    t = np.linspace(0, 1.6, 81)
    sigma = ((t > 0.1) & (t < 1.1)).astype(float)
    out = 10 * sigma if mode == "isometric" else 0.06 + 0.002 * sigma
    band = None
    if method in ("ocp", "direct"):  # the methods with a band; wide (undetermined) on the plateau
        half = np.where((t > 0.3) & (t < 0.9), 0.3, 0.05)
        band = SigmaBand(t, 0.95 * sigma, half / 1.645, np.clip(0.95 * sigma - half, 0, 1),
                         np.clip(0.95 * sigma + half, 0, 1), 0.9, 0.02, 0.05, 0.1)  # fmt: skip
    return SimpleNamespace(t=t, sigma=sigma * 0.95, output=out, target=out * 1.01, method=method, engine="reference",
                           mode=mode, details={}, objective=SimpleNamespace(total=0.1), band=band,
                           output_name="force_N" if mode == "isometric" else "length_m")  # fmt: skip


def test_reconstruction_figures():
    rec = SimpleNamespace(sigma=_reconstruction("ocp").sigma / 0.95)
    for mode in ("isometric", "concentric"):
        _passes(RP.plot_reconstruction([_reconstruction(m, mode) for m in ("ocp", "asm", "direct", "rl")], rec,
                                       title=mode))  # fmt: skip
    grid = {f"{r:g} l_ref": [_reconstruction(m) for m in ("ocp", "asm")] for r in (0.94, 1.0, 1.06)}
    _passes(RP.plot_reconstruction_grid(grid, {k: rec for k in grid}, title="three lengths"))
    # a method missing from the last column is still in the legend
    grid["1.06 l_ref"] = [_reconstruction("ocp")]
    fig = _passes(RP.plot_reconstruction_grid(grid, {k: rec for k in grid}, title="direct not everywhere"))
    assert {"ocp", "asm"} <= _labels(fig)
    # the ten thesis lengths wrap into two rows of five
    grid = {f"{0.85 + 0.03 * k:.2f} l_ref": [_reconstruction("ocp")] for k in range(7)}
    fig = _passes(RP.plot_reconstruction_grid(grid, {k: rec for k in grid}, title="seven lengths"))
    assert sum(ax.get_visible() for ax in fig.axes) == 14 and len(fig.axes) == 20
    _passes(RP.plot_activation_comparison({"zajac": [0.6, 0.8, 0.9], "hatze": [0.95, 1.0, 1.0]}, [0.85, 1.0, 1.1],
                                          {"zajac": "ch7_zajac", "hatze": "model5b"}))  # fmt: skip


def test_example_figures():
    t = np.linspace(0, 1, 101)
    sols = [SimpleNamespace(t=t, x=np.sin(t) * om, sigma=np.cos(t), omega=om, objective=1.0, method="adjoint")
            for om in (10.0, 0.1)]  # fmt: skip
    _passes(EP.plot_toy_solutions(sols, np.sin, title="Example 6.2.2", exact=sols))
    tm = np.linspace(0, 10, 51)
    den = [SimpleNamespace(omega=om, j_x=1e5 / k, j_u=1e4 * k, j_x_uncontrolled=2e5,
                           solution=SimpleNamespace(t=tm, states=np.outer(tm, np.ones(5)) / k,
                                                    controls=np.outer(tm, np.ones(2)) / (10 * k)))
           for k, om in enumerate((1e5, 1e6, 1e7), start=1)]  # fmt: skip
    _passes(EP.plot_dengue(den))


def test_checks_catch_what_the_issue_named():
    """The checks fail the old defects: a legend over the data, an unlabelled axis, two series
    alike."""
    fig = Figure()
    ax = fig.subplots()
    x = np.linspace(0, 1, 50)
    ax.plot(x, x, color="C0", label="a")
    ax.plot(x, 1 - x, color="C0", label="b")
    ax.legend(loc="center")
    problems = " ".join(figure_problems(fig))
    assert "no y label" in problems and "covers" in problems and "share colour" in problems


def test_figures_md_lists_every_figure_with_a_small_thumbnail():
    """docs/figures.md (scripts/make_figure_gallery.py) names every PNG the package and the
    scripts write under a literal name, and every thumbnail it shows is there and small."""
    import re
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    doc = (repo / "docs" / "figures.md").read_text(encoding="utf-8")
    sources = [p for p in list((repo / "hillmj").rglob("*.py")) + list((repo / "scripts").glob("*.py"))
               if p.name != "make_figure_gallery.py"]  # fmt: skip
    written = {Path(m).name for p in sources for m in re.findall(r'"([a-z0-9_./]+\.png)"', p.read_text())}
    assert written, "no figure names found in the sources"
    listed = set(re.findall(r"`([^`]+\.png)`", doc))
    assert {n for n in written} <= {Path(n).name for n in listed}
    images = re.findall(r"\]\((img/[^)]+\.png)\)", doc)
    assert len(images) >= len(written)
    for rel in images:
        path = repo / "docs" / rel
        assert path.is_file(), rel
        if rel.startswith("img/figures/"):
            assert path.stat().st_size < 150_000, rel
