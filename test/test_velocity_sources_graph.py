"""
The bench's velocity sources drive the real graph over DDS (ROS domain 163, localhost).

pioneer_sim (a loaded 2DX, theta1 and theta2 x2, under the real-robot profile: 10 Hz
odometry, quantised, commands 30 ms late) and smnac_controller with ``velocity_source: twist``
run as processes; the test process is the source: the regulated pure pursuit at 20 Hz (reading
the odometry), teleop key steps at 10 Hz and the smoothed ramps at 20 Hz of
:mod:`smnac_ros.bench.velocity_sources` publish plain Twist on ``velocity_reference``. Each
source runs with Sw1 off, then Sw1 goes on mid-run. Asserted: the robot moves as commanded
(the RMS of the odometry's velocities against the newest reference, over the run, within a
bound; the follower keeps the robot on its path), and every cmd_vel is within the limits.
"""

import math
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_harness import running, TestNode

from smnac_ros.bench import velocity_sources as vs
from smnac_ros.core.config import config_file
from smnac_ros.core.messages import odometry_to_state
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.qos import CONTROL_QOS, DATA_QOS
from std_srvs.srv import SetBool

DOMAIN = 163
LIMITS = (0.75, 1.75)      # smnac_controller's max_linear_speed, max_angular_speed
OFF, ON = 2.5, 4.5         # seconds of each source with Sw1 off, then on
#: RMS of u - u_ref (m/s) and omega - omega_ref (rad/s) over a run (Sw1 off, then on), the
#: reference taken 0.3 s earlier: measured 0.075, 0.008 (follower), 0.052, 0.074 (teleop),
#: 0.056, 0.017 (ramp); a robot that stood still would be 0.2-0.35 m/s off
BOUND = {'follower': (0.12, 0.03), 'teleop': (0.085, 0.12), 'ramp': (0.09, 0.04)}

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Start pioneer_sim and smnac_controller (twist); yield the test's node."""
    group = ProcessGroup(graph_env(DOMAIN), tmp_path_factory.mktemp('vsources_logs'))
    loaded = PIONEER_2DX.loaded(2.0)
    sim = NodeProcess('pioneer_sim', 'pioneer_sim',
                      {'theta': list(loaded.as_tuple()), 'profile': 'pioneer2dx_real'},
                      config_file('pioneer_sim'))
    ctrl = NodeProcess('smnac_controller', 'smnac_controller',
                       {'velocity_source': 'twist', 'reference_time_constant': 0.3},
                       config_file('smnac_controller'))
    with ros_context(DOMAIN) as ctx:
        h = TestNode(ctx, 'test_velocity_sources', 'smnac_controller')
        h.odom, h.cmd = [], []
        h.node.create_subscription(Odometry, 'odom', lambda m: h.odom.append(
            odometry_to_state(m)[1]), DATA_QOS)
        h.node.create_subscription(Twist, 'cmd_vel', lambda m: h.cmd.append(
            (time.monotonic(), m.linear.x, m.angular.z)), DATA_QOS)
        h.ref_pub = h.node.create_publisher(Twist, 'velocity_reference', CONTROL_QOS)
        h.sw1 = h.node.create_client(SetBool, 'smnac_controller/sw1')
        group.start(sim)
        with running(h, group, ctrl, lambda: (h.odom and h.sw1.service_is_ready()
                                              and h.ref_pub.get_subscription_count() > 0),
                     'the graph', timeout=30.0):
            yield h


def _publish(h, xref):
    msg = Twist()
    msg.linear.x, msg.angular.z = float(xref[0]), float(xref[1])
    h.ref_pub.publish(msg)


def _sw1(h, on):
    res = h.call(h.sw1, SetBool.Request(data=on))
    assert res.success, res.message


