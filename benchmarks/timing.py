"""Wall-clock helper shared by the benchmarks (imported with benchmarks/ on sys.path)."""

from __future__ import annotations

import statistics
import time


def median_wall(fn, repeats: int):
    """(median wall time [s] of ``repeats`` calls of ``fn``, the last call's result). The median,
    not the minimum, because the benchmarks report what a user sees on a shared machine."""
    if repeats < 1:
        raise ValueError(f"repeats = {repeats!r} is invalid: expected an integer >= 1")
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
