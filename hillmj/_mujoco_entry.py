"""hillmj's ``mujoco.plugins`` entry point: ``import mujoco`` calls :func:`register`, so any MuJoCo
host in Python (``python -m mujoco.viewer`` included) knows ``hillmj.muscle`` without importing hillmj.

It lives outside :mod:`hillmj.mujoco` because that package loads the plugin when it is imported
and raises :class:`hillmj.mujoco.PluginError` where it cannot (no build for the running MuJoCo and
no compiler, say). Here that stays quiet, so that ``import mujoco`` works, without the plugin, and
``import hillmj.mujoco`` is where the user is told why and what to do.
"""

from __future__ import annotations

import sys


def register() -> None:
    try:
        from .mujoco import plugin
    except ImportError as exc:
        # PluginError is defined in a module that imports nothing of hillmj's, so it is there
        # (and is the class a later `import hillmj.mujoco` raises) even when the package failed
        library = sys.modules.get("hillmj.mujoco.plugin._library")
        if library is not None and isinstance(exc, library.PluginError):
            return
        raise
    plugin.register()
