"""Targets and synthetic recordings: plausible stimulation patterns pushed through the model.

:func:`random_stimulation` draws a stimulation pattern (pulses, ramps, sub-maximal plateaus,
doublets, staircases) from a seeded generator; :func:`synthesize` simulates a protocol with
it, samples the output like a transducer would (500 Hz by default), adds measurement noise and,
optionally, the deviations from the model the thesis saw in its piglet data (:class:`Artefacts`,
MODEL.md §5). The bundled recordings (``scripts/make_recordings.py``) and the Gymnasium
environments' generated targets both come from here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .params import Muscle
from .protocols import Concentric, Isometric, Prescribed
from .recordings import Recording
from .simulate import simulate
from .stimulation import Stimulation
from .validation import nonnegative, positive

__all__ = ["PATTERNS", "random_stimulation", "Artefacts", "synthesize"]


PATTERNS = ("pulse", "ramp", "plateau", "doublet", "steps")


def random_stimulation(
    rng: np.random.Generator,
    t_span: tuple[float, float] = (0.0, 1.6),
    pattern: str | None = None,
    max_level: float = 1.0,
) -> tuple[Stimulation, str]:
    """A plausible stimulation pattern drawn with ``rng``.

    Patterns: ``pulse`` (a rectangular pulse of random onset, length and amplitude), ``ramp``
    (linear rise, hold, fall), ``plateau`` (a sub-maximal plateau on a ramped rise),
    ``doublet`` (two short pulses), ``steps`` (a staircase of levels). ``pattern=None`` picks
    one at random. Amplitudes are fractions of ``max_level``. Returns the stimulation and a
    short description.
    """
    t0, t1 = map(float, t_span)
    span = t1 - t0
    kind = pattern if pattern is not None else str(rng.choice(PATTERNS))
    if kind not in PATTERNS:
        raise ValueError(f"pattern = {kind!r} is invalid: expected one of {', '.join(PATTERNS)}")
    lo = t0 + 0.05 * span
    if kind == "pulse":
        on = rng.uniform(lo, t0 + 0.3 * span)
        off = rng.uniform(on + 0.2 * span, t0 + 0.8 * span)
        amp = max_level * rng.uniform(0.3, 1.0)
        return Stimulation.pulse(on, off, amp), f"pulse {amp:.2f} on [{on:.3f}, {off:.3f}) s"
    if kind == "ramp":
        on = rng.uniform(lo, t0 + 0.25 * span)
        top = on + rng.uniform(0.05, 0.25) * span
        hold = top + rng.uniform(0.1, 0.3) * span
        off = min(hold + rng.uniform(0.05, 0.2) * span, t0 + 0.95 * span)
        amp = max_level * rng.uniform(0.3, 1.0)
        return Stimulation.piecewise_linear(
            [on, top, hold, off], [0.0, amp, amp, 0.0]
        ), f"ramp to {amp:.2f}, {on:.3f}-{off:.3f} s"
    if kind == "plateau":
        on = rng.uniform(lo, t0 + 0.2 * span)
        rise = on + rng.uniform(0.02, 0.1) * span
        off = rng.uniform(rise + 0.3 * span, t0 + 0.85 * span)
        amp = max_level * rng.uniform(0.2, 0.7)
        return (
            Stimulation.piecewise_linear([on, rise, off, off + 0.01 * span], [0.0, amp, amp, 0.0]),
            f"plateau {amp:.2f}, {on:.3f}-{off:.3f} s",
        )
    if kind == "doublet":
        on = rng.uniform(lo, t0 + 0.3 * span)
        width = rng.uniform(0.02, 0.06) * span
        gap = rng.uniform(0.03, 0.15) * span
        amp = max_level * rng.uniform(0.5, 1.0)
        times = [on, on + width, on + width + gap, on + 2 * width + gap]
        return Stimulation.piecewise_constant(times, [0.0, amp, 0.0, amp, 0.0]), f"doublet {amp:.2f} at {on:.3f} s"
    n = int(rng.integers(2, 5))
    times = np.sort(rng.uniform(lo, t0 + 0.9 * span, n + 1))
    levels = max_level * rng.uniform(0.0, 1.0, n)
    return Stimulation.piecewise_constant(times, [0.0, *levels, 0.0]), f"{n} steps"


# ------------------------------------------------------------------------------------------
# synthetic recordings


@dataclass(frozen=True)
class Artefacts:
    """Deviations of real recordings from the model the thesis reports (MODEL.md §5, Ch 7/8).

    Attributes:
        decline_per_s: fractional decline of the active force per second after
            ``decline_start`` while stimulated (fatigue-like; the thesis saw 2-5 %/s).
        decline_start: time the decline starts [s].
        passive_offset: constant force offset added to the whole recording [N] (the thesis
            saw ±2 N at 1.03 and 1.06 l_ref).
    """

    decline_per_s: float = 0.0
    decline_start: float = 0.5
    passive_offset: float = 0.0

    @property
    def any(self) -> bool:
        return self.decline_per_s != 0.0 or self.passive_offset != 0.0


def synthesize(
    muscle: Muscle,
    protocol: Isometric | Concentric | Prescribed,
    rng: np.random.Generator | int = 0,
    *,
    sample_rate: float = 500.0,
    force_noise: float = 0.05,
    length_noise: float = 5e-6,
    artefacts: Artefacts = Artefacts(),
    meta: dict[str, Any] | None = None,
    noise_correlation_s: float = 0.0,
) -> Recording:
    """A recording generated by the reference model with known stimulation.

    The force (isometric) or MTC length (concentric) is sampled at ``sample_rate``, Gaussian
    noise of standard deviation ``force_noise`` [N] / ``length_noise`` [m] is added; along a
    :class:`~hillmj.protocols.Prescribed` length both are recorded, the force with its noise and
    the length the MTC followed with white digitisation noise ``length_noise`` (an encoder's; the
    protocol's own samples may be finer than ``sample_rate``). For
    isometric recordings the ``artefacts``: the active force F_MTC - F_MTC(0) declines by
    ``decline_per_s`` per second from ``decline_start`` until the stimulation ends (and stays
    reduced while it decays), and ``passive_offset`` shifts the whole trace. ``rng`` is a
    generator or a seed. ``noise_correlation_s`` > 0 makes the noise coloured: an AR(1) with
    lag-1 correlation exp(-1/(rate · τ)) and the same marginal SD (an amplifier's filter, a slow
    drift), as real transducers give.
    """
    positive("synthesize", "sample_rate", sample_rate, "samples per second, Hz")
    nonnegative("synthesize", "noise_correlation_s", noise_correlation_s, "correlation time of the noise, s")
    nonnegative("synthesize", "force_noise", force_noise, "standard deviation of the force noise, N")
    nonnegative("synthesize", "length_noise", length_noise, "standard deviation of the length noise, m")
    rng = np.random.default_rng(rng)
    t0, t1 = protocol.t_span
    n = int(round((t1 - t0) * sample_rate)) + 1
    t = t0 + np.arange(n) / sample_rate
    res = simulate(muscle, protocol, t_eval=t)
    stim = protocol.get_stimulation()
    sigma = np.asarray(stim(t), float)
    base_meta: dict[str, Any] = {"mode": protocol.mode, "preset": muscle.name, "activation": muscle.variant}
    if protocol.mode == "isometric":
        base_meta["l_mtc"] = protocol.initial_length(muscle)
        base_meta["l_mtc_rel"] = round(protocol.initial_length(muscle) / muscle.l_mtc_ref, 6)
        force = res.F_MTC.copy()
        if artefacts.decline_per_s:
            on = np.flatnonzero(sigma > 0)
            t_off = t[on[-1]] if on.size else t0
            elapsed = np.clip(np.minimum(t, t_off) - artefacts.decline_start, 0.0, None)
            factor = 1.0 - artefacts.decline_per_s * elapsed
            force = force[0] + (force - force[0]) * factor
        force = force + artefacts.passive_offset + _noise(rng, n, force_noise, noise_correlation_s * sample_rate)
        rec_force, rec_len = force, None
        noise = {"force_N_sd": force_noise}
        if noise_correlation_s:
            noise["correlation_s"] = noise_correlation_s
    elif protocol.mode == "prescribed":
        if artefacts.any:
            raise ValueError(
                "synthesize: artefacts are modelled for isometric recordings only, not a prescribed length"
            )
        force = res.F_MTC + _noise(rng, n, force_noise, noise_correlation_s * sample_rate)
        rec_force, rec_len = force, res.l_MTC + rng.normal(0.0, length_noise, n)
        noise = {"force_N_sd": force_noise, "l_mtc_m_sd": length_noise}
        if noise_correlation_s:
            noise["correlation_s"] = noise_correlation_s  # of the force noise; the length's is white
    else:
        base_meta["l_mtc"] = protocol.initial_length(muscle)
        base_meta["l_mtc_rel"] = round(protocol.initial_length(muscle) / muscle.l_mtc_ref, 6)
        base_meta["mass"] = protocol.mass
        rec_force, rec_len = None, res.l_MTC + _noise(rng, n, length_noise, noise_correlation_s * sample_rate)
        noise = {"l_mtc_m_sd": length_noise}
        if noise_correlation_s:
            noise["correlation_s"] = noise_correlation_s
    truth = {
        "stimulation": {"kind": stim.kind, "times": stim.times.tolist(), "values": stim.values.tolist()},
        "muscle": {
            "preset": muscle.name,
            "variant": muscle.variant,
            "parameters": dict(zip(muscle.parameter_names, muscle.to_array().tolist())),
        },  # fmt: skip
        "noise": noise,
        "artefacts": dataclasses.asdict(artefacts),
        "clean_output": (res.l_MTC if protocol.mode == "concentric" else res.F_MTC).tolist(),
    }
    return Recording(
        t=t,
        force=rec_force,
        l_mtc=rec_len,
        sigma=sigma,
        meta={**base_meta, **(meta or {})},
        truth=truth,
        source=f"synthetic {muscle.name}/{muscle.variant} {protocol.mode}",
    )


def _noise(rng: np.random.Generator, n: int, sd: float, correlation_samples: float) -> np.ndarray:
    """n samples of noise with marginal SD ``sd``: white, or an AR(1) whose correlation decays
    over ``correlation_samples`` samples, started in its stationary distribution."""
    if correlation_samples <= 0.0:
        return rng.normal(0.0, sd, n)
    from scipy.signal import lfilter

    rho = float(np.exp(-1.0 / correlation_samples))
    w = rng.normal(0.0, sd * np.sqrt(1.0 - rho * rho), n)
    w[0] = rng.normal(0.0, sd)
    return lfilter([1.0], [1.0, -rho], w)
