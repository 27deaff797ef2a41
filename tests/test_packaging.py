"""models/ and envs/ are installed as hillmj.models and hillmj.envs; import does no work."""

import subprocess
import sys

import pytest


def test_models_and_envs_are_subpackages():
    import hillmj.envs
    import hillmj.models

    assert hillmj.models.__name__ == "hillmj.models"
    with pytest.raises(FileNotFoundError, match="no MJCF rig 'nope.xml'"):
        hillmj.models.path("nope")


def test_import_prints_nothing():
    res = subprocess.run([sys.executable, "-c", "import hillmj"], capture_output=True, text=True, check=True)
    assert res.stdout == "" and res.stderr == ""


def test_every_package_is_listed_for_the_wheel():
    """pyproject lists the packages explicitly (find() cannot see the remapped models/ and envs/);
    a package missing there works in an editable install but not from a wheel."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(root).parts) for p in (root / "hillmj").rglob("__init__.py")}
    assert found - listed == set()
