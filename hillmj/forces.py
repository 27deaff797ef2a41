"""Vectorised evaluation of the MTC force law (thesis Eqs 7.3-7.13) on arrays of states."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import kernels as K
from .params import Muscle

__all__ = ["MTCForces", "mtc_forces", "rigid_tendon_forces", "mtc_force_gradients", "validity", "invalid_state_reason"]


@dataclass(frozen=True)
class MTCForces:
    """Element forces and CE velocity, broadcast to a common shape.

    Attributes:
        F_MTC: MTC force F_SEE + F_SDE (= F_CE + F_PEE) [N].
        v_CE: CE velocity dl_CE/dt from the quadratic force balance [m/s].
        F_SEE, F_PEE, F_CE, F_SDE: element forces [N].
        F_isom: isometric force-length factor [-].
        branch: 0 concentric, 1 eccentric, 2 no real root (v_CE set to 0; see
            :data:`hillmj.kernels.BRANCH_NAMES`).
        valid: True where the state lies in the model's valid region (:func:`validity`);
            the forces elsewhere are what the equations give, not a muscle's.
    """

    F_MTC: np.ndarray
    v_CE: np.ndarray
    F_SEE: np.ndarray
    F_PEE: np.ndarray
    F_isom: np.ndarray
    F_CE: np.ndarray
    F_SDE: np.ndarray
    branch: np.ndarray
    valid: np.ndarray

    @property
    def n_invalid(self) -> int:
        """How many states lie outside the model's valid region."""
        return int(np.count_nonzero(~self.valid))

    @property
    def n_no_real_root(self) -> int:
        """How many states had a negative discriminant (v_CE := 0)."""
        return int(np.count_nonzero(self.branch == K.BRANCH_NO_REAL_ROOT))


@njit(cache=True, error_model="numpy")
def _eval_many(l_ce, l_mtc, v_mtc, q, p, out, branch):
    for i in range(l_ce.shape[0]):
        r = K.force_law(l_ce[i], l_mtc[i], v_mtc[i], q[i], p)
        out[0, i], out[1, i], out[2, i], out[3, i] = r[0], r[1], r[2], r[3]
        out[4, i], out[5, i], out[6, i] = r[4], r[5], r[6]
        branch[i] = r[7]


@njit(cache=True, error_model="numpy")
def _eval_many_rigid(l_mtc, v_mtc, q, l_see_rigid, p, out, branch):
    for i in range(l_mtc.shape[0]):
        r = K.rigid_force_law(l_mtc[i], v_mtc[i], q[i], l_see_rigid, p)
        out[0, i], out[1, i], out[2, i], out[3, i] = r[0], r[1], r[2], r[3]
        out[4, i], out[5, i], out[6, i] = r[4], r[5], r[6]
        branch[i] = r[7]


@njit(cache=True, error_model="numpy")
def _grad_many(l_ce, l_mtc, v_mtc, q, p, out, grad, branch):
    vals = np.empty(K.N_FORCE_OUT)
    g = np.empty((K.N_FORCE_OUT, K.N_FORCE_IN))
    for i in range(l_ce.shape[0]):
        branch[i] = K.force_law_gradient(l_ce[i], l_mtc[i], v_mtc[i], q[i], p, vals, g)
        out[:, i] = vals
        grad[i] = g


def _flat_states(names, values):
    """The state arrays broadcast and flattened (shape, list), finite and with q (the last) in (0, 1]."""
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in values))
    shape = arrs[0].shape
    flat = [np.ascontiguousarray(x.ravel()) for x in arrs]
    for name, x in zip(names, flat):
        bad = ~np.isfinite(x)
        if bad.any():
            raise ValueError(
                f"{name} contains a non-finite value {float(x[bad][0])!r} (at flat index {int(np.flatnonzero(bad)[0])})"
            )
    q_arr = flat[-1]
    if ((q_arr <= 0) | (q_arr > 1)).any():
        bad = float(q_arr[(q_arr <= 0) | (q_arr > 1)][0])
        raise ValueError(f"q = {bad!r} is invalid: expected an activity in (0, 1]")
    return shape, flat


