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
