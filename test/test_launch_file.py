"""
Check launch/smnac_sim.launch.py without launch installed.

It parses; its nodes are the rows of smnac_ros.graph.table (test_graph_table.py imports it
with stand-ins and compares them with the demo's processes); every row names an executable
that the installed package provides (a console script of its distribution) and a config file
that exists and is installed in its share/ directory, with the launch file; every launch
argument it declares is one the table reads, and only those.
"""

import ast
import importlib.metadata
from pathlib import Path, PurePosixPath

from conftest import skip_or_fail
import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.graph.table import LAUNCH_ARGUMENTS, launch_config, launch_nodes

pytestmark = pytest.mark.no_ros

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'smnac_sim.launch.py'


def _tree():
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


@pytest.fixture(scope='module')
def installed():
    """
    Return the installed package's console scripts and the files of its share/smnac_ros/.

    As pip installed them (importlib.metadata: the entry points and the record of the
    distribution's files), not as setup.py spells them; skipped or failed when not installed.
    """
    try:
        dist = importlib.metadata.distribution('smnac_ros')
    except importlib.metadata.PackageNotFoundError:
        skip_or_fail('smnac_ros is not installed (run `make venv`)')
    scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == 'console_scripts'}
    share = set()
    for f in dist.files or ():
        parts = PurePosixPath(f).parts
        if 'share' in parts and parts[parts.index('share') + 1:][:1] == ('smnac_ros',):
            rel = PurePosixPath(*parts[parts.index('share') + 2:])
            if dist.locate_file(f).is_file():
                share.add(rel.as_posix())
    return scripts, share


def _rows():
    """Return the launch file's rows for its defaults and for every boolean flipped."""
    defaults = {a.name: a.default for a in LAUNCH_ARGUMENTS}
    rows = list(launch_nodes(defaults))
    for a in LAUNCH_ARGUMENTS:
        if a.default in ('true', 'false'):
            flipped = {'true': 'false', 'false': 'true'}[a.default]
            rows += launch_nodes({**defaults, a.name: flipped})
    return rows


def test_the_launch_file_builds_its_nodes_from_the_graph_table():
    tree = _tree()
    names = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in names
    compile(tree, str(LAUNCH), 'exec')
    imported = {alias.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                and n.module == 'smnac_ros.graph.table' for alias in n.names}
    assert imported == {'LAUNCH_ARGUMENTS', 'launch_nodes'}
    packages = {kw.value.value for n in ast.walk(tree) if isinstance(n, ast.Call)
                for kw in n.keywords if kw.arg == 'package'}
    assert packages == {'smnac_ros'}


def test_every_executable_it_starts_is_an_installed_console_script(installed):
    scripts, _ = installed
    executables = {row.executable for row in _rows()}
    assert executables == {'pioneer_sim', 'reference_publisher', 'kinematic_controller',
                           'smnac_controller'}
    for name in executables:  # `ros2 run smnac_ros NAME` runs the node's main
        assert scripts.get(name) == f'smnac_ros.nodes.{name}:main', (name, scripts)


def test_every_config_file_it_names_exists_and_is_installed(installed):
    _, share = installed
    named = {row.config for row in _rows()}
    assert named == {'pioneer_sim.yaml', 'reference_publisher.yaml',
                     'kinematic_controller.yaml', 'smnac_controller.yaml'}
    for name in named:
        assert (ROOT / 'config' / name).is_file(), name
        assert f'config/{name}' in share, f'{name} is not installed (run `make venv`)'
    assert f'launch/{LAUNCH.name}' in share, f'{LAUNCH.name} is not installed'


def test_every_launch_argument_is_read_and_no_other_is_taken():
    declared = [a.name for a in LAUNCH_ARGUMENTS]
    assert len(set(declared)) == len(declared)
    assert {'namespace', 'use_sim_time', 'lockstep'} <= set(declared)
    defaults = {a.name: a.default for a in LAUNCH_ARGUMENTS}
    base = launch_config(defaults)
    for a in LAUNCH_ARGUMENTS:  # each one reaches the graph's configuration
        other = {'true': 'false', 'false': 'true'}.get(a.default)
        if other is None:
            other = {'namespace': 'robot7', 'control_period': '0.05',
                     'time_scale': '3.0'}.get(a.name, 'x' + a.default)
        assert launch_config({**defaults, a.name: other}) != base, a.name
    with pytest.raises(ConfigError, match='unknown launch arguments: no_such'):
        launch_config({'no_such': '1'})