def _drive(h, source):
    """
    Publish ``source`` for OFF s (Sw1 off), switch Sw1 on, ON s more; then stop.

    Returns the samples ``(t, u, omega, u_ref, omega_ref, x, y)``: each odometry with the
    newest reference published before it; the commands received meanwhile ``(t, u, omega,
    u_ref, omega_ref, u_ref', omega_ref')`` with the newest reference then and the one before
    it (t: s from the start).
    """
    source.reset()
    t0 = time.monotonic()
    sent = []
    rows = []
    seen = len(h.odom)
    first_cmd = len(h.cmd)

    def tick():
        s = h.odom[-1]
        ref = source.reference(time.monotonic() - t0, vs.Odometry(s.x, s.y, s.psi, s.u,
                                                                  s.omega))
        sent.append((time.monotonic(), ref))
        _publish(h, ref)

    timer = h.node.create_timer(source.period, tick)
    try:
        end = t0 + OFF + ON
        switched = False
        while time.monotonic() < end:
            h.spin_for(0.05)
            if not switched and time.monotonic() >= t0 + OFF:
                _sw1(h, True)
                switched = True
            while seen < len(h.odom):
                s = h.odom[seen]
                seen += 1
                if sent:
                    rows.append((time.monotonic() - t0, s.u, s.omega, *sent[-1][1], s.x, s.y))
    finally:
        h.node.destroy_timer(timer)
    _sw1(h, False)
    for _ in range(10):  # stop the robot before the next source
        _publish(h, (0.0, 0.0))
        h.spin_for(0.1)
    cmds = []
    for tc, u, w in h.cmd[first_cmd:]:
        before = [ref for ts, ref in sent if ts <= tc]
        if before and tc <= end:
            # the newest reference then, and how far the command is from the nearest of the
            # references sent over the 0.5 s before it (the node computes on the odometry
            # with the reference it last received, which a loaded machine delivers late); at
            # the source's start the node still holds the stop before it, zero (a fresh clone
            # once saw the first command 0.025 from the first ramp reference: the zero)
            held = [(t0, (0.0, 0.0))] + sent
            recent = [ref for ts, ref in held if tc - 0.5 <= ts <= tc] or before[-1:]
            near = min(max(abs(u - r[0]), abs(w - r[1])) for r in recent)
            cmds.append((tc - t0, u, w, *before[-1], near))
    return np.array(rows), np.array(cmds)


def _check(name, rows, cmds, source):
    assert len(rows) > 50, f'{name}: only {len(rows)} odometry samples'
    assert len(cmds) > 50, f'{name}: only {len(cmds)} commands'
    assert np.all(np.abs(cmds[:, 1]) <= LIMITS[0] + 1e-9), f'{name}: u beyond the limit'
    assert np.all(np.abs(cmds[:, 2]) <= LIMITS[1] + 1e-9), f'{name}: omega beyond the limit'
    # Sw1 off: cmd_vel is the source's reference; on (after its 1 s blend): the SMNAC's own
    off = cmds[cmds[:, 0] < OFF - 0.2]
    on = cmds[cmds[:, 0] > OFF + 1.5]
    assert np.max(off[:, 5]) < 1e-6, f'{name}: Sw1 off is not the source'
    assert np.max(np.abs(on[:, 1:3] - on[:, 3:5])) > 0.01, f'{name}: no SMNAC after Sw1 on'
    # the reference a source sends at t is realised about 0.3-0.6 s later: compare the
    # odometry with the reference held 0.3 s before (the offline bench's lag, Sw1 on)
    lag = int(round(0.3 / 0.1))
    eu = rows[lag:, 1] - rows[:-lag, 3]
    ew = rows[lag:, 2] - rows[:-lag, 4]
    rms = (math.sqrt(float(np.mean(eu ** 2))), math.sqrt(float(np.mean(ew ** 2))))
    bound = BOUND[name]
    print(f'{name}: RMS {rms[0]:.4f} m/s, {rms[1]:.4f} rad/s over {len(rows)} samples')
    assert rms[0] < bound[0] and rms[1] < bound[1], (name, rms, bound)
    # the robot moved: it reached the references' speeds
    assert np.max(np.abs(rows[:, 1])) > 0.5 * np.max(np.abs(rows[:, 3]))
    assert np.max(np.abs(rows[:, 2])) > 0.5 * np.max(np.abs(rows[:, 4]))
    return rms


def test_the_follower_drives_the_robot_along_its_path(graph):
    h = graph
    s = h.odom[-1]
    # the rounded square from the robot's pose, heading along it
    c, si = math.cos(s.psi), math.sin(s.psi)
    base = vs.rounded_square_path()
    path = np.stack([s.x + c * base[:, 0] - si * base[:, 1],
                     s.y + si * base[:, 0] + c * base[:, 1]], axis=1)
    src = vs.PurePursuit(path=path)
    rows, cmds = _drive(h, src)
    _check('follower', rows, cmds, src)
    dist = [float(np.min(np.hypot(*(path - p).T))) for p in rows[:, 5:7]]
    print(f'follower: {max(dist):.3f} m off the path at most')
    assert max(dist) < 0.1, max(dist)


def test_teleop_steps_drive_the_robot(graph):
    src = vs.TeleopSteps()
    rows, cmds = _drive(graph, src)
    _check('teleop', rows, cmds, src)


def test_smoothed_ramps_drive_the_robot(graph):
    src = vs.SmoothedRamps()
    rows, cmds = _drive(graph, src)
    _check('ramp', rows, cmds, src)
