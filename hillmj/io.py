"""File output at the edges: output directories that never overwrite silently, atomic writes.

Every writer goes through :class:`OutputDir`: it refuses a file that already exists unless
``force`` was given, and writes to a temporary sibling that is renamed into place only once
complete, so an interrupted run never leaves a half-written file that looks like a result.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["OutputDir", "OutputExistsError", "write_csv", "read_csv_columns", "read_parameter_table"]


class OutputExistsError(FileExistsError):
    """An output file exists and ``force`` was not given."""


class OutputDir:
    """A directory receiving result files.

    Args:
        path: the directory (created if missing).
        force: allow replacing existing files.
    """

    def __init__(self, path: str | os.PathLike, force: bool = False):
        self.root = Path(path)
        self.force = force
        if self.root.exists() and not self.root.is_dir():
            raise OutputExistsError(f"output path {self.root} exists and is not a directory")

    def check(self, names: Iterable[str]) -> None:
        """Raise before any work if one of ``names`` would be overwritten without force."""
        if self.force:
            return
        existing = [n for n in names if (self.root / n).exists()]
        if existing:
            raise OutputExistsError(
                f"{self.root} already contains {', '.join(existing)}; pass --force (force=True) to overwrite"
            )

    def _target(self, name: str) -> Path:
        target = self.root / name
        if target.exists() and not self.force:
            raise OutputExistsError(f"{target} exists; pass --force (force=True) to overwrite")
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def _atomic(self, name: str, write) -> Path:
        target = self._target(name)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
        os.close(fd)
        try:
            write(tmp)
            # mkstemp creates the file private (0600); results get the usual umask permissions
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return target

    def write_text(self, name: str, text: str) -> Path:
        return self._atomic(name, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))

    def write_json(self, name: str, obj: Any) -> Path:
        # strict JSON: a non-finite number (a failed method's objective) is written as null
        return self.write_text(name, json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False) + "\n")

    def write_csv(self, name: str, columns: Mapping[str, Any], float_format: str = "%.10g") -> Path:
        return self._atomic(name, lambda tmp: write_csv(tmp, columns, float_format))

    def write_figure(self, name: str, fig, dpi: int = 120) -> Path:
        fmt = Path(name).suffix.lstrip(".") or "png"
        return self._atomic(name, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))

    def write_bytes_from(self, name: str, writer) -> Path:
        """Call ``writer(tmp_path)`` and move the finished file into place."""
        return self._atomic(name, writer)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _finite(o: Any):
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if np.isfinite(o) else None
    return o


def _json_default(o: Any):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    return str(o)


def write_csv(path: str | os.PathLike, columns: Mapping[str, Any], float_format: str = "%.10g") -> None:
    """Write equal-length columns (numbers, booleans or strings) with a header row."""
    import csv

    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    lengths = {a.shape[0] for a in arrays}
    if len(lengths) > 1:
        raise ValueError(f"CSV columns have different lengths: {dict(zip(names, [a.shape[0] for a in arrays]))}")

    def fmt(a: np.ndarray):
        if a.dtype.kind in "iub":
            return [str(int(x)) for x in a]
        if a.dtype.kind == "f":
            return [float_format % x for x in a]
        return [str(x) for x in a]

    cols = [fmt(a) for a in arrays]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows(zip(*cols))


def read_csv_columns(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header row into named float columns."""
    arr = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    return {n: np.atleast_1d(arr[n]) for n in arr.dtype.names}


def read_parameter_table(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """Per-name parameter values from a JSON or CSV file: ``{name: {parameter: value text}}``.

    Accepted layouts: JSON ``{"name": {"parameter": value, ...}, ...}``; a long CSV with the
    columns ``actuator, parameter, value`` (any further column, such as ``source``, is ignored:
    the table ``hillmj convert`` writes reads back); a wide CSV with an ``actuator`` column and
    one column per parameter (empty cells are skipped). Values stay text for the caller to check.

    Raises:
        ValueError: naming the file, for a file that is missing, unreadable, or in none of these
            layouts.
    """
    import csv

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the parameter table ({exc})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
            raise ValueError(f'{path}: expected a JSON object {{"actuator": {{"parameter": value}}}}')
        return {str(k): {str(p): str(v) for p, v in row.items()} for k, row in data.items()}
    rows = list(csv.DictReader(text.splitlines()))
    columns = set(rows[0]) if rows else set()
    if "actuator" not in columns:
        raise ValueError(
            f"{path}: expected a CSV with an 'actuator' column (and parameter columns, or 'parameter' and 'value')"
        )
    out: dict[str, dict[str, str]] = {}
    if {"parameter", "value"} <= columns:
        for row in rows:
            out.setdefault(row["actuator"], {})[row["parameter"]] = row["value"]
    else:
        for row in rows:
            out.setdefault(row["actuator"], {}).update(
                {k: v for k, v in row.items() if k != "actuator" and v not in ("", None)}
            )
    return out