def _broadcast(muscle: Muscle, l_ce, l_mtc, v_mtc, q):
    shape, flat = _flat_states(("l_ce", "l_mtc", "v_mtc", "q"), (l_ce, l_mtc, v_mtc, q))
    if (flat[0] <= 0).any():
        raise ValueError(f"l_ce must be positive, got {float(flat[0][flat[0] <= 0][0])!r} m")
    return shape, flat


def mtc_forces(muscle: Muscle, l_ce, l_mtc, v_mtc, q) -> MTCForces:
    """Element forces of the MTC at (arrays of) states.

    Args:
        muscle: the muscle parameters.
        l_ce: CE length [m].
        l_mtc: MTC length [m].
        v_mtc: MTC velocity dl_MTC/dt [m/s].
        q: activity in (0, 1].

    All state arguments broadcast against each other.

    Returns:
        :class:`MTCForces` with arrays of the broadcast shape.

    Raises:
        ValueError: for non-finite inputs, l_ce <= 0 or q outside (0, 1].
    """
    shape, (a, b, c, d) = _broadcast(muscle, l_ce, l_mtc, v_mtc, q)
    p, _, _ = K.pack(muscle)
    out = np.empty((7, a.shape[0]))
    branch = np.empty(a.shape[0], dtype=np.int64)
    _eval_many(a, b, c, d, p, out, branch)
    return MTCForces(*(out[i].reshape(shape) for i in range(7)), branch=branch.astype(np.int8).reshape(shape),
                     valid=validity(muscle, a, b).reshape(shape))  # fmt: skip


def rigid_tendon_forces(muscle: Muscle, l_mtc, v_mtc, q) -> MTCForces:
    """Element forces of a muscle with a rigid tendon (``muscle.tendon == "rigid"``) at (arrays of) states.

    The CE is where the path puts it, l_CE = l_MTC - l_SEE(F_max) (:attr:`~hillmj.params.Muscle.l_see_loaded`),
    and moves with it, v_CE = v_MTC; F_MTC = F_CE + F_PEE = F_SEE, F_SDE = 0
    (:func:`hillmj.kernels.rigid_force_law`).

    Args:
        muscle: the muscle parameters, with ``tendon="rigid"``.
        l_mtc: MTC length [m].
        v_mtc: MTC velocity dl_MTC/dt [m/s].
        q: activity in (0, 1].

    Returns:
        :class:`MTCForces` with arrays of the broadcast shape; ``valid`` where l_CE > 0 (and,
        with Hatze activation, below the pole ℓ_ρ l_CE,opt).

    Raises:
        ValueError: for an elastic-tendon muscle (use :func:`mtc_forces`), non-finite inputs or q
            outside (0, 1].
    """
    if muscle.tendon != "rigid":
        raise ValueError(
            f"muscle {muscle.name!r} has tendon = {muscle.tendon!r}: expected 'rigid' (mtc_forces is the elastic "
            "tendon's force law)"
        )
    l_see = muscle.l_see_loaded
    shape, (b, c, d) = _flat_states(("l_mtc", "v_mtc", "q"), (l_mtc, v_mtc, q))
    p, _, _ = K.pack(muscle, rigid=True)
    out = np.empty((7, b.shape[0]))
    branch = np.empty(b.shape[0], dtype=np.int64)
    _eval_many_rigid(b, c, d, l_see, p, out, branch)
    l_ce = b - l_see
    valid = l_ce > 0
    if muscle.activation.kind == "hatze":
        valid &= l_ce / muscle.ce.l_ce_opt < muscle.activation.l_rho
    return MTCForces(*(out[i].reshape(shape) for i in range(7)), branch=branch.astype(np.int8).reshape(shape),
                     valid=valid.reshape(shape))  # fmt: skip


def see_strain_limit(muscle: Muscle) -> float:
    """The largest SEE strain (l_SEE - l_SEE,0)/l_SEE,0 of the model's valid region:
    ΔU_SEE,nll + ΔU_SEE,l, where the linear part of the tendon law (Eq 7.6) carries
    2 ΔF_SEE,0. The thesis states the tendon by its nonlinear range ΔU_SEE,nll (up to
    ΔF_SEE,0) and the linear slope per ΔU_SEE,l; hillmj calls one ΔU_SEE,l past the toe the
    end of that statement (2 ΔF_SEE,0 = 4 F_max for the piglet soleus), far beyond any force
    of the thesis' experiments."""
    return muscle.see.delta_u_nll + muscle.see.delta_u_l


