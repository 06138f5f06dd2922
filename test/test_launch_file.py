"""
Check launch/smnac_sim.launch.py without launch installed.

It parses, names only executables that setup.py installs and config files that exist, and
declares every argument it uses.
"""

import ast
from pathlib import Path
import re

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'smnac_sim.launch.py'


def _tree():
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _console_scripts():
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = smnac_ros[\w.]*:main'", text))


def _keywords(tree, name):
    return [kw.value for node in ast.walk(tree) if isinstance(node, ast.Call)
            for kw in node.keywords if kw.arg == name]


def test_the_launch_file_defines_generate_launch_description():
    tree = _tree()
    names = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in names
    compile(tree, str(LAUNCH), 'exec')


def test_every_executable_it_names_is_a_console_script_of_setup_py():
    scripts = _console_scripts()
    assert {'pioneer_sim', 'reference_publisher', 'kinematic_controller',
            'smnac_controller'} <= scripts
    executables = _keywords(_tree(), 'executable')
    assert len(executables) == 4
    for value in executables:
        assert isinstance(value, ast.Constant) and value.value in scripts, ast.dump(value)
    packages = {v.value for v in _keywords(_tree(), 'package')}
    assert packages == {'smnac_ros'}


def test_every_config_file_it_names_exists_and_is_installed():
    named = {n.value for n in ast.walk(_tree())
             if isinstance(n, ast.Constant) and isinstance(n.value, str)
             and n.value.endswith('.yaml')}
    assert named == {'pioneer_sim.yaml', 'reference_publisher.yaml',
                     'kinematic_controller.yaml', 'smnac_controller.yaml'}
    for name in named:
        assert (ROOT / 'config' / name).is_file(), name
    setup = (ROOT / 'setup.py').read_text()
    assert "glob('config/*.yaml')" in setup and "glob('launch/*.launch.py')" in setup


def test_every_launch_argument_it_uses_is_declared():
    tree = _tree()
    table = next(n for n in tree.body if isinstance(n, ast.Assign)
                 and n.targets[0].id == 'ARGUMENTS')
    declared = {row.elts[0].value for row in table.value.elts}
    used = {node.slice.value for node in ast.walk(tree)
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
            and node.value.id == 'arg' and isinstance(node.slice, ast.Constant)}
    used |= {node.args[0].value for node in ast.walk(tree)
             if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'text'}
    assert used and used <= declared, used - declared
    assert {'namespace', 'use_sim_time', 'lockstep'} <= declared
