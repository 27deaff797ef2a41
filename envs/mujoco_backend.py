"""The MuJoCo rigs as an environment backend.

The environment's protocol is run on the rig :func:`hillmj.mujoco.default_rig_for` picks
(clamped isometric, servo lever, pulley and mass) through the rig's task, which sets the
apparatus up exactly as :func:`hillmj.mujoco.run` does; the agent's σ replaces the protocol's
stimulation. Each control interval is ``frame_skip`` MuJoCo steps.

Default timesteps trade accuracy for throughput. Measured against the reference backend
under random stimulation (a new σ every 10 ms): RK4 at 2.5 ms for the isometric and concentric
tasks, RMS output error 0.05 % F_max and 0.05 % of 0.1 l_MTC,ref (1 ms: 0.007 %, 0.012 %);
RK4 at 0.2 ms for quick release (0.06 % on the thesis protocols; at 1 ms the stiff rope costs
1.4 %); the lever's own implicitfast at 0.1 ms (its servo is stiff). Pass ``mujoco_timestep``
to choose another.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from hillmj import kernels as K
from hillmj.mujoco import apparatus_for, default_rig_for, make_rig, task_for
from hillmj.mujoco.experiments import ConcentricTask, IsometricTask
from hillmj.mujoco.video import activation_rgba, default_camera, offscreen_renderer
from hillmj.stimulation import Stimulation

from .backends import Backend

__all__ = ["MujocoBackend", "DEFAULT_TIMESTEPS"]

DEFAULT_TIMESTEPS = {
    "isometric": (2.5e-3, "rk4"),
    "concentric": (2.5e-3, "rk4"),
    "quick_release": (2e-4, "rk4"),
    "isotonic": (None, None),
}
"""(timestep [s], integrator) per protocol mode; None keeps the rig's MJCF setting."""

RIG_SETTINGS = ("ideal", "realistic")


