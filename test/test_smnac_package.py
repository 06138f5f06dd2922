"""
The SMNAC package's structure, and what it promises its callers.

Modules by job without an import circle, the laws importing nothing but numpy and the records,
a committed state nobody can change, the backend chosen by argument.
"""

import ast
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.smnac import backend, laws, Smnac, SmnacConfig

pytestmark = pytest.mark.no_ros

PACKAGE = Path(__file__).resolve().parents[1] / 'smnac_ros' / 'core' / 'smnac'
#: the package's modules, and the one outside it that its laws serve (the derivative filter)
MODULES = [f'smnac_ros.core.smnac.{p.stem}' for p in sorted(PACKAGE.glob('*.py'))
           if p.stem != '__init__'] + ['smnac_ros.core.filters']


@pytest.mark.parametrize('module', MODULES)
def test_each_module_imports_alone_in_a_fresh_interpreter(module):
    # an import circle shows up as an ImportError when the circle's far end is imported first
    proc = subprocess.run([sys.executable, '-c', f'import {module}'],
                          capture_output=True, text=True, timeout=60,
                          cwd=PACKAGE.parents[2])
    assert proc.returncode == 0, proc.stderr


def test_the_laws_import_only_math_numpy_and_the_records():
    tree = ast.parse((PACKAGE / 'laws.py').read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module)
    assert imported == {'__future__', 'math', 'numpy', 'smnac_ros.core.smnac.records'}


def test_importing_the_package_loads_no_numba():
    proc = subprocess.run([sys.executable, '-c', 'import sys; from smnac_ros.core.smnac import '
                           'Smnac, SmnacConfig; import smnac_ros.cli; '
                           "print('numba' in sys.modules)"],
                          capture_output=True, text=True, timeout=60, cwd=PACKAGE.parents[2])
    assert proc.stdout.strip() == 'False', proc.stderr


@pytest.mark.parametrize('name', ['c', 'zeta', 'theta_f', 'theta_g', 'kp', 'R', 'int_e'])
def test_the_committed_state_cannot_be_changed_by_a_caller(name):
    ctrl = Smnac(SmnacConfig(adaptation='composite'))
    for k in range(5):
        ctrl.update(0.1 * k, (0.1, 0.02 * k), (0.15, 0.05))
    before = ctrl._state.tobytes()
    xi = ctrl.activations((0.1, 0.1))
    with pytest.raises(ValueError, match='read-only'):
        getattr(ctrl.state, name)[...] = 0.0
    assert ctrl._state.tobytes() == before
    assert np.array_equal(ctrl.activations((0.1, 0.1)), xi)


def test_the_backend_is_an_argument():
    assert Smnac(backend='python').backend == 'python'
    assert Smnac(backend='python').describe_backend() == 'samples on the Python laws'
    with pytest.raises(ConfigError, match='backend must be one of auto, compiled, python, '
                                          "got 'numpy'"):
        Smnac(backend='numpy')
    assert backend.default_backend({}) == 'auto'
    assert backend.default_backend({'SMNAC_BACKEND': 'python'}) == 'python'
    with pytest.raises(ConfigError, match='SMNAC_BACKEND must be one of'):
        backend.default_backend({'SMNAC_BACKEND': 'fast'})


def test_auto_falls_back_to_python_and_says_why(monkeypatch):
    monkeypatch.setattr(backend, '_compiled', 'no numba (a test)')
    ctrl = Smnac()
    assert ctrl.backend == 'python' and ctrl.why == 'auto: no numba (a test)'
    assert ctrl.describe_backend() == 'samples on the Python laws (auto: no numba (a test))'
    with pytest.raises(ConfigError, match=r'backend compiled is not available here: no numba'):
        Smnac(backend='compiled')


def test_a_rejected_sample_on_either_backend_names_the_law_that_refused(monkeypatch):
    # the status of laws.check becomes the message: a command that is not finite
    ctrl = Smnac(backend='python')
    ctrl.update(0.0, (0.1, 0.0), (0.1, 0.0))
    monkeypatch.setattr(laws, 'control_law', lambda *a: (math.nan,) + (0.0,) * 5 + (True,))
    with pytest.raises(SampleError, match=r'its command \[nan, nan\] is not finite'):
        ctrl.update(0.1, (0.1, 0.0), (0.1, 0.0))
