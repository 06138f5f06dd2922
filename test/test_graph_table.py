"""
The graph's one table: ``smnac demo``'s processes and the launch file's nodes are its rows.

No ROS: launch is not installed here, so the launch file is imported with stand-ins of the
launch and launch_ros classes it uses that record what they are given; its Node actions are
then compared with the demo's processes for the same launch arguments.
"""

from __future__ import annotations

import importlib.util
import sys
import types

from conftest import REPO_ROOT
import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.graph import (
    DEFAULT_TIME_SCALE,
    graph_nodes,
    graph_processes,
    GraphConfig,
    LAUNCH_ARGUMENTS,
    launch_config,
    recorder_process,
    RECORDER_TOPICS,
)

pytestmark = pytest.mark.no_ros

LAUNCH_FILE = REPO_ROOT / 'launch' / 'smnac_sim.launch.py'


class _Recorded:
    """A stand-in of a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration(_Recorded):
    def perform(self, context):
        return context[self.args[0]]


def _launch_modules():
    """Return stand-in modules for what the launch file imports from launch and launch_ros."""
    names = {
        'launch': {'LaunchDescription': type('LaunchDescription', (_Recorded,), {})},
        'launch.actions': {n: type(n, (_Recorded,), {})
                           for n in ('DeclareLaunchArgument', 'OpaqueFunction')},
        'launch.substitutions': {'LaunchConfiguration': _LaunchConfiguration,
                                 'PathJoinSubstitution': type('PathJoin', (_Recorded,), {})},
        'launch_ros': {},
        'launch_ros.actions': {'Node': type('Node', (_Recorded,), {})},
        'launch_ros.parameter_descriptions': {
            'ParameterValue': type('ParameterValue', (_Recorded,), {})},
        'launch_ros.substitutions': {
            'FindPackageShare': type('FindPackageShare', (_Recorded,), {})},
    }
    out = {}
    for name, attrs in names.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        out[name] = module
    return out


@pytest.fixture
def launch_file(monkeypatch):
    """Return the launch file imported with the stand-in launch modules."""
    for name, module in _launch_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('smnac_sim_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launched(launch_file, **given):
    """Return the Node actions' rows of the launch file for the launch arguments ``given``."""
    ld = launch_file.generate_launch_description()
    entities = ld.args[0]
    declared = {e.args[0]: e.kwargs['default_value'] for e in entities
                if type(e).__name__ == 'DeclareLaunchArgument'}
    assert set(given) <= set(declared)
    [opaque] = [e for e in entities if type(e).__name__ == 'OpaqueFunction']
    rows = []
    for node in opaque.kwargs['function']({**declared, **given}):
        kw = dict(node.kwargs)
        config, params = kw.pop('parameters')
        assert kw.pop('package') == 'smnac_ros' and kw.pop('output') == 'screen'
        rows.append({
            **kw, 'remappings': [tuple(r) for r in kw['remappings']],
            'config': config.args[0][1:],
            'parameters': {k: (v.args[0] if type(v).__name__ == 'ParameterValue' else v)
                           for k, v in params.items()},
            'strings': sorted(k for k, v in params.items()
                              if type(v).__name__ == 'ParameterValue'
                              and v.kwargs == {'value_type': str})})
    return rows


def _demo(cfg):
    """Return the demo's processes of ``cfg`` as rows comparable with _launched's."""
    rows = []
    for p in graph_processes(cfg):
        ros_args = list(p.ros_args)
        namespace, remappings = '', []
        while ros_args:
            flag, rule = ros_args.pop(0), ros_args.pop(0)
            assert flag == '-r'
            source, target = rule.split(':=')
            if source == '__ns':
                namespace = target
            else:
                remappings.append((source, target))
        rows.append({'executable': p.module, 'name': p.name, 'namespace': namespace,
                     'remappings': remappings, 'config': ['config', p.params_file.name],
                     'parameters': p.params,
                     'strings': sorted(k for k, v in p.params.items() if isinstance(v, str))})
    return rows