class MujocoBackend(Backend):
    """Run an environment's protocol on its MuJoCo rig, one control interval at a time."""

    def __init__(
        self,
        env,
        rig: str = "ideal",
        frame_skip: int | None = None,
        timestep: float | None = None,
        render_size=(480, 640),
    ):
        if rig not in RIG_SETTINGS:
            raise ValueError(
                f"rig = {rig!r} is invalid: expected one of {', '.join(RIG_SETTINGS)} (the apparatus setting)"
            )
        self._args = (rig, frame_skip, timestep, render_size)
        self.muscle = env.muscle
        # the agent provides σ; the rig's start is the passive equilibrium like the reference backend
        self.protocol = dataclasses.replace(env.protocol, stimulation=Stimulation.constant(0.0))
        self.control_dt = env.control_dt
        self.t_steps = env.times
        rig_name = default_rig_for(self.protocol)
        default_h, default_integrator = DEFAULT_TIMESTEPS.get(self.protocol.mode, (None, None))
        h = timestep if timestep is not None else default_h
        self.rig = make_rig(
            rig_name,
            self.muscle,
            apparatus_for(rig_name, rig),
            timestep=h,
            integrator=default_integrator if timestep is None else None,
        )
        self.h = self.rig.timestep
        n = self.control_dt / self.h if frame_skip is None else frame_skip
        if frame_skip is None and abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"control_dt = {self.control_dt!r} is not a multiple of the MuJoCo timestep {self.h:g} s; pass frame_skip"
            )
        self.frame_skip = int(round(n))
        if self.frame_skip < 1:
            raise ValueError(
                f"frame_skip = {frame_skip!r} is invalid: expected at least one MuJoCo step per control interval"
            )
        if frame_skip is not None and abs(self.frame_skip * self.h - self.control_dt) > 1e-9:
            raise ValueError(
                f"frame_skip = {frame_skip} with timestep {self.h:g} s gives {self.frame_skip * self.h:g} s, not control_dt = {self.control_dt:g} s"
            )
        hill = self.rig.hill
        self._ctrl = int(hill.ctrl_adr[0])
        self._act = int(hill.act_adr[0])
        self._tendon = int(hill.tendon_ids[0])
        self._p, self._kind, self._a = K.pack(self.rig.muscle())
        self._render_size = render_size
        self._renderer = None
        self._camera = None
        self.task = None
        self._n = 0

    # -- lifecycle -------------------------------------------------------------------------------

    def reset(self) -> None:
        rig = self.rig
        t0 = float(self.t_steps[0])
        n_total = int(round((self.t_steps[-1] - t0) / self.h)) + 1
        self.task = task_for(rig, self.protocol)
        self.task.schedule(t0 + self.h * np.arange(n_total + 1))
        rig.reset()
        rig.data.time = t0
        self.task.setup()
        rig.data.time = t0
        rig.forward()
        self._n = 0
        self.time = t0
        # tasks whose control is the stimulation alone can hand MuJoCo a whole interval
        self._batch = isinstance(self.task, (IsometricTask, ConcentricTask))

    def step(self, sigma: np.ndarray, t_next: float) -> None:
        rig, task = self.rig, self.task
        m, d = rig.model, rig.data
        s = float(sigma[0])
        if self._batch:
            task.control(self._n, self.time)
            d.ctrl[self._ctrl] = s
            mujoco.mj_step(m, d, self.frame_skip)
            self._n += self.frame_skip
        else:
            for _ in range(self.frame_skip):
                task.control(self._n, float(self.t_steps[0]) + self._n * self.h)
                d.ctrl[self._ctrl] = s
                mujoco.mj_step(m, d)
                self._n += 1
        self.time = float(self.t_steps[0]) + self._n * self.h
        rig.forward()
        rig.check(f" (MuJoCo timestep {self.h:g} s; pass a smaller mujoco_timestep)")

    def measure(self) -> dict[str, float]:
        # scalar kernel calls: the vectorised read-out would cost more than the physics
        d = self.rig.data
        state, l_ce = float(d.act[self._act]), float(d.act[self._act + 1])
        l_mtc, v_mtc = float(d.ten_length[self._tendon]), float(d.ten_velocity[self._tendon])
        q = K.activity(state, l_ce, self._p[K.L_OPT], self._kind, self._a)
        f = K.force_law(l_ce, l_mtc, v_mtc, q, self._p)[0]
        return {"F_MTC": f, "l_MTC": l_mtc, "v_MTC": v_mtc, "q": q, "l_CE": l_ce}

    def render(self) -> np.ndarray:
        m = self.rig.model
        if self._renderer is None:
            h, w = self._render_size
            self._renderer = offscreen_renderer(m, h, w)
            self._camera = default_camera(self.rig, w / h)
        for name, tid in zip(self.rig.muscle_names, self.rig.hill.tendon_ids):
            m.tendon_rgba[int(tid)] = activation_rgba(self.rig.activation(name))
        self._renderer.update_scene(self.rig.data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling: rebuild the rig, restore the physics state -------------------------------------

    def __getstate__(self) -> dict[str, Any]:
        d = self.rig.data
        physics = None
        if self.task is not None:
            physics = {k: getattr(d, k).copy() for k in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "eq_active")}
            physics["time"] = float(d.time)
        return {"args": self._args, "muscle": self.muscle, "protocol": self.protocol, "control_dt": self.control_dt,
                "t_steps": self.t_steps, "n": self._n, "physics": physics,
                "body_pos": self.rig.model.body_pos.copy()}  # fmt: skip

    def __setstate__(self, state: dict[str, Any]) -> None:
        rig, frame_skip, timestep, render_size = state["args"]
        shim = type("_Env", (), {"muscle": state["muscle"], "protocol": state["protocol"], "control_dt": state["control_dt"],
                                  "times": state["t_steps"]})  # fmt: skip
        self.__init__(shim, rig=rig, frame_skip=frame_skip, timestep=timestep, render_size=render_size)
        if state["physics"] is not None:
            self.reset()
            self.rig.model.body_pos[:] = state["body_pos"]
            d = self.rig.data
            for k, v in state["physics"].items():
                if k == "time":
                    d.time = v
                else:
                    getattr(d, k)[:] = v
            self._n = state["n"]
            self.time = float(self.t_steps[0]) + self._n * self.h
            self.rig.forward()


