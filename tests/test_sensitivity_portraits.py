"""Chapter 5.2: phase portraits (Figs 5.6-5.9) and Table 5.1; the figures of the sensitivity package."""

import numpy as np
import pytest
from matplotlib.figure import Figure

import hillmj
from hillmj.sensitivity import plots as P
from hillmj.sensitivity.portraits import PORTRAITS, chapter5_simulations, damping_deviation, reference_curves
from hillmj.sensitivity.tables import chapter5_muscle


@pytest.fixture(scope="module")
def isometric_set():
    return chapter5_simulations(modes=("isometric",))


def test_table_5_1_isometric(isometric_set):
    """MODEL.md §4L: max |F_SDE| over the ten isometric runs is 2.05 N (thesis 3.21), peaking at 1.03."""
    peak, mean = damping_deviation(isometric_set)["isometric"]
    assert peak == pytest.approx(2.05, abs=0.02)
    per_run = [np.abs(r.F_SDE).max() for r in isometric_set["isometric"].results]
    assert isometric_set["isometric"].labels[int(np.argmax(per_run))] == "1.03"
    assert 0.01 < mean < 0.12


def test_reference_curves_are_the_model():
    m = chapter5_muscle()
    fl = reference_curves(m, "force_length")
    i = int(np.argmin(np.abs(fl["x"] - 1.0)))
    assert fl["active"][i] == pytest.approx(hillmj.find_equilibrium(m, fl["x"][i] * m.l_mtc_ref, 1.0).f_mtc)
    fv = reference_curves(m, "force_velocity")
    assert fv["y"][0] == pytest.approx(0.0, abs=1e-9)  # Hill: F_CE(-v_max) = 0 at q = 1, l_CE,opt
    assert fv["y"].max() < m.ce.f_e * m.ce.f_max  # below the eccentric asymptote
    sde = reference_curves(m, "sde")
    assert sde["y"][-1] == pytest.approx(-m.d_se_max * (m.ce.l_ce_opt * m.ce.b_rel0 / m.ce.a_rel0))
    with pytest.raises(ValueError, match="kind = 'sideways'"):
        reference_curves(m, "sideways")


def test_figures_are_returned_not_saved(isometric_set, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for kind in PORTRAITS:
        assert isinstance(P.plot_phase_portraits(isometric_set, kind), Figure)
    assert list(tmp_path.iterdir()) == []
