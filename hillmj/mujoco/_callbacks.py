"""Compiled MuJoCo callbacks that evaluate the Hill muscles, and their process-wide registry.

MuJoCo has one ``mjcb_act_dyn``, one ``mjcb_act_gain`` and one ``mjcb_act_bias`` per process.
hillmj installs a single compiled dispatcher for each: it receives ``(m, d, id)``, looks the
model pointer ``m`` up in a registry of models with Hill muscles, and evaluates the muscle
of actuator ``id`` from that model's parameter table. Several models (and any number of
muscles per model) are therefore served at once, each with its own parameters.

Memory layout shared between Python and the compiled code (all plain numpy arrays, read and
written through raw addresses):

* **registry** ``int64[MAX_MODELS + 1, REG_COLS]``. Row 0 is a header: the ``mjData`` byte
  offsets of ``act, act_dot, ctrl, actuator_length, actuator_velocity, time`` (see
  :mod:`._layout`), the number of calls for models not registered, and the highest row in
  use. Rows 1.. hold one registered model each: its ``mjModel*`` address, ``nu``, and the
  addresses and sizes of its slot map, parameter table and status table.
* **slot map** ``int64[nu]``: muscle slot of each actuator, ``-1`` if it is not a Hill muscle.
* **parameter table** ``float64[n_muscles, N_PARAM]``: the packed kernel parameters
  (:func:`hillmj.kernels.pack`), the activation kind and the actuator's addresses in
  ``act``, ``ctrl`` and the actuator outputs.
* **status table** ``float64[n_muscles, N_STATUS]``: the first invalid state a muscle met
  (code, time and the state), and counters of evaluations, of eccentric-branch evaluations
  and of negative discriminants (v_CE := 0).

The force law itself is :func:`hillmj.kernels.force_law` and the activation dynamics are
:func:`hillmj.kernels.activation_rate`: the callbacks only move numbers between MuJoCo and
the core kernels. The work functions are cached ``njit`` functions; only thin ``cfunc``
wrappers, which bake the registry address in as a constant, are compiled per process.

What the callbacks do (MuJoCo computes ``act_dot`` for all actuators first, then forces):

* ``act_dyn``: ``act_dot[adr] = d(activation state)/dt`` and ``act_dot[adr+1] = v_CE``
  (for ``actdim > 1`` MuJoCo expects the callback to write ``act_dot`` itself).
* ``act_gain``: 0, so MuJoCo's ``gain * act[last]`` term vanishes (``act[last]`` is l_CE).
* ``act_bias``: ``-F_MTC``: the MTC pulls, i.e. shortens its tendon.

Actuators that are not registered Hill muscles get MuJoCo's own defaults for user types
without callbacks (no activation dynamics, gain 1, bias 0).

An invalid state (non-finite numbers, l_CE <= 0 or l_CE >= l_MTC, l_CE at the pole of
Hatze's ρ, activity outside [0, 1]) is what an integration that went unstable produces. The
callbacks then freeze the muscle (``act_dot = 0``, force 0) instead of handing NaNs to
MuJoCo, which would otherwise reset the simulation, and record the first such event; the
Python side (:meth:`hillmj.mujoco.HillMuscles.check`) turns it into an exception naming
the muscle and the time.
"""

from __future__ import annotations

import contextlib
import ctypes

import llvmlite.ir as llvm_ir
import mujoco
import numpy as np
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from .. import kernels as K
from ._layout import data_offsets

__all__ = [
    "MAX_MODELS",
    "N_PARAM",
    "N_STATUS",
    "STATUS_TEXT",
    "register_model",
    "unregister_model",
    "install",
    "uninstall",
    "installed_depth",
    "unknown_model_calls",
]

MAX_MODELS = 64

# registry header (row 0)
H_OFF_ACT, H_OFF_ACT_DOT, H_OFF_CTRL, H_OFF_LEN, H_OFF_VEL, H_OFF_TIME, H_UNKNOWN, H_NROWS = range(8)
# registry rows 1..MAX_MODELS
R_MODEL, R_NU, R_SLOTMAP, R_PARAMS, R_STATUS, R_NSLOTS = range(6)
REG_COLS = 8