class AntagonistBackend(Backend):
    """Flexor and extensor of the antagonist rig; the agent sets both stimulations.

    The episode starts at the co-contraction protocol's resting tone (both σ = ``tone``) in
    the equilibrium angle that tone holds against gravity (about -0.21 rad for σ = 0.04).
    """

    n_muscles = 2

    def __init__(self, env, rig: str = "ideal", frame_skip: int | None = None, timestep: float | None = None,
                 render_size=(480, 640)):  # fmt: skip
        from hillmj.mujoco import AntagonistRig, CoContraction

        if rig not in RIG_SETTINGS:
            raise ValueError(
                f"rig = {rig!r} is invalid: expected one of {', '.join(RIG_SETTINGS)} (the apparatus setting)"
            )
        self._args = (rig, frame_skip, timestep, render_size)
        self.env_times = env.times
        self.control_dt = env.control_dt
        self.tone = env.tone
        # the rig's own muscles unless the caller chose one (HillAntagonistEnv.muscle_chosen); the
        # target rig is built alike: a Muscle read back from the plugin is not its whole config
        self._muscle_argument = env.muscle if env.muscle_chosen else None
        self.rig = AntagonistRig(
            self._muscle_argument, apparatus_for("antagonist", rig), timestep=1e-3 if timestep is None else timestep
        )
        env.muscle = self.rig.muscle()
        self.h = self.rig.timestep
        n = self.control_dt / self.h if frame_skip is None else frame_skip
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ValueError(
                f"control_dt = {self.control_dt!r} is not a positive multiple of the MuJoCo timestep {self.h:g} s"
            )
        self.frame_skip = int(round(n))
        t_span = (float(env.times[0]), float(env.times[-1]))
        rest = Stimulation.constant(self.tone)
        self.protocol = CoContraction(stimulations=tuple((n, rest) for n in self.rig.muscle_names), t_span=t_span)
        hill = self.rig.hill
        self._ctrl = [int(hill.ctrl_adr[hill.index(n)]) for n in self.rig.muscle_names]
        self._render_size = render_size
        self._renderer = None
        self._camera = None
        self._target_rig = None
        self._n = 0

    close = MujocoBackend.close

    def reset(self) -> None:
        self._start(self.rig)
        self._n = 0
        self.time = float(self.env_times[0])

    def _start(self, rig) -> None:
        t0 = float(self.env_times[0])
        task = task_for(rig, self.protocol)
        rig.reset()
        rig.data.time = t0
        task.setup()
        rig.data.time = t0
        rig.forward()

    def _advance(self, rig, sigma) -> None:
        d = rig.data
        for adr, s in zip(self._ctrl, sigma):
            d.ctrl[adr] = float(s)
        mujoco.mj_step(rig.model, d, self.frame_skip)
        rig.forward()
        rig.check(f" (MuJoCo timestep {self.h:g} s; pass a smaller mujoco_timestep)")

    def step(self, sigma: np.ndarray, t_next: float) -> None:
        self._advance(self.rig, sigma)
        self._n += self.frame_skip
        self.time = float(self.env_times[0]) + self._n * self.h

    def measure(self) -> dict[str, float]:
        rig = self.rig
        out = {"angle": rig.elbow_angle(), "angular_velocity": float(rig.data.qvel[rig.elbow_dof])}
        for i, name in enumerate(rig.muscle_names):
            out[f"F_MTC_{i}"] = rig.mtc_force(name)
        return out

    render = MujocoBackend.render

    def trajectory(self, stimulations, times: np.ndarray) -> np.ndarray:
        """Elbow angle at ``times`` under per-muscle stimulations (for generated targets), made
        the way an episode runs: from the same start, each σ(t_k) held over its control
        interval, so that replaying the target's stimulation reproduces the target exactly."""
        # a second instance of the rig, so the episode's state is untouched
        if self._target_rig is None:
            from hillmj.mujoco import AntagonistRig

            self._target_rig = AntagonistRig(self._muscle_argument, self.rig.apparatus, timestep=self.h)
        rig = self._target_rig
        self._start(rig)
        angles = [rig.elbow_angle()]
        for t in times[:-1]:
            self._advance(rig, [float(stim(t)) for stim in stimulations])
            angles.append(rig.elbow_angle())
        return np.asarray(angles, float)

    def __getstate__(self):
        d = self.rig.data
        return {"args": self._args, "env": (self.env_times, self.control_dt, self.tone, self._muscle_argument), "n": self._n,
                "physics": {k: getattr(d, k).copy() for k in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart")},
                "time": float(d.time)}  # fmt: skip

    def __setstate__(self, state):
        times, dt, tone, muscle = state["env"]
        shim = type("_Env", (), {"times": times, "control_dt": dt, "tone": tone, "muscle": muscle,
                                 "muscle_chosen": muscle is not None})  # fmt: skip
        rig, frame_skip, timestep, render_size = state["args"]
        self.__init__(shim, rig=rig, frame_skip=frame_skip, timestep=timestep, render_size=render_size)
        self.reset()
        d = self.rig.data
        for k, v in state["physics"].items():
            getattr(d, k)[:] = v
        d.time = state["time"]
        self._n = state["n"]
        self.time = float(self.env_times[0]) + self._n * self.h
        self.rig.forward()