@pytest.mark.parametrize('given', [
    {},
    {'time_scale': '2.0', 'sw1_initially_on': 'true', 'profile': 'pioneer2dx_real'},
    {'namespace': '/robot1', 'own_clock': 'true', 'trajectory': 'circle'},
    {'use_sim_time': 'false', 'lockstep': 'false'},
    {'lockstep': 'false'},
    {'trajectory': 'bag', 'trajectory_bag': 'run1', 'trajectory_bag_namespace': '/robot1',
     'start_paused': 'true', 'control_period': '0.05'},
    {'trajectory': 'file', 'trajectory_file': 'path.csv'},
])
def test_the_launch_files_nodes_are_the_demos_processes(launch_file, given):
    launched = _launched(launch_file, **given)
    demo = _demo(launch_config(given))
    assert [r['name'] for r in launched] == [
        'reference_publisher', 'kinematic_controller', 'smnac_controller', 'pioneer_sim']
    assert launched == demo


def test_the_launch_arguments_default_to_the_graph_config():
    cfg = GraphConfig()
    assert graph_nodes(launch_config({})) == graph_nodes(cfg)
    defaults = {a.name: a.default for a in LAUNCH_ARGUMENTS}
    assert defaults['use_sim_time'] == defaults['lockstep'] == 'true'
    assert defaults['control_period'] == repr(cfg.control_period)
    assert defaults['start_paused'] == 'false'


@pytest.mark.parametrize('given,message', [
    ({'lockstep': 'maybe'}, 'launch argument lockstep must be true or false'),
    ({'time_scale': 'fast'}, 'launch argument time_scale must be a number'),
    ({'speed': '1'}, 'unknown launch arguments: speed'),
])
def test_a_bad_launch_argument_is_a_config_error(given, message):
    with pytest.raises(ConfigError, match=message):
        launch_config(given)


def test_the_demos_graph_in_lockstep():
    """The values the README's figures come from (the launch file has them too)."""
    rows = {n.name: n for n in graph_nodes(GraphConfig(time_scale=DEFAULT_TIME_SCALE))}
    ref = rows['reference_publisher'].parameters
    assert ref == {'use_sim_time': True, 'trajectory': 'figure8', 'time_scale': 2.0,
                   'start_time': 0.0, 'rate': 2.0, 'horizon': 2.0}
    sim = rows['pioneer_sim'].parameters
    assert sim['publish_clock'] is sim['lockstep'] is sim['cmd_vel_stamped'] is True
    assert 'start_paused' not in sim and sim['control_period'] == 0.1
    assert rows['smnac_controller'].parameters == {
        'use_sim_time': True, 'cmd_vel_stamped': True, 'sw1_initially_on': False}
    assert rows['kinematic_controller'].parameters == {'use_sim_time': True}
    # what a supervisor waits for before it unpauses the sim
    assert {n: r.subscribes for n, r in rows.items()} == {
        'reference_publisher': (), 'kinematic_controller': ('odom', 'reference_trajectory'),
        'smnac_controller': ('odom', 'velocity_reference'), 'pioneer_sim': ('cmd_vel',)}
    real = {n.name: n.parameters for n in graph_nodes(GraphConfig(lockstep=False))}
    assert real['reference_publisher'] == {'trajectory': 'figure8', 'time_scale': 1.0}
    assert real['pioneer_sim']['cmd_vel_stamped'] is False
    assert not {'publish_clock', 'lockstep', 'use_sim_time'} & set(real['pioneer_sim'])


def test_overrides_and_the_recorder():
    cfg = GraphConfig(load_change_time=80.0, load_factor=2.0,
                      overrides={'smnac_controller': {'adapt': False}})
    rows = {n.name: n.parameters for n in graph_nodes(cfg)}
    assert rows['smnac_controller']['adapt'] is False
    assert rows['pioneer_sim']['load_change_time'] == 80.0
    assert rows['pioneer_sim']['loaded_theta'] == list(
        cfg.robot_theta.loaded(2.0).as_tuple())
    rec = recorder_process(REPO_ROOT / 'bag', 'sqlite3', '/robot1')
    assert rec.stop_last and rec.stop_timeout == 30.0 and rec.subscribes == RECORDER_TOPICS
    assert rec.argv()[-2:] == ['-r', '__ns:=/robot1']
    assert 'storage:=sqlite3' in rec.argv()
