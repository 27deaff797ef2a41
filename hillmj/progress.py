"""Progress bars for what a person waits for: drawn on a terminal, silent in pipes, logs and CI.

Every bar in hillmj comes from :func:`progress_bar`, so they all follow one rule: ``enabled``
is the caller's wish (``--no-progress`` turns it off) and the bar only appears when standard
error is a terminal (tqdm's ``disable=None``).
"""

from __future__ import annotations

from typing import Any

__all__ = ["progress_bar"]


def progress_bar(iterable: Any = None, *, enabled: bool = True, **options: Any):
    """A :class:`tqdm.tqdm` that draws only on a terminal and only if ``enabled``."""
    from tqdm import tqdm

    return tqdm(iterable, disable=None if enabled else True, dynamic_ncols=True, **options)