# parameter table columns
C_P = 0  # K.N_MTC + 1 packed MTC parameters (incl. the eccentric flag)
C_KIND = K.N_MTC + 1
C_A = C_KIND + 1  # K.N_ACT activation parameters
C_ACTADR = C_A + K.N_ACT
C_CTRLADR = C_ACTADR + 1
C_OUTADR = C_CTRLADR + 1
N_PARAM = 32

# status table columns
S_CODE, S_TIME, S_ACT, S_L_CE, S_L_MTC, S_V_MTC, S_SIGMA, S_NO_REAL_ROOT, S_ECCENTRIC, S_EVALS = range(10)
N_STATUS = 10

# status codes
ST_OK = 0
ST_NONFINITE_STATE = 1
ST_CE_LENGTH = 2
ST_HATZE_POLE = 3
ST_ACTIVATION_RANGE = 4
ST_NONFINITE_OUTPUT = 5
STATUS_TEXT = {
    ST_NONFINITE_STATE: "a muscle state or the MTC length/velocity is not finite",
    ST_CE_LENGTH: "the CE length left (0, l_MTC) (a CE longer than the whole MTC or of non-positive length)",
    ST_HATZE_POLE: "l_CE/l_CE,opt reached the pole l_rho of Hatze's length dependency rho(l_rel)",
    ST_ACTIVATION_RANGE: "the activity q left [0, 1]",
    ST_NONFINITE_OUTPUT: "the force law returned a non-finite force or CE velocity",
}
# tolerance on q > 1 before it counts as invalid (integration error of a stable run is far below)
Q_TOLERANCE = 1e-6

# ------------------------------------------------------------------------------------------
# raw memory access from compiled code


@intrinsic
def _address(typingctx, ptr):
    """The integer address of a ``void*``."""
    sig = types.int64(ptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], llvm_ir.IntType(64))

    return sig, codegen


