"""File output at the edges: output directories that never overwrite silently, results that
are whole or absent.

Every writer goes through :class:`OutputDir`: it refuses a file that already exists unless
``force`` was given. A command's results are one transaction (``with OutputDir(...) as out``):
they appear together, replacing the earlier result as a whole, or not at all; and one
transaction at a time writes to a directory.
"""

from __future__ import annotations

import errno
import glob
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "OutputDir",
    "OutputExistsError",
    "OutputLocationError",
    "OutputInUseError",
    "write_csv",
    "read_csv_columns",
    "read_parameter_table",
    "read_muscle_parameters",
    "remember_interrupts",
    "interrupted",
]


# -- Ctrl-C that cannot be lost on the way -------------------------------------------------
# Python raises KeyboardInterrupt wherever the main thread is when SIGINT arrives. Raised inside
# a weakref callback, a __del__ or another finaliser (numba's type cache runs one whenever the
# garbage collector frees a type), it is printed as "Exception ignored in ..." and dropped, and
# the run goes on as if nothing had happened: it would finish and commit its results after the
# user pressed Ctrl-C. The handler remembers the interrupt, so that OutputDir.commit (and the
# CLI at a command's end) can raise it again.

_interrupted = False


def _remembering_handler(signum, frame) -> None:
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def remember_interrupts() -> None:
    """Have SIGINT remembered as well as raised, where Python's own handler is in place (the CLI
    calls this): a transaction then refuses to commit after a Ctrl-C whose KeyboardInterrupt was
    lost. A no-op outside the main thread, or where SIGINT is ignored or has another handler."""
    global _interrupted
    _interrupted = False
    if threading.current_thread() is threading.main_thread():
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _remembering_handler)
            if sys.unraisablehook is not _quiet_when_remembered:
                global _unraisablehook
                _unraisablehook = sys.unraisablehook
                sys.unraisablehook = _quiet_when_remembered


_unraisablehook = sys.unraisablehook


def _quiet_when_remembered(unraisable) -> None:
    # the dropped KeyboardInterrupt is remembered and ends the run with the CLI's one line:
    # Python's "Exception ignored in ..." traceback would only be noise before it
    if _interrupted and isinstance(unraisable.exc_value, KeyboardInterrupt):
        return
    _unraisablehook(unraisable)


def interrupted() -> bool:
    """Whether SIGINT arrived since :func:`remember_interrupts`, whether or not its
    KeyboardInterrupt got through."""
    return _interrupted


class OutputExistsError(FileExistsError):
    """An output file exists and ``force`` was not given."""


class OutputLocationError(OSError):
    """The output location cannot hold results (not a directory, not writable, ...)."""


class OutputInUseError(OutputLocationError):
    """Another run's transaction is writing to the output directory."""


_STAGING_TAG = ".hillmj-"
_LOCK_TAG = ".hillmj.lock"


