import os
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
TESTS = Path(__file__).parent
DATA = TESTS / "data"
sys.path.insert(0, str(TESTS))  # the independent reference implementation

import hillmj  # noqa: E402


@pytest.fixture(scope="session")
def piglet():
    return hillmj.load_muscle("piglet_soleus")


@pytest.fixture(scope="session")
def piglet_zajac():
    return hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")


@pytest.fixture(scope="session")
def mus01():
    return hillmj.load_muscle("mus01")


def load_grid(name):
    return np.genfromtxt(DATA / name, delimiter=",", names=True)


@pytest.fixture()
def cli(capsys):
    """Run ``hillmj ARGS...`` in-process: ``code, captured = cli([...])``."""
    from hillmj.cli import main

    def run(argv):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code
        return code, capsys.readouterr()

    return run
