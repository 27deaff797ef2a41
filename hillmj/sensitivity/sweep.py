"""Running a model over many parameter samples: in-process, on local worker processes, or on Dask.

:func:`run_sweep` evaluates ``model(X_chunk) -> Y_chunk`` over the rows of a sample matrix in
chunks. By default the chunks go to worker processes on this machine (one per core); given a
scheduler address (``"tcp://host:8786"``) or a ``dask.distributed.Client`` they go to a Dask
cluster instead. With a ``store`` directory every finished chunk is written there at once
(atomically), and a later call with the same samples and model resumes: only the missing
chunks are computed. A manifest guards against resuming a different sweep into the same
directory.

This module is the one place of the sensitivity package that touches files (the store) and
shows progress (a tqdm bar on stderr, off unless ``progress=True``); the models and the
estimators are pure.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from ..io import OutputDir

__all__ = ["run_sweep", "SweepStore", "default_workers"]

Model = Callable[[np.ndarray], np.ndarray]


def default_workers() -> int:
    """Worker processes used by default: one per core the process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _fingerprint(x: np.ndarray, model: Model, chunk_size: int) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(x, dtype=float).tobytes())
    h.update(str(x.shape).encode())
    h.update(str(chunk_size).encode())
    try:
        h.update(pickle.dumps(model, protocol=4))
    except Exception:  # noqa: BLE001 - an unpicklable model is identified by its repr
        h.update(repr(model).encode())
    return h.hexdigest()


class SweepStore:
    """A directory holding the finished chunks of one sweep (``chunk_00000.npy``, ...).

    Args:
        path: the directory (created if missing).
        fingerprint: identifies the samples, the model and the chunking.
        n_chunks: number of chunks of the sweep.

    Raises:
        ValueError: if the directory holds chunks of a different sweep.
    """

    MANIFEST = "manifest.json"

    def __init__(self, path: str | os.PathLike, fingerprint: str, n_chunks: int):
        self.root = Path(path)
        self.out = OutputDir(self.root, force=False)
        manifest = self.root / self.MANIFEST
        info = {"fingerprint": fingerprint, "n_chunks": n_chunks, "format": "hillmj-sweep-1"}
        if manifest.exists():
            old = json.loads(manifest.read_text(encoding="utf-8"))
            if old.get("fingerprint") != fingerprint or old.get("n_chunks") != n_chunks:
                raise ValueError(
                    f"{self.root} holds a different sweep (other samples, model or chunking); "
                    "use a new directory or delete it to start over"
                )
        else:
            self.out.write_json(self.MANIFEST, info)

    @staticmethod
    def chunk_name(k: int) -> str:
        return f"chunk_{k:05d}.npy"

    def done(self) -> set[int]:
        """Indices of the chunks already stored."""
        found = set()
        for p in self.root.glob("chunk_*.npy"):
            try:
                found.add(int(p.stem.split("_")[1]))
            except (IndexError, ValueError):
                continue
        return found

    def load(self, k: int) -> np.ndarray:
        return np.load(self.root / self.chunk_name(k), allow_pickle=False)

    def save(self, k: int, y: np.ndarray) -> None:
        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.save(fh, y, allow_pickle=False)

        self.out.write_bytes_from(self.chunk_name(k), write)


def _evaluate(model: Model, x: np.ndarray) -> np.ndarray:
    return np.asarray(model(x), dtype=float)


def run_sweep(
    model: Model,
    x: np.ndarray,
    *,
    chunk_size: int = 256,
    workers: int | None = None,
    scheduler=None,
    store: str | os.PathLike | None = None,
    progress: bool = False,
    description: str = "sweep",
) -> np.ndarray:
    """Evaluate ``model`` on the rows of ``x`` and return the stacked outputs.

    Args:
        model: ``model(X) -> Y`` with X of shape (m, d) and Y of shape (m, ...); picklable (a
            module-level function or a frozen dataclass) when run on workers.
        x: sample matrix (n, d).
        chunk_size: rows per task (and per stored file).
        workers: local worker processes (default: one per core; 1 runs in this process). The
            workers are spawned (forking a process that holds numba/BLAS threads is unsafe), so
            a script that runs a sweep on workers needs the ``if __name__ == "__main__":``
            guard.
        scheduler: a Dask scheduler address (``"tcp://127.0.0.1:8786"``) or a
            ``dask.distributed.Client``: run the chunks on that cluster instead.
        store: directory for the finished chunks; an interrupted sweep resumes from it.
        progress: show a tqdm progress bar.
        description: the progress bar's label.

    Returns:
        The outputs, shape (n, ...), in the order of ``x``.

    Raises:
        ValueError: for an empty sample matrix, a bad chunk size or worker count, or a store
            holding a different sweep.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"the sample matrix must have shape (n, d) with n >= 1, got {x.shape}")
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"chunk_size = {chunk_size!r} is invalid: expected a positive integer")
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers < 1:
        raise ValueError(f"workers = {workers!r} is invalid: expected at least 1")
    bounds = [(s, min(s + chunk_size, x.shape[0])) for s in range(0, x.shape[0], chunk_size)]
    st = SweepStore(store, _fingerprint(x, model, chunk_size), len(bounds)) if store is not None else None
    results: dict[int, np.ndarray] = {}
    if st is not None:
        for k in st.done():
            if k < len(bounds):
                results[k] = st.load(k)
    todo = [k for k in range(len(bounds)) if k not in results]

    from ..progress import progress_bar

    bar = progress_bar(total=len(bounds), initial=len(results), desc=description, unit="chunk", enabled=progress)

    def finish(k: int, y: np.ndarray) -> None:
        results[k] = y
        if st is not None:
            st.save(k, y)
        bar.update(1)

    try:
        if todo and scheduler is not None:
            _run_dask(model, x, bounds, todo, scheduler, finish)
        elif todo and (n_workers == 1 or len(todo) == 1):
            for k in todo:
                s, e = bounds[k]
                finish(k, _evaluate(model, x[s:e]))
        elif todo:
            import multiprocessing as mp

            # spawn: the parent may hold threads (numba, BLAS); forking those is unsafe
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(n_workers, len(todo)), mp_context=ctx) as pool:
                futures = {pool.submit(_evaluate, model, x[bounds[k][0] : bounds[k][1]]): k for k in todo}
                for fut in as_completed(futures):
                    finish(futures[fut], fut.result())
    finally:
        bar.close()
    return np.concatenate([results[k] for k in range(len(bounds))], axis=0)


def _run_dask(model, x, bounds, todo, scheduler, finish) -> None:
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        remote_model = client.scatter(model, broadcast=True)
        futures = {}
        for k in todo:
            s, e = bounds[k]
            futures[client.submit(_evaluate, remote_model, x[s:e], pure=False)] = k
        for fut in dask_completed(futures):
            finish(futures[fut], np.asarray(fut.result()))
    finally:
        if own:
            client.close()
