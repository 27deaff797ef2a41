"""Many worlds of one MuJoCo model in MuJoCo Warp, its Hill muscles computed by :mod:`hillmj.warp.kernels`.

mujoco_warp refuses actuator plugins, so :class:`Batch` hands it a copy of the model in which each
``hillmj.muscle`` actuator is a plain ``dyntype="user"`` actuator on the same tendon, with the same
states (``act``) and gain. After mujoco_warp's actuator kernel, a callback (``m.callback.act_dyn``)
runs the muscle kernel, which writes the force, the rates and a rigid tendon's damping state as the
plugin would; mujoco_warp's step then integrates qvel and qpos (Euler or implicitfast, the rigid
tendon's damping read through the gain as in C MuJoCo) and leaves ``dyntype="user"`` states alone,
so :func:`hillmj.warp.kernels.integrate` takes the Euler step of (activation, l_CE) that C MuJoCo
takes for them.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np
import warp as wp

from ..mujoco import plugin as P
from ..mujoco.actuator import HillMuscles
from . import kernels as K

__all__ = ["Batch", "muscle_tables", "STATUS_TEXT"]

# what Batch.status holds (the plugin's status codes)
STATUS_TEXT = P.STATUS_TEXT

_SUPPORTED_INTEGRATORS = (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)


def _power_kind(e: float) -> int:
    """How the kernels compute x^e (hill_model.h hm_power_kind)."""
    if e == 3.0:
        return K.POW_3
    if e == 4.0:
        return K.POW_4
    if abs(e - 2.5) <= 1e-14:
        return K.POW_2_5
    if e == 2.0:
        return K.POW_2
    if abs(e - 1.5) <= 1e-14:
        return K.POW_1_5
    if abs(e - 4.0 / 3.0) <= 1e-14:
        return K.POW_4_3
    return K.POW_GENERAL


def muscle_tables(model: mujoco.MjModel, hill: HillMuscles) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' per-muscle rows: ``prm`` (n, :data:`~hillmj.warp.kernels.N_PRM`) float64, the
    parameter table with the plugin's derived quantities and the control range; ``ids`` (n,
    :data:`~hillmj.warp.kernels.N_IDS`) int32."""
    table, kinds = hill.parameter_table()
    n = len(hill.names)
    prm = np.zeros((n, K.N_PRM))
    ids = np.zeros((n, K.N_IDS), dtype=np.int32)
    prm[:, : K.N_TABLE] = table
    for k, name in enumerate(hill.names):
        p, row, i = table[k], prm[k], int(hill.actuator_ids[k])
        l_opt, q0 = p[K.L_OPT], p[K.Q0]
        row[K.D_L_PEE0] = p[K.L_PEE0_REL] * l_opt
        row[K.D_PEE_SPAN] = l_opt * (1.0 + p[K.DW_DES] - p[K.L_PEE0_REL])
        row[K.D_L_NLL] = (1.0 + p[K.DU_NLL]) * p[K.L_SEE0]
        row[K.D_SEE_TOE] = p[K.DU_NLL] * p[K.L_SEE0]
        row[K.D_NU_SEE] = p[K.DU_NLL] / p[K.DU_L]
        row[K.D_SEE_LIN] = p[K.DU_L] * p[K.L_SEE0]
        row[K.D_D_SE_MAX] = p[K.D_SE] * p[K.F_MAX] * p[K.A_REL0] / (l_opt * p[K.B_REL0])
        row[K.D_F_PEE_MAX] = p[K.F_MAX] * p[K.F_PEE]
        row[K.D_A_REL_4] = p[K.A_REL0] * 0.25
        row[K.D_ONE_R_SE] = 1.0 - p[K.R_SE]
        row[K.D_L_SEE_RIGID] = hill.muscle(name).l_see_loaded
        row[K.D_ONE_Q0] = 1.0 - q0
        kind = int(kinds[k])
        if kind == K.ZAJAC:
            row[K.D_ZAJAC_DEN] = p[K.TAU] * (1.0 - q0)
        else:
            nu = p[K.NU_HATZE]
            row[K.D_M_Q0] = p[K.M_HATZE] / (1.0 - q0)
            row[K.D_W_EXP] = 1.0 + 1.0 / nu
            row[K.D_U_MAX] = (1.0 - q0) ** (1.0 / nu)
            ids[k, K.I_POW_NU] = _power_kind(nu)
            ids[k, K.I_POW_W] = _power_kind(row[K.D_W_EXP])
        row[K.CTRL_LO], row[K.CTRL_HI] = model.actuator_ctrlrange[i]
        ids[k, K.I_KIND] = kind
        ids[k, K.I_RIGID] = hill.muscle(name).tendon == "rigid"
        ids[k, K.I_ECC] = p[K.ECC_FLAG] > 0.5
        ids[k, K.I_POW_DES] = _power_kind(p[K.NU_DES])
        ids[k, K.I_POW_ASC] = _power_kind(p[K.NU_ASC])
        ids[k, K.I_POW_PEE] = _power_kind(p[K.NU_PEE])
        ids[k, K.I_POW_SEE] = _power_kind(row[K.D_NU_SEE])
        ids[k, K.I_ACTUATOR] = i
        ids[k, K.I_ACT_ADR] = model.actuator_actadr[i]
        ids[k, K.I_ACT_NUM] = model.actuator_actnum[i]
        ids[k, K.I_CTRL_ADR] = model.actuator_ctrladr[i]
        ids[k, K.I_CTRL_LIMITED] = model.actuator_ctrllimited[i]
        group = int(model.actuator_group[i])
        ids[k, K.I_DISABLED] = 0 <= group <= 30 and bool(model.opt.disableactuator & (1 << group))
    return prm, ids


