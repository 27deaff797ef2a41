"""Global sensitivity (Eq 3.15): estimators on functions with known indices, SALib, the muscle, sweeps."""

import numpy as np
import pytest
from SALib.analyze import sobol as salib_analyze
from SALib.sample import sobol as salib_sample

import hillmj
from hillmj.examples import sobol_functions as F
from hillmj.sensitivity import global_sa as G
from hillmj.sensitivity.sweep import run_sweep
from hillmj.sensitivity.tables import chapter5_muscle


@pytest.mark.parametrize("scheme", ["thesis", "saltelli"])
@pytest.mark.parametrize(
    "function,model,exact",
    [("ishigami", F.ishigami, F.ishigami_indices()), ("sobol_g", F.sobol_g, F.sobol_g_indices())],
)
def test_known_indices(scheme, function, model, exact):
    design = G.sample_design(F.problem_for(function), 2**13, seed=11, scheme=scheme)
    res = G.sobol_indices(model(design.points), design, n_bootstrap=100, seed=2)
    first, total = exact
    np.testing.assert_allclose(res.first, first, atol=0.015)
    np.testing.assert_allclose(res.total, total, atol=0.015)
    # the bootstrap intervals cover the truth (generously: 3 half-widths)
    assert np.all(np.abs(res.first - first) <= 3 * res.first_conf + 2e-3)
    assert np.all(np.abs(res.total - total) <= 3 * res.total_conf + 2e-3)


def test_thesis_design_is_more_accurate_than_saltellis():
    """The B_A^i points of the thesis' recipe halve the estimators' variance (same n)."""
    errors = {}
    first, total = F.ishigami_indices()
    for scheme in ("thesis", "saltelli"):
        errs = []
        for seed in range(8):
            d = G.sample_design(F.problem_for("ishigami"), 512, seed=seed, scheme=scheme)
            r = G.sobol_indices(F.ishigami(d.points), d)
            errs.append(np.abs(np.r_[r.first - first, r.total - total]).mean())
        errors[scheme] = np.mean(errs)
    assert errors["thesis"] < errors["saltelli"]


NAMES = ("l_see0", "f_max", "a_rel0", "b_rel0", "rho_c", "m", "nu", "q0")
TIMES = (0.15, 0.5, 1.2)


@pytest.fixture(scope="module")
def muscle_model():
    m = chapter5_muscle()
    problem = G.muscle_problem(m, NAMES)
    return problem, G.MuscleResponse(m, problem.names, hillmj.Isometric(), TIMES)


def test_estimators_equal_salib_on_the_muscle(muscle_model):
    """With SALib's own samples our estimators reproduce SALib.analyze.sobol to rounding."""
    problem, model = muscle_model
    x = salib_sample.sample(problem.salib(), 64, calc_second_order=False, scramble=True, seed=3)
    y = model(x)
    n, d = x.shape[0] // (len(NAMES) + 2), len(NAMES)
    design = G.Design(problem, n, G.salib_layout(x, n, d), False, None)
    ours = G.sobol_indices(G.salib_layout(y, n, d), design)
    for k in range(len(TIMES)):
        ref = salib_analyze.analyze(problem.salib(), y[:, k], calc_second_order=False, seed=1)
        np.testing.assert_allclose(ours.first[:, k], ref["S1"], atol=1e-12)
        np.testing.assert_allclose(ours.total[:, k], ref["ST"], atol=1e-12)


def test_thesis_recipe_agrees_with_salib_statistically(muscle_model):
    """Independent samples: our thesis design against SALib's estimate within their intervals."""
    problem, model = muscle_model
    ours, _, _ = G.sobol_analysis(model, problem, 128, seed=5, workers=1, n_bootstrap=100)
    x = salib_sample.sample(problem.salib(), 128, calc_second_order=False, scramble=True, seed=9)
    y = model(x)
    for k in range(len(TIMES)):
        ref = salib_analyze.analyze(problem.salib(), y[:, k], calc_second_order=False, seed=1)
        tol = 3 * np.hypot(ours.total_conf[:, k], ref["ST_conf"]) + 0.01
        assert np.all(np.abs(ours.total[:, k] - ref["ST"]) <= tol)
    # the tendon slack length dominates the isometric force at the onset (Table 5.2's largest row)
    assert ours.total[ours.index("l_see0"), 0] > 0.8


