"""``python -m hillmj.mujoco.plugin``: print the path of the plugin library for the running MuJoCo,
building it first if this machine has none, for hosts outside Python (``simulate`` loads every
library in its ``mujoco_plugin`` directory; C programs call ``mj_loadPluginLibrary``)."""

import sys

from . import PLUGIN_LIBRARY, PluginError, load

try:
    load()
except PluginError as exc:
    sys.exit(f"error: {exc}")
print(PLUGIN_LIBRARY)
