"""
Far stamps and the speed limits at the real nodes, in-process (private rclpy Contexts).

kinematic_controller and smnac_controller are built with real rclpy in a private Context
(domain 230, no traffic: the callbacks are called directly and the publishers are recorders).
The nodes run on sim time whose clock the test sets to each good sample's stamp, so that two
runs given the same good input give the same output bit for bit: a run with one far-stamped
message among the good ones must give exactly the commands of the run without it (the bad
message rejected, counted, changing nothing). One test uses the wall clock.
"""

from conftest import ros_imports
import numpy as np
import pytest
with ros_imports():  # in-process nodes: rclpy, the messages and the nodes' modules
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from ros_harness import Recorder
    from smnac_ros.nodes.convert import ns_to_time, samples_to_trajectory, state_to_odometry
    from smnac_ros.nodes.kinematic_controller import KinematicControllerNode
    from smnac_ros.nodes.smnac_controller import SmnacControllerNode
    from std_srvs.srv import SetBool

from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros

DOMAIN = 230         # NO_TRAFFIC_DOMAIN of conftest.py: the callbacks are called directly
LIMITS = (0.75, 1.75)      # max_linear_speed, max_angular_speed (SmnacConfig's defaults)
STEP = 20_000_000          # ns between the good samples
T0 = 100 * NS              # stamp of the first good sample (sim time)
#: the far stamps of the issue: 0, +1e6 s, +1e8 s (as header stamps: sec, nanosec)
FAR = {'at 0': 0, '+1e6 s': T0 + 10 ** 6 * NS, '+1e8 s': T0 + 10 ** 8 * NS}
TRAJ = figure8(2.0)
POSE = RobotState(x=0.1, y=-0.05, psi=0.3, u=0.1, omega=0.0)


