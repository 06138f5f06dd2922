"""
A planner's path tracked over DDS (issue 21): path_reference in the real-time graph (domain 53).

pioneer_sim (real time, 50 Hz odometry), kinematic_controller and smnac_controller (their
config files, Sw1 on) and path_reference (config/path_reference.yaml)
run as separate processes; the test is the planner. It publishes on ``plan`` a path with two
90 degree corners from the robot's start, and, once the axle is past x = PAST_X on its first
leg, a replan: a path that starts 0.5 m behind the axle, 5 cm to the left of the first one,
and turns right at x = 1.3 instead. Asserted: the robot reaches the end of the replanned path
and stops there (the axle on its last pose); every cmd_vel within max_linear_speed /
max_angular_speed; point h stays within H_BOUND of the path in force (ground truth); the
reference the kinematic controller holds (the newest message, evaluated every 10 ms) moves
by no more than max_speed allows between two instants, at the replan too, and its speed does
not jump there. The figures are printed (``pytest -s``).

Sw1 on: with Sw1 off (the graph's default) the robot's velocity lags its commands (Eq. 2,
nothing compensates it), point h overshot the end by 5.7 cm and backed up, which turned the
heading 11 degrees off the last segment, and the axle stopped 4 cm from the last pose (one run,
measured); with the SMNAC in the loop, 7 mm.
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from smnac_ros.core.config import config_file, load_params
from smnac_ros.core.errors import SampleError
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.model import point_h
from smnac_ros.core.stamps import NS
from smnac_ros.graph import (
    DemoError,
    graph_env,
    graph_processes,
    GraphConfig,
    NodeProcess,
    ProcessGroup,
    ros_context,
    spin_until,
)
from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
from smnac_ros.nodes.path_reference import PATH_QOS
from trajectory_msgs.msg import MultiDOFJointTrajectory

DOMAIN = 53
pytestmark = pytest.mark.timeout(120)

A = 0.2                                    # point h ahead of the axle (m), every config file
PARAMS = load_params('path_reference')
MAX_SPEED = PARAMS['max_speed']            # of the reference (m/s)
SIM = load_params('pioneer_sim')
CMD_LIMITS = (SIM['max_linear_speed'], SIM['max_angular_speed'])
#: the first path: from the robot's start (axle at the origin, heading +x), two left corners
PATH1 = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.8), (0.2, 0.8)]
#: the replan once the axle is past this x on the first leg (m)
PAST_X = 0.5
#: the replanned path's lateral offset from the first (m) and its corner (x, then down to y)
OFFSET, CORNER_X, END_Y = 0.05, 1.3, -0.6
#: the axle at rest this close to the last pose (m). Measured 6.9-7.5 mm on five runs (Sw1
#: on): point h stops on the end of the extension, and the axle a behind it along the final
#: heading, 2-3 degrees off the last segment's after the right-hand corner
END_BOUND = 0.02
#: standing still: |u| and |omega| below these (m/s, rad/s), for STILL_FOR seconds
STILL, STILL_FOR = (0.003, 0.01), 1.0
#: point h's distance (ground truth) from the path in force, and from the route the reference
#: took (the chord to the new path included). Measured 6.4-10.6 mm on eleven runs (8.9 mm but
#: once), the same for both: the largest where point h, slowed to 0.032 m/s, turns through a
#: 90 degree corner that the reference turns within one 0.05 m piece (the kinematic controller
#: reads the horizon through a cubic Hermite interpolation, which rounds the vertex, and Eq. 4's
#: feedback lags it). 1.5 times the largest measured, for a loaded CPU's late commands; without
#: the corner slow-down (break-check, three runs) 17.7 and 21.7 mm and saturated commands.
H_BOUND = 0.016
#: the profile keeps the commands off the robot's limits (measured peaks 0.42-0.46 m/s, once
#: 0.62, and 1.43-1.45 rad/s, the latter the robot turning about point h in the right-hand
#: corner); a corner taken at full speed, or a speed jump at the replan, saturated both at
#: 0.75 m/s and 1.75 rad/s (break-checks)
UNSATURATED = 0.95
#: between two instants dt apart the reference moves at most MAX_SPEED dt; plus this (m) for
#: the Hermite interpolation between the 50 ms horizon points (it cuts a corner's vertex)
STEP_SLACK = 1e-3
#: the reference speed's change across the replan (m/s): the current speed projected on the
#: chord to the new path, v (1 - cos(atan(OFFSET / 0.3))) = 0.0041 at 0.3 m/s, read off the
#: Hermite interpolant
SPEED_JUMP = 0.01


def path_msg(points):
    """Return a nav_msgs/Path in odom through ``points``."""
    msg = Path()
    msg.header.frame_id = 'odom'
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = 'odom'
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def polyline_distance(points, q):
    """Return the distance (m) of ``q`` from the polyline ``points``."""
    p = np.asarray(points, dtype=float)
    p = p[np.concatenate(([True], np.hypot(*np.diff(p, axis=0).T) > 1e-12))]  # no zero piece
    if len(p) == 1:
        return float(np.hypot(*(p[0] - q)))
    a, b = p[:-1], p[1:]
    d = b - a
    f = np.clip(np.einsum('ij,ij->i', np.asarray(q) - a, d) / np.einsum('ij,ij->i', d, d),
                0.0, 1.0)
    c = a + f[:, None] * d
    return float(np.min(np.hypot(c[:, 0] - q[0], c[:, 1] - q[1])))


def extended(points):
    """Return the path of point h: ``points`` extended by A along their last segment."""
    p = np.asarray(points, dtype=float)
    d = p[-1] - p[-2]
    return np.vstack([p, p[-1] + A * d / np.hypot(*d)])


class Planner:
    """The test's node: publishes ``plan``, records ground truth, cmd_vel and the reference."""

    def __init__(self, ctx):
        """Create the node in ``ctx``."""
        self.node = rclpy.create_node('path_planner', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        self.plan = self.node.create_publisher(Path, 'plan', PATH_QOS)
        self.truth = []      # (stamp s, x, y, psi, u, omega)
        self.cmds = []       # (u, omega)
        self.refs = []       # (stamp s, Reference)
        sub = self.node.create_subscription
        sub(Odometry, 'pioneer_sim/ground_truth', self._on_truth, deep)
        sub(Twist, 'cmd_vel', lambda m: self.cmds.append((m.linear.x, m.angular.z)), deep)
        sub(MultiDOFJointTrajectory, 'reference_trajectory', self._on_reference, deep)

    def _on_truth(self, msg):
        p, v = msg.pose.pose, msg.twist.twist
        self.truth.append((time_to_ns(msg.header.stamp) / NS, p.position.x, p.position.y,
                           quaternion_to_yaw(p.orientation), v.linear.x, v.angular.z))

    def _on_reference(self, msg):
        try:
            self.refs.append((time_to_ns(msg.header.stamp) / NS, trajectory_to_reference(msg)))
        except SampleError as exc:  # the node must never publish one: the test fails below
            self.refs.append((math.nan, exc))

    def still_at(self, goal):
        """Return True once the axle stood still within END_BOUND of ``goal`` for STILL_FOR."""
        if not self.truth or self.truth[-1][0] - self.truth[0][0] < STILL_FOR:
            return False
        t_end = self.truth[-1][0]
        last = [s for s in self.truth if s[0] >= t_end - STILL_FOR]
        return all(abs(u) < STILL[0] and abs(w) < STILL[1]
                   and math.hypot(x - goal[0], y - goal[1]) < END_BOUND
                   for _, x, y, _, u, w in last)


def reference_seen(refs, times):
    """Return the reference at each of ``times`` (s) from the newest message stamped before."""
    stamps = np.array([s for s, _ in refs])
    out = []
    for t in times:
        i = int(np.searchsorted(stamps, t, side='right')) - 1
        out.append(refs[i][1].evaluate(t) if i >= 0 else None)
    return out


def test_a_path_with_corners_and_a_replan_is_tracked_to_a_stop(tmp_path):
    cfg = GraphConfig(lockstep=False, sw1_initially_on=True)
    specs = {s.name: s for s in graph_processes(cfg)}
    group = ProcessGroup(graph_env(DOMAIN), tmp_path / 'logs')
    with ros_context(DOMAIN) as ctx:
        w = Planner(ctx)
        n = w.node
        try:
            wall0 = time.monotonic()
            for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller'):
                group.start(specs[name])
            group.start(NodeProcess('path_reference', 'path_reference', {},
                                    config_file('path_reference'),
                                    subscribes=('plan', 'odom')))

            def connected():
                # plan: matched by the test's own publisher, not only seen in the graph
                return (w.plan.get_subscription_count() >= 1 and n.count_subscribers('odom') >= 3
                        and n.count_subscribers('reference_trajectory') >= 2
                        and n.count_subscribers('velocity_reference') >= 1
                        and n.count_subscribers('cmd_vel') >= 2 and len(w.truth) > 5)

            spin_until(w.executor, connected, 30.0, [group], 'the graph to connect')
            # a planner publishes again until it is heard; once is enough when it is
            for _ in range(20):
                w.plan.publish(path_msg(PATH1))
                try:
                    spin_until(w.executor, lambda: w.refs, 0.5, [group], 'a reference')
                    break
                except DemoError:
                    continue
            spin_until(w.executor, lambda: w.truth[-1][1] > PAST_X, 20.0, [group],
                       'the axle past x = 0.5 on the first leg')
            t_replan = w.truth[-1][0]
            xb = w.truth[-1][1]
            path2 = [(xb - 0.5, OFFSET), (CORNER_X, OFFSET), (CORNER_X, END_Y)]
            w.plan.publish(path_msg(path2))
            goal = path2[-1]
            try:
                spin_until(w.executor, lambda: w.still_at(goal), 30.0, [group],
                           'the robot to stop at the last pose')
            except DemoError as exc:
                raise AssertionError(f'{exc}: the axle at {w.truth[-1][1:4]}, the goal {goal}, '
                                     f'the replan at x = {xb:.3f}') from None
            wall = time.monotonic() - wall0
        finally:
            np.save(tmp_path / 'truth.npy', np.array(w.truth))  # (t, x, y, psi, u, omega)
            group.stop()
            w.executor.shutdown()
            n.destroy_node()

    refs = [r for r in w.refs if r[0] >= 0.0 or math.isnan(r[0])]
    assert refs and not any(math.isnan(s) for s, _ in refs), 'a reference was not finite'
    refs.sort(key=lambda r: r[0])
    # 1. the end: the axle on the last pose, at rest
    _, x, y, psi, u, om = w.truth[-1]
    end_error = math.hypot(x - goal[0], y - goal[1])
    assert end_error < END_BOUND
    # 2. every command within the limits
    assert w.cmds
    peak = (max(abs(c[0]) for c in w.cmds), max(abs(c[1]) for c in w.cmds))
    assert peak[0] <= CMD_LIMITS[0] + 1e-9 and peak[1] <= CMD_LIMITS[1] + 1e-9, peak
    assert peak[0] < UNSATURATED * CMD_LIMITS[0] and peak[1] < UNSATURATED * CMD_LIMITS[1], peak
    # 3. the reference the controller holds (the newest message, every 10 ms): continuous,
    # at the replan too
    t_first = refs[0][0]
    times = np.arange(t_first + 0.1, w.truth[-1][0], 0.01)
    seen = reference_seen(refs, times)
    pos = np.array([(s.x, s.y) for s in seen])
    steps = np.hypot(*np.diff(pos, axis=0).T)
    allowed = MAX_SPEED * 0.01 + STEP_SLACK
    speed = np.array([math.hypot(s.vx, s.vy) for s in seen])
    near = (times[1:] > t_replan - 0.5) & (times[1:] < t_replan + 1.5)
    speed_jump = float(np.max(np.abs(np.diff(speed))[near]))
    # 4. point h near the path in force: the first path before the replan, the second once
    # the reference has joined it (the chord from the old path to the new one in between:
    # there, point h is measured against the route the reference took)
    path1, path2_ext = extended(PATH1), extended(path2)
    on2 = [polyline_distance(path2_ext, p) < 1e-3 for p in pos]
    i_join = next(i for i in range(len(times)) if times[i] > t_replan and on2[i])
    t_joined = times[i_join]
    errs, route_errs = [], []
    for t, x, y, psi, _, _ in w.truth:
        if t < t_first:
            continue
        h = point_h(x, y, psi, A)
        route_errs.append(polyline_distance(pos, h))
        if t < t_replan:
            errs.append(polyline_distance(path1, h))
        elif t >= t_joined:
            errs.append(polyline_distance(path2_ext, h))
    h_error, route_error = max(errs), max(route_errs)
    print(f'\npath_reference over DDS: {wall:.1f} s wall; replan at {t_replan - t_first:.2f} s; '
          f'stopped {end_error * 1000:.1f} mm '
          f'from the last pose; |cmd| max {peak[0]:.3f} m/s, {peak[1]:.3f} rad/s; point h '
          f'within {h_error * 1000:.1f} mm of the path (joined {t_joined - t_replan:.2f} s '
          f'after the replan), {route_error * 1000:.1f} mm of the route; reference step max '
          f'{steps.max() * 1000:.2f} mm per 10 ms (allowed {allowed * 1000:.2f}), speed change '
          f'at the replan {speed_jump:.4f} m/s per 10 ms; peak reference speed '
          f'{speed.max():.4f} m/s')
    assert h_error < H_BOUND
    assert route_error < H_BOUND
    assert steps.max() <= allowed
    assert speed_jump <= SPEED_JUMP
    # the published points keep max_speed exactly; the Hermite interpolant between them, as
    # the controller reads it, overshoots it a little where the direction turns (0.3014 m/s
    # measured at 0.3)
    published = max(float(np.max(np.hypot(*r.v.T))) for _, r in refs)
    assert published <= MAX_SPEED + 1e-9
    assert speed.max() <= 1.02 * MAX_SPEED
