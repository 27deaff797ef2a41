"""The forward models ("engines") a reconstructed σ is replayed and scored on, and the one place
that chooses between them: :func:`forward_model` with an engine name of
:data:`hillmj.simulate.ENGINES`, ``"reference"`` (:class:`ReferenceForwardModel`) or ``"mujoco"``
(:class:`~hillmj.reconstruction.mujoco_engine.MujocoForwardModel`, imported only when asked for:
importing :mod:`hillmj.reconstruction` does not import MuJoCo).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..simulate import ENGINES, SimulationResult, simulate
from ..stimulation import Stimulation
from .muscle_ocp import CONCENTRIC, experiment_mode

__all__ = ["ForwardModel", "ReferenceForwardModel", "ENGINES", "forward_model"]

ForwardModel = Callable[[np.ndarray], np.ndarray]
"""σ samples on the recording grid -> model output samples (F_MTC [N] or l_MTC [m]). The
reference model is :class:`ReferenceForwardModel`; the MuJoCo rig plugs in with the same call."""


def _experiment(protocol, t: np.ndarray, sigma: np.ndarray):
    stim = Stimulation.samples(t, np.clip(sigma, 0.0, 1.0), hold="linear")
    return dataclasses.replace(protocol, stimulation=stim, t_span=(float(t[0]), float(t[-1])))


class ReferenceForwardModel:
    """The reference model as a forward map σ -> output, for replay and as ASM's fine model.

    σ is interpolated linearly between the samples (as in the adjoint discretisation) and the
    experiment integrated by :func:`hillmj.simulate` (adaptive DOPRI5, located events) from
    the passive equilibrium at the experiment's MTC length.

    Args:
        muscle: the muscle.
        protocol: Isometric, Concentric or Prescribed experiment.
        t: the recording grid [s].
        rtol: integrator tolerance.
    """

    name = "reference"

    def __init__(self, muscle: Muscle, protocol, t, *, rtol: float = 1e-8):
        self.muscle = muscle
        self.protocol = protocol
        self.t = np.asarray(t, dtype=float)
        self.rtol = rtol
        self.mode = experiment_mode(protocol)
        self.n_calls = 0
        # every method starts the experiment at rest, whatever σ(t_0) is (Algorithm 2: q(0) = q0,
        # l_CE(0) from Eq 7.3 at σ = 0); simulate() alone would start from the equilibrium at σ(t_0)
        eq = find_equilibrium(muscle, protocol.initial_length(muscle), 0.0)
        self.initial_state = np.array([eq.q, eq.l_ce, eq.l_mtc, 0.0])

    def simulate(self, sigma: np.ndarray) -> SimulationResult:
        """The full trajectory for σ samples on the grid, from the passive equilibrium."""
        self.n_calls += 1
        return simulate(self.muscle, _experiment(self.protocol, self.t, np.asarray(sigma, float)), t_eval=self.t,
                        rtol=self.rtol, initial_state=self.initial_state)  # fmt: skip

    def __call__(self, sigma: np.ndarray) -> np.ndarray:
        r = self.simulate(sigma)
        return r.l_MTC if self.mode == CONCENTRIC else r.F_MTC

    def replay(self, stimulation: Stimulation) -> np.ndarray:
        """The output on the grid for an exact stimulation (e.g. a recording's known truth)
        instead of grid samples, which would turn a switch into a ramp over one interval."""
        span = (float(self.t[0]), float(self.t[-1]))
        protocol = dataclasses.replace(self.protocol, stimulation=stimulation, t_span=span)
        r = simulate(self.muscle, protocol, t_eval=self.t, rtol=self.rtol, initial_state=self.initial_state)
        return r.l_MTC if self.mode == CONCENTRIC else r.F_MTC


def forward_model(name: str, muscle: Muscle, protocol, t, **options) -> ForwardModel:
    """The forward model ``name`` on the grid ``t``: ``"reference"``
    (:class:`ReferenceForwardModel`) or ``"mujoco"`` (the ideal MuJoCo rig,
    :class:`~hillmj.reconstruction.mujoco_engine.MujocoForwardModel`; needs mujoco)."""
    if name == "reference":
        return ReferenceForwardModel(muscle, protocol, t, **options)
    if name == "mujoco":
        from .mujoco_engine import MujocoForwardModel

        return MujocoForwardModel(muscle, protocol, t, **options)
    raise ValueError(f"engine {name!r} is invalid: expected one of {', '.join(ENGINES)}")
