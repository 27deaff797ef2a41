"""Chapter 5 tables against the thesis (Table 5.2 within 10 % or a documented reason)."""

import numpy as np
import pytest

import hillmj
from hillmj.sensitivity import thesis_values as TV
from hillmj.sensitivity.tables import (
    DEVIATION_REASONS,
    TABLE_5_2_ACCEPTANCE,
    TABLE_5_2_DEVIATIONS,
    chapter5_muscle,
    compare_tables,
    compare_with_thesis,
    maximum_phase,
    row_maxima,
    sensitivity_table,
    table_markdown,
)


@pytest.fixture(scope="module")
def table_5_2():
    return sensitivity_table(chapter5_muscle(), "isometric")


def test_transcription_table_5_6_is_the_row_maximum_of_5_2_to_5_5():
    """The thesis' Table 5.6 is the row-wise maximum of its Tables 5.2-5.5: checks the transcription."""
    for j, mode in enumerate(TV.TABLE_5_6["columns"]):
        table = TV.THESIS_TABLES[mode]["values"]
        for name, row in TV.TABLE_5_6["values"].items():
            assert max(table[name]) == pytest.approx(row[j], abs=0.0051), (mode, name)


def test_table_5_2_agrees_with_the_thesis_or_says_why(table_5_2):
    comparison = compare_with_thesis(table_5_2)
    disagree = {(n, c) for n, c, _, _ in comparison.cells(agree=False)}
    region = set(TABLE_5_2_ACCEPTANCE)
    assert len(region) == 118
    # every cell of the acceptance region is within 10 % (+ the rounding of two printed decimals) ...
    unexplained = (disagree & region) - set(TABLE_5_2_DEVIATIONS)
    assert not unexplained, sorted(unexplained)
    # ... or is listed with a reason, and every listed cell really deviates (the list is not stale)
    assert set(TABLE_5_2_DEVIATIONS) <= disagree
    assert len(region - disagree) == 91  # README and docs/sensitivity.md: 91 of the 118
    # the whole table, as README and docs state it beside the region: 125 of the 240 cells
    agree = list(comparison.cells(agree=True))
    assert (len(agree), len(agree) + len(disagree)) == (125, 240)
    # the reason names where in time hillmj's maximum lies
    for (name, column), reason in TABLE_5_2_DEVIATIONS.items():
        assert reason in DEVIATION_REASONS
        i = table_5_2.parameter_names.index(name)
        j = table_5_2.columns.index(column)
        assert maximum_phase(table_5_2.argmax_time[i, j]) == reason, (name, column)


@pytest.mark.parametrize(
    "name,column,thesis",
    # MODEL.md §4H: values an independent reproduction shares with the thesis
    [
        ("f_max", 1.00, 0.85), ("rho_c", 1.00, 2.56), ("l_rho", 1.00, 0.53), ("nu_asc", 1.00, 0.16),
        ("a_rel0", 1.00, 0.22), ("b_rel0", 1.00, 0.61), ("r_se", 1.00, 0.01), ("f_e", 1.00, 0.96),
        ("delta_f_see0", 0.94, 0.57), ("s_e", 0.94, 0.13), ("nu", 0.94, 3.08),
    ],
)  # fmt: skip
def test_table_5_2_spot_values(table_5_2, name, column, thesis):
    assert table_5_2.value(name, column) == pytest.approx(thesis, rel=0.05, abs=0.005)


def test_table_5_2_known_thesis_deviations(table_5_2):
    """MODEL.md §4H: where an independent reproduction and hillmj both differ from the thesis."""
    assert table_5_2.value("l_pee0_rel", 1.00) == pytest.approx(7.45, rel=0.01)  # thesis 2.81
    assert table_5_2.value("m", 1.10) == pytest.approx(1.37, rel=0.02)  # thesis 2.62
    assert table_5_2.value("l_see0", 0.85) == pytest.approx(39.0, rel=0.02)  # thesis 323.51
    assert table_5_2.value("a_rel0", 0.85) == pytest.approx(0.78, rel=0.02)  # thesis 2.54


def test_recomputed_equilibrium_is_what_the_thesis_needs():
    """With a literally fixed initial state the static entries explode (MODEL.md §4H: l_SEE0 153 at 0.94)."""
    protocol = [hillmj.Isometric(l_mtc_rel=0.94)]
    fixed = sensitivity_table(chapter5_muscle(), "isometric", protocol, parameters=["l_see0", "m"], initial="fixed")
    recomputed = sensitivity_table(chapter5_muscle(), "isometric", protocol, parameters=["l_see0", "m"])
    assert fixed.value("l_see0", 0.94) > 5 * TV.TABLE_5_2["values"]["l_see0"][3]
    assert recomputed.value("l_see0", 0.94) == pytest.approx(15.7, rel=0.02)
    # the dynamic parameter's maximum (after switch-off) does not care
    assert fixed.value("m", 0.94) == pytest.approx(recomputed.value("m", 0.94), rel=0.02)


def test_dynamic_modes_and_row_maxima():
    m = chapter5_muscle()
    tables = {
        "isometric": sensitivity_table(m, "isometric", [hillmj.Isometric(l_mtc_rel=0.94)]),
        "quick_release": sensitivity_table(m, "quick_release", [hillmj.QuickRelease(mass=0.6)]),
    }
    qr = tables["quick_release"]
    # MODEL.md §4I: with q = q3* < 1 (not the thesis' frozen q = 1) Hatze's ρc matters, ≈ 0.1 at 600 g
    assert qr.value("rho_c", 0.6) == pytest.approx(0.1, abs=0.03)
    # a slack SEE would make S̃ unbounded: samples below F_max/100 are left out
    assert qr.floor == pytest.approx(0.3)
    t56 = row_maxima(tables)
    np.testing.assert_allclose(t56.values[:, 0], tables["isometric"].row_max())
    assert t56.columns == ("isometric", "quick_release")
    assert compare_tables(tables["isometric"], tables["isometric"]).agree.all()
    text = table_markdown(tables["isometric"], compare_with_thesis(tables["isometric"]))
    assert "| SEE | l_see0 | 15.70 (19.98)* |" in text


def test_central_difference_table_matches_forward():
    """The route for other engines (e.g. a MuJoCo rig): central differences of a simulator."""
    m = chapter5_muscle()
    protocol = [hillmj.Isometric(l_mtc_rel=1.03)]
    names = ["l_see0", "f_max", "m", "s_e"]
    fwd = sensitivity_table(m, "isometric", protocol, parameters=names)
    fd = sensitivity_table(m, "isometric", protocol, parameters=names, method="central_difference")
    assert compare_tables(fd, fwd, rel_tol=1e-3).agree.all()


def test_bad_table_input():
    m = chapter5_muscle()
    with pytest.raises(ValueError, match="not isometric"):
        sensitivity_table(m, "isometric", [hillmj.Isotonic(load=8.0)])
    with pytest.raises(ValueError, match="method = 'adjoint'"):
        sensitivity_table(m, "isometric", method="adjoint")
    with pytest.raises(ValueError, match="no protocols"):
        sensitivity_table(m, "isometric", [])