@intrinsic
def _f64_ptr(typingctx, addr):
    """``(double*) addr``."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], llvm_ir.PointerType(llvm_ir.DoubleType()))

    return sig, codegen


@intrinsic
def _i64_ptr(typingctx, addr):
    """``(int64_t*) addr``."""
    sig = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], llvm_ir.PointerType(llvm_ir.IntType(64)))

    return sig, codegen


@njit(cache=True)
def _field_f64(d_addr, offset, n):
    """The ``mjtNum*`` array stored at byte ``offset`` of struct ``d_addr``, as ``n`` values."""
    return carray(_f64_ptr(carray(_i64_ptr(d_addr + offset), 1)[0]), n)


@njit(cache=True)
def _registry(reg_addr):
    return carray(_i64_ptr(reg_addr), (MAX_MODELS + 1, REG_COLS))


@njit(cache=True)
def _find(reg, m_addr):
    for r in range(1, reg[0, H_NROWS] + 1):
        if reg[r, R_MODEL] == m_addr:
            return r
    return -1


@njit(cache=True)
def _slot(reg, m_addr, i):
    """(registry row, muscle slot) of actuator i of model m_addr; slot -1 if not a Hill muscle."""
    r = _find(reg, m_addr)
    if r < 0:
        reg[0, H_UNKNOWN] += 1
        return r, -1
    if i < 0 or i >= reg[r, R_NU]:
        return r, -1
    return r, carray(_i64_ptr(reg[r, R_SLOTMAP]), reg[r, R_NU])[i]


# ------------------------------------------------------------------------------------------
# the muscle evaluation shared by the callbacks


@njit(cache=True, error_model="numpy")
def _state_code(state, l_ce, l_mtc, v_mtc, q, l_opt, kind, a):
    if not (np.isfinite(state) and np.isfinite(l_ce) and np.isfinite(l_mtc) and np.isfinite(v_mtc)):
        return ST_NONFINITE_STATE
    if l_ce <= 0.0 or l_ce >= l_mtc:
        return ST_CE_LENGTH
    if kind != K.ZAJAC and l_ce / l_opt >= a[K.L_RHO]:
        return ST_HATZE_POLE
    if not (q >= 0.0 and q <= 1.0 + Q_TOLERANCE) or (kind != K.ZAJAC and state < -Q_TOLERANCE):
        return ST_ACTIVATION_RANGE
    return ST_OK


@njit(cache=True, error_model="numpy")
def _record(status, s, code, time, state, l_ce, l_mtc, v_mtc, sigma):
    if status[s, S_CODE] == ST_OK:
        status[s, S_CODE] = code
        status[s, S_TIME] = time
        status[s, S_ACT] = state
        status[s, S_L_CE] = l_ce
        status[s, S_L_MTC] = l_mtc
        status[s, S_V_MTC] = v_mtc
        status[s, S_SIGMA] = sigma


@njit(cache=True, error_model="numpy")
def _evaluate(reg, r, s, d_addr, write_rates):
    """Evaluate muscle slot s of registry row r on mjData d_addr.

    Writes (activation rate, v_CE) into act_dot if ``write_rates`` and returns F_MTC; on an
    invalid state records it, writes zero rates and returns 0.
    """
    ns = reg[r, R_NSLOTS]
    params = carray(_f64_ptr(reg[r, R_PARAMS]), (ns, N_PARAM))
    status = carray(_f64_ptr(reg[r, R_STATUS]), (ns, N_STATUS))
    row = params[s]
    p = row[C_P : C_P + K.N_MTC + 1]
    kind = int(row[C_KIND])
    a = row[C_A : C_A + K.N_ACT]
    adr = int(row[C_ACTADR])
    cadr = int(row[C_CTRLADR])
    oadr = int(row[C_OUTADR])
    act = _field_f64(d_addr, reg[0, H_OFF_ACT], adr + 2)
    state = act[adr]
    l_ce = act[adr + 1]
    l_mtc = _field_f64(d_addr, reg[0, H_OFF_LEN], oadr + 1)[oadr]
    v_mtc = _field_f64(d_addr, reg[0, H_OFF_VEL], oadr + 1)[oadr]
    sigma = _field_f64(d_addr, reg[0, H_OFF_CTRL], cadr + 1)[cadr]
    # MuJoCo clamps its own copy of ctrl, not d->ctrl, which is what a callback sees
    if not np.isfinite(sigma):
        sigma = 0.0
    sigma = min(max(sigma, 0.0), 1.0)
    l_opt = p[K.L_OPT]
    q = K.activity(state, l_ce, l_opt, kind, a) if np.isfinite(state) and np.isfinite(l_ce) else np.nan
    code = _state_code(state, l_ce, l_mtc, v_mtc, q, l_opt, kind, a)
    f_mtc = 0.0
    rate = 0.0
    v_ce = 0.0
    if code == ST_OK:
        out = K.force_law(l_ce, l_mtc, v_mtc, q, p)
        f_mtc = out[0]
        v_ce = out[1]
        rate = K.activation_rate(state, sigma, l_ce, l_opt, kind, a)
        if not (np.isfinite(f_mtc) and np.isfinite(v_ce) and np.isfinite(rate)):
            code = ST_NONFINITE_OUTPUT
            f_mtc = rate = v_ce = 0.0
        elif write_rates:
            status[s, S_EVALS] += 1.0
            if out[7] == K.BRANCH_NO_REAL_ROOT:
                status[s, S_NO_REAL_ROOT] += 1.0
            elif out[7] == K.BRANCH_ECCENTRIC:
                status[s, S_ECCENTRIC] += 1.0
    if code != ST_OK:
        time = carray(_f64_ptr(d_addr + reg[0, H_OFF_TIME]), 1)[0]
        _record(status, s, code, time, state, l_ce, l_mtc, v_mtc, sigma)
    if write_rates:
        act_dot = _field_f64(d_addr, reg[0, H_OFF_ACT_DOT], adr + 2)
        act_dot[adr] = rate
        act_dot[adr + 1] = v_ce
    return f_mtc


@njit(cache=True, error_model="numpy")
def act_dyn_impl(m_addr, d_addr, i, reg_addr):
    reg = _registry(reg_addr)
    r, s = _slot(reg, m_addr, i)
    if s < 0:
        return 0.0
    _evaluate(reg, r, s, d_addr, True)
    return 0.0


@njit(cache=True, error_model="numpy")
def act_gain_impl(m_addr, d_addr, i, reg_addr):
    reg = _registry(reg_addr)
    r, s = _slot(reg, m_addr, i)
    return 1.0 if s < 0 else 0.0


@njit(cache=True, error_model="numpy")
def act_bias_impl(m_addr, d_addr, i, reg_addr):
    reg = _registry(reg_addr)
    r, s = _slot(reg, m_addr, i)
    if s < 0:
        return 0.0
    return -_evaluate(reg, r, s, d_addr, False)


# ------------------------------------------------------------------------------------------
# the registry (Python side)

_REGISTRY = np.zeros((MAX_MODELS + 1, REG_COLS), dtype=np.int64)
_KEEP_ALIVE: dict[int, tuple] = {}  # row -> arrays the row points to
_CFUNCS: dict[str, object] = {}
_INSTALL = {"depth": 0, "previous": None}
_SETTERS = (
    ("dyn", mujoco.set_mjcb_act_dyn, mujoco.get_mjcb_act_dyn),
    ("gain", mujoco.set_mjcb_act_gain, mujoco.get_mjcb_act_gain),
    ("bias", mujoco.set_mjcb_act_bias, mujoco.get_mjcb_act_bias),
)


def _init_header() -> None:
    if _REGISTRY[0, H_OFF_ACT] == 0:
        off = data_offsets()
        _REGISTRY[0, H_OFF_ACT : H_OFF_TIME + 1] = off.as_tuple()


def register_model(model_address: int, slot_map: np.ndarray, params: np.ndarray, status: np.ndarray) -> int:
    """Add a model's tables to the registry; returns its row (pass it to :func:`unregister_model`).

    The arrays must stay alive and at the same address while registered (the registry keeps a
    reference). A model may be registered once.
    """
    _init_header()
    if not (slot_map.dtype == np.int64 and slot_map.flags.c_contiguous):
        raise ValueError("slot_map must be a C-contiguous int64 array")
    for name, arr, width in (("params", params, N_PARAM), ("status", status, N_STATUS)):
        if not (arr.dtype == np.float64 and arr.flags.c_contiguous and arr.ndim == 2 and arr.shape[1] == width):
            raise ValueError(f"{name} must be a C-contiguous float64 array with {width} columns")
    if params.shape[0] != status.shape[0]:
        raise ValueError("params and status must have one row per muscle")
    if np.any(_REGISTRY[1:, R_MODEL] == model_address):
        raise ValueError(
            "this MjModel already has registered Hill muscles (one HillMuscles per model may be active at a time)"
        )
    free = np.flatnonzero(_REGISTRY[1:, R_MODEL] == 0)
    if free.size == 0:
        raise RuntimeError(f"more than {MAX_MODELS} models with Hill muscles are registered at once")
    row = int(free[0]) + 1
    _KEEP_ALIVE[row] = (slot_map, params, status)
    _REGISTRY[row, R_NU] = slot_map.shape[0]
    _REGISTRY[row, R_SLOTMAP] = slot_map.ctypes.data
    _REGISTRY[row, R_PARAMS] = params.ctypes.data
    _REGISTRY[row, R_STATUS] = status.ctypes.data
    _REGISTRY[row, R_NSLOTS] = params.shape[0]
    # the model address last: a callback running now sees either no row or a complete one
    _REGISTRY[row, R_MODEL] = model_address
    _REGISTRY[0, H_NROWS] = max(int(_REGISTRY[0, H_NROWS]), row)
    return row


def unregister_model(row: int) -> None:
    """Remove a registry row added by :func:`register_model`."""
    _REGISTRY[row, R_MODEL] = 0
    _REGISTRY[row, 1:] = 0
    _KEEP_ALIVE.pop(row, None)
    used = np.flatnonzero(_REGISTRY[1:, R_MODEL] != 0)
    _REGISTRY[0, H_NROWS] = int(used[-1]) + 1 if used.size else 0


@contextlib.contextmanager
def compiling():
    """Do not count the callbacks' calls for an unregistered model inside this block.

    Compiling a model (``MjSpec.compile``) evaluates its actuators before the model can be
    registered; when another model's callbacks are installed those calls are expected, not a
    sign of a copied model.
    """
    before = int(_REGISTRY[0, H_UNKNOWN])
    try:
        yield
    finally:
        _REGISTRY[0, H_UNKNOWN] = before


def unknown_model_calls() -> int:
    """How often the callbacks were called for a model without registered Hill muscles."""
    return int(_REGISTRY[0, H_UNKNOWN])


def _compiled():
    """The three ``cfunc`` dispatchers (compiled on first use in this process)."""
    if not _CFUNCS:
        _init_header()
        reg_addr = int(_REGISTRY.ctypes.data)
        sig = types.float64(types.voidptr, types.voidptr, types.int32)

        @cfunc(sig)
        def act_dyn(m, d, i):
            return act_dyn_impl(_address(m), _address(d), i, reg_addr)

        @cfunc(sig)
        def act_gain(m, d, i):
            return act_gain_impl(_address(m), _address(d), i, reg_addr)

        @cfunc(sig)
        def act_bias(m, d, i):
            return act_bias_impl(_address(m), _address(d), i, reg_addr)

        _CFUNCS.update(dyn=act_dyn, gain=act_gain, bias=act_bias)
        # the ctypes objects MuJoCo's setters accept; keep them to compare on restore
        _CFUNCS.update({f"{k}_ctypes": v.ctypes for k, v in list(_CFUNCS.items())})
    return _CFUNCS


def _is_ours(obj, key: str) -> bool:
    ours = _CFUNCS.get(f"{key}_ctypes")
    if ours is None or obj is None:
        return False
    return ctypes.cast(obj, ctypes.c_void_p).value == ctypes.cast(ours, ctypes.c_void_p).value


def install() -> None:
    """Install the dispatchers (nested calls are counted; the outermost remembers what was there)."""
    funcs = _compiled()
    if _INSTALL["depth"] == 0:
        _INSTALL["previous"] = tuple(getter() for _, _, getter in _SETTERS)
        try:
            for key, setter, _ in _SETTERS:
                setter(funcs[f"{key}_ctypes"])
        except BaseException:
            for (_, setter, _), prev in zip(_SETTERS, _INSTALL["previous"]):
                setter(prev)
            raise
    _INSTALL["depth"] += 1


def uninstall() -> None:
    """Undo one :func:`install`; the outermost restores the callbacks found when it installed."""
    if _INSTALL["depth"] <= 0:
        raise RuntimeError("hillmj's MuJoCo callbacks are not installed")
    _INSTALL["depth"] -= 1
    if _INSTALL["depth"] == 0:
        previous = _INSTALL["previous"]
        _INSTALL["previous"] = None
        for (_, setter, _), prev in zip(_SETTERS, previous):
            setter(prev)


def installed_depth() -> int:
    """How many :func:`install` calls are active (0: hillmj's callbacks are not installed)."""
    return int(_INSTALL["depth"])


def callbacks_are_ours() -> bool:
    """Whether all three MuJoCo actuator callbacks are currently hillmj's dispatchers."""
    return all(_is_ours(getter(), key) for key, _, getter in _SETTERS)
