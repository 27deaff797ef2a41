"""Recordings: the measured force or length a reconstruction starts from, and synthetic ones.

File format (CSV with a header row, comma separated):

=============  ======  =====================================================================
column         unit    meaning
=============  ======  =====================================================================
``time_s``     s       sample times, strictly increasing
``force_N``    N       MTC force at the transducer (isometric and prescribed recordings)
``l_mtc_m``    m       MTC length (concentric lifts: the tracked output; prescribed recordings:
                       the length the servo imposed, which the model follows); at least one of
                       force_N / l_mtc_m
``sigma``      -       optional: the true stimulation, used only for scoring
=============  ======  =====================================================================

Metadata sits in a JSON sidecar with the same stem (``rec.csv`` -> ``rec.json``)::

    {"mode": "isometric", "l_mtc_rel": 1.0, "preset": "piglet_soleus", "activation": "model5b",
     "truth": {...}}

with ``mode`` ("isometric", "concentric" or "prescribed"), the MTC length (``l_mtc`` [m] or
``l_mtc_rel``) or the lifted ``mass`` [kg], and the muscle (``preset``, ``activation``).

Mode ``prescribed`` (ramps, stretch-hold, sinusoids and work loops of a length servo): the
recording has both force_N and l_mtc_m; the model's MTC follows l_mtc_m, smoothed and
differentiated so that its digitisation noise does not drive the serial damper
(:class:`hillmj.Prescribed`), and the force is what a reconstruction tracks or a fit fits. ``truth`` (the
generating stimulation, parameters and noise) is for scoring only and never used to
reconstruct. Command-line options override the sidecar.

Synthetic recordings (the bundled ones, environment targets) come from :mod:`hillmj.targets`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .io import OutputDir
from .stimulation import Stimulation

__all__ = [
    "Recording",
    "RecordingError",
    "MAX_SAMPLE_INTERVAL",
    "read_recording",
    "write_recording",
    "recording_columns",
    "bundled_recordings",
    "bundled_sets",
    "stimulation_from_truth",
    "checked_truth",
    "NoiseEstimate",
    "estimate_noise",
    "NOISE_WINDOW_S",
]

MAX_SAMPLE_INTERVAL = 20e-3
"""Coarsest sampling accepted [s] (50 Hz): the reconstructions optimise σ on an internal grid
fine enough for the activation dynamics (:data:`hillmj.reconstruction.problem.MAX_INTERNAL_STEP`)
and track the recording at its samples, but a force sampled more coarsely than 20 ms no longer
shows the rise of a twitch (activation τ = 25 ms, electro-mechanical delay 10-50 ms)."""


class RecordingError(ValueError):
    """A recording file or array that cannot be used, with the offending detail."""


@dataclass(frozen=True, eq=False)
class Recording:
    """A measured (or synthetic) trajectory.

    Attributes:
        t: sample times [s], strictly increasing.
        force: MTC force [N] or None.
        l_mtc: MTC length [m] or None.
        sigma: true stimulation (scoring only) or None.
        meta: metadata (mode, l_mtc / l_mtc_rel / mass, preset, activation, ...).
        truth: generating stimulation, parameters and noise (scoring only), or {}.
        source: file path or description.
        warnings: what reading it found and left out (a malformed truth is dropped, since it
            is never used to reconstruct); the caller reports them.
    """

    t: np.ndarray
    force: np.ndarray | None = None
    l_mtc: np.ndarray | None = None
    sigma: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    truth: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        where = self.source or "recording"
        for name, col in (("t", "time_s"), ("force", "force_N"), ("l_mtc", "l_mtc_m"), ("sigma", "sigma")):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _float_column(value, col, where))
        _validate(self.t, self.force, self.l_mtc, self.sigma, where)

    @property
    def mode(self) -> str:
        return str(self.meta.get("mode", "isometric" if self.force is not None else "concentric"))

    @property
    def sample_rate(self) -> float:
        """Mean sampling rate [Hz]."""
        return (len(self.t) - 1) / (self.t[-1] - self.t[0])

    @property
    def sample_interval(self) -> float:
        """Largest sampling interval [s]."""
        return float(np.max(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """t_N - t_0 [s]."""
        return float(self.t[-1] - self.t[0])

    def output(self, mode: str | None = None) -> np.ndarray:
        """The tracked output of a ``mode`` experiment (default: the recording's own mode):
        the MTC length for concentric recordings, else (isometric, prescribed) the force."""
        mode = mode or self.mode
        out = self.l_mtc if mode == "concentric" else self.force
        if out is None:
            col = "l_mtc_m" if mode == "concentric" else "force_N"
            raise RecordingError(f"{self.source or 'recording'}: a {mode} reconstruction needs the {col} column")
        return out

    def with_meta(self, **changes: Any) -> Recording:
        """A copy with metadata entries set (None values are ignored)."""
        meta = dict(self.meta)
        meta.update({k: v for k, v in changes.items() if v is not None})
        return dataclasses.replace(self, meta=meta)


def _float_column(value, name: str, where: str) -> np.ndarray:
    """A read-only float copy: a recording is shared by every method that reconstructs from it."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise RecordingError(f"{where}: column {name} is not numeric") from None
    if arr.ndim != 1:
        raise RecordingError(f"{where}: column {name} must be one-dimensional, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _validate(t, force, l_mtc, sigma, where: str) -> None:
    # samples are counted from 1; in a CSV file with its header row, sample k is line k + 1
    if t.size < 3:
        raise RecordingError(f"{where}: needs at least 3 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise RecordingError(f"{where}: time_s has a non-finite value at sample {i + 1}")
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise RecordingError(
            f"{where}: time_s must be strictly increasing, but sample {i + 2} ({t[i + 1]:g} s) does not exceed "
            f"sample {i + 1} ({t[i]:g} s)"
        )
    if d.max() > MAX_SAMPLE_INTERVAL * (1 + 1e-9):
        i = int(np.argmax(d))
        raise RecordingError(
            f"{where}: sampling too coarse: {d[i] * 1e3:.4g} ms between samples {i + 1} and {i + 2}; at most "
            f"{MAX_SAMPLE_INTERVAL * 1e3:g} ms (>= {1 / MAX_SAMPLE_INTERVAL:g} Hz) shows the rise of the force"
        )
    if force is None and l_mtc is None:
        raise RecordingError(f"{where}: needs a force_N or an l_mtc_m column")
    for name, col in (("force_N", force), ("l_mtc_m", l_mtc), ("sigma", sigma)):
        if col is None:
            continue
        if col.shape != t.shape:
            raise RecordingError(f"{where}: column {name} has {col.size} samples but time_s has {t.size}")
        if not np.all(np.isfinite(col)):
            i = int(np.flatnonzero(~np.isfinite(col))[0])
            raise RecordingError(
                f"{where}: column {name} has a NaN or infinite value at sample {i + 1} (t = {t[i]:g} s)"
            )
    for name, col, ok, expected in (
        ("sigma", sigma, lambda c: (c >= 0) & (c <= 1), "a stimulation in [0, 1]"),
        ("l_mtc_m", l_mtc, lambda c: c > 0, "a positive length in metres"),
    ):
        if col is not None and not np.all(ok(col)):
            i = int(np.flatnonzero(~ok(col))[0])
            raise RecordingError(
                f"{where}: column {name} is {col[i]:g} at sample {i + 1} (t = {t[i]:g} s): expected {expected}"
            )


def read_recording(path: str | Path, **meta_overrides: Any) -> Recording:
    """Read a recording CSV and its JSON sidecar (if present); ``meta_overrides`` win.

    Raises:
        RecordingError: malformed CSV, missing or non-numeric columns, non-increasing time,
            NaN samples, sampling too coarse — each naming the file and the offending detail.
        FileNotFoundError: if the file does not exist.
    """
    import csv

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording {path} does not exist")
    try:
        # utf-8-sig: spreadsheet exports start with a byte-order mark
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{path}: not a text CSV (byte {exc.start} is not UTF-8); expected a header row and numbers"
        ) from None
    except csv.Error as exc:
        raise RecordingError(f"{path}: not a readable CSV ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise RecordingError(f"{path}: the file is empty")
    header = [h.strip() for h in rows[0]]
    if "time_s" not in header:
        raise RecordingError(f"{path}: missing column time_s (header is {', '.join(header)})")
    known = [c for c in ("time_s", "force_N", "l_mtc_m", "sigma") if c in header]
    data: dict[str, list[float]] = {c: [] for c in known}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise RecordingError(f"{path}: line {lineno} has {len(row)} fields, the header has {len(header)}")
        for c in known:
            cell = row[header.index(c)].strip()
            try:
                data[c].append(float(cell))
            except ValueError:
                raise RecordingError(f"{path}: line {lineno}, column {c}: {cell!r} is not a number") from None
    sidecar = path.with_suffix(".json")
    meta: dict[str, Any] = {}
    truth: dict[str, Any] = {}
    notes: list[str] = []
    if sidecar.is_file():
        try:
            doc = json.loads(sidecar.read_text(encoding="utf-8"))
        except UnicodeDecodeError as exc:
            raise RecordingError(f"{sidecar}: not a text JSON file (byte {exc.start} is not UTF-8)") from None
        except json.JSONDecodeError as exc:
            raise RecordingError(f"{sidecar}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
        if not isinstance(doc, dict):
            raise RecordingError(f"{sidecar}: expected a JSON object of metadata, got a {type(doc).__name__}")
        truth, notes = checked_truth(doc.pop("truth", None), f"{sidecar}", len(data["time_s"]))
        meta = _checked_meta(doc, f"{sidecar}")
    meta.update({k: v for k, v in meta_overrides.items() if v is not None})
    arr = {c: np.asarray(v, dtype=float) for c, v in data.items()}
    return Recording(
        t=arr["time_s"],
        force=arr.get("force_N"),
        l_mtc=arr.get("l_mtc_m"),
        sigma=arr.get("sigma"),
        meta=meta,
        truth=truth,
        source=str(path),
        warnings=tuple(notes),
    )


_META_TEXT = {"mode": ("isometric", "concentric", "prescribed"), "preset": None, "activation": None, "family": None}
_META_NUMBERS = ("l_mtc", "l_mtc_rel", "mass", "noise_sd")


def _checked_meta(doc: dict[str, Any], where: str) -> dict[str, Any]:
    """The sidecar's metadata with the types hillmj reads checked (the values are checked
    against the model where they are used, naming the sidecar)."""
    for key, allowed in _META_TEXT.items():
        value = doc.get(key)
        if value is None:
            continue
        if not isinstance(value, str):
            raise RecordingError(f"{where}: {key} = {value!r} is invalid: expected a string")
        if allowed is not None and value not in allowed:
            raise RecordingError(f"{where}: {key} = {value!r} is invalid: expected one of {', '.join(allowed)}")
    for key in _META_NUMBERS:
        value = doc.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise RecordingError(f"{where}: {key} = {value!r} is invalid: expected a number")
    return doc


def checked_truth(truth: Any, where: str, n_samples: int) -> tuple[dict[str, Any], list[str]]:
    """A sidecar's ``truth`` with every part hillmj scores with checked: ``(the usable truth,
    warnings naming what was dropped)``. A malformed truth is never an error, because it is
    never used to reconstruct; it only means that part of the scoring is skipped."""
    if truth is None or truth == {}:
        return {}, []
    if not isinstance(truth, dict):
        return {}, [f"{where}: truth is a {type(truth).__name__}, expected an object; scoring against it is skipped"]
    kept = dict(truth)
    notes = []

    def drop(key: str, why: str) -> None:
        kept.pop(key, None)
        notes.append(f"{where}: truth.{key} {why}; scoring that uses it is skipped")

    if "stimulation" in kept:
        s = kept["stimulation"]
        try:
            if not isinstance(s, dict):
                raise TypeError(f"is a {type(s).__name__}, expected an object with kind, times and values")
            missing = [k for k in ("kind", "times", "values") if k not in s]
            if missing:
                raise KeyError(f"lacks {', '.join(missing)}")
            for k in ("times", "values"):
                if not isinstance(s[k], list) or not all(_is_number(x) for x in s[k]):
                    raise TypeError(f"{k} = {s[k]!r} is not a list of numbers")
            Stimulation(s["kind"], np.asarray(s["times"], float), np.asarray(s["values"], float))
        except (TypeError, KeyError, ValueError) as exc:
            drop("stimulation", f"is invalid ({exc.args[0] if exc.args else exc})")
    if "noise" in kept:
        noise = kept["noise"]
        bad = (
            [f"is a {type(noise).__name__}"]
            if not isinstance(noise, dict)
            else [f"{k} = {v!r}" for k, v in noise.items() if not (_is_number(v) and v >= 0)]
        )
        if bad:
            drop("noise", f"is invalid ({', '.join(bad)}; expected standard deviations >= 0)")
    for key in ("muscle", "artefacts"):
        if key in kept and not isinstance(kept[key], dict):
            drop(key, f"is a {type(kept[key]).__name__}, expected an object")
    if isinstance(kept.get("muscle"), dict) and not isinstance(kept["muscle"].get("variant", ""), str):
        drop("muscle", f"variant = {kept['muscle']['variant']!r} is not a string")
    if "clean_output" in kept:
        c = kept["clean_output"]
        if not isinstance(c, list) or len(c) != n_samples or not all(_is_number(x) for x in c):
            drop("clean_output", f"is not a list of {n_samples} numbers (one per sample)")
    return kept, notes


def _is_number(x: Any) -> bool:
    """A finite JSON number that fits a double (JSON integers are unbounded: np.isfinite refuses
    one beyond int64, a float() beyond 1.8e308 overflows)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return abs(x) <= sys.float_info.max if isinstance(x, int) else math.isfinite(x)


def recording_columns(rec: Recording, include_sigma: bool = True) -> dict[str, np.ndarray]:
    """The CSV columns of a recording."""
    cols: dict[str, np.ndarray] = {"time_s": rec.t}
    if rec.force is not None:
        cols["force_N"] = rec.force
    if rec.l_mtc is not None:
        cols["l_mtc_m"] = rec.l_mtc
    if include_sigma and rec.sigma is not None:
        cols["sigma"] = rec.sigma
    return cols


def write_recording(out: OutputDir, name: str, rec: Recording, include_truth: bool = True) -> tuple[Path, Path]:
    """Write ``<name>.csv`` and its ``<name>.json`` sidecar (metadata, and truth if asked)."""
    csv_path = out.write_csv(f"{name}.csv", recording_columns(rec, include_sigma=include_truth))
    doc = dict(rec.meta)
    if include_truth and rec.truth:
        doc["truth"] = rec.truth
    json_path = out.write_json(f"{name}.json", doc)
    return csv_path, json_path


def _bundled_root() -> Path:
    from importlib import resources

    return Path(str(resources.files("hillmj") / "data" / "recordings"))


def bundled_sets() -> dict[str, list[str]]:
    """The named sets of bundled recordings (``index.json``): ``clean``, ``artefact``,
    ``pattern``, ``concentric`` and ``default`` (what ``make demo`` reconstructs)."""
    index = json.loads((_bundled_root() / "index.json").read_text(encoding="utf-8"))
    return {**index["sets"], "default": list(index["default"])}


def bundled_recordings(name: str | None = None) -> list[Path]:
    """CSV files of the recordings shipped with hillmj (``hillmj/data/recordings``): all of
    them (sorted), or those of a set of :func:`bundled_sets` in the set's order."""
    root = _bundled_root()
    if name is None:
        return sorted(p for p in root.iterdir() if p.name.endswith(".csv"))
    sets = bundled_sets()
    if name not in sets:
        raise ValueError(f"unknown set of bundled recordings {name!r}: expected one of {', '.join(sets)}")
    return [root / f"{stem}.csv" for stem in sets[name]]


def stimulation_from_truth(truth: dict[str, Any]) -> Stimulation:
    """The generating stimulation recorded in a sidecar's ``truth``."""
    s = truth["stimulation"]
    return Stimulation(s["kind"], np.asarray(s["times"], float), np.asarray(s["values"], float))


# ------------------------------------------------------------------------------------------
# the noise level

NOISE_WINDOW_S = 0.1
"""Length [s] of the windows :func:`estimate_noise` detrends: long against the noise's
correlation (an AR(1) of 20 ms, a 100 Hz recording resampled to 500 Hz), short against the
force's curvature on a plateau or at rest."""

_NOISE_MAX_WINDOW = 100  # samples per window: above, the window is decimated into interleaved ones
_NOISE_DETREND = 2  # polynomial degree removed per window
_NOISE_MIN_WINDOW = 20  # samples per window at least: at 100 Hz, 0.2 s (the lags an AR(1) of 20 ms needs)
_NOISE_WHITE_LAG1 = 0.35  # white synthetic 500 Hz recordings of 0.05 N show lag-1 0.00-0.26 (signal left over)
_NOISE_KEEP = 2.0  # windows kept: residual power up to this many times the quietest quarter's


@dataclass(frozen=True)
class NoiseEstimate:
    """The noise standard deviation of a recording's output, and where it comes from.

    Attributes:
        sd: standard deviation [output units: N or m].
        source: ``"estimated"``, ``"option"`` (``--noise-sd``) or ``"sidecar"`` (``noise_sd``).
        detail: how it was obtained, for the report.
        lag1: estimated lag-1 autocorrelation of the noise (nan if not estimated).
        long_run_sd: the SD that averages over many samples see, √(Σ_k γ(k)), taken as an
            AR(1)'s with correlation ``lag1``: ``sd``·√((1+ρ)/(1-ρ)) (= ``sd`` for white noise;
            an overestimate for resampled data, whose correlation falls faster). The band of σ
            is determined by the force's slow content, so it uses this one.
    """

    sd: float
    source: str
    detail: str
    lag1: float = float("nan")
    long_run_sd: float = float("nan")

    def __post_init__(self) -> None:
        if math.isnan(self.long_run_sd):
            object.__setattr__(self, "long_run_sd", float(self.sd))

    def band_sd(self, sample_interval: float, window_s: float) -> float:
        """The SD of white noise with the same power as this noise over the frequencies a
        running mean of ``window_s`` passes, 0 to 1/(2 window): what the band of σ's running
        mean sees. For an AR(1) of correlation ρ, the mean of its spectral density over
        ω ∈ [0, ω_c], ω_c = π h/window: sd²·2 arctan((1+ρ)/(1-ρ) · tan(ω_c/2))/ω_c (sd² for
        white noise, the long-run variance for a window much longer than the correlation).
        The long-run SD alone made the 100 Hz bands 1.5× too wide (98.8 % coverage)."""
        rho = self.lag1 if math.isfinite(self.lag1) and self.long_run_sd > self.sd else 0.0
        if rho <= 0.0:
            return float(self.sd)
        wc = min(math.pi, math.pi * sample_interval / window_s) if window_s > 0 else math.pi
        ratio = 2.0 * math.atan((1.0 + rho) / (1.0 - rho) * math.tan(0.5 * wc)) / wc
        return float(self.sd * math.sqrt(ratio))


def white_noise_sd(y: np.ndarray) -> float:
    """The SD of white noise on ``y`` from the median absolute second difference: exact for white
    noise and blind to the few samples of a rise; far too low for correlated noise."""
    y = np.asarray(y, dtype=float)
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    return float(np.median(np.abs(d2)) / (0.6745 * math.sqrt(6.0)))


def estimate_noise(t: np.ndarray, y: np.ndarray, *, window_s: float = NOISE_WINDOW_S) -> NoiseEstimate:
    """The marginal noise SD of ``y``, from the quiet stretches of the recording, robust to
    coloured noise and to data resampled from a coarser rate.

    Why not differences: the median of |Δ²y| assumes white noise. Noise correlated between
    samples (a filter in the amplifier, an AR(1) drift, a 100 Hz recording interpolated to
    500 Hz) has small differences, and that estimate came out 20-1000× too low.

    How: the record is cut into windows of ``window_s``; a quadratic is removed from each (the
    force's own slow change); windows whose residual power is more than twice that of the
    quietest quarter of the windows are dropped (a rise or a fall, not noise). The pooled
    residual autocovariance ĉ(k) at lags k = 0..K is a known linear map of the noise's autocovariance γ (detrending a window is the
    projection I - P, so E[r rᵀ] = (I - P) Γ (I - P)); solving ĉ = A γ for γ(0..K) with
    γ(k) = 0 beyond K undoes the detrending's loss for correlated noise. K is a third of the
    window. Where the lag-1 correlation found is below 0.35 (what the detrending leaves of a
    white record's signal), the noise is taken as white and the median absolute second
    difference used: exact for white noise and blind to the few samples of a rise. Accuracy on seeded synthetic forces (tests/test_recordings.py, docs/control.md):
    within 0.75-1.25 of the true SD for white, AR(1) and resampled noise.
    Noise correlated over longer than about a third of the window is not separable from the
    signal by any estimator that sees one recording; its SD comes out low (pass it with
    ``--noise-sd``).

    Returns a :class:`NoiseEstimate` (sd 0.0 for a noise-free record).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    h = float(np.median(np.diff(t)))
    n = max(int(round(window_s / h)), _NOISE_MIN_WINDOW)
    stride = 1
    if n > _NOISE_MAX_WINDOW:
        # a 10 kHz record: interleaved sub-series keep the windows' cost bounded
        stride = int(math.ceil(n / _NOISE_MAX_WINDOW))
        n = int(math.ceil(n / stride))
    hop = max(1, n // 4)  # overlapping windows: more of them fit between a recording's transitions
    segments = []
    for s in range(stride):
        ys = y[s::stride]
        if ys.shape[0] >= n:
            starts = np.arange(0, ys.shape[0] - n + 1, hop)
            segments.append(ys[starts[:, None] + np.arange(n)[None, :]])
    if not segments:
        n = y.shape[0]
        segments = [y[None, :]]
    Y = np.vstack(segments)
    x = np.linspace(-1.0, 1.0, n)
    V = np.vander(x, _NOISE_DETREND + 1)
    Q, _ = np.linalg.qr(V)
    R = Y - (Y @ Q) @ Q.T
    power = np.mean(R * R, axis=1)
    quiet = float(np.quantile(power, 0.25))
    if not quiet > 0.0:
        return NoiseEstimate(
            0.0, "estimated", "the recording is noise-free (its quiet stretches are exact polynomials)"
        )
    # a window holding a rise or a fall has many times the power of the quietest quarter
    R = R[power <= _NOISE_KEEP * quiet]
    K = max(1, min(n // 3, n - _NOISE_DETREND - 2))
    c = np.array([np.mean(np.sum(R[:, : n - k] * R[:, k:], axis=1)) / n for k in range(K + 1)])
    A = _detrended_autocovariance_map(Q, K)
    gamma = np.linalg.lstsq(A, c, rcond=None)[0]
    var = float(gamma[0])
    if not var > 0.0:
        # the correction failed (too few windows): the uncorrected white-noise value
        var = float(c[0]) * n / (n - _NOISE_DETREND - 1)
    sd = math.sqrt(var)
    lag1 = float(gamma[1] / gamma[0]) if gamma[0] > 0 and K >= 1 else float("nan")
    if math.isfinite(lag1):
        # the least-squares γ is not held to |γ(1)| <= γ(0): a correlation of 1 or more is no noise's
        lag1 = min(max(lag1, -0.99), 0.99)
    # the long-run SD of an AR(1) with that lag-1 correlation: summing the estimated γ(k) over
    # lags instead picks up the signal the detrending leaves (1.3-2.8× on white bundled records)
    every = f", every {stride}th sample" if stride > 1 else ""
    if not (math.isfinite(lag1) and lag1 >= _NOISE_WHITE_LAG1):
        # white noise (lags below _NOISE_WHITE_LAG1 are what the detrending leaves of the signal):
        # the median of |Δ²y| is exact for it and blind to the few samples of a rise
        white = white_noise_sd(y)
        detail = (f"estimated as white noise (lag-1 correlation {lag1:.2f} in {R.shape[0]} of {Y.shape[0]} detrended "
                  f"windows of {n * stride * h:.3g} s{every}) from the median absolute second difference")  # fmt: skip
        return NoiseEstimate(white, "estimated", detail, lag1, white)
    rho = min(lag1, 0.99)
    long_run = sd * math.sqrt((1.0 + rho) / (1.0 - rho))
    detail = (f"estimated from {R.shape[0]} of {Y.shape[0]} windows of {n * stride * h:.3g} s{every} (quadratic "
              f"detrend, corrected for the noise's autocorrelation over {K} lags; lag-1 correlation {lag1:.2f})")  # fmt: skip
    return NoiseEstimate(sd, "estimated", detail, lag1, long_run)


def _detrended_autocovariance_map(Q: np.ndarray, K: int) -> np.ndarray:
    """A[k, j] = E[(1/n) Σ_i r_i r_i+k] per unit γ(j), r = (I - QQᵀ) e for noise e whose
    autocovariance is 1 at lag ±j and 0 elsewhere (k, j = 0..K)."""
    n = Q.shape[0]
    M = np.eye(n) - Q @ Q.T
    A = np.empty((K + 1, K + 1))
    for j in range(K + 1):
        T = np.eye(n, k=j) + (np.eye(n, k=-j) if j else 0.0)
        C = M @ T @ M
        for k in range(K + 1):
            A[k, j] = np.trace(C, offset=k) / n
    return A