def validity(muscle: Muscle, l_ce, l_mtc) -> np.ndarray:
    """True where (l_CE, l_MTC) lies in the model's valid region: a serial element of positive
    length (l_CE < l_MTC), its strain at most :func:`see_strain_limit`, and, with Hatze
    activation, l_CE/l_CE,opt below the pole ℓ_ρ of ρ (Eq 3.4)."""
    l_ce, l_mtc = np.broadcast_arrays(np.asarray(l_ce, float), np.asarray(l_mtc, float))
    l_see = l_mtc - l_ce
    ok = (l_see > 0) & ((l_see - muscle.see.l_see0) / muscle.see.l_see0 <= see_strain_limit(muscle))
    if muscle.activation.kind == "hatze":
        ok &= l_ce / muscle.ce.l_ce_opt < muscle.activation.l_rho
    return ok


def invalid_state_reason(muscle: Muscle, l_ce: float, l_mtc: float, *, strain: bool = True) -> str | None:
    """Why the state (l_CE, l_MTC) lies outside :func:`validity`'s region, naming the quantity
    and the bound, or None if it lies inside. ``strain=False`` leaves the tendon strain out (a
    phase portrait starts trajectories far from any equilibrium on purpose)."""
    l_see = l_mtc - l_ce
    if not l_see > 0:
        return f"l_CE = {l_ce:.6g} m is not shorter than l_MTC = {l_mtc:.6g} m (the serial element would have length {l_see:.3g} m)"
    see_strain, limit = (l_see - muscle.see.l_see0) / muscle.see.l_see0, see_strain_limit(muscle)
    if strain and see_strain > limit:
        return (
            f"the SEE strain (l_SEE - l_SEE,0)/l_SEE,0 = {see_strain:.4g} at l_MTC = {l_mtc:.6g} m is past the model's "
            f"range ΔU_SEE,nll + ΔU_SEE,l = {limit:.4g} (a tendon force above 2 ΔF_SEE,0 = {2 * muscle.see.delta_f_see0:g} N)"
        )
    if muscle.activation.kind == "hatze" and not l_ce / muscle.ce.l_ce_opt < muscle.activation.l_rho:
        return (
            f"l_CE/l_CE,opt = {l_ce / muscle.ce.l_ce_opt:.4g} is at or past the pole ℓ_ρ = {muscle.activation.l_rho:g} "
            "of Hatze's length dependency ρ (Eq 3.4)"
        )
    return None


def mtc_force_gradients(muscle: Muscle, l_ce, l_mtc, v_mtc, q) -> tuple[MTCForces, np.ndarray]:
    """Force law values and analytic gradients.

    Returns:
        ``(forces, grad)`` where ``grad`` has shape ``shape + (7, 4 + 19)``: d(F_MTC, v_CE,
        F_SEE, F_PEE, F_isom, F_CE, F_SDE)/d(l_CE, l_MTC, v_MTC, q, MTC parameters in
        :data:`hillmj.params.MTC_PARAMETER_NAMES` order).
    """
    shape, (a, b, c, d) = _broadcast(muscle, l_ce, l_mtc, v_mtc, q)
    p, _, _ = K.pack(muscle)
    n = a.shape[0]
    out = np.empty((7, n))
    grad = np.empty((n, K.N_FORCE_OUT, K.N_FORCE_IN))
    branch = np.empty(n, dtype=np.int64)
    _grad_many(a, b, c, d, p, out, grad, branch)
    forces = MTCForces(*(out[i].reshape(shape) for i in range(7)), branch=branch.astype(np.int8).reshape(shape),
                       valid=validity(muscle, a, b).reshape(shape))  # fmt: skip
    return forces, grad.reshape(shape + (K.N_FORCE_OUT, K.N_FORCE_IN))
