"""MJCF rigs shipped with hillmj (installed as ``hillmj.models``).

Find a rig with :func:`path`, which uses :mod:`importlib.resources`, so it works from a
source checkout, an editable install and a wheel alike.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def path(name: str) -> Path:
    """Filesystem path of the MJCF file ``name`` (with or without ``.xml``)."""
    fname = name if name.endswith(".xml") else f"{name}.xml"
    ref = resources.files(__name__) / fname
    if not ref.is_file():
        available = sorted(p.name for p in resources.files(__name__).iterdir() if p.name.endswith(".xml"))
        raise FileNotFoundError(f"no MJCF rig {fname!r} in hillmj.models; available: {', '.join(available) or 'none'}")
    return Path(str(ref))
