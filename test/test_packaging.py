"""
The two install layouts of the package, pip and colcon.

pip: every console script of setup.py is on the venv's PATH and starts. colcon: a throw-away
workspace built from this tree puts each executable in install/smnac_ros/lib/smnac_ros/ and
registers the package in the ament index, which is where `ros2 run smnac_ros NAME` looks.
"""

import ast
import importlib.metadata
import os
from pathlib import Path
import shutil
import subprocess
import sys

from conftest import REPO_ROOT, skip_or_fail
import pytest

pytestmark = pytest.mark.no_ros

PACKAGE = 'smnac_ros'
EXCLUDED = {'.venv', '.git', 'build', 'install', 'log', 'out', '.pytest_cache', '__pycache__'}


def console_scripts():
    """Return {name: 'module:function'} of the console_scripts in setup.py, read, not run."""
    tree = ast.parse((REPO_ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    specs = [ast.literal_eval(elt) for elt in value.elts]
                    return dict(
                        (part.strip() for part in spec.split('=', 1)) for spec in specs)
    raise AssertionError('setup.py has no console_scripts')


SCRIPTS = console_scripts()


def test_console_scripts_are_the_interface():
    assert set(SCRIPTS) == {
        'pioneer_sim', 'reference_publisher', 'path_reference', 'kinematic_controller',
        'smnac_controller', 'controllers', 'bag_recorder', 'bag_player', 'smnac'}


# --------------------------------------------------------------------------- pip layout

@pytest.fixture(scope='module')
def pip_install():
    """Return the venv prefix that has this package installed, or skip/fail."""
    if sys.prefix == sys.base_prefix:
        skip_or_fail('not running in a venv (run `make test`)')
    try:
        dist = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        skip_or_fail(f'{PACKAGE} is not installed in {sys.prefix} (run `make venv`)')
    return Path(sys.prefix), dist


def test_pip_console_scripts_on_path(pip_install, venv_bin):
    prefix, dist = pip_install
    installed = {ep.name for ep in dist.entry_points if ep.group == 'console_scripts'}
    assert installed == set(SCRIPTS), 'installed package is stale: run `make venv`'
    for name in SCRIPTS:
        exe = venv_bin / name
        assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing or not executable'


def test_pip_data_files(pip_install):
    prefix, _ = pip_install
    assert (prefix / 'share/ament_index/resource_index/packages' / PACKAGE).is_file()
    share = prefix / 'share' / PACKAGE
    assert (share / 'package.xml').is_file()
    for yaml in (REPO_ROOT / 'config').glob('*.yaml'):
        assert (share / 'config' / yaml.name).is_file(), f'{yaml.name} not installed'


def test_pip_install_is_current(pip_install):
    """Every module of the source tree is in the installed copy (no stale install)."""
    prefix, dist = pip_install
    installed = {str(f) for f in dist.files or () if str(f).endswith('.py')}
    source = {p.relative_to(REPO_ROOT).as_posix() for p in (REPO_ROOT / PACKAGE).rglob('*.py')
              if '__pycache__' not in p.parts}
    missing = sorted(source - installed)
    assert not missing, f'not installed (run `make venv`): {missing}'


def test_pip_smnac_help_starts(pip_install, venv_bin, tmp_path):
    # From another directory, so that the installed copy is imported, not the source tree.
    result = subprocess.run([str(venv_bin / 'smnac'), '--help'], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage: smnac' in result.stdout


@pytest.mark.parametrize('name', sorted(SCRIPTS))
def test_pip_entry_point_loads(pip_install, venv_bin, tmp_path, name):
    """Each console script names a module and a callable that exist."""
    module, func = SCRIPTS[name].split(':')
    code = f'import {module} as m; assert callable(m.{func})'
    result = subprocess.run([str(venv_bin / 'python'), '-c', code], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, f'{name} -> {SCRIPTS[name]}:\n{result.stderr}'


# --------------------------------------------------------------------------- colcon layout

def _copy_source(dst):
    def ignore(directory, names):
        top = Path(directory) == REPO_ROOT
        return [n for n in names
                if n == '__pycache__' or (top and (n in EXCLUDED or n.endswith('.egg-info')))]
    shutil.copytree(REPO_ROOT, dst, ignore=ignore, symlinks=True)


@pytest.fixture(scope='module', params=['copy', 'symlink-install'])
def colcon_ws(request, tmp_path_factory, venv_bin):
    """Build this tree with colcon in a throw-away workspace; return (ws, env)."""
    colcon = shutil.which('colcon', path=str(venv_bin)) or shutil.which('colcon')
    if colcon is None:
        skip_or_fail('colcon is not installed (pip install colcon-common-extensions)')
    ws = tmp_path_factory.mktemp('ws')
    _copy_source(ws / 'src' / PACKAGE)
    env = dict(os.environ)
    env['PATH'] = os.pathsep.join([str(venv_bin), env.get('PATH', '')])
    cmd = [colcon, 'build', '--base-paths', 'src', '--event-handlers', 'console_cohesion+']
    if request.param == 'symlink-install':
        cmd.append('--symlink-install')
    result = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True,
                            stdin=subprocess.DEVNULL, timeout=240)
    assert result.returncode == 0, f'colcon build failed:\n{result.stdout}\n{result.stderr}'
    return ws, env


@pytest.mark.slow
def test_colcon_layout(colcon_ws):
    ws, _ = colcon_ws
    prefix = ws / 'install' / PACKAGE
    for name in SCRIPTS:
        exe = prefix / 'lib' / PACKAGE / name
        assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing or not executable'
    assert (prefix / 'share/ament_index/resource_index/packages' / PACKAGE).is_file()
    share = prefix / 'share' / PACKAGE
    assert (share / 'package.xml').is_file()
    assert (share / 'LICENSE').read_text() == (REPO_ROOT / 'LICENSE').read_text()
    for yaml in (REPO_ROOT / 'config').glob('*.yaml'):
        assert (share / 'config' / yaml.name).exists(), f'{yaml.name} not installed'


@pytest.mark.slow
def test_colcon_sourced_executable_starts(colcon_ws, tmp_path):
    ws, env = colcon_ws
    exe = ws / 'install' / PACKAGE / 'lib' / PACKAGE / 'smnac'
    script = f'source "{ws}/install/setup.bash" && cd "{tmp_path}" && "{exe}" --help'
    result = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                            stdin=subprocess.DEVNULL, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage: smnac' in result.stdout


@pytest.mark.slow
def test_colcon_ament_index_finds_package(colcon_ws, tmp_path):
    """ament_index_python resolves the package as `ros2 run smnac_ros NAME` does."""
    ws, env = colcon_ws
    prefix = ws / 'install' / PACKAGE
    env = dict(env, AMENT_PREFIX_PATH=str(prefix))
    code = ('from ament_index_python.packages import get_package_prefix as p, '
            'get_package_share_directory as s; '
            f'print(p("{PACKAGE}")); print(s("{PACKAGE}"))')
    result = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(prefix), str(prefix / 'share' / PACKAGE)]