@pytest.fixture
def make():
    """Give a builder of nodes: each of ``cls`` with ``params``, in its own context, sim time."""
    made = []

    def build(cls, **params):
        ctx = Context()
        rclpy.init(context=ctx, domain_id=DOMAIN)
        overrides = [Parameter('use_sim_time', value=True)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        node = cls(context=ctx, parameter_overrides=overrides)
        made.append((node, ctx))
        return node

    yield build
    for node, ctx in made:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _clock(node, t_ns):
    node.get_clock().set_ros_time_override(Time(nanoseconds=t_ns))


def _odometry(k, stamp=None, x=(0.2, 0.1)):
    state = RobotState(u=float(x[0]), omega=float(x[1]))
    return state_to_odometry(state, T0 + k * STEP if stamp is None else stamp)


def _xref(k):
    """Return the good velocity reference of sample ``k``: a slow wave about (0.2, 0.1)."""
    return 0.2 + 0.05 * np.sin(0.1 * k), 0.1 + 0.1 * np.cos(0.07 * k)


def _reference(k, xref=None, stamp=None):
    msg = TwistStamped()
    msg.header.stamp = ns_to_time(T0 + k * STEP if stamp is None else stamp)
    msg.twist.linear.x, msg.twist.angular.z = map(float, _xref(k) if xref is None else xref)
    return msg


class _Robot:
    """Velocities that follow the last command with a first-order lag (0.1 s)."""

    def __init__(self, node):
        self.node = node
        self.x = (0.2, 0.2)

    def step(self):
        cmds = _cmds(self.node)
        if cmds:
            c = cmds[-1]
            self.x = tuple(a + 0.2 * (b - a) for a, b in zip(self.x, c))
        return self.x


def _smnac(make, **params):
    node = make(SmnacControllerNode, **params)
    node._cmd_pub = Recorder()
    return node


def _cmds(node):
    return [(m.linear.x, m.angular.z) for m in node._cmd_pub.messages]


def _drive(node, steps, start=0, extra=None, replace=None, xref=None):
    """
    Drive samples ``start .. start + steps - 1`` with the robot following the commands.

    ``extra[k] = (input, msg)``: a message given before sample ``k``'s; ``replace[k]``: the
    velocity reference given instead of sample ``k``'s.
    """
    robot = getattr(node, 'robot', None) or _Robot(node)
    node.robot = robot
    extra, replace = extra or {}, replace or {}
    for k in range(start, start + steps):
        _clock(node, T0 + k * STEP)
        if k in extra:
            stream, msg = extra[k]
            (node._on_odom if stream == 'odometry' else node._on_reference)(msg)
        node._on_odom(_odometry(k, x=robot.step()))
        node._on_reference(replace[k] if k in replace else _reference(k, xref))


def _at_limits(cmds):
    return [c for c in cmds if abs(c[0]) >= LIMITS[0] - 1e-9 or abs(c[1]) >= LIMITS[1] - 1e-9]


@pytest.mark.parametrize('far', FAR)
@pytest.mark.parametrize('stream', ['odometry', 'velocity_reference'])
def test_one_far_stamped_input_is_rejected_counted_and_changes_no_command(make, stream, far):
    clean = _smnac(make, sw1_initially_on=True)
    _drive(clean, 80)
    faulty = _smnac(make, sw1_initially_on=True)
    message = (_odometry(40, FAR[far]) if stream == 'odometry'
               else _reference(40, (0.0, 0.0), FAR[far]))
    _drive(faulty, 80, extra={40: (stream, message)})
    counter = 'rejected_odometry' if stream == 'odometry' else 'rejected_velocity_references'
    assert faulty._diag.counters.get(counter) == 1
    for other in ('odometry_time_jumps_back', 'stale_odometry', 'rejected_samples',
                  'out_of_order_velocity_references', 'unmatched_velocity_references'):
        assert other not in faulty._diag.counters
    # the bad message changed nothing: the commands are the clean run's, bit for bit, and
    # none of them is at the limits
    assert len(_cmds(clean)) == 80 and _cmds(faulty) == _cmds(clean)
    assert _at_limits(_cmds(clean)) == []
    assert 'header.stamp' in (faulty._odom_log if stream == 'odometry'
                              else faulty._ref_log).last_reason


def test_a_burst_of_far_stamped_velocity_references_gives_no_full_scale_command(make):
    # the issue: 9 references stamped 0 (zero references) made 20 of 24 commands full scale
    clean = _smnac(make, sw1_initially_on=True)
    _drive(clean, 80)
    faulty = _smnac(make, sw1_initially_on=True)
    _drive(faulty, 80, replace={k: _reference(k, (0.0, 0.0), 0) for k in range(40, 49)})
    assert faulty._diag.counters['rejected_velocity_references'] == 9
    # the nine steps got no command (their references were rejected), the ones before are
    # the clean run's; after the gap the SMNAC goes on from its last sample, close to the
    # clean run and nowhere near the limits
    got, want = _cmds(faulty), _cmds(clean)
    assert len(got) == 71 and got[:40] == want[:40]
    after = np.abs(np.array(got[40:]) - np.array(want[49:])).max(axis=0)
    print(f'\nafter 9 references stamped 0: largest difference from the clean run '
          f'{after[0]:.4f} m/s, {after[1]:.4f} rad/s')
    assert after[0] < 0.05 and after[1] < 0.1
    assert _at_limits(got) == []


def test_odometry_that_goes_back_with_the_clock_restarts_the_time_base(make):
    node = _smnac(make, sw1_initially_on=True)
    _drive(node, 30)
    # a sim started again: the clock goes back to 0.02 s, and the odometry with it
    for k in range(1, 10):
        _clock(node, k * STEP)
        node._on_odom(_odometry(k, k * STEP))
        node._on_reference(_reference(k, stamp=k * STEP))
    assert node._diag.counters['odometry_time_jumps_back'] == 1
    assert 'rejected_odometry' not in node._diag.counters
    assert len(_cmds(node)) == 30 + 9


def test_odometry_going_back_while_the_clock_does_not_is_rejected(make):
    node = _smnac(make, sw1_initially_on=True)
    _drive(node, 30)
    node._on_odom(_odometry(0, T0 + 29 * STEP - NS // 10))   # 0.1 s back, the clock not
    assert node._diag.counters['rejected_odometry'] == 1
    assert 'odometry_time_jumps_back' not in node._diag.counters


def test_on_the_wall_clock_odometry_stamped_at_0_is_rejected():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = SmnacControllerNode(context=ctx)
    try:
        now = node.get_clock().now().nanoseconds
        node._on_odom(_odometry(0, now))
        node._on_odom(_odometry(1, 0))
        node._on_odom(_odometry(2, now + NS))       # 1 s ahead: more than max_stamp_lead
        assert node._diag.counters['rejected_odometry'] == 2
        assert len(node._inputs.history) == 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_the_stamp_tolerance_is_a_validated_runtime_parameter(make):
    node = _smnac(make)
    assert not node.set_parameters([Parameter('max_stamp_lead', value=0.0)])[0].successful
    assert node.set_parameters([Parameter('max_stamp_lead', value=2.0)])[0].successful
    assert node._odom_stamps.tolerance.lead == node._ref_stamps.tolerance.lead == 2.0


# -- Sw1 off within the limits -----------------------------------------------------------------

def test_sw1_off_publishes_a_large_reference_clipped_and_the_blend_starts_within_the_limits(
        make):
    node = _smnac(make)
    _drive(node, 10, xref=(1.2, -2.65))        # the reference after a restart
    assert _cmds(node) == [(0.75, -1.75)] * 10
    assert node._diag.counters['clipped_commands'] == 10
    res = node._on_sw1(SetBool.Request(data=True), SetBool.Response())
    assert res.success
    node._cmd_pub.messages.clear()
    _drive(node, 30, start=10, xref=(1.2, -2.65))
    cmds = _cmds(node)
    # the blend starts from what the robot got, (0.75, -1.75), not from (1.2, -2.65)
    assert len(cmds) == 30 and cmds[0] == (0.75, -1.75)
    assert all(abs(u) <= LIMITS[0] and abs(w) <= LIMITS[1] for u, w in cmds)


def test_lowered_speed_limits_hold_at_once_with_sw1_off(make):
    node = _smnac(make)
    _drive(node, 5, xref=(0.7, 1.5))
    assert _cmds(node) == [(0.7, 1.5)] * 5
    assert node.set_parameters([Parameter('max_linear_speed', value=0.5),
                                Parameter('max_angular_speed', value=1.0)])[0].successful
    node._cmd_pub.messages.clear()
    _drive(node, 5, start=5, xref=(0.7, 1.5))
    assert _cmds(node) == [(0.5, 1.0)] * 5


# -- kinematic_controller ----------------------------------------------------------------------

def _horizon(t_ns, stamp=None):
    """Return the figure eight over 1 s from ``t_ns`` at 50 ms, its header stamped ``stamp``."""
    times = [t_ns + i * 50_000_000 for i in range(21)]
    samples = [TRAJ.sample((t - T0) / NS) for t in times]
    msg = samples_to_trajectory(times[0], [t - times[0] for t in times], samples)
    if stamp is not None:
        msg.header.stamp = ns_to_time(stamp)
    return msg


def _kinematic(make, **params):
    node = make(KinematicControllerNode, horizon_wait=0.0, **params)
    node._pub = Recorder()
    return node


def _kin_drive(node, steps, bad_at=None, bad=None):
    for k in range(steps):
        t = T0 + k * STEP
        _clock(node, t)
        if k % 10 == 0:
            node._on_reference(_horizon(t))
        if k == bad_at:
            node._on_reference(bad)
        node._on_odom(state_to_odometry(POSE, t))
    return [(m.twist.linear.x, m.twist.angular.z) for m in node._pub.messages]


@pytest.mark.parametrize('far', FAR)
def test_one_far_stamped_reference_is_rejected_and_changes_no_velocity_reference(make, far):
    clean = _kin_drive(_kinematic(make), 40)
    node = _kinematic(make)
    got = _kin_drive(node, 40, bad_at=25, bad=_horizon(T0 + 25 * STEP, FAR[far]))
    assert node._diag.counters.get('rejected_references') == 1
    assert 'stale_reference' not in node._diag.counters
    assert len(clean) == 40 and got == clean
    assert (0.0, 0.0) not in got


@pytest.mark.parametrize('far', FAR)
def test_one_far_stamped_odometry_is_rejected_by_the_kinematic_controller(make, far):
    clean = _kinematic(make)
    want = _kin_drive(clean, 40)
    node = _kinematic(make)
    for k in range(40):
        t = T0 + k * STEP
        _clock(node, t)
        if k % 10 == 0:
            node._on_reference(_horizon(t))
        if k == 25:
            node._on_odom(state_to_odometry(POSE, FAR[far]))
        node._on_odom(state_to_odometry(POSE, t))
    got = [(m.twist.linear.x, m.twist.angular.z) for m in node._pub.messages]
    assert node._diag.counters.get('rejected_odometry') == 1
    assert got == want


def test_the_stale_reference_says_which_side_of_the_odometry_stamp_it_lies(make):
    node = _kinematic(make, reference_timeout=0.1)
    t = T0
    _clock(node, t)
    # points that start 0.3 s after the odometry (the header within max_stamp_lead)
    node._on_reference(_horizon(t + 300_000_000))
    node._on_odom(state_to_odometry(POSE, t))
    assert node._state.startswith('reference stale (its points start 0.3 s after the '
                                  'odometry stamp)'), node._state
    # points that end 0.25 s before it
    t2 = t + 300_000_000 + 1_000_000_000 + 250_000_000
    _clock(node, t2)
    node._on_odom(state_to_odometry(POSE, t2))
    assert node._state.startswith('reference stale (its points end 0.25 s before the '
                                  'odometry stamp)'), node._state
