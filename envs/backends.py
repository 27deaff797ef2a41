"""Simulation backends of the tracking environments.

A backend owns the physics of one episode: it starts from the protocol's equilibrium,
advances under a stimulation held constant over each control interval, and reports the
measured outputs. ``ReferenceBackend`` runs hillmj's reference model (fast, used for
cross-checks and quick training); the MuJoCo backend runs the same protocol on the MJCF rig.
"""

from __future__ import annotations

import numpy as np

from hillmj.params import Muscle
from hillmj.protocols import Protocol
from hillmj.simulate import ProtocolRun, SimulationError

__all__ = ["Backend", "ReferenceBackend", "MEASUREMENTS"]

MEASUREMENTS = ("F_MTC", "l_MTC", "v_MTC", "q", "l_CE")
"""Names of the measured quantities every single-muscle backend reports."""


class Backend:
    """Interface: ``reset()``, ``step(sigma, t_next)``, ``measure() -> dict``, ``render()``."""

    n_muscles: int = 1
    time: float = 0.0

    def reset(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def step(self, sigma: np.ndarray, t_next: float) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def measure(self) -> dict[str, float]:  # pragma: no cover - interface
        raise NotImplementedError

    def render(self) -> np.ndarray | None:
        return None

    def close(self) -> None:
        pass


class ReferenceBackend(Backend):
    """The reference model (:class:`hillmj.simulate.ProtocolRun`) as an environment backend.

    Args:
        muscle: the muscle.
        protocol: the experiment (its stimulation is ignored: the agent provides it).
        rtol: relative tolerance of the adaptive integrator (1e-6 keeps force errors near
            1e-5 F_max at a fraction of the cost of the default 1e-8).
    """

    def __init__(self, muscle: Muscle, protocol: Protocol, rtol: float = 1e-6):
        self.muscle = muscle
        self.protocol = protocol
        self.rtol = rtol
        self._times = np.empty(0)
        self._value = np.zeros(1)
        self.run: ProtocolRun | None = None

    def reset(self) -> None:
        # the episode starts at rest: the passive equilibrium of the protocol's start
        self.run = ProtocolRun(self.muscle, self.protocol, rtol=self.rtol, initial_sigma=0.0)
        self.time = self.run.t

    def step(self, sigma: np.ndarray, t_next: float) -> None:
        run = self.run
        self._value[0] = float(sigma[0])
        run.advance(t_next, 0, self._times, self._value)
        if run.failed:
            raise SimulationError(f"reference backend failed: {run.message}", None)  # type: ignore[arg-type]
        self.time = run.t

    def measure(self) -> dict[str, float]:
        out = self.run.outputs()
        y = self.run.y
        return {
            "F_MTC": float(out[2]),
            "l_MTC": float(y[2]),
            "v_MTC": float(out[1]),
            "q": float(out[0]),
            "l_CE": float(y[1]),
        }
