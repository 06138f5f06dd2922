"""Shared pytest fixtures of the smnac_ros tests."""

import os
from pathlib import Path
import sys

import pytest

#: the source tree (the directory holding setup.py and package.xml)
REPO_ROOT = Path(__file__).resolve().parents[1]

#: set by `make test`: a missing tool or install is a failure there, never a skip
STRICT = os.environ.get('SMNAC_TEST_STRICT', '') not in ('', '0')


def skip_or_fail(reason):
    """
    Skip the calling test, or fail it under `make test` (SMNAC_TEST_STRICT=1).

    Use it where a test needs something the Makefile installs (colcon, the package in the
    venv): a plain `pytest` elsewhere may skip, but `make test` and CI must not.
    """
    if STRICT:
        pytest.fail(reason + ' (SMNAC_TEST_STRICT is set, so this is a failure)')
    pytest.skip(reason)


@pytest.fixture(scope='session')
def repo_root():
    """Return the source tree of the package."""
    return REPO_ROOT


@pytest.fixture(scope='session')
def venv_bin():
    """Return the directory of the running interpreter (the venv's bin/ under `make test`)."""
    return Path(sys.executable).parent


@pytest.fixture
def ros_env(monkeypatch):
    """
    Return an environment for child ROS processes, isolated to this machine.

    The domain id comes from ROS_DOMAIN_ID when set (the Makefile sets 42), else 42.
    """
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', '42')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env
