"""The Ch 5 sensitivities through the MuJoCo rigs against the reference model."""

import numpy as np
import pytest

import hillmj
from hillmj.sensitivity.local import finite_difference_sensitivities, forward_sensitivities
from hillmj.sensitivity.rig import engine_columns, engine_comparison, mujoco_simulator, rig_sensitivity_table
from hillmj.sensitivity.tables import chapter5_muscle, sensitivity_table

pytest.importorskip("mujoco")
M = chapter5_muscle()


def test_isometric_rig_has_the_reference_sensitivities():
    protocol = hillmj.Isometric(l_mtc_rel=0.94)
    names = ["l_see0", "m", "f_max", "s_e"]
    rig = finite_difference_sensitivities(M, protocol, names, rel_step=1e-4, simulator=mujoco_simulator(),
                                          engine="mujoco")  # fmt: skip
    ref = forward_sensitivities(M, protocol, names)
    scale = np.abs(ref.values["F_MTC"]).max()
    err = np.abs(rig.sensitivity("F_MTC") - ref.sensitivity("F_MTC")) * ref.parameter_values / scale
    assert err.max() < 1e-3  # the rig's fixed-step integration is a tight match here
    assert rig.engine == "mujoco"
    with pytest.raises(ValueError, match="starts from the protocol's equilibrium"):
        finite_difference_sensitivities(M, protocol, ["m"], initial="fixed", simulator=mujoco_simulator())


def test_isotonic_rig_table_with_the_event_guard():
    """The lever landing on its stop is detected on the rig's step grid: without the guard the
    difference quotient at that sample is no derivative (l_SEE0 ≈ 60 instead of 37)."""
    protocol = [hillmj.Isotonic(load=8.0)]
    names = ["l_see0", "f_max", "m"]
    ref = sensitivity_table(M, "isotonic", protocol, parameters=names)
    rig = rig_sensitivity_table(M, "isotonic", protocol, parameters=names, workers=1)
    comp = engine_comparison(ref, rig)
    assert comp.agree.all(), comp.cells(agree=False)
    raw = rig_sensitivity_table(M, "isotonic", protocol, parameters=["l_see0"], workers=1, event_guard=None)
    assert raw.values[0, 0] > 1.3 * ref.values[0, 0]
    cols = engine_columns([comp])
    assert set(cols) == {"mode", "column", "parameter", "reference", "mujoco", "ratio", "within_tolerance"}
    assert cols["within_tolerance"].all()


def test_bad_rig_input():
    with pytest.raises(ValueError, match="rel_step = 0.9"):
        rig_sensitivity_table(M, "isometric", rel_step=0.9)
    with pytest.raises(ValueError, match="no protocols"):
        rig_sensitivity_table(M, "isometric", [])