def test_activation_vbs_tsi_table_3_1():
    """Figs 3.4/3.5: Eq 3.16 bounds; VBS(q_init) = 1 at t = 0; Hatze couples σ and ℓ_CE more than Zajac."""
    t = np.linspace(0.0, 0.3, 31)
    out = {}
    for model in ("zajac", "hatze"):
        problem = G.table_3_1_problem(model)
        res, _, _ = G.sobol_analysis(G.ActivationResponse(model, tuple(t)), problem, 2**12, seed=4, workers=1)
        assert np.all(res.first.sum(axis=0)[1:] <= 1.02)  # Σ VBS <= 1 (Eq 3.16)
        assert np.all(res.total.sum(axis=0)[1:] >= 0.98)  # Σ TSI >= 1
        assert res.first[res.index("q_init"), 0] == pytest.approx(1.0, abs=0.01)  # q(0) = q_init
        assert res.first[res.index("q_init"), -1] < 0.05  # the memory of q_init is lost
        out[model] = res
    z, h = out["zajac"], out["hatze"]
    assert np.max(z.total - z.first) < 0.15  # Zajac: almost no interactions (thesis §3.6.3)
    gap = h.total - h.first
    assert gap[h.index("sigma"), -1] > 0.1 and gap[h.index("l_ce_rel"), -1] > 0.05
    # ρc multiplies σ in Eq 3.5 but its narrower relative range makes it far less important
    assert h.total[h.index("rho_c"), -1] < 0.5 * h.total[h.index("sigma"), -1]
    # τ matters during the build-up, not at steady state (Fig 3.4)
    tsi_tau = z.total[z.index("tau")]
    assert np.argmax(tsi_tau) not in (0, len(t) - 1)


def test_failed_runs_are_dropped():
    problem = F.problem_for("ishigami")
    design = G.sample_design(problem, 256, seed=1)
    y = F.ishigami(design.points)
    y[3] = np.nan  # a failed run in block A
    res = G.sobol_indices(y, design)
    assert res.n_used == 255 and np.all(np.isfinite(res.first))


def test_local_workers_give_the_serial_result(muscle_model):
    problem, model = muscle_model
    x = G.sample_design(problem, 8, seed=0, scheme="saltelli").points
    serial = run_sweep(model, x, chunk_size=16, workers=1)
    parallel = run_sweep(model, x, chunk_size=16, workers=2)
    np.testing.assert_array_equal(serial, parallel)


class _CountingModel:
    """Counts its chunks and fails on one, like a sweep killed half-way."""

    def __init__(self, fail_at=None):
        self.calls = 0
        self.fail_at = fail_at

    def __call__(self, x):
        self.calls += 1
        if self.calls == self.fail_at:
            raise KeyboardInterrupt
        return F.ishigami(x)[:, None]

    def __reduce__(self):  # the fingerprint identifies the function, not the counter
        return (_CountingModel, ())


def test_interrupted_sweep_resumes(tmp_path):
    x = G.sample_design(F.problem_for("ishigami"), 64, seed=0).points
    store = tmp_path / "sweep"
    first = _CountingModel(fail_at=4)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(first, x, chunk_size=32, workers=1, store=store)
    assert len(list(store.glob("chunk_*.npy"))) == 3
    second = _CountingModel()
    y = run_sweep(second, x, chunk_size=32, workers=1, store=store)
    assert second.calls == x.shape[0] // 32 - 3  # only the missing chunks
    np.testing.assert_array_equal(y[:, 0], F.ishigami(x))
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(second, x[:-32], chunk_size=32, workers=1, store=store)


def test_dask_local_cluster_on_loopback(muscle_model):
    distributed = pytest.importorskip("dask.distributed")
    problem, model = muscle_model
    x = G.sample_design(problem, 4, seed=0, scheme="saltelli").points
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        y = run_sweep(model, x, chunk_size=10, scheduler=cluster.scheduler_address)
    np.testing.assert_array_equal(y, run_sweep(model, x, chunk_size=10, workers=1))


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: G.Problem((), np.empty(0), np.empty(0)), "empty parameter subset"),
        (lambda: G.Problem(("a", "a"), np.zeros(2), np.ones(2)), "given twice"),
        (lambda: G.Problem(("a",), np.ones(1), np.ones(1)), "lower < upper"),
        (lambda: G.muscle_problem(chapter5_muscle(), ["r_se"], fraction=2.0), "fraction = 2.0"),
        (lambda: G.muscle_problem(chapter5_muscle(), ["bogus"]), "unknown parameter name 'bogus'"),
        (lambda: G.sample_design(F.problem_for("ishigami"), 1), "n = 1"),
        (lambda: run_sweep(F.ishigami, np.empty((0, 3))), "n >= 1"),
    ],
)
def test_bad_global_input(make, match):
    with pytest.raises(ValueError, match=match):
        make()