class OutputDir:
    """A directory receiving result files.

    Used as a context manager it is a transaction: every file goes into a hidden sibling
    directory (created on entry, so an unwritable location fails before any work), which
    replaces the directory in one atomic exchange (Linux ``renameat2(RENAME_EXCHANGE)``) when
    the block ends without an error. The user's own files in the directory are carried over as
    hard links (same inode, content and timestamps untouched). After an interruption or failure
    at any point the directory holds the complete old result or the complete new one. Where
    the exchange is impossible (no ``renameat2``, the directory is a mount point or the current
    working directory, hard links refused, a parent that is not writable) the new files replace
    the old ones one by one, each atomically, and :meth:`commit` warns that the set was not
    replaced as a whole. From entry to the end of the block the transaction holds a lock on the
    directory (``flock`` on a hidden file beside it, released with the process however it ends):
    a second transaction on the directory, in any process, fails on entry, before its work.

    Without ``with``, each write goes straight into the directory, atomically per file: that is
    for stores whose files must survive an interruption (checkpoints, sweep chunks).

    Args:
        path: the directory (created if missing).
        force: allow replacing existing files.

    Raises:
        OutputLocationError: naming the path, if it exists and is not a directory.
        OutputInUseError: on entry, naming the directory and the process id of the run whose
            transaction holds it.
    """

    def __init__(self, path: str | os.PathLike, force: bool = False):
        self.root = Path(path)
        self.force = force
        if self.root.exists() and not self.root.is_dir():
            raise OutputLocationError(f"output path {self.root} exists and is not a directory")
        self._stage: Path | None = None
        self._written: set[str] = set()
        self._discard: set[str] = set()
        self._created: list[Path] = []
        self._lock: _Lock | None = None

    # -- the transaction ------------------------------------------------------------------

    def __enter__(self) -> OutputDir:
        if self._stage is not None:
            raise RuntimeError(f"the output transaction on {self.root} is already open")
        self._written.clear()
        self._discard.clear()
        root = _absolute(self.root)
        try:
            _make_parents(root, self._created)
            self._lock = _Lock.take(root)
            self._stage = _open_stage(root)
        except BaseException:
            self.abort()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()

    def commit(self) -> None:
        """Put this run's files in place (see the class docs); called by a clean ``with`` exit.

        Raises:
            KeyboardInterrupt: after dropping this run's files, if Ctrl-C came during the run
                but its KeyboardInterrupt was lost on the way (:func:`remember_interrupts`).
        """
        if interrupted():
            self.abort()
            raise KeyboardInterrupt
        stage, self._stage = self._require_stage(), None
        try:
            _commit(stage, _absolute(self.root), self._written, self._discard)
        finally:
            # whatever is left there is this run's unused stage or, after the exchange, the old result
            shutil.rmtree(stage, ignore_errors=True)
            self._release()
            self._created.clear()

    def abort(self) -> None:
        """Drop this run's files; the directory keeps what it held. Called when ``with`` fails."""
        stage, self._stage = self._stage, None
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        self._release()
        for d in reversed(self._created):  # directories made only to hold the stage
            try:
                d.rmdir()
            except OSError:
                break
        self._created.clear()

    def discard(self, name: str) -> None:
        """Leave the earlier run's file ``name`` out of the committed directory (a stale result);
        outside a transaction, delete it now (and its directory, if that becomes empty)."""
        rel = _relative(name)
        if self._stage is not None:
            self._discard.add(rel)
            return
        _remove_files(_absolute(self.root), {rel})

    def _release(self) -> None:
        lock, self._lock = self._lock, None
        if lock is not None:
            lock.release()

    def _require_stage(self) -> Path:
        if self._stage is None:
            raise RuntimeError(f"no output transaction is open on {self.root} (use `with OutputDir(...)`)")
        return self._stage

    # -- writing --------------------------------------------------------------------------

    def check(self, names: Iterable[str]) -> None:
        """Raise before any work if one of ``names`` would be overwritten without force."""
        if self.force:
            return
        existing = [n for n in names if (self.root / n).exists()]
        if existing:
            raise OutputExistsError(
                f"{self.root} already contains {', '.join(existing)}; pass --force (force=True) to overwrite"
            )

    def _target(self, name: str, durable: bool = False) -> tuple[Path, Path]:
        """(where the bytes go now, where the file will be)."""
        final = self.root / name
        if final.exists() and not self.force:
            raise OutputExistsError(f"{final} exists; pass --force (force=True) to overwrite")
        if self._stage is None or durable:
            where = final
        else:
            rel = _relative(name)
            self._written.add(rel)
            self._discard.discard(rel)
            where = self._stage / rel
        try:
            where.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputLocationError(f"cannot create the output directory {final.parent}: {exc.strerror}") from None
        return where, final

    def _atomic(self, name: str, write, durable: bool = False) -> Path:
        where, final = self._target(name, durable)
        fd, tmp = tempfile.mkstemp(prefix=f".{where.name}.", suffix=".part", dir=where.parent)
        os.close(fd)
        try:
            write(tmp)
            # mkstemp creates the file private (0600); results get the usual umask permissions
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, where)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return final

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

    def write_bytes_from(self, name: str, writer, durable: bool = False) -> Path:
        """Call ``writer(tmp_path)`` and move the finished file into place; ``durable`` puts it
        into the directory at once, even inside a transaction (a checkpoint that must outlive an
        interruption of the run that writes it)."""
        return self._atomic(name, writer, durable)


def _absolute(path: Path) -> Path:
    # the real directory: a symlinked output directory is replaced behind its link
    return Path(os.path.realpath(path))


