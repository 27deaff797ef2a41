"""Every analytic derivative against central finite differences."""

import numpy as np
import pytest

import hillmj
from hillmj import dynamics as D
from hillmj import kernels as K
from hillmj.stability import hatze_compact_slope


def _fd_check(f, x0, analytic, rel_step=1e-6, floor=1e-9, rtol=2e-5, atol_scale=None, valid=None):
    """Compare analytic[i, j] = d f_i/d x_j with Richardson-extrapolated central differences.

    Points whose stencil crosses a branch or regime change (``valid`` false) are skipped.
    """
    x0 = np.asarray(x0, float)
    f0 = np.asarray(f(x0), float)
    fd = np.empty_like(analytic)

    def central(j, h):
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        if valid is not None and not (valid(xp) and valid(xm)):
            return None
        return (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h)

    for j in range(x0.size):
        h = rel_step * max(abs(x0[j]), floor)
        d1, d2 = central(j, h), central(j, h / 2)
        fd[:, j] = np.nan if d1 is None or d2 is None else (4 * d2 - d1) / 3
    scale = (
        atol_scale if atol_scale is not None else (np.abs(f0)[:, None] / np.maximum(np.abs(x0), floor)[None, :] + 1e-12)
    )
    ok = np.isnan(fd) | (np.abs(analytic - fd) <= rtol * np.abs(fd) + 1e-4 * scale)
    return ok, fd


@pytest.mark.parametrize("preset", ["piglet_soleus", "mus01"])
def test_force_law_gradient(preset):
    m = hillmj.load_muscle(preset)
    p, _, _ = K.pack(m)
    rng = np.random.default_rng(1)
    lo = m.ce.l_ce_opt
    seen_branches, seen_see = set(), set()
    for _ in range(150):
        z0 = np.concatenate(
            [
                [rng.uniform(0.5, 1.5) * lo, 0.0, rng.uniform(-1, 1) * lo * m.ce.b_rel0, rng.uniform(0.05, 1.0)],
                p[: K.N_MTC],
            ]
        )
        z0[1] = z0[0] + m.see.l_see0 * rng.uniform(1.01, 1.35)

        def run(z, grad=None):
            pp = p.copy()
            pp[: K.N_MTC] = z[4:]
            out = np.empty(7)
            g = np.empty((7, K.N_FORCE_IN))
            br = K.force_law_gradient(z[0], z[1], z[2], z[3], pp, out, g)
            return out, g, br, K.force_law_full(z[0], z[1], z[2], z[3], pp)

        out, g, br, full = run(z0)
        key = (br, full[K.FL_DESC], full[K.FL_PEE_ON], full[K.FL_SEE_REGIME])
        valid = lambda z: (lambda r: (r[2], r[3][K.FL_DESC], r[3][K.FL_PEE_ON], r[3][K.FL_SEE_REGIME]) == key)(run(z))  # noqa: E731
        ok, fd = _fd_check(lambda z: run(z)[0], z0, g, valid=valid)
        assert ok.all(), (np.argwhere(~ok), g[~ok], fd[~ok])
        seen_branches.add(br)
        seen_see.add(full[K.FL_SEE_REGIME])
    assert {K.BRANCH_CONCENTRIC, K.BRANCH_ECCENTRIC} <= seen_branches
    assert {1, 2} <= seen_see


@pytest.mark.parametrize("variant,form", [("ch7_zajac", None), ("start", "compact"), ("start", "gamma")])
def test_activation_gradient(variant, form):
    m = hillmj.load_muscle("piglet_soleus", activation=variant, **({"hatze_form": form} if form else {}))
    p, kind, a = K.pack(m)
    rng = np.random.default_rng(2)
    for _ in range(60):
        state = rng.uniform(0.05, 0.9)
        z0 = np.array([state, rng.uniform(0, 1), rng.uniform(0.6, 1.4) * 0.015, 0.015, *a[:5]])

        def run(z):
            aa = a.copy()
            aa[:5] = z[4:]
            gr = np.zeros(K.N_ACT_IN)
            gq = np.zeros(K.N_ACT_IN)
            rate, q = K.activation_gradient(z[0], z[1], z[2], z[3], kind, aa, gr, gq)
            return np.array([rate, q]), np.vstack([gr, gq])

        vals, g = run(z0)
        if kind == K.ZAJAC:  # slots 3, 4 are unused
            g = g[:, :7]
            z0 = z0[:7]
            f = lambda z: run(np.concatenate([z, [0.0, 0.0]]))[0]  # noqa: E731
        else:
            f = lambda z: run(z)[0]  # noqa: E731
        ok, fd = _fd_check(f, z0, g)
        assert ok.all(), (np.argwhere(~ok), g[~ok], fd[~ok])


