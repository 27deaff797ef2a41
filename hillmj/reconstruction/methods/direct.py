"""The direct comparator (first discretise, then optimise): trapezoidal collocation of the
isometric muscle OCP (Eq 7.18/7.19) solved by IPOPT through CasADi, standing in for the
thesis' PROPT (Ch 7.5); along a prescribed MTC length (:class:`hillmj.Prescribed`) the same with
l_MTC(t_i) and v_MTC(t_i) of the protocol's trajectory at each node, in F_SEE and F_SDE.

Formulation. On the recording grid t_0..t_N (the *documented grid*: every sample is a
collocation node, 801 nodes for 1.6 s at 500 Hz; ``n_nodes`` selects a coarser uniform grid,
e.g. the thesis' 120 points) the unknowns are the activation state a_i, the CE length l_CE,i,
the CE velocity v_i and σ_i. The constraints are the trapezoidal defects

    x_{i+1} - x_i = h/2 (f(x_i, v_i, σ_i) + f(x_{i+1}, v_{i+1}, σ_{i+1})),   x = (a, l_CE),

with f = (activation rate, v), and at every node the force balance of Eq 7.3 written as an
algebraic equation for v (the DAE form, rather than the explicit root of Eq 7.13, which
collocation handles poorly):

    F_CE(l_CE, v, q) + F_PEE(l_CE) - F_SEE(l_MTC - l_CE) - F_SDE(v, F_CE + F_PEE) = 0.

x_0 is the passive equilibrium (as for the adjoint method); 0 <= σ <= 1. The objective is
Eq 7.18 by the trapezoidal rule, with F_MTC = F_SEE + F_SDE at the nodes.

Smoothing. IPOPT needs twice-differentiable functions, so every switch of the model is
replaced by the thesis' logistic Θ_k(x) = 1/(1 + e^(-2kx)) with k = 3000 (Ch 7.5), applied
to dimensionless arguments (so that the transition width 1/(2k) ≈ 1.7e-4 is relative):

* F_isom and a_rel: the ascending/descending switch Θ_k(l_CE/l_CE,opt - 1) (Eq 7.16);
* the concentric/eccentric switch of Eq 7.5: Θ_k(v/(l_CE,opt b_rel,0)); a_rel and 1/b_rel
  are blended (blending b itself would pass through b = 0);
* the PEE and SEE slack lengths: the positive part x⁺ becomes the softplus
  log(1 + e^(2kx))/(2k); the SEE's non-linear/linear switch Θ_k at ΔU_SEE,nll.

The element formulas are therefore written here a second time, symbolically; the packed
parameters and their indices are the core's (:mod:`hillmj.kernels`), and a test holds this
model to the compiled kernels away from the switches.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time

import numpy as np

from ... import kernels as K
from ...params import Muscle
from ...protocols import Isometric, Prescribed
from ...recordings import Recording
from ..coarse import checked_sigma0, initial_sigma
from ..errors import MissingDependencyError
from ..muscle_ocp import CONCENTRIC, PRESCRIBED, MuscleSystem
from ..problem import ReconstructionResult, finish, prepare
from .ocp import band_for

__all__ = ["reconstruct_direct", "smoothed_model", "SMOOTHING_K", "DirectSolution"]

SMOOTHING_K = 3000.0
"""k of the logistic Θ_k(x) = 1/(1 + e^(-2kx)) (thesis Ch 7.5)."""


def _casadi():
    try:
        import casadi as ca
    except ImportError:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            "the direct method needs CasADi (with IPOPT): install the extra with  pip install 'hillmj[direct]'"
        ) from None
    return ca


def smoothed_model(muscle: Muscle, l_mtc: float | None, k: float = SMOOTHING_K):
    """CasADi function (a, l_CE, v, σ) -> (da/dt, force-balance residual [N], F_MTC [N], q).

    The isometric (v_MTC = 0) model at the MTC length ``l_mtc`` with the Θ_k smoothing of the
    module docstring; with ``l_mtc=None`` the MTC length and velocity are inputs too, (a, l_CE,
    v, σ, l_MTC, v_MTC) (a prescribed length). The activation is Zajac (state q), Hatze compact
    (state u = (q-q0)^(1/ν)) or Hatze gamma (γ), as in the core.
    """
    ca = _casadi()
    p, kind, a = K.pack(muscle)
    a_st = ca.SX.sym("a")
    l_ce = ca.SX.sym("l_ce")
    v = ca.SX.sym("v")
    sigma = ca.SX.sym("sigma")
    path = l_mtc is None
    if path:
        l_mtc, v_mtc = ca.SX.sym("l_mtc"), ca.SX.sym("v_mtc")
    else:
        v_mtc = 0.0

    def theta(x):
        return 0.5 * (1.0 + ca.tanh(k * x))  # = 1/(1 + e^(-2kx)), without overflow

    def positive(x):
        # softplus log(1 + e^(2kx))/(2k), written to stay finite for large |x|
        return ca.fmax(x, 0.0) + ca.log1p(ca.exp(-2.0 * k * ca.fabs(x))) / (2.0 * k)

    l_opt, f_max = p[K.L_OPT], p[K.F_MAX]
    q0 = a[K.Q0]
    # activation (Eq 2.2 / 3.5 in u / 3.2-3.4), as hillmj.kernels.activation_rate and activity
    l_rel = l_ce / l_opt
    if kind == K.ZAJAC:
        tau, beta = a[K.TAU], a[K.BETA]
        d = a_st - q0
        rate = (sigma * (1.0 - q0) - sigma * (1.0 - beta) * d - beta * d) / (tau * (1.0 - q0))
        q = a_st
    else:
        nu, m = a[K.NU_HATZE], a[K.M_HATZE]
        rho = a[K.RHO_C] * l_rel * (a[K.L_RHO] - 1.0) / (a[K.L_RHO] - l_rel)
        if kind == K.HATZE_COMPACT:
            w = 1.0 - q0 - a_st**nu
            rate = m / (1.0 - q0) * (sigma * rho * w ** (1.0 + 1.0 / nu) - w * a_st)
            q = q0 + a_st**nu
        else:
            rate = m * (sigma - a_st)
            rg = (rho * a_st) ** nu
            q = (q0 + rg) / (1.0 + rg)
    # force-length (Eq 7.16 with Θ_k)
    x = l_rel - 1.0
    asc = ca.exp(-((ca.fabs(x) / p[K.DW_ASC]) ** p[K.NU_ASC]))
    des = ca.exp(-((ca.fabs(x) / p[K.DW_DES]) ** p[K.NU_DES]))
    th_des = theta(x)
    f_isom = asc + (des - asc) * th_des
    # PEE (Eq 7.10), SEE (Eq 7.11 with argument l_MTC - l_CE)
    span = 1.0 + p[K.DW_DES] - p[K.L_PEE0_REL]
    f_pee = f_max * p[K.F_PEE] * positive((l_rel - p[K.L_PEE0_REL]) / span) ** p[K.NU_PEE]
    l_see0 = p[K.L_SEE0]
    e = (l_mtc - l_ce - l_see0) / (p[K.DU_NLL] * l_see0)  # 1 at l_SEE,nll
    nonlin = p[K.DF_SEE0] * positive(e) ** (p[K.DU_NLL] / p[K.DU_L])
    linear = p[K.DF_SEE0] * (1.0 + (e - 1.0) * p[K.DU_NLL] / p[K.DU_L])
    f_see = nonlin + (linear - nonlin) * theta(e - 1.0)
    # Hill constants (Eq 7.8, 7.9)
    a_rel = p[K.A_REL0] * 0.25 * (1.0 + 3.0 * q) * (1.0 + (f_isom - 1.0) * th_des)
    b_rel = p[K.B_REL0] * (3.0 + 4.0 * q) / 7.0
    qf = q * f_isom
    a_e = -p[K.F_E] * qf
    b_e = b_rel * (1.0 - p[K.F_E]) / (p[K.S_E] * (1.0 + a_rel / qf))
    th_ecc = theta(v / (l_opt * p[K.B_REL0])) if p[K.ECC_FLAG] > 0.5 else 0.0
    a_sw = a_rel + (a_e - a_rel) * th_ecc
    inv_b = (1.0 - th_ecc) / b_rel + th_ecc / b_e
    f_ce = f_max * ((qf + a_sw) / (1.0 - v * inv_b / l_opt) - a_sw)  # Eq 7.5
    d_se_max = p[K.D_SE] * f_max * p[K.A_REL0] / (l_opt * p[K.B_REL0])
    f_sde = d_se_max * ((1.0 - p[K.R_SE]) * (f_ce + f_pee) / f_max + p[K.R_SE]) * (v_mtc - v)  # Eq 7.12
    residual = f_ce + f_pee - f_see - f_sde  # Eq 7.3
    f_mtc = f_see + f_sde
    inputs, names = [a_st, l_ce, v, sigma], ["a", "l_ce", "v", "sigma"]
    if path:
        inputs, names = inputs + [l_mtc, v_mtc], names + ["l_mtc", "v_mtc"]
    return ca.Function("hill_mtc_smoothed", inputs, [rate, residual, f_mtc, q], names,
                       ["rate", "residual", "f_mtc", "q"])  # fmt: skip


@contextlib.contextmanager
def _ctrl_c_kept():
    """Raise the KeyboardInterrupt of a Ctrl-C during the solve once IPOPT has returned.

    CasADi checks for Ctrl-C between IPOPT's evaluations by running Python's SIGINT handler; it
    catches the KeyboardInterrupt that raises, prints a warning, stops IPOPT (status
    ``NonIpopt_Exception_Thrown``) and returns normally, so the interrupted solve would look like
    a failed method. The handler installed here notes the interrupt on its way through, and that
    warning is left out of standard error (the interruption is reported by whoever catches it).
    IPOPT's own handling of SIGINT ends with ``User_Requested_Stop``: :func:`solve_direct` raises
    for that.
    """
    previous = signal.getsignal(signal.SIGINT)
    # only the main thread may set handlers; an ignored or default SIGINT never reaches CasADi
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield
        return
    interrupted = []

    def note(signum, frame):
        try:
            previous(signum, frame)
        except KeyboardInterrupt:
            interrupted.append(signum)
            raise

    stderr = sys.stderr
    filtered = _LinesWithout('WARNING("KeyboardInterruptException")', stderr)
    signal.signal(signal.SIGINT, note)
    sys.stderr = filtered
    try:
        yield
    finally:
        sys.stderr = stderr
        signal.signal(signal.SIGINT, previous)
        filtered.close()
    if interrupted:
        raise KeyboardInterrupt


class _LinesWithout:
    """A text stream that passes whole lines on to ``stream``, except those containing ``text``
    (CasADi writes a warning in many pieces)."""

    def __init__(self, text: str, stream):
        self._text, self._stream, self._line = text, stream, ""

    def write(self, s: str) -> int:
        *lines, self._line = (self._line + s).split("\n")
        for line in lines:
            if self._text not in line:
                self._stream.write(line + "\n")
        return len(s)

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        """Pass on an unfinished last line (the stream itself stays open)."""
        if self._line and self._text not in self._line:
            self._stream.write(self._line)
        self._line = ""
        self._stream.flush()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


class DirectSolution:
    """What IPOPT returned, on the collocation grid (attributes t, sigma, states, v, f_mtc,
    objective, status, iterations, wall_time_s, stats)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __repr__(self) -> str:
        return f"DirectSolution(status={self.status!r}, objective={self.objective:.6g}, iterations={self.iterations})"