def _relative(name: str) -> str:
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise ValueError(f"output name {name!r} is invalid: expected a relative path inside the output directory")
    return rel.as_posix()


def _make_parents(root: Path, created: list[Path]) -> None:
    """Create the missing parents of ``root``, recording them in ``created`` (for :meth:`OutputDir.abort`)."""
    missing = []
    for d in [root.parent, *root.parent.parents]:
        if d.exists():
            break
        missing.append(d)
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputLocationError(f"cannot create the output directory {d}: {exc.strerror}") from None
        created.append(d)


def _open_stage(root: Path) -> Path:
    """Create the hidden sibling that receives a run's files; the probe of the location."""
    if not root.parent.is_dir():
        raise OutputLocationError(f"cannot write results to {root}: {root.parent} is not a directory")
    _remove_abandoned_stages(root)
    prefix = f".{root.name}{_STAGING_TAG}{os.getpid()}."
    for base in (root.parent, root):  # beside the directory; inside it if only it is writable
        try:
            stage = Path(tempfile.mkdtemp(prefix=prefix, dir=base))
        except OSError:
            continue
        try:
            os.chmod(stage, (root.stat().st_mode if root.is_dir() else 0o777 & ~_umask()) & 0o7777)
        except OSError:
            pass
        return stage
    reason = "is not writable" if root.exists() else "cannot be created"
    raise OutputLocationError(f"cannot write results to {root}: the directory {reason}")


class _Lock:
    """An exclusive ``flock`` on a hidden file beside the output directory (inside it where only
    the directory is writable, as for the stage), which holds the process id of its owner.

    The kernel releases it when its process ends in any way, so a killed run leaves no lock
    behind, at most the file, which the next run takes over.
    """

    def __init__(self, fd: int, path: Path):
        self.fd, self.path = fd, path

    @classmethod
    def take(cls, root: Path) -> _Lock | None:
        """The lock on ``root``; None where no lock file can be created (then :func:`_open_stage`
        fails too, with its message) or the file system has no locks.

        Raises:
            OutputInUseError: another transaction holds it.
        """
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: transactions are not serialised
            return None
        for path in (root.parent / f".{root.name}{_LOCK_TAG}", root / _LOCK_TAG):
            while True:
                try:
                    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
                except OSError:
                    break  # not writable here: the next place
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                    os.close(fd)
                    who = "another transaction of this process" if owner == str(os.getpid()) else "another run"
                    raise OutputInUseError(
                        f"{root} is in use: {who} (pid {owner}) is writing its results there; wait for it to "
                        "finish or choose another output directory"
                    ) from None
                except OSError:
                    os.close(fd)
                    return None  # a file system without locks
                # the owner removes the file before it lets go: if it did between our open and our
                # lock, ours is on a removed file and another run may hold the one now there
                try:
                    current = os.stat(path)
                except FileNotFoundError:
                    current = None
                if current is None or not os.path.samestat(os.fstat(fd), current):
                    os.close(fd)
                    continue
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return cls(fd, path)
        return None

    def release(self) -> None:
        try:
            self.path.unlink()  # while still held: see take
        except OSError:
            pass
        os.close(self.fd)


