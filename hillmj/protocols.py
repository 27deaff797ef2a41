"""The thesis' contraction experiments as protocol objects (Ch 5, MODEL.md §1.10).

A protocol is a frozen description of an experiment: the MTC's initial length, the
stimulation, the time window, and the apparatus (lever load, mass, release time). It tells
the simulation driver which phase of :mod:`hillmj.dynamics` applies when, and how each
event (force reaching the load, the mass lifting off or touching down) changes the phase.
The same objects drive the reference model (:func:`hillmj.simulate`) and the MuJoCo rigs.

Defaults follow the thesis; where it is silent the choice is documented on the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from .dynamics import CLAMPED, INERTIAL, ISOTONIC, PATH, PRESCRIBED, pack_path, path_at
from .integrate import EV_FORCE_ABOVE, EV_LENGTH_ABOVE, EV_NONE
from .params import Muscle
from .stimulation import Stimulation
from .validation import positive

__all__ = [
    "Isometric",
    "Isotonic",
    "QuickRelease",
    "Concentric",
    "Prescribed",
    "Protocol",
    "ISOMETRIC_LENGTHS",
    "ISOTONIC_LOADS",
    "QUICK_RELEASE_MASSES",
    "CONCENTRIC_MASSES",
    "thesis_protocols",
    "make_protocol",
    "protocol_fields",
    "table_phase",
]

ISOMETRIC_LENGTHS = (0.85, 0.88, 0.91, 0.94, 0.97, 1.00, 1.03, 1.06, 1.08, 1.10)
"""Relative MTC lengths l_MTC/l_MTC,ref of the isometric experiments (Ch 4, 5, 7)."""
ISOTONIC_LOADS = (4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0)
"""Isotonic lever loads F_ext [N] (Table 5.3)."""
QUICK_RELEASE_MASSES = (0.2, 0.4, 0.6, 0.8, 1.0, 1.5)
"""Quick-release masses [kg] (Table 5.4)."""
CONCENTRIC_MASSES = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.4, 1.8)
"""Masses lifted from a table [kg] (Table 5.5)."""


CALLABLE_SAMPLING_DT = 1e-3
"""Sampling interval [s] for a stimulation given as a Python callable (see :func:`_coerce_stimulation`)."""


def _coerce_stimulation(owner: str, stim, t_span) -> Stimulation:
    """A :class:`Stimulation` from a callable σ(t) or a sampled pair (t, σ).

    A callable is sampled every :data:`CALLABLE_SAMPLING_DT` over the protocol window and
    interpolated linearly (interpolation error ≤ dt²/8·max|σ''|, 1.25e-7 for |σ''| ≤ 1 s⁻²);
    for steps or higher fidelity construct a :class:`Stimulation` directly. A pair (t, σ) of
    arrays is interpolated linearly between the samples.
    """
    if callable(stim):
        return Stimulation.from_callable(stim, t_span, dt=CALLABLE_SAMPLING_DT)
    if isinstance(stim, (tuple, list)) and len(stim) == 2:
        return Stimulation.samples(stim[0], stim[1], hold="linear")
    raise ValueError(
        f"{owner}.stimulation = {stim!r} is invalid: expected a hillmj.Stimulation, a callable sigma(t) or a (t, sigma) pair"
    )


@dataclass(frozen=True)
class _Base:
    l_mtc_rel: float = 1.0
    l_mtc: float | None = None
    stimulation: Stimulation | None = None
    t_span: tuple[float, float] = (0.0, 1.6)

    mode: ClassVar[str] = ""

    def __post_init__(self) -> None:
        name = type(self).__name__
        if self.l_mtc is None:
            positive(name, "l_mtc_rel", self.l_mtc_rel, "MTC length relative to l_mtc_ref, -")
        else:
            positive(name, "l_mtc", self.l_mtc, "MTC length, m")
        t0, t1 = self.t_span
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValueError(f"{name}.t_span = {self.t_span!r} is invalid: expected (t0, t1) with t1 > t0, in s")
        stim = self.stimulation
        if stim is not None and not isinstance(stim, Stimulation):
            object.__setattr__(self, "stimulation", _coerce_stimulation(name, stim, self.t_span))

    def initial_length(self, muscle: Muscle) -> float:
        """MTC length at the start of the experiment [m]."""
        return float(self.l_mtc) if self.l_mtc is not None else self.l_mtc_rel * muscle.l_mtc_ref

    def get_stimulation(self) -> Stimulation:
        return self.stimulation if self.stimulation is not None else self.default_stimulation()

    def default_stimulation(self) -> Stimulation:
        raise NotImplementedError

    # phase machine used by the driver -------------------------------------------------------
    initial_phase: ClassVar[int] = CLAMPED

    def aux(self, muscle: Muscle) -> np.ndarray:
        return np.array([0.0, 1.0, 9.81, 0.0])

    def switch_times(self) -> tuple[float, ...]:
        return ()

    def at_time(self, t: float, phase: int, y: np.ndarray, l_mtc0: float) -> tuple[int, np.ndarray, str]:
        return phase, y, ""

    def event(self, phase: int, t: float, l_mtc0: float) -> tuple[int, float]:
        return EV_NONE, 0.0

    def on_event(self, phase: int, y: np.ndarray, l_mtc0: float) -> tuple[int, np.ndarray, str]:
        raise AssertionError("no events in this protocol")

    def check_start(self, muscle: Muscle, f_mtc0: float) -> None:
        """Raise if the initial equilibrium is incompatible with the apparatus."""


@dataclass(frozen=True)
class Isometric(_Base):
    """Isometric contraction: MTC clamped at l_MTC throughout (Ch 4/5/7, Fig 5.1).

    Defaults: σ = 1 on [0.1, 1.1) s (Eq 7.17), window [0, 1.6] s (Ch 4), start from the
    passive equilibrium.
    """

    mode: ClassVar[str] = "isometric"

    def default_stimulation(self) -> Stimulation:
        return Stimulation.pulse(0.1, 1.1)


@dataclass(frozen=True)
class Isotonic(_Base):
    """Isotonic contraction against a servo lever (Ch 5.1.2, Fig 5.2).

    Phase A: a stop holds l_MTC0 while F_MTC < F_ext. Phase B: F_MTC = F_ext, the MTC shortens
    (and lengthens back onto the stop if the load wins). Phase C from ``t_ramp``: stimulation
    off and the lever lengthens the MTC at ``v_ramp`` until it is back at l_MTC0, where the
    stop holds it.

    The thesis does not state the ramp velocity, its end or the end time: ``v_ramp`` =
    0.05 m/s (≈ 3.3 l_CE,opt/s), the ramp ends at l_MTC0, the window ends at 1.6 s.

    Attributes:
        load: F_ext [N].
        t_stim: stimulation onset [s].
        t_ramp: end of stimulation and start of the lengthening ramp [s].
        v_ramp: ramp velocity [m/s].
    """

    load: float = 10.0
    t_stim: float = 0.1
    t_ramp: float = 1.1
    v_ramp: float = 0.05

    mode: ClassVar[str] = "isotonic"

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("Isotonic", "load", self.load, "lever load, N")
        positive("Isotonic", "v_ramp", self.v_ramp, "ramp velocity, m/s")
        if not (self.t_span[0] <= self.t_stim < self.t_ramp):
            raise ValueError(
                f"Isotonic.t_stim = {self.t_stim!r}, t_ramp = {self.t_ramp!r} are invalid: expected "
                f"t_span[0] <= t_stim < t_ramp"
            )

    def default_stimulation(self) -> Stimulation:
        return Stimulation.pulse(self.t_stim, self.t_ramp)

    def aux(self, muscle: Muscle) -> np.ndarray:
        return np.array([self.load, 1.0, 9.81, self.v_ramp])

    def switch_times(self) -> tuple[float, ...]:
        return (self.t_ramp,)

    def at_time(self, t, phase, y, l_mtc0):
        y = y.copy()
        if y[2] < l_mtc0 * (1.0 - 1e-12):
            y[3] = self.v_ramp
            return PRESCRIBED, y, "ramp: lever lengthens the MTC"
        y[2], y[3] = l_mtc0, 0.0
        return CLAMPED, y, "ramp: MTC already on the stop"

    def event(self, phase, t, l_mtc0):
        if phase == CLAMPED and t < self.t_ramp:
            return EV_FORCE_ABOVE, self.load
        if phase in (ISOTONIC, PRESCRIBED):
            return EV_LENGTH_ABOVE, l_mtc0
        return EV_NONE, 0.0

    def on_event(self, phase, y, l_mtc0):
        y = y.copy()
        if phase == CLAMPED:
            y[3] = 0.0
            return ISOTONIC, y, "F_MTC reached the load: isotonic shortening"
        y[2], y[3] = l_mtc0, 0.0
        return CLAMPED, y, "MTC back on the stop"

    def check_start(self, muscle, f_mtc0):
        if f_mtc0 >= self.load:
            raise ValueError(
                f"Isotonic.load = {self.load:g} N is invalid at this length: the passive force is already "
                f"{f_mtc0:.4g} N, so the lever could not hold the stop; use a larger load or a shorter l_mtc"
            )


@dataclass(frozen=True)
class QuickRelease(_Base):
    """Quick release: fully stimulated and clamped, then released against a hanging mass.

    Starts from the σ = 1 equilibrium at l_MTC0; at ``t_release`` the clamp opens and
    d²l_MTC/dt² = g - F_MTC/mass (l_MTC grows as the mass descends). End time unstated in the
    thesis: 0.5 s.

    Attributes:
        mass: hanging mass [kg].
        t_release: release time [s].
        g: gravitational acceleration [m/s²] (unstated in the thesis; 9.81).
    """

    mass: float = 0.6
    t_release: float = 0.2
    g: float = 9.81
    t_span: tuple[float, float] = (0.0, 0.5)

    mode: ClassVar[str] = "quick_release"

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("QuickRelease", "mass", self.mass, "released mass, kg")
        positive("QuickRelease", "g", self.g, "gravitational acceleration, m/s^2")
        if not (self.t_span[0] <= self.t_release < self.t_span[1]):
            raise ValueError(f"QuickRelease.t_release = {self.t_release!r} is invalid: expected a time inside t_span")

    def default_stimulation(self) -> Stimulation:
        return Stimulation.constant(1.0)

    def aux(self, muscle):
        return np.array([0.0, self.mass, self.g, 0.0])

    def switch_times(self):
        return (self.t_release,)

    def at_time(self, t, phase, y, l_mtc0):
        y = y.copy()
        y[3] = 0.0
        return INERTIAL, y, "clamp released"


@dataclass(frozen=True)
class Concentric(_Base):
    """Concentric contraction lifting a mass from a table (Ch 5.1.4, Fig 5.4; Ch 9).

    Starts from the passive equilibrium at l_MTC0 = 0.97 l_ref (Ch 9; at l_ref the passive
    force would already lift 100 g). While the mass rests on the table l_MTC = l_MTC0; it lifts
    off when F_MTC exceeds mass·g, then d²l_MTC/dt² = g - F_MTC/mass, and the table stops it
    again at l_MTC0 (inelastic contact). End time unstated: 1.0 s.

    Attributes:
        mass: lifted mass [kg].
        t_stim: stimulation onset [s] (0.5 s in Ch 5; ≈ 0.034 s in Ch 9).
        g: gravitational acceleration [m/s²].
    """

    l_mtc_rel: float = 0.97
    mass: float = 0.1
    t_stim: float = 0.5
    g: float = 9.81
    t_span: tuple[float, float] = (0.0, 1.0)

    mode: ClassVar[str] = "concentric"

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("Concentric", "mass", self.mass, "lifted mass, kg")
        positive("Concentric", "g", self.g, "gravitational acceleration, m/s^2")

    def default_stimulation(self) -> Stimulation:
        return Stimulation.step(self.t_stim)

    def aux(self, muscle):
        return np.array([0.0, self.mass, self.g, 0.0])

    def event(self, phase, t, l_mtc0):
        if phase == CLAMPED:
            return EV_FORCE_ABOVE, self.mass * self.g
        return EV_LENGTH_ABOVE, l_mtc0

    def on_event(self, phase, y, l_mtc0):
        y = y.copy()
        if phase == CLAMPED:
            y[3] = 0.0
            return INERTIAL, y, "lift-off: F_MTC exceeded the weight"
        y[2], y[3] = l_mtc0, 0.0
        return CLAMPED, y, "touchdown on the table"

    def check_start(self, muscle, f_mtc0):
        w = self.mass * self.g
        if f_mtc0 >= w:
            raise ValueError(
                f"Concentric.mass = {self.mass:g} kg is invalid at this length: the passive force {f_mtc0:.4g} N "
                f"already exceeds its weight {w:.4g} N, so it would not rest on the table; "
                "use a shorter l_mtc_rel (the thesis' Ch 9 used 0.97) or a heavier mass"
            )


@njit(cache=True)
def table_phase(l_mtc: float, v_mtc: float, f_mtc: float, l_mtc0: float, weight: float) -> int:
    """The :class:`Concentric` table contact as a rule on one state: CLAMPED while the mass
    rests on the table (l_MTC >= l_MTC,0 at v_MTC = 0) and F_MTC <= m g, INERTIAL otherwise.

    The protocol applies it through located events (lift-off when F_MTC rises through m g,
    touchdown when l_MTC rises through l_MTC,0, then l_MTC = l_MTC,0, v_MTC = 0); a fixed-step
    discretisation evaluates it at each step's start (:mod:`hillmj.reconstruction.muscle_ocp`)."""
    if not (l_mtc >= l_mtc0 and v_mtc == 0.0) or f_mtc > weight:
        return INERTIAL
    return CLAMPED


