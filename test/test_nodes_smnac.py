"""
smnac_controller as a separate process over real DDS (ROS domain 60).

The test process plays the robot and the kinematic controller: it publishes ``odom`` and
``velocity_reference`` at 20 Hz and watches ``cmd_vel``, ``sw1_state``, ``state`` and
``/diagnostics``.
"""

import json
import math
import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest

from ros_harness import TestNode
from smnac_ros.core.config import config_file, load_params, smnac_config
from smnac_ros.core.loop import make_controller
from smnac_ros.core.model import parse_theta, RobotState
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.qos import DATA_QOS, LATCHED_QOS
from smnac_ros.nodes.smnac_controller import STATE_FIELDS
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

DOMAIN = 60
XREF = (0.3, 0.25)
TIMEOUT = 0.3  # odom_timeout and reference_timeout of the controller under test
SATURATION = (0.75, 1.75)  # max_linear_speed, max_angular_speed of config/smnac_controller.yaml
#: what the SMNAC learns (core.smnac.Smnac.state_dict)
LEARNED = ('theta_f', 'theta_g', 'c', 'zeta', 'kp', 'ki')

pytestmark = pytest.mark.timeout(120)


class Harness(TestNode):
    """The test's node: publishes odometry and references, records what comes back."""

    def __init__(self, ctx):
        super().__init__(ctx, 'test_smnac', 'smnac_controller')
        n = self.node
        self.odom_pub = n.create_publisher(Odometry, 'odom', DATA_QOS)
        self.ref_pub = n.create_publisher(TwistStamped, 'velocity_reference', DATA_QOS)
        self.cmds = []
        self.states = []
        self.sw1 = []
        self.diag = {}
        n.create_subscription(Twist, 'cmd_vel', self.cmds.append, DATA_QOS)
        n.create_subscription(Float64MultiArray, 'smnac_controller/state', self.states.append,
                              DATA_QOS)
        n.create_subscription(Bool, 'smnac_controller/sw1_state',
                              lambda m: self.sw1.append(m.data), LATCHED_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.sw1_client = n.create_client(SetBool, 'smnac_controller/sw1')
        self.reset_client = n.create_client(Trigger, 'smnac_controller/reset')
        self.save_client = n.create_client(Trigger, 'smnac_controller/save_state')
        self.send_odom = True
        self.send_ref = True
        self.swing = 0.0
        self.nan_odom = 0
        self.nan_ref = 0
        n.create_timer(0.05, self._publish, clock=steady_clock())

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('smnac_controller'):
                self.diag = {kv.key: kv.value for kv in s.values}
                self.diag['_message'] = s.message

    def _publish(self):
        stamp = self.node.get_clock().now().nanoseconds
        if self.send_odom:
            s = self.swing * (1.0 if (stamp // 500_000_000) % 2 else -1.0)  # 0.5 s a side
            odom = state_to_odometry(RobotState(u=0.2 + s, omega=0.1 + 2.0 * s), stamp)
            if self.nan_odom:
                self.nan_odom -= 1
                odom.twist.twist.linear.x = math.nan
            self.odom_pub.publish(odom)
        ref = TwistStamped()
        ref.header.stamp = ns_to_time(stamp)
        ref.twist.linear.x, ref.twist.angular.z = XREF
        if self.nan_ref:
            self.nan_ref -= 1
            ref.twist.angular.z = math.inf
        if self.send_ref:
            self.ref_pub.publish(ref)

    def last_cmds(self, n):
        self.cmds.clear()
        self.spin_until(lambda: len(self.cmds) >= n, 5.0, f'{n} commands')
        return [(c.linear.x, c.angular.z) for c in self.cmds[-n:]]

    def rows(self):
        """Return the state messages received as ``{field: value}`` rows."""
        return [dict(zip(STATE_FIELDS, m.data)) for m in self.states]

    def sw1_on(self, on):
        """Switch Sw1 and wait for a state row of a control step with Sw1 so."""
        res = self.call(self.sw1_client, SetBool.Request(data=on))
        assert res.success, res.message
        self.spin_until(lambda: self.states and self.states[-1].data[1] == float(on), 3.0,
                        f'a state row with sw1 {on}')


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    logs = tmp_path_factory.mktemp('smnac_logs')
    group = ProcessGroup(graph_env(DOMAIN), logs)
    with ros_context(DOMAIN) as ctx:
        h = Harness(ctx)
        try:
            group.start(NodeProcess('smnac_controller', 'smnac_controller',
                                    {'odom_timeout': TIMEOUT, 'reference_timeout': TIMEOUT},
                                    config_file('smnac_controller')))
            h.spin_until(lambda: h.sw1_client.service_is_ready() and len(h.cmds) > 5, 20.0,
                         'smnac_controller to answer')
            yield h
        finally:
            group.stop()
            h.executor.shutdown()
            h.node.destroy_node()


def test_sw1_off_sends_the_velocity_reference_unchanged(ros):
    assert ros.sw1 and ros.sw1[-1] is False
    assert all(c == XREF for c in ros.last_cmds(10))


def test_sw1_service_toggles_both_ways_and_sw1_state_is_latched(ros):
    ros.states.clear()
    res = ros.call(ros.sw1_client, SetBool.Request(data=True))
    assert res.success and res.message.startswith('Sw1 on'), res.message
    ros.spin_until(lambda: ros.sw1[-1] is True, 2.0, 'sw1_state true')
    ros.spin_until(lambda: sum(m.data[1] for m in ros.states) >= 3, 3.0, 'steps with Sw1 on')
    # the SMNAC is in the loop from the next control step: its first command is the last one
    # (the blend starts there, r = 0), the next moves at most r = dt / switch_blend_time of
    # the way to the SMNAC's command, which the saturation bounds
    rows = ros.rows()
    k = next(i for i, r in enumerate(rows) if r['sw1'] == 1.0)
    before, first, second = rows[k - 1], rows[k], rows[k + 1]
    assert k > 0 and before['sw1'] == 0.0 and (before['u_cmd'], before['omega_cmd']) == XREF
    assert (first['u_cmd'], first['omega_cmd']) == pytest.approx(XREF, abs=1e-12)
    assert first['blending'] == 1.0
    r = (second['t'] - first['t']) / 1.0   # switch_blend_time of config/smnac_controller.yaml
    for cmd, ref, bound in zip(('u_cmd', 'omega_cmd'), XREF, SATURATION):
        assert abs(second[cmd] - ref) <= r * (bound + abs(ref)) + 1e-12, (cmd, second[cmd])
    # then the command is the SMNAC's own, finite, and the state says so
    ros.spin_for(0.2)
    cmds = ros.last_cmds(5)
    assert all(c != XREF and all(math.isfinite(v) for v in c) for c in cmds)
    ros.states.clear()
    ros.spin_until(lambda: ros.states, 2.0, 'state')
    row = dict(zip(ros.states[-1].layout.dim[0].label.split(','), ros.states[-1].data))
    assert list(row) == list(STATE_FIELDS) and row['sw1'] == 1.0
    assert math.isfinite(row['S1']) and math.isfinite(row['g_hat1'])
    # what the least squares sees, and whether the base's limits held it back (none set)
    assert row['eps2_1'] >= 0.0 and row['eps2_2'] >= 0.0 and row['limited'] == 0.0

    late = []
    sub = ros.node.create_subscription(Bool, 'smnac_controller/sw1_state',
                                       lambda m: late.append(m.data), LATCHED_QOS)
    ros.spin_until(lambda: late, 5.0, 'the latched sw1_state')
    assert late == [True]
    ros.node.destroy_subscription(sub)

    assert 'already on' in ros.call(ros.sw1_client, SetBool.Request(data=True)).message
    res = ros.call(ros.sw1_client, SetBool.Request(data=False))
    assert res.success and res.message.startswith('Sw1 off'), res.message
    ros.spin_until(lambda: ros.sw1[-1] is False, 2.0, 'sw1_state false')
    late.clear()
    sub = ros.node.create_subscription(Bool, 'smnac_controller/sw1_state',
                                       lambda m: late.append(m.data), LATCHED_QOS)
    ros.spin_until(lambda: late, 5.0, 'the latched sw1_state')
    assert late == [False]
    ros.node.destroy_subscription(sub)
    # after the 1 s blend the kinematic references go through unchanged again
    ros.spin_until(lambda: ros.cmds and (ros.cmds[-1].linear.x,
                                         ros.cmds[-1].angular.z) == XREF, 3.0, 'x_ref again')


@pytest.mark.parametrize('name,value,reason', [
    ('lambda', [-1.0, 4.0], 'lambda must be > 0'),
    ('gamma', [10.0, 5.0, 5.0, 0.5], 'gamma needs five numbers'),
    ('boundary_layer', [0.0, 0.1], 'boundary_layer must be > 0'),
    ('g_min', 30.0, 'must be below g_max'),
    ('nominal_theta', [0.3, -0.2, 0.0, 1.0, 0.0, 1.0], 'theta2 must be > 0'),
    ('neurons', 7, 'read-only'),
    ('odom_timeout', -1.0, 'out of range'),
    ('adapt', 1.0, 'Wrong parameter type'),
])
def test_a_refused_update_names_the_reason_and_changes_nothing(ros, name, value, reason):
    before = ros.get_param(name)
    res = ros.set_param(name, value)
    assert not res.successful
    assert reason in res.reason, res.reason
    assert ros.get_param(name) == before


def test_an_accepted_gain_update_rebuilds_the_smnac_and_keeps_running(ros):
    assert ros.set_param('leakage', 0.2).successful
    assert ros.get_param('leakage') == pytest.approx(0.2)
    ros.sw1_on(True)   # S is NaN while Sw1 is off: the update must be seen in the SMNAC's S
    try:
        ros.spin_for(0.2)
        assert ros.set_param('lambda', [3.0, 2.0]).successful
        ros.states.clear()
        ros.spin_until(lambda: len(ros.states) >= 10, 5.0, 'state rows')
        rows = ros.rows()
        # the rebuilt SMNAC restarts its integrators: its first sample has int(e) = 0, S = e
        restarts = [i for i, r in enumerate(rows) if r['S1'] == r['e1'] and r['S2'] == r['e2']]
        assert restarts, 'no sample with int(e) = 0 after the update: the SMNAC was not rebuilt'
        k = restarts[0]
        # S = e + Lambda int(e) with int(e) += e dt (Eq. 13, core.smnac.laws.control_law): from
        # one sample to the next S - e grows by Lambda e dt (integrals far from their clamp,
        # no saturation: the anti-windup would hold them)
        pairs = [(a, b) for a, b in zip(rows[k:], rows[k + 1:])
                 if not a['saturated'] and not b['saturated']]
        assert len(pairs) >= 3, rows
        for a, b in pairs:
            for i, lam in ((1, 3.0), (2, 2.0)):
                grown = (b[f'S{i}'] - b[f'e{i}']) - (a[f'S{i}'] - a[f'e{i}'])
                assert grown == pytest.approx(lam * b[f'e{i}'] * (b['t'] - a['t']), rel=1e-6)
        assert len(ros.last_cmds(3)) == 3
    finally:
        ros.sw1_on(False)
    assert ros.set_param('leakage', 0.1).successful
    assert ros.set_param('lambda', [4.0, 4.0]).successful


def test_non_finite_inputs_are_rejected_counted_and_never_reach_cmd_vel(ros):
    ros.call(ros.sw1_client, SetBool.Request(data=True))
    ros.cmds.clear()
    ros.nan_odom, ros.nan_ref = 5, 5
    ros.spin_until(lambda: int(ros.diag.get('rejected_odometry', 0)) >= 5
                   and int(ros.diag.get('rejected_velocity_references', 0)) >= 5, 5.0,
                   'the rejections in /diagnostics')
    ros.spin_until(lambda: len(ros.cmds) > 20, 5.0, 'commands after the bad input')
    assert all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z) for c in ros.cmds)
    assert any(c.linear.x != 0.0 for c in ros.cmds[-5:])  # still controlling
    ros.call(ros.sw1_client, SetBool.Request(data=False))


def test_stale_odometry_gives_a_zero_command_within_the_timeout(ros):
    import time
    ros.last_cmds(3)
    ros.send_odom = False
    t0 = time.monotonic()
    try:
        ros.spin_until(lambda: ros.cmds and ros.cmds[-1].linear.x == 0.0
                       and ros.cmds[-1].angular.z == 0.0, 3.0, 'a zero command')
        assert time.monotonic() - t0 < TIMEOUT + 0.3
        ros.spin_until(lambda: 'zero command' in ros.diag.get('_message', ''), 3.0,
                       'diagnostics to report the stop')
        before = int(ros.diag.get('stale_input_stops', '0'))
        ros.spin_for(1.5)   # the outage goes on: the watchdog keeps the robot stopped...
        assert ros.cmds[-1].linear.x == 0.0 and ros.cmds[-1].angular.z == 0.0
        # ...but counts (and warns about) the outage once, not at its 20 Hz rate
        assert int(ros.diag.get('stale_input_stops', '0')) == before
    finally:
        ros.send_odom = True
    ros.spin_until(lambda: ros.cmds and ros.cmds[-1].linear.x == XREF[0], 3.0, 'control again')


def test_no_velocity_reference_makes_the_watchdog_stop_the_robot_within_the_timeout(ros):
    import time
    ros.last_cmds(3)
    ros.send_ref = False   # nothing to compute on: only the watchdog can stop the robot
    t0 = time.monotonic()
    try:
        ros.spin_until(lambda: ros.cmds and ros.cmds[-1].linear.x == 0.0
                       and ros.cmds[-1].angular.z == 0.0, 3.0, 'a zero command')
        assert time.monotonic() - t0 < TIMEOUT + 0.3
        ros.spin_until(lambda: 'no velocity_reference' in ros.diag.get('_message', ''), 3.0,
                       'diagnostics to name the stop')
    finally:
        ros.send_ref = True
    ros.spin_until(lambda: ros.cmds and ros.cmds[-1].linear.x == XREF[0], 3.0, 'control again')


def test_save_state_and_reset(ros, tmp_path):
    assert ros.set_param('state_file', '').successful
    res = ros.call(ros.save_client, Trigger.Request())
    assert not res.success and 'state_file is empty' in res.message
    path = tmp_path / 'learned.json'
    assert ros.set_param('state_file', str(path)).successful
    res = ros.call(ros.save_client, Trigger.Request())
    assert res.success, res.message
    assert json.loads(path.read_text())['format'] == 'smnac_ros/learned_state/1'
    assert ros.set_param('state_file', str(tmp_path / 'no' / 'such' / 'dir.json')).successful
    res = ros.call(ros.save_client, Trigger.Request())
    assert not res.success and 'cannot write' in res.message
    # what was learned since the start is saved; reset brings the nominal start back (adapt
    # frozen, so that nothing is learned again before save_state)
    assert ros.set_param('state_file', str(path)).successful
    learned = json.loads(path.read_text())
    params = load_params('smnac_controller')
    start = make_controller('smnac', parse_theta(params['nominal_theta']),
                            smnac_config(params)).state_dict()
    assert not np.array_equal(learned['theta_f'], start['theta_f'])
    assert ros.set_param('adapt', False).successful
    try:
        res = ros.call(ros.reset_client, Trigger.Request())
        assert res.success and 'forgot what was learned' in res.message
        res = ros.call(ros.save_client, Trigger.Request())
        assert res.success, res.message
    finally:
        assert ros.set_param('adapt', True).successful
    after = json.loads(path.read_text())
    for key in LEARNED:
        assert np.array_equal(after[key], start[key]), key


def test_a_swinging_command_backs_the_smnac_off_and_says_so(ros):
    # odometry that swings 0.5 s to either side of the reference: the command goes from one
    # speed limit to the other, the oscillation guard backs the SMNAC off (state row
    # backed_off, /diagnostics backoffs); reset lets it learn again
    ros.sw1_on(True)
    try:
        ros.states.clear()
        ros.swing = 0.3
        ros.spin_until(lambda: any(r['backed_off'] == 1.0 for r in ros.rows()), 15.0,
                       'a state row with backed_off')
        ros.swing = 0.0
        ros.spin_until(lambda: int(ros.diag.get('backoffs', '0')) >= 1, 5.0,
                       'backoffs on /diagnostics')
        res = ros.call(ros.reset_client, Trigger.Request())
        assert res.success, res.message
        ros.states.clear()
        ros.spin_until(lambda: len(ros.states) > 3, 5.0, 'state rows after the reset')
        assert ros.rows()[-1]['backed_off'] == 0.0
    finally:
        ros.swing = 0.0
        ros.sw1_on(False)


@pytest.mark.parametrize('args,expected', [
    (['-p', 'initial_state_file:=/nonexistent/smnac_state.json'],
     '/nonexistent/smnac_state.json: no such learned-state file'),
    (['-p', 'lambda:=[1, 2]'], 'expected a list of decimal numbers'),
    (['-p', 'gamma:=[1.0, 2.0]'], 'gamma needs five numbers'),
])
def test_a_bad_start_up_parameter_is_a_one_line_error(args, expected):
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.smnac_controller',
                           '--ros-args', *args], env=graph_env(DOMAIN + 1),
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith('smnac_controller: error: ') and expected in lines[-1], \
        proc.stderr


@pytest.mark.parametrize('backend, expected', [
    ('python', 'samples on the Python laws'),
    ('compiled', 'samples on the compiled laws (numba)'),
    ('', 'samples on the compiled laws (numba)'),  # auto, numba being installed here
])
def test_the_start_line_says_which_backend_runs_the_samples(backend, expected):
    """SMNAC_BACKEND is the node's default backend; its start line says which one runs."""
    env = {**graph_env(DOMAIN + 2), 'SMNAC_BACKEND': backend}
    proc = subprocess.Popen([sys.executable, '-m', 'smnac_ros.nodes.smnac_controller'],
                            env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True)
    try:
        lines = []
        for line in proc.stderr:  # the node logs to stderr; the start line ends __init__
            lines.append(line)
            if 'learning from' in line:
                break
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    assert lines and 'learning from' in lines[-1], ''.join(lines)
    assert lines[-1].rstrip().endswith(expected), lines[-1]


def test_an_unknown_backend_is_a_one_line_error():
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.smnac_controller'],
                          env={**graph_env(DOMAIN + 1), 'SMNAC_BACKEND': 'fast'},
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last == ('smnac_controller: error: SMNAC_BACKEND must be one of auto, compiled, '
                    "python, got 'fast'"), proc.stderr
