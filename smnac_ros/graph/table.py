"""
The one table of the graph of Fig. 2: its nodes, their parameters and remappings.

:func:`graph_nodes` turns a :class:`GraphConfig` into the rows of the graph (a
:class:`GraphNode` each: executable, node name, namespace, parameters on top of the node's
``config/NAME.yaml``, remappings, and the topics it subscribes to). Both entry points that start
the graph build from these rows: ``smnac demo`` (:func:`graph_processes`, one
:class:`~smnac_ros.graph.processes.NodeProcess` per row) and ``launch/smnac_sim.launch.py``
(:func:`launch_nodes` of its launch arguments, :data:`LAUNCH_ARGUMENTS`, one ``Node`` action per
row). No rclpy and no launch here: the launch file imports this module from the installed
package, the tests import it without ROS.

The values come from the demo, where the README's figures come from: in lockstep the
reference starts at the sim's time zero and carries a 2 s horizon twice a second of sim time
(``start_time`` 0, ``rate`` 2, ``horizon`` 2); with sim time but no lockstep time zero is
still the sim's (``start_time`` 0) and the rate and horizon are ``config/reference_publisher
.yaml``'s; in real time all three are the file's. ``start_paused`` is False unless asked for:
a supervisor that unpauses (:func:`smnac_ros.graph.run.run_graph`) asks for it; a lockstep sim
without one waits for the first command anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, NamedTuple

from smnac_ros.core.config import config_file
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PIONEER_2DX, Theta
from smnac_ros.graph.defaults import DEFAULT_LOAD_FACTOR
from smnac_ros.graph.processes import NodeProcess

__all__ = [
    'GraphConfig',
    'GraphNode',
    'LAUNCH_ARGUMENTS',
    'LaunchArgument',
    'RECORDER_TOPICS',
    'graph_nodes',
    'graph_processes',
    'launch_config',
    'launch_nodes',
    'node_process',
    'recorder_process',
]

#: the reference in lockstep: a horizon of this many seconds, this many times a second of sim
#: time (the kinematic controller interpolates it at every odometry stamp: plenty, and light)
LOCKSTEP_REFERENCE = {'rate': 2.0, 'horizon': 2.0}

#: what a recorder of the graph must have subscribed to before the sim runs
RECORDER_TOPICS = ('odom', 'cmd_vel', 'reference_trajectory', 'velocity_reference',
                   'smnac_controller/sw1_state', 'smnac_controller/state',
                   'pioneer_sim/ground_truth', 'pioneer_sim/true_theta')


@dataclass
class GraphConfig:
    """
    What a run of the four-node graph needs; defaults: a lockstep figure eight on the 2DX.

    ``smnac demo`` adds its payload change (``load_change_time``, ``load_factor``); without it
    the robot keeps ``robot_theta`` all the way.
    """

    namespace: str = ''
    #: lockstep sim time (the sim publishes /clock); False: real time, wall clock
    lockstep: bool = True
    #: the nodes on the sim's /clock (None: as ``lockstep``)
    use_sim_time: bool | None = None
    control_period: float = 0.1
    robot_theta: Theta = PIONEER_2DX
    trajectory: str = 'figure8'
    #: the CSV of ``trajectory`` file
    trajectory_file: str = ''
    #: replay the reference recorded in this bag (reference_publisher trajectory: bag)
    trajectory_bag: str = ''
    #: the namespace of reference_trajectory in that bag, e.g. /robot1
    trajectory_bag_namespace: str = ''
    time_scale: float = 1.0
    #: the robot picks up a payload at this time (s; None: never): theta1, theta2 x load_factor
    load_change_time: float | None = None
    load_factor: float = DEFAULT_LOAD_FACTOR
    profile: str = 'ideal'
    sw1_initially_on: bool = False
    #: the sim starts paused until pioneer_sim/pause is called with false
    start_paused: bool = False
    #: remap /clock into the namespace (a second lockstep graph in the same domain)
    own_clock: bool = False
    #: cmd_vel as TwistStamped (default: in lockstep, so the sim matches commands to steps)
    cmd_vel_stamped: bool | None = None
    #: extra parameters by node name, e.g. {'smnac_controller': {'adapt': False}}
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def stamped(self) -> bool:
        """Return whether cmd_vel is TwistStamped in this graph."""
        return self.lockstep if self.cmd_vel_stamped is None else self.cmd_vel_stamped

    @property
    def sim_time(self) -> bool:
        """Return whether the nodes run on the sim's /clock."""
        return self.lockstep if self.use_sim_time is None else self.use_sim_time