def _activation_bounds(muscle: Muscle) -> tuple[float, float]:
    p, kind, a = K.pack(muscle)
    if kind == K.ZAJAC:
        return a[K.Q0], 1.0
    if kind == K.HATZE_COMPACT:
        # just below u(q = 1): there w = 1 - q0 - u^ν reaches 0 and w^(1+1/ν) has no real value
        # beyond, which IPOPT's bound relaxation could otherwise touch
        return 0.0, (0.9999 * (1.0 - a[K.Q0])) ** (1.0 / a[K.NU_HATZE])
    return 0.0, 1.0


def solve_direct(
    muscle: Muscle,
    protocol: Isometric | Prescribed,
    t: np.ndarray,
    target: np.ndarray,
    *,
    alpha: float,
    sigma0: float | np.ndarray = 0.5,
    k: float = SMOOTHING_K,
    tol: float = 1e-6,
    max_iterations: int = 3000,
    output_scale: float = 1.0,
    hessian: str = "limited-memory",
    tracking_weights: np.ndarray | None = None,
) -> DirectSolution:
    """Trapezoidal collocation on the grid ``t`` solved by IPOPT (MUMPS); the tracking term
    with ``tracking_weights`` per node where given (a recording's samples within the grid:
    :attr:`hillmj.reconstruction.problem.Prepared.tracking_weights`), else trapezoidal.

    ``hessian="limited-memory"`` (default) lets IPOPT build an L-BFGS approximation: the exact
    Hessian of the Lagrangian is strongly indefinite across the steep Θ_k switches, so IPOPT's
    inertia correction shrinks its steps to gradient-like ones and it needs thousands of
    iterations (measured: about 2700 against about 280 at l_ref). ``"exact"`` is available.
    """
    if hessian not in ("limited-memory", "exact"):
        raise ValueError(f"hessian = {hessian!r} is invalid: expected 'limited-memory' or 'exact'")
    ca = _casadi()
    wall0 = time.perf_counter()
    t = np.asarray(t, dtype=float)
    N1 = t.shape[0]
    h = np.diff(t)
    w = np.zeros(N1)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    system = MuscleSystem(muscle, protocol, t)  # passive equilibrium and a feasible initial guess
    prescribed = system.mode == PRESCRIBED
    if prescribed:  # the MTC's length and velocity at the nodes, from the protocol's trajectory
        l_nodes, v_nodes = protocol.length(t), protocol.velocity(t)
    else:
        l_nodes, v_nodes = np.full(N1, system.l_mtc), np.zeros(N1)
    node = smoothed_model(muscle, None if prescribed else system.l_mtc, k)
    mapped = node.map(N1)
    path_in = (ca.DM(l_nodes).T, ca.DM(v_nodes).T) if prescribed else ()

    def nodes(*args):
        return mapped(*args, *path_in)

    # scaled unknowns: l_CE/l_CE,opt, v/(l_CE,opt b_rel,0), and constraints in units of the
    # state scales and F_max, so that IPOPT sees quantities of order one
    l_opt = muscle.ce.l_ce_opt
    v_scale = l_opt * muscle.ce.b_rel0
    f_scale = muscle.ce.f_max
    A = ca.MX.sym("a", 1, N1)
    Ls = ca.MX.sym("l_ce_rel", 1, N1)
    Vs = ca.MX.sym("v_rel", 1, N1)
    S = ca.MX.sym("sigma", 1, N1)
    rate, res, f_mtc, _ = nodes(A, Ls * l_opt, Vs * v_scale, S)
    H = ca.DM(h).T
    defect_a = A[1:] - A[:-1] - 0.5 * H * (rate[:-1] + rate[1:])
    defect_l = Ls[1:] - Ls[:-1] - 0.5 * H * muscle.ce.b_rel0 * (Vs[:-1] + Vs[1:])  # d(l/l_opt)/dt = b_rel0·ṽ
    W = ca.DM(w).T
    W_track = W if tracking_weights is None else ca.DM(np.asarray(tracking_weights, float)).T
    Fbar = ca.DM(np.asarray(target, float)).T
    r = (f_mtc - Fbar) / output_scale
    J = 0.5 * ca.sum2(W_track * r * r) + 0.5 * alpha * ca.sum2(W * S * S)
    z = ca.vertcat(ca.vec(A), ca.vec(Ls), ca.vec(Vs), ca.vec(S))
    g = ca.vertcat(ca.vec(defect_a), ca.vec(defect_l), ca.vec(res) / f_scale)
    solver = ca.nlpsol(
        "direct_isometric",
        "ipopt",
        {"x": z, "f": J, "g": g},
        {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.tol": tol,
            "ipopt.max_iter": int(max_iterations),
            "ipopt.linear_solver": "mumps",
            "ipopt.hessian_approximation": hessian,
            # measured on the ten lengths × two activations: with the default L-BFGS memory (6)
            # and the adaptive barrier, IPOPT stalled at 0.88 l_ref (Hatze) for 3000 iterations;
            # memory 20 and a monotone barrier from μ = 1e-2 converged everywhere
            "ipopt.limited_memory_max_history": 20,
            "ipopt.mu_strategy": "monotone",
            "ipopt.mu_init": 1e-2,
        },
    )
    # bounds: x_0 fixed at the passive equilibrium, σ in [0, 1], states in their physical ranges
    a_lo, a_hi = _activation_bounds(muscle)
    l_hi = (float(np.max(l_nodes)) - 0.5 * muscle.see.l_see0) / l_opt
    lbx = np.concatenate([np.full(N1, a_lo), np.full(N1, 0.1), np.full(N1, -np.inf), np.zeros(N1)])
    ubx = np.concatenate([np.full(N1, a_hi), np.full(N1, l_hi), np.full(N1, np.inf), np.ones(N1)])
    x0 = system.x0
    lbx[0] = ubx[0] = x0[0]
    lbx[N1] = ubx[N1] = x0[1] / l_opt
    # initial guess: the model's response to σ0 (a feasible start, like the adjoint method's)
    U0 = checked_sigma0(np.broadcast_to(np.asarray(sigma0, dtype=float).ravel(), (N1,)).astype(float))
    X0, _ = system.simulate(U0)
    V0 = np.array([K.force_law(xx[1], lm, vm, K.activity(xx[0], xx[1], l_opt, system.kind, system.a), system.p)[1]
                   for xx, lm, vm in zip(X0, l_nodes, v_nodes)])  # fmt: skip
    guess = np.concatenate([X0[:, 0], X0[:, 1] / l_opt, V0 / v_scale, U0])
    ng = 3 * N1 - 2
    build = time.perf_counter() - wall0
    with _ctrl_c_kept():
        sol = solver(x0=guess, lbx=lbx, ubx=ubx, lbg=np.zeros(ng), ubg=np.zeros(ng))
    stats = solver.stats()
    if stats.get("return_status") == "User_Requested_Stop":
        raise KeyboardInterrupt  # IPOPT caught the Ctrl-C itself
    zz = np.asarray(sol["x"]).ravel()
    Aopt, Lopt, Vopt, Sopt = zz[:N1], zz[N1 : 2 * N1] * l_opt, zz[2 * N1 : 3 * N1] * v_scale, zz[3 * N1 :]
    Fopt = np.asarray(nodes(Aopt[None, :], Lopt[None, :], Vopt[None, :], Sopt[None, :])[2]).ravel()
    return DirectSolution(
        t=t,
        sigma=np.clip(Sopt, 0.0, 1.0),
        states=np.column_stack([Aopt, Lopt]),
        v=Vopt,
        f_mtc=Fopt,
        objective=float(sol["f"]),
        status=str(stats.get("return_status", "")),
        success=bool(stats.get("success", False)),
        iterations=int(stats.get("iter_count", -1)),
        wall_time_s=time.perf_counter() - wall0,
        build_time_s=build,
        n_variables=int(z.shape[0]),
        n_constraints=int(ng),
        smoothing_k=float(k),
        stats={key: val for key, val in stats.items() if isinstance(val, (int, float, str, bool))},
    )