VELOCITY_NOISE = 1e-3
"""Velocity noise [m/s] the smoothing of a :class:`Prescribed` length aims at: the SD of dl_MTC/dt
that white length noise leaves after the Savitzky-Golay derivative (through the piglet's serial
damping d_SE,max = 60 N s/m about 0.06 N of force, the bundled recordings' force noise)."""

MAX_WINDOW = 51
"""Widest Savitzky-Golay window [samples] the noise may choose (at 500 Hz, 0.1 s)."""


def _savgol(y: np.ndarray, window: int, deriv: int, dt: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    return savgol_filter(y, window, 2, deriv=deriv, delta=dt, mode="interp")


def length_noise_std(l_mtc: np.ndarray) -> float:
    """White-noise SD [m] of a sampled length: the robust SD (MAD) of its residual from a local
    quadratic fit over 7 samples (Savitzky-Golay), divided by √(1 - 1/3), the residual's share of
    the noise variance for that fit (its central weight is 1/3). A smooth trajectory's curvature
    is fitted, so only its third and higher derivatives leak in."""
    y = np.asarray(l_mtc, dtype=float)
    if y.size < 7:
        return 0.0
    res = y - _savgol(y, 7, 0, 1.0)
    return float(np.median(np.abs(res - np.median(res))) / 0.6745 / math.sqrt(2.0 / 3.0))


def velocity_gain(window: int) -> float:
    """SD of the Savitzky-Golay (order 2) derivative of unit white noise sampled every unit
    time: the derivative weights are k/Σk², k = -(W-1)/2..(W-1)/2, so the gain is
    √(12/(W(W²-1))) (1/√2 for W = 3, the central difference)."""
    return math.sqrt(12.0 / (window * (window * window - 1.0)))


def length_gain(window: int) -> float:
    """SD of the Savitzky-Golay (order 2) smoothed value of unit white noise: the square root of
    its central weight (3(3W² - 7))/(4W(W² - 4)) (a projection's weights squared sum to it)."""
    return math.sqrt(3.0 * (3.0 * window * window - 7.0) / (4.0 * window * (window * window - 4.0)))


def smoothing_window(noise_std: float, dt: float, velocity_noise: float = VELOCITY_NOISE) -> int:
    """The narrowest odd window W >= 3 (at most :data:`MAX_WINDOW`) whose derivative leaves white
    length noise ``noise_std`` [m] sampled every ``dt`` [s] below ``velocity_noise`` [m/s]:
    noise_std/dt·:func:`velocity_gain` (W) <= velocity_noise."""
    w = 3
    while w < MAX_WINDOW and noise_std / dt * velocity_gain(w) > velocity_noise:
        w += 2
    return w


@dataclass(frozen=True, eq=False)
class Prescribed:
    """The MTC follows a given length trajectory l_MTC(t): a servo motor's ramp, stretch-hold or
    work loop, or the length column of a recording (``hillmj simulate/reconstruct/estimate --mode
    prescribed``).

    The samples are smoothed and differentiated by one Savitzky-Golay filter (quadratic, window
    ``window`` samples) so that digitisation noise does not drive the model through the serial
    damper: the window is the narrowest that leaves the length noise (estimated by
    :func:`length_noise_std`) below :data:`VELOCITY_NOISE` in dl_MTC/dt (:func:`smoothing_window`),
    3 samples for a noise-free trajectory (the central difference). The model then follows the C1
    cubic Hermite interpolant of the smoothed lengths and velocities; outside the samples the last
    velocity continues. ``window=3`` takes the samples as they are (central differences).

    Attributes:
        time: sample times [s], uniformly spaced, strictly increasing.
        l_mtc: MTC lengths [m] at those times.
        stimulation: σ(t) (default: σ = 1 on [0.1, 1.1) s, as :class:`Isometric`).
        t_span: the window (default: the samples' span).
        window: Savitzky-Golay window [samples], odd; None chooses it from the noise.
        velocity_noise: the velocity noise [m/s] the chosen window aims at.
        noise_std: the estimated length noise [m] (computed).
        smoothing: the window used [samples] (computed).
    """

    time: np.ndarray
    l_mtc: np.ndarray
    stimulation: Stimulation | None = None
    t_span: tuple[float, float] | None = None
    window: int | None = None
    velocity_noise: float = VELOCITY_NOISE
    noise_std: float = field(init=False, default=0.0)
    smoothing: int = field(init=False, default=1)

    mode: ClassVar[str] = "prescribed"
    initial_phase: ClassVar[int] = PATH

    def __post_init__(self) -> None:
        t = np.array(self.time, dtype=float)
        l_mtc = np.array(self.l_mtc, dtype=float)
        if t.ndim != 1 or l_mtc.shape != t.shape or t.size < 4:
            raise ValueError(
                f"Prescribed.time and l_mtc are invalid: expected two 1-D arrays of the same length >= 4, got shapes "
                f"{t.shape} and {l_mtc.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(l_mtc))):
            raise ValueError("Prescribed.time and l_mtc are invalid: expected finite numbers")
        if np.any(l_mtc <= 0):
            i = int(np.flatnonzero(l_mtc <= 0)[0])
            raise ValueError(f"Prescribed.l_mtc[{i}] = {float(l_mtc[i])!r} is invalid: expected a positive length in m")
        d = np.diff(t)
        dt = float(np.mean(d))
        if np.any(d <= 0) or np.max(np.abs(d - dt)) > 1e-3 * dt:
            raise ValueError(
                f"Prescribed.time is invalid: expected uniformly spaced, increasing samples (intervals "
                f"{float(np.min(d)):.6g}..{float(np.max(d)):.6g} s); resample the length first"
            )
        positive("Prescribed", "velocity_noise", self.velocity_noise, "velocity noise, m/s")
        noise = length_noise_std(l_mtc)
        if self.window is None:
            w = smoothing_window(noise, dt, self.velocity_noise)
        else:
            w = self.window
            if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 3 or w % 2 == 0:
                raise ValueError(
                    f"Prescribed.window = {w!r} is invalid: expected an odd number of samples >= 3 (3: the samples as "
                    "they are, with central differences), or None to choose it from the length noise"
                )
        w = int(min(w, t.size - (1 - t.size % 2)))
        if w == 3:
            # a quadratic through 3 points passes through them: the samples and their central differences
            smooth, vel = l_mtc, np.gradient(l_mtc, dt)
        else:
            smooth, vel = _savgol(l_mtc, w, 0, dt), _savgol(l_mtc, w, 1, dt)
        span = (float(t[0]), float(t[-1])) if self.t_span is None else tuple(map(float, self.t_span))
        if not (np.isfinite(span[0]) and np.isfinite(span[1]) and span[1] > span[0]):
            raise ValueError(f"Prescribed.t_span = {self.t_span!r} is invalid: expected (t0, t1) with t1 > t0, in s")
        if span[0] < t[0] or span[1] > t[-1]:
            # beyond its samples the path would go on at its end velocity: a length nobody recorded
            raise ValueError(f"Prescribed.t_span = {span!r} is invalid: expected it within the recorded length's "
                             f"times [{t[0]:g}, {t[-1]:g}] s")  # fmt: skip
        t.setflags(write=False)
        l_mtc.setflags(write=False)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "l_mtc", l_mtc)
        object.__setattr__(self, "t_span", span)
        object.__setattr__(self, "noise_std", noise)
        object.__setattr__(self, "smoothing", w)
        object.__setattr__(self, "_path", pack_path(np.array([0.0, 1.0, 9.81, 0.0]), t, smooth, vel))
        stim = self.stimulation
        if stim is not None and not isinstance(stim, Stimulation):
            object.__setattr__(self, "stimulation", _coerce_stimulation("Prescribed", stim, span))

    def length(self, t) -> np.ndarray:
        """The smoothed l_MTC(t) the model follows [m]."""
        return np.array([path_at(float(x), self._path)[0] for x in np.atleast_1d(t)])

    def velocity(self, t) -> np.ndarray:
        """Its dl_MTC/dt [m/s]."""
        return np.array([path_at(float(x), self._path)[1] for x in np.atleast_1d(t)])

    def initial_length(self, muscle: Muscle) -> float:
        """MTC length at the start of the window [m]."""
        return float(path_at(self.t_span[0], self._path)[0])

    def get_stimulation(self) -> Stimulation:
        return self.stimulation if self.stimulation is not None else Stimulation.pulse(0.1, 1.1)

    def aux(self, muscle: Muscle) -> np.ndarray:
        return self._path

    def switch_times(self) -> tuple[float, ...]:
        # the path's second derivative jumps at every knot: the integrator steps knot to knot,
        # as it does across a stimulation's breakpoints, rather than over them
        return tuple(self.time.tolist())

    def at_time(self, t, phase, y, l_mtc0):
        return phase, y, ""

    def event(self, phase, t, l_mtc0):
        return EV_NONE, 0.0

    def on_event(self, phase, y, l_mtc0):
        raise AssertionError("no events in this protocol")

    def check_start(self, muscle: Muscle, f_mtc0: float) -> None:
        """Any start is possible: the path moves the MTC from wherever it is."""


Protocol = Isometric | Isotonic | QuickRelease | Concentric | Prescribed

_BY_MODE = {cls.mode: cls for cls in (Isometric, Isotonic, QuickRelease, Concentric, Prescribed)}


def make_protocol(mode: str, **options) -> Protocol:
    """A protocol from its mode name (``isometric``, ``isotonic``, ``quick_release``,
    ``concentric``, ``prescribed``) and keyword options (the dataclass fields)."""
    key = mode.replace("-", "_")
    if key not in _BY_MODE:
        raise ValueError(f"unknown contraction mode {mode!r}: expected one of {', '.join(_BY_MODE)}")
    cls = _BY_MODE[key]
    names = {name for name, f in cls.__dataclass_fields__.items() if f.init}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for mode {key!r}: expected some of {sorted(names)}")
    return cls(**options)


def protocol_fields(protocol: Protocol) -> dict:
    """A protocol's fields for a JSON summary, without its stimulation (reported apart) and with
    a prescribed trajectory as its extent (the samples are the recording's or the CSV's)."""
    fields = {k: v for k, v in dataclasses.asdict(protocol).items() if k != "stimulation"}
    if isinstance(protocol, Prescribed):
        del fields["time"], fields["l_mtc"]
        fields.update(samples=int(protocol.time.size), l_mtc_min_m=float(np.min(protocol.l_mtc)),
                      l_mtc_max_m=float(np.max(protocol.l_mtc)))  # fmt: skip
    return fields


def thesis_protocols(mode: str) -> list[Protocol]:
    """The thesis' protocol set of a mode (Tables 5.2-5.5)."""
    key = mode.replace("-", "_")
    if key == "isometric":
        return [Isometric(l_mtc_rel=r) for r in ISOMETRIC_LENGTHS]
    if key == "isotonic":
        return [Isotonic(load=f) for f in ISOTONIC_LOADS]
    if key == "quick_release":
        return [QuickRelease(mass=m) for m in QUICK_RELEASE_MASSES]
    if key == "concentric":
        return [Concentric(mass=m) for m in CONCENTRIC_MASSES]
    raise ValueError(f"unknown contraction mode {mode!r}: expected one of {', '.join(_BY_MODE)}")