PHASES = [(D.CLAMPED, {}), (D.PRESCRIBED, {"v_p": 0.03}), (D.ISOTONIC, {"f_ext": 8.0}), (D.INERTIAL, {"mass": 0.3})]


@pytest.mark.parametrize("phase,aux_kw", PHASES)
@pytest.mark.parametrize("variant,form", [("ch7_zajac", None), ("model5b", "compact"), ("start", "gamma")])
def test_phase_jacobian(phase, aux_kw, variant, form):
    m = hillmj.load_muscle("piglet_soleus", activation=variant, **({"hatze_form": form} if form else {}))
    model = D.Model(m)
    aux = model.aux(**aux_kw)
    n = len(model.parameter_names)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(100):
        y = np.array([rng.uniform(0.2, 0.8), rng.uniform(0.7, 1.2) * 0.015, 0.0, rng.uniform(-0.02, 0.02)])
        y[2] = y[1] + 0.045 * rng.uniform(1.05, 1.3)
        sigma = rng.uniform(0, 1)
        try:
            jac = model.jacobian(y, sigma, phase, aux)
        except FloatingPointError:
            continue
        x0 = np.concatenate([y, [sigma], m.to_array()])

        def rhs_and_f(x):
            mm = m.from_array(x[5:])
            mod = D.Model(mm)
            dy = np.empty(4)
            st = D.phase_rhs(phase, 0.0, x[:4], x[4], mod.p, mod.kind, mod.a, aux, dy)
            jj = mod.jacobian(x[:4], x[4], phase, aux)
            q = K.activity(x[0], x[1], mod.p[K.L_OPT], mod.kind, mod.a)
            vm, _ = D.mtc_velocity(phase, 0.0, x[:4], q, mod.p, aux)
            r = K.force_law_full(x[1], x[2], vm, q, mod.p)
            regime = (st, r[K.FL_BRANCH], r[K.FL_DESC], r[K.FL_PEE_ON], r[K.FL_SEE_REGIME])
            return np.concatenate([dy, [jj.f_mtc]]), regime

        base_st = rhs_and_f(x0)[1]

        def valid(x):
            try:
                return rhs_and_f(x)[1] == base_st
            except (FloatingPointError, ValueError):
                return False

        analytic = np.zeros((5, 5 + n))
        analytic[:4, :4] = jac.states
        analytic[:4, 4] = jac.control
        analytic[:4, 5:] = jac.params
        analytic[4, :4] = jac.f_mtc_states
        analytic[4, 4] = jac.f_mtc_control
        analytic[4, 5:] = jac.f_mtc_params
        if phase == D.ISOTONIC:
            analytic[4, :] = 0.0  # F_MTC is the load
        # v_MTC is not a state in the clamped/prescribed/isotonic phases
        if phase != D.INERTIAL:
            x_mask = np.ones(5 + n, bool)
            x_mask[3] = False
        else:
            x_mask = np.ones(5 + n, bool)
        ok, fd = _fd_check(lambda x: rhs_and_f(x)[0], x0, analytic, valid=valid)
        assert ok[:, x_mask].all(), (np.argwhere(~ok), analytic[~ok], fd[~ok])
        checked += 1
    assert checked >= 20


def test_hatze_compact_slope_formula():
    a = np.zeros(K.N_ACT)
    a[K.Q0], a[K.L_RHO], a[K.RHO_C], a[K.M_HATZE], a[K.NU_HATZE] = 0.005, 2.9, 7.24, 10.0, 3.0
    rho = float(K.rho(1.0, a))
    for q in (0.01, 0.2, 0.5, 0.9, 0.99):
        for s in (0.0, 0.3, 1.0):
            h = 1e-7
            fd = (K.compact_rate_q(q + h, s, 1.0, a) - K.compact_rate_q(q - h, s, 1.0, a)) / (2 * h)
            assert hatze_compact_slope(q, s, rho, 3.0, 10.0, 0.005) == pytest.approx(fd, rel=1e-6, abs=1e-6)
