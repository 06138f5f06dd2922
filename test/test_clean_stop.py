"""
A clean stop (issue 20): SIGINT and SIGTERM end every node with exit 0 and no FATAL or ERROR.

Every executable of the package that runs a node (setup.py's entry points but the ``smnac``
CLI) is started as a real process, in its own ROS domain (72) on localhost: pioneer_sim in real
time at a high odometry rate, reference_publisher, kinematic_controller and smnac_controller
(Sw1 on), in some rounds ``controllers`` (both controllers in one process) instead, a
bag_recorder recording everything and, from the second round on, a bag_player replaying the
first round's bag (``/odom`` and ``/cmd_vel`` remapped under ``/replay``, so it does not
drive the graph). Once messages flow (cmd_vel reaches the test's node, the recorder has
subscribed, the replay arrives), each process gets SIGINT or SIGTERM at its own random moment
within :data:`SPREAD` s, so some stop while their peers are still talking and some after
they have gone. Each must exit 0 within :data:`STOP_WITHIN` s with no line of the kinds in
:data:`DIRTY` in its output.

The rounds run under the default executor (events) but one each under single_threaded and
multi_threaded (``SMNAC_EXECUTOR``). Before the fix in ``smnac_ros/nodes/runner.py`` (rclpy's
own signal handlers, which shut the context down from another thread while a callback
publishes), these rounds found the FATAL ``publisher's context is invalid`` or a bare
KeyboardInterrupt in a callback in 11 of the 44 stops, the first at stop 1 (see
docs/safety.md, "A clean stop").
"""

from __future__ import annotations

import random
import signal
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from smnac_ros.core.config import config_file
from smnac_ros.graph import (
    graph_env,
    graph_processes,
    GraphConfig,
    NodeProcess,
    ProcessGroup,
    ros_context,
    spin_until,
)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]

DOMAIN = 72
SEED = 20
#: rounds, and the executor of each (SMNAC_EXECUTOR): the default but for one each of the others
EXECUTOR_OF_ROUND = ('events', 'events', 'events', 'single_threaded', 'events', 'events',
                     'multi_threaded', 'events', 'events', 'events')
#: rounds that run ``controllers`` (both controllers in one process) instead of the two nodes
COMPOSED_ROUNDS = (2, 5, 8)
#: rounds with a bag_recorder; all but the first also run a bag_player replaying its bag (the
#: bag nodes are in a few rounds only: each process started costs about a second of CPU, and
#: the rounds' time is better spent on the nodes whose callbacks publish all the time)
BAG_ROUNDS = (0, 4, 7, 9)
#: pioneer_sim's odometry rate (Hz): every controller publishes on each sample, so a signal
#: finds a callback publishing more often than at the 50 Hz of the ideal profile (before the
#: fix: 1-4 of 52-56 stops not clean at 200 Hz, 8 of 52 and 11 of 44 at 1 kHz)
ODOM_RATE = 1000.0
#: reference_publisher's rate (Hz; 20 in its config file), for the same reason
REFERENCE_RATE = 100.0
#: each process is signalled at its own random moment within this many seconds of the graph
#: running
SPREAD = 0.5
#: seconds a process may take to exit after its signal (the recorder drains for up to 2 s, the
#: player waits up to 2 s for its reliable subscribers' acknowledgements)
STOP_WITHIN = 6.0
#: what a clean stop never prints: the executor's report of a failed callback, an error, a
#: traceback, rclpy's complaint about publishing after the context went
DIRTY = ('[FATAL]', '[ERROR]', 'Traceback', 'KeyboardInterrupt', 'context is invalid',
         'Failed to publish')
#: topics the player replays, and where (absolute names remapped)
REPLAYED = {'/odom': '/replay/odom', '/cmd_vel': '/replay/cmd_vel'}


def recorder(output):
    """Return the bag_recorder process recording every topic into ``output``."""
    return NodeProcess('bag_recorder', 'bag_recorder',
                       {'output': str(output), 'storage': 'mcap', 'topics': []},
                       config_file('bag_recorder'))


def player(bag):
    """Return the bag_player process replaying ``bag``'s odometry and commands, looped."""
    remaps = [arg for src, dst in REPLAYED.items() for arg in ('-r', f'{src}:={dst}')]
    return NodeProcess('bag_player', 'bag_player',
                       {'bag': str(bag), 'loop': True, 'topics': list(REPLAYED)},
                       ros_args=remaps)


def graph_specs(composed):
    """Return the graph's processes: the four nodes, or sim, reference and ``controllers``."""
    cfg = GraphConfig(lockstep=False, sw1_initially_on=True,
                      overrides={'pioneer_sim': {'odom_rate': ODOM_RATE},
                                 'reference_publisher': {'rate': REFERENCE_RATE}})
    specs = graph_processes(cfg)
    if not composed:
        return specs
    by_name = {s.name: s for s in specs}
    # one params file keyed by node name each: the two controllers' own files, one after the
    # other (ros2's --params-file may be given more than once)
    both = NodeProcess('controllers', 'controllers', {'sw1_initially_on': True},
                       ros_args=['--params-file', str(config_file('kinematic_controller')),
                                 '--params-file', str(config_file('smnac_controller'))])
    return [by_name['reference_publisher'], both, by_name['pioneer_sim']]


