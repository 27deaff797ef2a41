"""What this model cannot do: history effects after an active stretch.

A Hill model's force is a function of the present state (length, velocity, activity): after a
stretch of the active muscle it settles to the isometric force at the final length. A real
muscle does not: the force stays above it while the stimulation lasts (residual force
enhancement, typically 5-20 % of the isometric force after a stretch of a few per cent of the
optimal length; Abbott and Aubert 1952, Herzog 2004), and the passive force after the
stimulation stays above the passive force-length curve (passive force enhancement). When a
recording along a prescribed length stretches the muscle while it is stimulated,
:func:`stretch_check` names those effects and measures the residual over the hold after the
stretch: a mean residual (recorded - model) beyond the noise SD is what a reconstruction that
cannot raise σ above 1, or that raises σ where the muscle did not, leaves behind.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..protocols import Prescribed

__all__ = [
    "HISTORY_EFFECTS",
    "STRETCH_SIGMA",
    "STRETCH_SPEED",
    "STRETCH_AMPLITUDE",
    "HOLD_SETTLE_S",
    "HOLD_TOLERANCE",
    "StretchCheck",
    "active_stretch",
    "stretch_check",
]

HISTORY_EFFECTS = (
    "residual force enhancement after active stretch",
    "passive force enhancement after stretch",
)
"""The history effects of muscle that this Hill model does not have."""

STRETCH_SIGMA = 0.1
"""σ from which a lengthening counts as a stretch of the active muscle [-]."""

STRETCH_SPEED = 0.1
"""dl_MTC/dt from which the MTC counts as lengthening [l_CE,opt/s]: 1.5 mm/s for the piglet,
twice the velocity noise the smoothing of a recorded length aims at."""

STRETCH_AMPLITUDE = 0.02
"""Smallest lengthening that counts as a stretch [l_CE,opt]: 0.3 mm for the piglet, 60× the
length noise of the synthetic recordings, so that noise never makes one."""

HOLD_TOLERANCE = 0.01
"""How far the length may move from where the stretch left it and still count as held
[l_CE,opt]: 0.15 mm for the piglet, 30× the synthetic recordings' length noise (a velocity
threshold would be crossed by the velocity noise)."""

HOLD_SETTLE_S = 0.05
"""Time after the stretch left out of the hold [s]: the model's own eccentric transient (the
SEE/SDE and the CE settling) is over by then, a history effect is not."""

MIN_HOLD_SAMPLES = 10
"""Fewest samples of a post-stretch hold to measure its residual on."""


@dataclass(frozen=True)
class StretchCheck:
    """The residual after a stretch of the active muscle.

    Attributes:
        stretch_start, stretch_end: the lengthening while σ >= :data:`STRETCH_SIGMA` [s].
        stretch_m: how much the MTC lengthened [m]; peak_speed_m_per_s: its fastest [m/s].
        hold_start, hold_end: the hold measured, from :data:`HOLD_SETTLE_S` after the stretch
            while the length stays within :data:`HOLD_TOLERANCE` of where the stretch left it
            and σ stays on [s] (None: no such hold).
        mean_residual: mean of recorded - model output over the hold [N].
        noise_std: the recording's noise SD [N].
        residual_over_noise: mean_residual / noise_std (None without a hold or a noise level).
        exceeds_noise: |mean residual| > the noise SD.
        history_effects: :data:`HISTORY_EFFECTS`.
    """

    stretch_start: float
    stretch_end: float
    stretch_m: float
    peak_speed_m_per_s: float
    hold_start: float | None
    hold_end: float | None
    mean_residual: float | None
    noise_std: float
    residual_over_noise: float | None
    exceeds_noise: bool
    history_effects: tuple[str, ...] = HISTORY_EFFECTS

    def summary(self) -> dict:
        return {**asdict(self), "history_effects": list(self.history_effects)}


def active_stretch(protocol, t: np.ndarray, sigma: np.ndarray, l_ce_opt: float) -> tuple[int, int] | None:
    """Sample indices (first, last) of the first stretch of the active muscle: dl_MTC/dt above
    :data:`STRETCH_SPEED` while σ >= :data:`STRETCH_SIGMA`, lengthening the MTC by at least
    :data:`STRETCH_AMPLITUDE` (both in l_CE,opt); None if there is none (an isometric or lifting
    experiment never stretches)."""
    if not isinstance(protocol, Prescribed):
        return None
    v = protocol.velocity(t)
    length = protocol.length(t)
    on = (v > STRETCH_SPEED * l_ce_opt) & (np.asarray(sigma) >= STRETCH_SIGMA)
    i = 0
    while i < t.size:
        if not on[i]:
            i += 1
            continue
        j = i
        while j + 1 < t.size and on[j + 1]:
            j += 1
        if length[j] - length[i] >= STRETCH_AMPLITUDE * l_ce_opt:
            return i, j
        i = j + 1
    return None


def stretch_check(
    protocol, t: np.ndarray, sigma: np.ndarray, residual: np.ndarray, noise_std: float, l_ce_opt: float
) -> StretchCheck | None:
    """The post-stretch residual of one reconstruction, or None without an active stretch.

    Args:
        protocol: the experiment (only a :class:`~hillmj.protocols.Prescribed` one stretches).
        t, sigma: the grid [s] and the reconstructed σ on it.
        residual: recorded - model output on the grid [N].
        noise_std: the recording's noise SD [N].
        l_ce_opt: the muscle's l_CE,opt [m] (the scale of the thresholds).
    """
    t = np.asarray(t, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    found = active_stretch(protocol, t, sigma, l_ce_opt)
    if found is None:
        return None
    i, j = found
    v = protocol.velocity(t)
    length = protocol.length(t)
    holding = (np.abs(length - length[j]) <= HOLD_TOLERANCE * l_ce_opt) & (sigma >= STRETCH_SIGMA)
    k = int(np.searchsorted(t, t[j] + HOLD_SETTLE_S))
    end = k
    while end < t.size and holding[end]:
        end += 1
    hold = slice(k, end)
    if end - k < MIN_HOLD_SAMPLES:
        mean = ratio = None
        exceeds = False
        h0 = h1 = None
    else:
        mean = float(np.mean(np.asarray(residual, dtype=float)[hold]))
        ratio = mean / noise_std if noise_std > 0 else None  # summary.json takes no inf or NaN
        exceeds = bool(abs(mean) > noise_std)
        h0, h1 = float(t[k]), float(t[end - 1])
    return StretchCheck(
        stretch_start=float(t[i]),
        stretch_end=float(t[j]),
        stretch_m=float(length[j] - length[i]),
        peak_speed_m_per_s=float(np.max(v[i : j + 1])),
        hold_start=h0,
        hold_end=h1,
        mean_residual=mean,
        noise_std=float(noise_std),
        residual_over_noise=ratio,
        exceeds_noise=exceeds,
    )
