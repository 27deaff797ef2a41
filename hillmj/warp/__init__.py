"""Batched simulation: the Hill muscle in MuJoCo Warp (``pip install hillmj[warp]``).

:class:`Batch` steps ``nworld`` copies of any MuJoCo model, ``hillmj.muscle`` actuators and native
muscles alike, in MuJoCo Warp (CPU or CUDA device); the Hill muscles run as Warp kernels
(:mod:`hillmj.warp.kernels`) that follow the C plugin. docs/warp.md has the guide.
"""

from __future__ import annotations

try:
    import mujoco_warp  # noqa: F401
    import warp  # noqa: F401
except ImportError as exc:
    raise ImportError(f"hillmj.warp needs MuJoCo Warp: pip install 'hillmj[warp]' ({exc})") from exc

from .batch import STATUS_TEXT, Batch, muscle_tables  # noqa: E402

__all__ = ["Batch", "STATUS_TEXT", "muscle_tables"]