@dataclass(frozen=True)
class GraphNode:
    """One row of the graph: a node, its parameters (over its config file) and remappings."""

    executable: str
    name: str
    namespace: str
    parameters: dict[str, Any]
    remappings: tuple[tuple[str, str], ...] = ()
    #: topics (relative to the namespace) it subscribes to
    subscribes: tuple[str, ...] = ()

    @property
    def config(self) -> str:
        """Return the name of its parameter file under ``config/``."""
        return f'{self.name}.yaml'


def graph_nodes(cfg: GraphConfig) -> list[GraphNode]:
    """Return the four nodes of the graph, ``pioneer_sim`` last (start it when the rest is up)."""
    sim_time = {'use_sim_time': True} if cfg.sim_time else {}
    sim: dict[str, Any] = {'theta': list(cfg.robot_theta.as_tuple()), 'profile': cfg.profile,
                           'cmd_vel_stamped': cfg.stamped}
    if cfg.start_paused:
        sim['start_paused'] = True
    if cfg.sim_time:
        sim['publish_clock'] = True
    if cfg.lockstep:
        sim.update(lockstep=True, control_period=float(cfg.control_period))
    if cfg.load_change_time is not None:
        sim.update(load_change_time=float(cfg.load_change_time),
                   loaded_theta=list(cfg.robot_theta.loaded(cfg.load_factor).as_tuple()))
    ref: dict[str, Any] = {'trajectory': cfg.trajectory, 'time_scale': float(cfg.time_scale)}
    if cfg.trajectory_file:
        ref['trajectory_file'] = str(Path(cfg.trajectory_file).resolve())
    if cfg.trajectory_bag:
        ref.update(trajectory='bag', trajectory_bag=str(Path(cfg.trajectory_bag).resolve()))
        if cfg.trajectory_bag_namespace:
            ref['trajectory_bag_namespace'] = cfg.trajectory_bag_namespace
    if cfg.sim_time:  # time zero = the sim's
        ref['start_time'] = 0.0
    if cfg.lockstep:
        ref.update(LOCKSTEP_REFERENCE)
    rows = [
        ('reference_publisher', {**sim_time, **ref}, ()),
        ('kinematic_controller', dict(sim_time), ('odom', 'reference_trajectory')),
        ('smnac_controller', {**sim_time, 'cmd_vel_stamped': cfg.stamped,
                              'sw1_initially_on': cfg.sw1_initially_on},
         ('odom', 'velocity_reference')),
        ('pioneer_sim', {**sim_time, **sim}, ('cmd_vel',)),
    ]
    remappings = (('/clock', 'clock'),) if cfg.own_clock else ()
    return [GraphNode(name, name, cfg.namespace, {**params, **cfg.overrides.get(name, {})},
                      remappings, subscribes)
            for name, params, subscribes in rows]


def node_process(node: GraphNode) -> NodeProcess:
    """Return the process that starts the row ``node`` (``python -m smnac_ros.nodes.NAME``)."""
    ros_args = ['-r', f'__ns:={node.namespace}'] if node.namespace else []
    for source, target in node.remappings:
        ros_args += ['-r', f'{source}:={target}']
    return NodeProcess(node.name, node.executable, dict(node.parameters),
                       config_file(node.name), ros_args, subscribes=node.subscribes)


def graph_processes(cfg: GraphConfig) -> list[NodeProcess]:
    """Return the processes of :func:`graph_nodes`, ``pioneer_sim`` last."""
    return [node_process(node) for node in graph_nodes(cfg)]