class Watch:
    """The test's node: counts the graph's commands and the player's replayed odometry."""

    def __init__(self, ctx):
        """Subscribe in ``ctx``."""
        self.node = rclpy.create_node('stop_watch', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.cmds = 0
        self.replayed = 0
        self.node.create_subscription(Twist, 'cmd_vel', self._on_cmd, 10)
        self.node.create_subscription(Odometry, REPLAYED['/odom'], self._on_replay,
                                      qos_profile_sensor_data)

    def _on_cmd(self, _msg):
        self.cmds += 1

    def _on_replay(self, _msg):
        self.replayed += 1

    def close(self):
        """Destroy the executor and the node."""
        self.executor.shutdown()
        self.node.destroy_node()


def dirty_lines(text):
    """Return the lines of a process's output that a clean stop never prints."""
    return [ln for ln in text.splitlines() if any(d in ln for d in DIRTY)]


def run_round(w, rng, tmp, r, bag):
    """Start one round's processes, stop each at a random moment; return one row per stop."""
    executor = EXECUTOR_OF_ROUND[r]
    env = graph_env(DOMAIN)
    env['SMNAC_EXECUTOR'] = executor
    logs = tmp / f'round{r}'
    group = ProcessGroup(env, logs)
    specs = graph_specs(r in COMPOSED_ROUNDS)
    if r in BAG_ROUNDS:
        specs.append(recorder(tmp / f'bag{r}'))
        if r != BAG_ROUNDS[0]:
            specs.append(player(bag))
    replaying = r in BAG_ROUNDS[1:]
    rows = []
    try:
        for spec in specs:
            group.start(spec)
        n_cmds, n_replayed = w.cmds, w.replayed
        n = w.node

        def running():
            # commands flow (odometry -> kinematic -> SMNAC -> cmd_vel), the recorder
            # subscribed to them (sim, recorder) and to the odometry (beside the two
            # controllers: a recorder that found cmd_vel but not yet odom, stopped early,
            # wrote a bag the next round's player refused, "/odom not in bag"), the replay
            # arrives
            return (w.cmds > n_cmds + 20
                    and n.count_subscribers('cmd_vel') >= (3 if r in BAG_ROUNDS else 2)
                    and n.count_subscribers('odom') >= (3 if r in BAG_ROUNDS else 2)
                    and (not replaying or w.replayed > n_replayed + 5))

        spin_until(w.executor, running, 60.0, [group], f'round {r} to run')
        plan = sorted((rng.uniform(0.0, SPREAD), rng.choice((signal.SIGINT, signal.SIGTERM)), i)
                      for i in range(len(group.procs)))
        t0 = time.monotonic()
        sent = {}
        for at, sig, i in plan:
            while time.monotonic() < t0 + at:
                w.executor.spin_once(timeout_sec=0.002)
            group.procs[i][1].send_signal(sig)
            sent[i] = (sig, time.monotonic())
        for i, (spec, proc) in enumerate(group.procs):
            sig, t_sig = sent[i]
            try:
                code = proc.wait(STOP_WITHIN + 10.0)
            except Exception:
                code = None
            took = time.monotonic() - t_sig
            text = (logs / f'{spec.name}.log').read_text(errors='replace')
            rows.append({'round': r, 'executor': executor, 'name': spec.name,
                         'signal': sig.name, 'code': code, 'took': took,
                         'dirty': dirty_lines(text)})
    finally:
        group.stop(2.0)
    return rows


def test_every_node_stops_cleanly_on_sigint_and_sigterm(tmp_path):
    rng = random.Random(SEED)
    t_start = time.monotonic()
    rows = []
    with ros_context(DOMAIN) as ctx:
        w = Watch(ctx)
        try:
            for r in range(len(EXECUTOR_OF_ROUND)):
                rows += run_round(w, rng, tmp_path, r, tmp_path / f'bag{BAG_ROUNDS[0]}')
        finally:
            w.close()
    wall = time.monotonic() - t_start
    bad = [row for row in rows if row['code'] != 0 or row['dirty']
           or row['took'] > STOP_WITHIN]
    names = sorted({row['name'] for row in rows})
    worst = max(rows, key=lambda row: row['took'])
    print(f'\nclean stop: {len(rows)} stops in {len(EXECUTOR_OF_ROUND)} rounds '
          f'({sum(row["signal"] == "SIGINT" for row in rows)} by SIGINT), {wall:.1f} s; '
          f'{len(bad)} not clean; slowest {worst["took"]:.2f} s ({worst["name"]}, '
          f'{worst["signal"]})')
    for name in names:
        took = sorted(row['took'] for row in rows if row['name'] == name)
        print(f'  {name}: {len(took)} stops, exit {took[0]:.2f}-{took[-1]:.2f} s after the signal')
    assert names == ['bag_player', 'bag_recorder', 'controllers', 'kinematic_controller',
                     'pioneer_sim', 'reference_publisher', 'smnac_controller']
    assert {row['signal'] for row in rows} == {'SIGINT', 'SIGTERM'}
    assert not bad, '\n'.join(
        f'stop {rows.index(row) + 1} (round {row["round"]}, {row["executor"]}): {row["name"]} '
        f'{row["signal"]}: exit {row["code"]} after {row["took"]:.2f} s; '
        + ' | '.join(row['dirty'][:2]) for row in bad)
