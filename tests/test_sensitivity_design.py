"""Chapter 4.3.4: the S_e experiment design and the norm conventions (MODEL.md §4J)."""

import numpy as np
import pytest

import hillmj
from hillmj.sensitivity import design as X

START = hillmj.load_muscle("piglet_soleus", activation="start")


def test_rectangle_wave():
    s = X.rectangle_wave(0.2, 2.0, 0.5)
    np.testing.assert_allclose(s.times[:3], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(s(np.array([0.1, 0.3, 0.6, 0.8])), [0.7, 0.3, 0.7, 0.3])
    clipped = X.rectangle_wave(0.4, 1.0, 0.8)
    assert clipped(0.1) == 1.0 and clipped(0.6) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="frequency = 0"):
        X.rectangle_wave(0.2, 0.0, 0.5)


def test_thesis_optimum_and_norm_conventions():
    """σ_R* at 1.03 l_ref: L∞ ≈ 0.039 (thesis 0.117); σ̄: L∞ 0.058, continuous L2 0.009 (MODEL.md §4J)."""
    star = X.se_norms(START, X.rectangle_wave(0.2, 2.0, 0.5), 1.03, start_sigma=0.5)
    assert star.linf == pytest.approx(0.039, abs=0.002)
    pulse = X.se_norms(START, hillmj.Stimulation.pulse(0.1, 1.1), 1.03)
    assert pulse.linf == pytest.approx(0.058, abs=0.002) and pulse.l2 == pytest.approx(0.009, abs=0.001)
    for n in (star, pulse):
        # a continuous L2 norm on [0, 1.6] s cannot exceed L∞·√1.6: the thesis' 0.76 is not one
        assert n.l2 <= n.linf * np.sqrt(1.6)
        assert n.n_samples == 1601
    assert 0.76 > 0.117 * np.sqrt(1.6)
    # the discrete norm is what the thesis' 0.76 can be; it grows with the sampling rate
    assert 0.5 < star.l2_discrete < 1.0
    fine = X.se_norms(START, X.rectangle_wave(0.2, 2.0, 0.5), 1.03, start_sigma=0.5, dt=5e-4)
    assert fine.l2_discrete / star.l2_discrete == pytest.approx(np.sqrt(2), rel=0.02)
    assert fine.l2 == pytest.approx(star.l2, rel=0.02)


def test_small_design_search():
    res = X.se_design_search(START, amplitudes=(0.1, 0.3), frequencies=(1.0, 4.0), means=(0.2,),
                             lengths=(0.94, 1.03), workers=1)  # fmt: skip
    assert res.points.shape == (8, 4) and np.all(np.isfinite(res.norms))
    assert res.best_linf.linf == pytest.approx(res.norms[:, 0].max())
    assert res.best_l2.l2_discrete >= res.best_linf.l2_discrete
    # S_e matters most at 0.94 l_ref, where the relaxation after a step down is slowest
    assert res.best_linf.l_mtc_rel == 0.94
    assert len(res.reference) == 2 and set(res.as_columns()) >= {"linf", "l2", "l2_discrete"}