def _remove_abandoned_stages(root: Path) -> None:
    """Stages of runs that were killed before they could clean up (their process is gone)."""
    for base in (root.parent, root):
        try:
            candidates = list(base.glob(f".{glob.escape(root.name)}{_STAGING_TAG}*"))
        except OSError:
            continue
        for stage in candidates:
            try:
                pid = int(stage.name[len(root.name) + 1 + len(_STAGING_TAG) :].split(".")[0])
            except ValueError:
                continue
            if pid != os.getpid() and not _alive(pid):
                shutil.rmtree(stage, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _commit(stage: Path, root: Path, written: set[str], discard: set[str]) -> None:
    inside = stage.parent == root
    if not inside and not root.exists():
        try:
            os.rename(stage, root)  # a new directory: one rename
            return
        except OSError:
            pass  # it appeared meanwhile: exchange below
    if not inside and not _cwd_within(root):
        try:
            _link_preserved(root, stage, written | discard)
            _exchange(stage, root)
        except OSError:
            pass  # fall back to replacing file by file, below
        else:
            return  # the old directory is at ``stage`` now; commit removes it
    _replace_files(stage, root, written, discard)
    warnings.warn(
        f"{root}: the results were replaced file by file, not as one set (an interruption now could "
        "have mixed old and new files)",
        stacklevel=3,
    )


def _cwd_within(root: Path) -> bool:
    # exchanging the directory a shell sits in would leave that shell in the deleted old one
    try:
        Path.cwd().resolve().relative_to(root)
    except (ValueError, OSError):
        return False
    return True


def _link_preserved(root: Path, stage: Path, replaced: set[str]) -> None:
    """Hard-link every entry of ``root`` that this run neither writes nor discards into ``stage``."""
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = Path(dirpath).relative_to(root)
        dirnames[:] = [d for d in dirnames if not (rel_dir == Path(".") and _STAGING_TAG in d)]
        for d in list(dirnames):
            if os.path.islink(os.path.join(dirpath, d)):
                filenames.append(d)  # a symlink to a directory is carried over as the link
                dirnames.remove(d)
        target_dir = stage / rel_dir
        if not filenames and not dirnames and rel_dir != Path("."):
            target_dir.mkdir(parents=True, exist_ok=True)  # the user's empty directory
        for f in filenames:
            rel = (rel_dir / f).as_posix()
            if rel in replaced:
                continue
            target_dir.mkdir(parents=True, exist_ok=True)
            src = os.path.join(dirpath, f)
            if os.path.islink(src):
                os.symlink(os.readlink(src), target_dir / f)
            else:
                os.link(src, target_dir / f, follow_symlinks=False)


def _exchange(a: Path, b: Path) -> None:
    """Swap two directory entries atomically (Linux renameat2 with RENAME_EXCHANGE)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), str(b))


def _replace_files(stage: Path, root: Path, written: set[str], discard: set[str]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    for rel in sorted(written):
        target = root / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, target)
    _remove_files(root, discard - written)


def _remove_files(root: Path, names: set[str]) -> None:
    for rel in sorted(names):
        (root / rel).unlink(missing_ok=True)
        parent = (root / rel).parent
        while parent != root and parent.is_dir() and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent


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


def _parameter_text(path: Path) -> tuple[str, Any]:
    """The text of a parameter file and, for a ``.json`` one, its decoded document."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the parameter table ({exc})") from None
    if path.suffix.lower() != ".json":
        return text, None
    try:
        return text, json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None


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
    text, data = _parameter_text(path)
    if data is not None:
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


def read_muscle_parameters(path: str | os.PathLike) -> dict[str, Any]:
    """One muscle's parameter file: ``{name: value}`` as written, for the caller to check.

    Accepted layouts (``--params FILE`` of every command that takes a muscle): JSON
    ``{"name": value, ...}`` with numbers and the texts ``preset``, ``activation``,
    ``hatze_form``; or a CSV with the columns ``name, value`` (``parameter, value`` as
    ``hillmj convert`` writes them is read too; further columns such as ``unit`` or ``source``
    are ignored), whose values stay text. What the names mean is
    :func:`hillmj.presets.apply_parameters`'.

    Raises:
        ValueError: naming the file, for a file that is missing, unreadable, in neither layout,
            or that names a parameter twice.
    """
    import csv

    path = Path(path)
    text, data = _parameter_text(path)
    if data is not None:
        if not isinstance(data, dict) or any(isinstance(v, (dict, list)) for v in data.values()):
            raise ValueError(f'{path}: expected a JSON object {{"name": value, ...}} of one muscle\'s parameters')
        return {str(k): v for k, v in data.items()}
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    header = [h.strip() for h in rows[0]] if rows else []
    if "actuator" in header:
        raise ValueError(
            f"{path}: a per-actuator table (an 'actuator' column, as hillmj convert reads): expected one muscle's "
            "name,value rows"
        )
    key = "name" if "name" in header else "parameter"
    if key not in header or "value" not in header:
        raise ValueError(
            f"{path}: expected a CSV with the columns name,value (header is {', '.join(header) or 'empty'})"
        )
    i_name, i_value = header.index(key), header.index("value")
    out: dict[str, Any] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: line {lineno} has {len(row)} fields, the header has {len(header)}")
        name = row[i_name].strip()
        if name in out:
            raise ValueError(f"{path}: line {lineno} names {name!r} a second time")
        out[name] = row[i_value].strip()
    return out