def _actuator_name(model: mujoco.MjModel, i: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
    return f"'{name}'" if name else str(i)


def _hill_actuators(model: mujoco.MjModel) -> HillMuscles | None:
    """The model's Hill muscles (None if it has none); an error naming any actuator the port cannot run."""
    slot = P.plugin_slot()
    for i in range(model.nu):
        inst = int(model.actuator_plugin[i])
        if inst >= 0 and int(model.plugin[inst]) != slot:
            raise ValueError(
                f"actuator {_actuator_name(model, i)} is an actuator plugin other than {P.PLUGIN_NAME} (plugin slot "
                f"{int(model.plugin[inst])}): hillmj.warp runs {P.PLUGIN_NAME} actuators and the actuators mujoco_warp "
                "supports natively, expected one of those"
            )
    if not any(int(model.actuator_plugin[i]) >= 0 for i in range(model.nu)):
        return None
    hill = HillMuscles(model)
    for i in hill.actuator_ids.tolist():
        if model.actuator_delay[i] > 0:
            raise ValueError(
                f"Hill actuator {_actuator_name(model, i)} has delay={model.actuator_delay[i]}: hillmj.warp reads "
                "the current ctrl, expected delay 0"
            )
    if model.opt.integrator not in _SUPPORTED_INTEGRATORS:
        raise ValueError(
            f"the model's integrator is {mujoco.mjtIntegrator(model.opt.integrator).name}: hillmj.warp integrates "
            "the Hill muscles' states as C MuJoCo's Euler and implicitfast integrators do (one rate evaluation "
            "per step), expected mjINT_EULER or mjINT_IMPLICITFAST"
        )
    return hill


def _engine_model(model: mujoco.MjModel, hill: HillMuscles | None):
    """mujoco_warp's model of `model`, each Hill actuator a plain dyntype="user" actuator."""
    import mujoco_warp as mjw
    from mujoco_warp._src import types as mjw_types

    if hill is None:
        return mjw.put_model(model)
    engine = copy.copy(model)
    engine.actuator_plugin[hill.actuator_ids] = -1
    # put_model sizes its plugin arrays by nplugin but fills them with the geom plugins only, so a
    # model whose (now unused) plugin instances are not geom plugins fails there: its Model is built
    # with nplugin = the geom plugins it keeps
    kept = int(np.count_nonzero(model.geom_plugin >= 0))
    real = mjw_types.Model

    @dataclasses.dataclass
    class _GeomPluginsOnly(real):
        def __post_init__(self):
            self.nplugin = kept

    mjw_types.Model = _GeomPluginsOnly
    try:
        return mjw.put_model(engine)
    finally:
        mjw_types.Model = real


class Batch:
    """``nworld`` copies of a MuJoCo model stepped together by MuJoCo Warp, Hill muscles included.

    Hill muscles (``hillmj.muscle`` actuators) run in :mod:`hillmj.warp.kernels`; every other
    actuator (native MuJoCo muscles among them) runs as mujoco_warp runs it, so one engine compares
    both. Each world starts as ``mj_resetData`` leaves a model (``qpos0``, zero velocities, states
    and controls) and its Hill muscles take the plugin's rest start at the first step.

    The state arrays are ``(nworld, n)`` numpy arrays in the engine's float32. Reading a property
    returns a **copy** (on every device: a CPU device array would otherwise be a view that the next
    step overwrites); assigning one (``batch.ctrl = u``, also to a single row's shape, broadcast)
    copies into the engine.

    Args:
        model: a compiled model; Hill actuators need delay 0 and the Euler or implicitfast
            integrator (what the plugin's states are integrated with here).
        nworld: the number of worlds, >= 1.
        device: a Warp device (``"cpu"``, ``"cuda"``, ``"cuda:0"``), default Warp's default device.

    Attributes:
        hill: the model's :class:`~hillmj.mujoco.HillMuscles` (None without Hill muscles); the
            muscles' order is ``hill.names``.
        status: ``(nworld, n_muscles)`` int32, per world and Hill muscle the plugin's code of the
            first invalid state met since the last reset (0: none; :data:`STATUS_TEXT` says what
            the others mean). A muscle in an invalid state is frozen (zero rates and force), as
            the plugin freezes it; updated by :meth:`step`, :meth:`forward` and :meth:`reset`.

    Raises:
        ValueError: for a model this port cannot run (naming the actuator or option and why), or a
            bad ``nworld``.
    """

    def __init__(self, model: mujoco.MjModel, nworld: int, device: str | None = None):
        if isinstance(nworld, bool) or not isinstance(nworld, (int, np.integer)) or nworld < 1:
            raise ValueError(f"nworld = {nworld!r} is invalid: expected an integer >= 1")
        import mujoco_warp as mjw

        self._mjw = mjw
        self.model = model
        self.nworld = int(nworld)
        self.device = wp.get_device(device)
        self.hill = _hill_actuators(model)
        with wp.ScopedDevice(self.device):
            self._m = _engine_model(model, self.hill)
            self._d = mjw.make_data(model, nworld=self.nworld)
            n = 0 if self.hill is None else len(self.hill.names)
            self.status = np.zeros((self.nworld, n), dtype=np.int32)
            self._status = wp.zeros((self.nworld, n), dtype=int)
            if self.hill is not None:
                prm, ids = muscle_tables(model, self.hill)
                self._prm = wp.array(prm, dtype=wp.float64)
                self._ids = wp.array(ids, dtype=int)
                self._m.callback.act_dyn = self._actuate
        self._timestep = float(model.opt.timestep)
        self._clamp_ctrl = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        self._graph = None

    # -- the muscles, at mujoco_warp's actuation stage and after its step --------------------

    def _actuate(self, m, d) -> None:
        wp.launch(
            K.evaluate,
            dim=(d.nworld, self._prm.shape[0]),
            inputs=[
                self._prm,
                self._ids,
                self._timestep,
                self._clamp_ctrl,
                d.ctrl,
                d.actuator_length,
                d.actuator_velocity,
                d.act,
                d.act_dot,
                d.actuator_force,
                self._status,
            ],
        )

    def _step_once(self) -> None:
        self._mjw.step(self._m, self._d)
        if self.hill is not None:
            wp.launch(
                K.integrate,
                dim=(self._d.nworld, self._prm.shape[0]),
                inputs=[self._ids, self._timestep, self._d.act_dot, self._d.act],
            )

    def step(self, nstep: int = 1) -> None:
        """Advance every world by ``nstep`` steps of ``model.opt.timestep``. On a CUDA device the
        step is captured once as a CUDA graph and replayed."""
        if isinstance(nstep, bool) or not isinstance(nstep, (int, np.integer)) or nstep < 0:
            raise ValueError(f"nstep = {nstep!r} is invalid: expected an integer >= 0")
        with wp.ScopedDevice(self.device):
            if nstep and self.device.is_cuda and self._graph is None:
                self._step_once()  # loads the kernels outside the capture
                nstep -= 1
                with wp.ScopedCapture() as capture:
                    self._step_once()
                self._graph = capture.graph
            for _ in range(nstep):
                if self._graph is not None:
                    wp.capture_launch(self._graph)
                else:
                    self._step_once()
        self.status = self._status.numpy().copy()

    def forward(self) -> None:
        """The forces and accelerations at the current state without stepping (``mj_forward``): a
        Hill muscle reset since its last step takes its rest start here, so that its activation,
        l_CE and force can be read before the first step."""
        with wp.ScopedDevice(self.device):
            self._mjw.forward(self._m, self._d)
        self.status = self._status.numpy().copy()

    def reset(self, worlds: Sequence[int] | np.ndarray | None = None) -> None:
        """Reset worlds (all, default) as ``mj_resetData`` does: qpos0, zero velocities, activations
        and controls, time 0; their Hill muscles take the rest start at the next step and their
        status is cleared."""
        mask = np.zeros(self.nworld, dtype=bool)
        if worlds is None:
            mask[:] = True
        else:
            idx = np.asarray(worlds).reshape(-1)
            if idx.size == 0:
                idx = idx.astype(np.int64)  # np.asarray([]) is float
            if idx.dtype == bool:
                if idx.shape != (self.nworld,):
                    raise ValueError(f"worlds is a mask of shape {idx.shape}: expected ({self.nworld},)")
                mask = idx.copy()
            else:
                if not np.issubdtype(idx.dtype, np.integer) or idx.size and (idx.min() < 0 or idx.max() >= self.nworld):
                    raise ValueError(f"worlds = {worlds!r} is invalid: expected world indices in [0, {self.nworld})")
                mask[idx] = True
        with wp.ScopedDevice(self.device):
            self._mjw.reset_data(self._m, self._d, reset=wp.array(mask, dtype=bool))
            status = self._status.numpy()
            status[mask] = K.ST_OK
            self._status.assign(status)
        self.status = self._status.numpy().copy()

    # -- state ---------------------------------------------------------------------------------

    def _get(self, name: str) -> np.ndarray:
        return getattr(self._d, name).numpy().copy()

    def _set(self, name: str, value) -> None:
        arr = getattr(self._d, name)
        v = np.asarray(value, dtype=np.float32)
        try:
            v = np.broadcast_to(v, arr.shape)
        except ValueError:
            raise ValueError(
                f"{name} of shape {np.shape(value)} is invalid: expected {tuple(arr.shape)} (nworld, n) or ({arr.shape[1]},)"
            ) from None
        arr.assign(np.ascontiguousarray(v))

    ctrl = property(lambda self: self._get("ctrl"), lambda self, v: self._set("ctrl", v), doc="(nworld, nu) controls")
    qpos = property(
        lambda self: self._get("qpos"), lambda self, v: self._set("qpos", v), doc="(nworld, nq) joint positions"
    )
    qvel = property(
        lambda self: self._get("qvel"), lambda self, v: self._set("qvel", v), doc="(nworld, nv) joint velocities"
    )
    act = property(
        lambda self: self._get("act"),
        lambda self, v: self._set("act", v),
        doc="(nworld, na) actuator states; a Hill muscle's act[adr] (activation), act[adr+1] (l_CE [m]) and, rigid, act[adr+2]",
    )

    @property
    def actuator_force(self) -> np.ndarray:
        """(nworld, nu) actuator forces of the last step's evaluation [N]; a Hill muscle's is -F_MTC."""
        return self._get("actuator_force")

    @property
    def actuator_length(self) -> np.ndarray:
        """(nworld, nu) actuator lengths of the last evaluation [m]; a Hill muscle's is l_MTC."""
        return self._get("actuator_length")

    @property
    def actuator_velocity(self) -> np.ndarray:
        """(nworld, nu) actuator velocities of the last evaluation [m/s]; a Hill muscle's is v_MTC."""
        return self._get("actuator_velocity")

    @property
    def time(self) -> np.ndarray:
        """(nworld,) simulated time [s]."""
        return self._get("time")
