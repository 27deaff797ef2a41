"""Vectorised evaluation of the MTC force law (thesis Eqs 7.3-7.13) on arrays of states."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import kernels as K
from .params import Muscle

__all__ = ["MTCForces", "mtc_forces", "mtc_force_gradients"]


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
    """

    F_MTC: np.ndarray
    v_CE: np.ndarray
    F_SEE: np.ndarray
    F_PEE: np.ndarray
    F_isom: np.ndarray
    F_CE: np.ndarray
    F_SDE: np.ndarray
    branch: np.ndarray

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
def _grad_many(l_ce, l_mtc, v_mtc, q, p, out, grad, branch):
    vals = np.empty(K.N_FORCE_OUT)
    g = np.empty((K.N_FORCE_OUT, K.N_FORCE_IN))
    for i in range(l_ce.shape[0]):
        branch[i] = K.force_law_gradient(l_ce[i], l_mtc[i], v_mtc[i], q[i], p, vals, g)
        out[:, i] = vals
        grad[i] = g


def _broadcast(muscle: Muscle, l_ce, l_mtc, v_mtc, q):
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (l_ce, l_mtc, v_mtc, q)))
    shape = arrs[0].shape
    flat = [np.ascontiguousarray(x.ravel()) for x in arrs]
    for name, x in zip(("l_ce", "l_mtc", "v_mtc", "q"), flat):
        bad = ~np.isfinite(x)
        if bad.any():
            raise ValueError(
                f"{name} contains a non-finite value {float(x[bad][0])!r} (at flat index {int(np.flatnonzero(bad)[0])})"
            )
    if (flat[0] <= 0).any():
        raise ValueError(f"l_ce must be positive, got {float(flat[0][flat[0] <= 0][0])!r} m")
    q_arr = flat[3]
    if ((q_arr <= 0) | (q_arr > 1)).any():
        bad = float(q_arr[(q_arr <= 0) | (q_arr > 1)][0])
        raise ValueError(f"q = {bad!r} is invalid: expected an activity in (0, 1]")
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
    return MTCForces(*(out[i].reshape(shape) for i in range(7)), branch=branch.astype(np.int8).reshape(shape))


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
    forces = MTCForces(*(out[i].reshape(shape) for i in range(7)), branch=branch.astype(np.int8).reshape(shape))
    return forces, grad.reshape(shape + (K.N_FORCE_OUT, K.N_FORCE_IN))
