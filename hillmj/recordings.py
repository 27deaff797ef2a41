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
]

MAX_SAMPLE_INTERVAL = 5e-3
"""Coarsest sampling accepted [s]: the reconstructions discretise σ on the recording grid, and
the activation time constants (τ = 25 ms, 1/m ≈ 70-100 ms) and the electro-mechanical delay
(10-50 ms) need at least 200 Hz."""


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
            f"{MAX_SAMPLE_INTERVAL * 1e3:g} ms (>= {1 / MAX_SAMPLE_INTERVAL:g} Hz) resolves the activation dynamics"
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
_META_NUMBERS = ("l_mtc", "l_mtc_rel", "mass")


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