def recorder_process(output: Path, storage: str, namespace: str = '') -> NodeProcess:
    """
    Return the ``bag_recorder`` process that records the whole graph into ``output``.

    Every topic (``topics`` empty), on sim time; stopped last, and given 30 s after SIGINT to
    write what it has received and close the bag. The graph counts as connected once it has
    subscribed to :data:`RECORDER_TOPICS`.
    """
    ros_args = ['-r', f'__ns:={namespace}'] if namespace else []
    return NodeProcess('bag_recorder', 'bag_recorder',
                       {'output': str(output), 'storage': storage, 'use_sim_time': True,
                        'topics': []},
                       config_file('bag_recorder'), ros_args, stop_last=True,
                       stop_timeout=30.0, subscribes=RECORDER_TOPICS)


# -- the launch file's side ------------------------------------------------------------------


class LaunchArgument(NamedTuple):
    """One argument of ``smnac_sim.launch.py``: its name, default text and description."""

    name: str
    default: str
    description: str


def _text(value: Any) -> str:
    """Return a GraphConfig default as a launch argument's text."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


_DEFAULTS = GraphConfig()

#: the launch file's arguments; the defaults are :class:`GraphConfig`'s
LAUNCH_ARGUMENTS = tuple(LaunchArgument(name, _text(getattr(_DEFAULTS, attr)), text) for
                         name, attr, text in (
    ('namespace', 'namespace', 'namespace of the whole graph, e.g. robot1'),
    ('use_sim_time', 'sim_time', 'sim time: the sim publishes /clock, every node follows it'),
    ('lockstep', 'lockstep', 'advance one control period per command (needs use_sim_time)'),
    ('control_period', 'control_period', 'lockstep step (s)'),
    ('profile', 'profile', 'odometry of the simulated robot: ideal or pioneer2dx_real'),
    ('trajectory', 'trajectory', 'figure8, ellipse, circle, excitation, file or bag'),
    ('trajectory_file', 'trajectory_file', 'CSV file for trajectory:=file'),
    ('trajectory_bag', 'trajectory_bag',
     'bag directory whose reference_trajectory trajectory:=bag replays'),
    ('trajectory_bag_namespace', 'trajectory_bag_namespace',
     'namespace of reference_trajectory in that bag, e.g. /robot1'),
    ('time_scale', 'time_scale', 'run the trajectory this many times faster'),
    ('sw1_initially_on', 'sw1_initially_on', 'start with the SMNAC in the loop'),
    ('start_paused', 'start_paused',
     'the sim waits for: ros2 service call pioneer_sim/pause std_srvs/srv/SetBool "{data: '
     'false}"'),
    ('own_clock', 'own_clock', 'remap /clock into the namespace (a second sim in the domain)'),
))

_BOOLEANS = ('use_sim_time', 'lockstep', 'sw1_initially_on', 'start_paused', 'own_clock')
_FLOATS = ('control_period', 'time_scale')


def launch_config(values: Mapping[str, str]) -> GraphConfig:
    """
    Return the GraphConfig of the launch arguments ``values`` (text, as launch gives them).

    Raises
    ------
    ConfigError
        an argument is unknown, or not a boolean (true / false) or number where one is due.

    """
    unknown = sorted(set(values) - {a.name for a in LAUNCH_ARGUMENTS})
    if unknown:
        raise ConfigError(f'unknown launch arguments: {", ".join(unknown)}')
    text = {a.name: a.default for a in LAUNCH_ARGUMENTS}
    text.update(values)
    kwargs: dict[str, Any] = {}
    for name, value in text.items():
        if name in _BOOLEANS:
            if value.strip().lower() not in ('true', 'false'):
                raise ConfigError(f'launch argument {name} must be true or false, got '
                                  f'{value!r}')
            kwargs[name] = value.strip().lower() == 'true'
        elif name in _FLOATS:
            try:
                kwargs[name] = float(value)
            except ValueError:
                raise ConfigError(f'launch argument {name} must be a number, got '
                                  f'{value!r}') from None
        else:
            kwargs[name] = value
    return GraphConfig(**kwargs)


def launch_nodes(values: Mapping[str, str]) -> list[GraphNode]:
    """Return the rows ``smnac_sim.launch.py`` starts for its launch arguments ``values``."""
    return graph_nodes(launch_config(values))
