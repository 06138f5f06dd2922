"""
Check launch/smnac_sim.launch.py without launch installed.

It parses; its nodes are the rows of smnac_ros.graph.table (test_graph_table.py imports it
with stand-ins and compares them with the demo's processes); every row names an executable
that setup.py installs and a config file that exists and is installed; every launch argument
it declares is one the table reads, and only those.
"""

import ast
from pathlib import Path
import re

import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.graph.table import LAUNCH_ARGUMENTS, launch_config, launch_nodes

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'smnac_sim.launch.py'


def _tree():
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _console_scripts():
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = smnac_ros[\w.]*:main'", text))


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


def test_every_executable_it_starts_is_a_console_script_of_setup_py():
    scripts = _console_scripts()
    executables = {row.executable for row in _rows()}
    assert executables == {'pioneer_sim', 'reference_publisher', 'kinematic_controller',
                           'smnac_controller'}
    assert executables <= scripts


def test_every_config_file_it_names_exists_and_is_installed():
    named = {row.config for row in _rows()}
    assert named == {'pioneer_sim.yaml', 'reference_publisher.yaml',
                     'kinematic_controller.yaml', 'smnac_controller.yaml'}
    for name in named:
        assert (ROOT / 'config' / name).is_file(), name
    setup = (ROOT / 'setup.py').read_text()
    assert "glob('config/*.yaml')" in setup and "glob('launch/*.launch.py')" in setup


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