def reconstruct_direct(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    sigma0: float = 0.5,
    n_nodes: int | None = None,
    k: float = SMOOTHING_K,
    tol: float = 1e-6,
    max_iterations: int = 3000,
    hessian: str = "limited-memory",
    output_scale: float | None = None,
    engine=None,
    uncertainty: bool = True,
) -> ReconstructionResult:
    """σ*(t) by direct trapezoidal collocation and IPOPT (isometric and prescribed-length recordings).

    Args:
        muscle, protocol, recording, alpha, sigma0, output_scale, engine: as
            :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp` (``protocol`` Isometric or
            Prescribed; the MTC's length and velocity enter at every collocation node).
        n_nodes: collocation nodes; default every sample of the recording, otherwise a
            uniform grid of ``n_nodes`` points on the recording's window (the thesis used 120),
            with the target interpolated linearly and σ interpolated back onto the samples.
        k: smoothing steepness of Θ_k (thesis: 3000).
        tol, max_iterations: IPOPT's tolerance and iteration budget.
        hessian: ``"limited-memory"`` (default) or ``"exact"`` (see :func:`solve_direct`).
        uncertainty: compute the band of σ* for the same objective (through the RK4 model of
            the adjoint method: :func:`~hillmj.reconstruction.methods.ocp.band_for`).

    Raises:
        MissingDependencyError: CasADi is not installed (extra ``hillmj[direct]``).
        NotImplementedError: for a concentric recording (the table contact is a
            complementarity constraint this collocation does not model).
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    if prep.mode == CONCENTRIC:
        raise NotImplementedError(
            "the direct method models force recordings (isometric or along a prescribed length) only; use method "
            "'ocp' or 'asm' for a concentric lift"
        )
    _casadi()
    t = prep.t
    weights = prep.tracking_weights
    if n_nodes is None:
        grid, target = t, prep.target
    else:
        weights = None
        if int(n_nodes) < 3:
            raise ValueError(f"n_nodes = {n_nodes!r} is invalid: expected at least 3 collocation nodes")
        grid = np.linspace(t[0], t[-1], int(n_nodes))
        target = np.interp(grid, t, prep.target)
    s0 = initial_sigma(sigma0, muscle, protocol, prep)
    s0 = s0 if n_nodes is None else np.interp(grid, t, s0)
    sol = solve_direct(muscle, protocol, grid, target, alpha=prep.alpha, sigma0=s0, k=k, tol=tol,
                       max_iterations=max_iterations, output_scale=prep.output_scale, hessian=hessian,
                       tracking_weights=weights)  # fmt: skip
    sigma = sol.sigma if n_nodes is None else np.interp(t, grid, sol.sigma)
    status = "converged" if sol.success else ("max_iterations" if "Maximum_Iterations" in sol.status else "failed")
    result = finish(
        prep,
        recording,
        method="direct",
        sigma=sigma,
        iterations=sol.iterations,
        n_model_evaluations=int(sol.stats.get("n_call_nlp_f", 0)),
        wall_time_s=sol.wall_time_s,
        status=status,
        message=f"IPOPT: {sol.status}",
        log=(),
        internal_objective=sol.objective,
        details={
            "grid": f"trapezoidal collocation on {grid.shape[0]} nodes "
            + ("(the internal grid: every recording sample among its nodes)" if n_nodes is None else "(uniform)"),
            "smoothing_k": k,
            "n_variables": sol.n_variables,
            "n_constraints": sol.n_constraints,
            "build_time_s": sol.build_time_s,
            "collocation_t": grid,
            "collocation_sigma": sol.sigma,
            "collocation_f_mtc": sol.f_mtc,
        },
        raw=sol,
    )
    # the band of the same objective, through the RK4 discretisation the adjoint method uses
    return band_for(result, muscle, protocol) if uncertainty else result
