"""
graph_ready without ROS: what it waits for comes from the processes started and the monitor.

A stand-in monitor answers the graph queries (who subscribes to a topic) from a set of
``(node, topic)`` pairs the test fills in; the graph is ready only once every subscription of
every process started (the table's ``subscribes``, the recorder's RECORDER_TOPICS) and the
monitor's own are there.
"""

from __future__ import annotations

from types import SimpleNamespace

from conftest import ros_imports
import pytest
from smnac_ros.graph import (
    graph_processes,
    GraphConfig,
    recorder_process,
    RECORDER_TOPICS,
)
with ros_imports():  # graph.readiness and graph.monitor import rclpy and the messages
    from smnac_ros.graph import graph_ready, TOPIC_NAMES

pytestmark = pytest.mark.no_ros


class Client:
    """A service client that is ready."""

    def service_is_ready(self):
        """Return True."""
        return True


class Monitor:
    """What graph_ready asks of a GraphMonitor."""

    topics = ('truth', 'reference', 'cmd')

    def __init__(self):
        """Start with nothing discovered, but step 0 and a reference received."""
        self.pairs = set()
        self.truth, self.reference_msgs = {0: (0.0, 0.0, 0.0)}, [object()]
        self.sw1_client = self.pause_client = Client()
        self.subscribed_topics = tuple(TOPIC_NAMES[t] for t in self.topics)

    def get_name(self):
        """Return the monitor's node name."""
        return 'smnac_monitor'

    def get_subscriptions_info_by_topic(self, topic):
        """Return who subscribes to ``topic``."""
        return [SimpleNamespace(node_name=n) for n, t in self.pairs if t == topic]


@pytest.mark.parametrize('recording', [False, True])
def test_the_graph_is_ready_once_every_declared_subscription_is_there(tmp_path, recording):
    specs = graph_processes(GraphConfig())
    if recording:
        specs = [recorder_process(tmp_path / 'bag', 'mcap'), *specs]
    wanted = {(s.name, t) for s in specs for t in s.subscribes}
    wanted |= {('smnac_monitor', t) for t in Monitor().subscribed_topics}
    assert ('kinematic_controller', 'reference_trajectory') in wanted
    assert ('bag_recorder', 'pioneer_sim/true_theta') in wanted or not recording
    assert len({t for n, t in wanted if n == 'bag_recorder'}) == (
        len(RECORDER_TOPICS) if recording else 0)
    mon = Monitor()
    for pair in sorted(wanted):  # one missing subscription: not ready
        mon.pairs = wanted - {pair}
        assert not graph_ready(mon, specs), pair
    mon.pairs = set(wanted)
    assert graph_ready(mon, specs)
    # another node's subscription does not stand in for the one a process declares
    mon.pairs = (wanted - {('smnac_controller', 'odom')}) | {('someone_else', 'odom')}
    assert not graph_ready(mon, specs)


def test_the_graph_is_not_ready_before_step_0_and_a_reference():
    specs = graph_processes(GraphConfig())
    mon = Monitor()
    mon.pairs = {(s.name, t) for s in specs for t in s.subscribes} | {
        ('smnac_monitor', t) for t in mon.subscribed_topics}
    assert graph_ready(mon, specs)
    mon.truth = {}
    assert not graph_ready(mon, specs)
    mon.truth, mon.reference_msgs = {0: (0.0, 0.0, 0.0)}, []
    assert not graph_ready(mon, specs)
