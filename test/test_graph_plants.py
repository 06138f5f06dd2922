"""
The graph over DDS on robots that are not Eq. 2 (issue 19): pioneer_sim's mujoco and wheelbase.

reference_publisher (the figure eight at time scale 2, 0.28 m/s at most), kinematic_controller,
smnac_controller (defaults: adapting, the Pioneer 2DX as nominal model) and pioneer_sim as
separate processes, in real time at the default rates (odometry at 50 Hz, the ideal profile),
each case in a ROS domain of its own. The robot is ``plant: mujoco`` (the MuJoCo base with the
Pioneer firmware's 0.3 m/s^2 and 100 deg/s^2 inside) or ``plant: wheelbase`` behind the same
ramps (``max_linear_accel``, ``max_angular_accel``). Sw1 goes on :data:`SWITCH_AT` s after the
reference starts; from :data:`SETTLE` s later to the end the test asserts, on what it receives:

- tracking: the distance of point h from its reference in the odometry's frame (the pose the
  controllers see; the dead reckoning's drift from the truth is no controller's to correct)
  stays within :data:`BOUND_FACTOR` times the offline loop's largest on the same scenario
  (about 0.8 mm), and its RMS within :data:`RMS_FACTOR` times the offline RMS, both computed
  first (:func:`offline_errors`);
- every cmd_vel is finite and within the SMNAC's speed limits (all run long), and no step of
  the omega command between consecutive commands exceeds :data:`MAX_OMEGA_STEP`;
- the sim keeps real time: odometry at >= 90 % of its rate, no overrun, and the wall time the
  plant's steps cost (pioneer_sim's ``/diagnostics``: ``load``) below :data:`MAX_LOAD`.

A third test starts pioneer_sim with ``plant: mujoco`` where mujoco cannot be imported: one
line naming ``pip install mujoco``, exit 2, no traceback. The figures are printed (``-s``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import subprocess
import sys
import time

from conftest import skip_or_fail
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from smnac_ros.core.errors import SampleError
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.model import point_h
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import (
    DEFAULT_TIME_SCALE,
    graph_env,
    graph_processes,
    GraphConfig,
    ProcessGroup,
    ros_context,
    spin_until,
)
from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
from smnac_ros.plants import mujoco_available
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

pytestmark = pytest.mark.timeout(120)

A = 0.2                 # point h ahead of the axle (m), config/pioneer_sim.yaml
ODOM_RATE = 50.0        # Hz, pioneer_sim's default (the ideal profile)
#: Sw1 goes on this long after the first reference message (wall s)
SWITCH_AT = 8.0
#: the switch's blend (1 s, switch_blend_time) and the transient it leaves: the assertions
#: start this long after Sw1 (s)
SETTLE = 3.0
#: the run ends this long after the first reference message (wall s)
END = 24.0
#: the graph's odometry-frame error of point h, from SETTLE s after Sw1 to the end, against
#: the offline loop's on the same scenario (core.loop.simulate: the same plant, controllers
#: and gains at the odometry rate, Sw1 at SWITCH_AT; computed by the test): the graph adds DDS
#: latency and the jitter of real time on shared cores to the same arithmetic. Its largest
#: error may be BOUND_FACTOR times the offline largest (0.74 mm mujoco, 0.79 mm wheelbase):
#: measured graph / offline 1.10, 1.58, 1.97, 1.73, 1.46, 2.05 and, with two more busy
#: processes on the two cores, 1.74 (mujoco); 1.03, 1.02, 1.29, 0.90, 1.37, 0.94 and, so
#: loaded, 0.91 (wheelbase). The largest varies most from run to run, so the factor leaves
#: about twice the worst seen. Its RMS may be RMS_FACTOR times the offline RMS (0.45 mm
#: mujoco, 0.54 mm wheelbase): measured 0.90-1.25 (mujoco) and 0.85-0.93 (wheelbase) times it
BOUND_FACTOR = 4.0
RMS_FACTOR = 2.0
#: the largest omega command step between consecutive commands once Sw1 settled (rad/s)
MAX_OMEGA_STEP = 0.5
#: the plant's steps may take at most this share of the wall time (pioneer_sim's ``load``)
MAX_LOAD = 0.5
#: the SMNAC's command limits (smnac_controller's defaults)
LIMITS = (SmnacConfig().max_linear_speed, SmnacConfig().max_angular_speed)

#: the cases: pioneer_sim's parameters, the same robot as a Scenario's fields, the ROS domain
CASES = {
    'mujoco': ({'plant': 'mujoco'}, {'plant': 'mujoco'}, 76),
    'wheelbase': ({'plant': 'wheelbase', 'max_linear_accel': 0.3, 'max_angular_accel': 1.745},
                  {'plant': 'wheelbase', 'accel_limits': (0.3, 1.745)}, 78),
}


def offline_errors(scenario_fields):
    """
    Return the offline loop's largest and RMS odometry-frame error over the graph's window (m).

    The graph's scenario: the figure eight at DEFAULT_TIME_SCALE from rest on it, one control
    instant per odometry sample (the controllers answer each), Sw1 on at SWITCH_AT, the
    package's default gains (config/*.yaml, which SmnacConfig's defaults are).
    """
    errors = []

    def hook(step):
        m, r = step.odometry, step.reference
        errors.append(math.hypot(r.x - m.x - A * math.cos(m.psi),
                                 r.y - m.y - A * math.sin(m.psi)))

    scn = Scenario(controller='smnac', trajectory=figure8(DEFAULT_TIME_SCALE), duration=END,
                   control_period=1.0 / ODOM_RATE, switch_at=SWITCH_AT, **scenario_fields)
    res = simulate(scn, hook=hook)
    window = np.array(errors)[res.t >= SWITCH_AT + SETTLE]
    return float(window.max()), float(np.sqrt(np.mean(window ** 2)))


class Watch:
    """The test's node: odometry-frame error of point h, commands, pioneer_sim's diagnostics."""

    def __init__(self, ctx):
        """Subscribe in ``ctx``."""
        self.node = rclpy.create_node('plant_watch', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.errors = []   # (odometry stamp ns, |h_ref - h| m)
        self.odom = []     # odometry stamps (ns)
        self.cmds = []     # (receive ns, u, omega)
        self.sim_diag = []  # pioneer_sim's {key: value} of /diagnostics
        self.first_ref_ns = None
        self._refs = []
        sub = self.node.create_subscription
        sub(Odometry, 'odom', self._on_odom, deep)
        sub(MultiDOFJointTrajectory, 'reference_trajectory', self._on_reference, deep)
        sub(Twist, 'cmd_vel', self._on_cmd, deep)
        sub(DiagnosticArray, '/diagnostics', self._on_diag, deep)
        self.sw1 = self.node.create_client(SetBool, 'smnac_controller/sw1')

    def _on_reference(self, msg):
        try:
            ref = trajectory_to_reference(msg)
        except SampleError:
            return
        if self.first_ref_ns is None:
            self.first_ref_ns = time.time_ns()
        self._refs = [*self._refs[-4:], ref]

    def _on_odom(self, msg):
        t_ns = time_to_ns(msg.header.stamp)
        self.odom.append(t_ns)
        t = t_ns / NS
        ref = next((r for r in reversed(self._refs) if r.age(t) == 0.0), None)
        if ref is None:
            return
        p = msg.pose.pose
        h = point_h(p.position.x, p.position.y, quaternion_to_yaw(p.orientation), A)
        s = ref.evaluate(t)
        self.errors.append((t_ns, math.hypot(s.x - h[0], s.y - h[1])))

    def _on_cmd(self, msg):
        self.cmds.append((time.time_ns(), msg.linear.x, msg.angular.z))

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == 'pioneer_sim':
                self.sim_diag.append({kv.key: kv.value for kv in st.values})


def _run(tmp_path, plant_params, domain):
    """Run the graph on ``plant_params``; return the figures the assertions need."""
    cfg = GraphConfig(lockstep=False, time_scale=DEFAULT_TIME_SCALE,
                      overrides={'pioneer_sim': dict(plant_params)})
    specs = {s.name: s for s in graph_processes(cfg)}
    group = ProcessGroup(graph_env(domain), tmp_path / 'logs')
    with ros_context(domain) as ctx:
        w = Watch(ctx)
        n = w.node

        def until(cond, timeout, what):
            spin_until(w.executor, cond, timeout, [group], what)

        try:
            for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller'):
                group.start(specs[name])
            until(lambda: (n.count_subscribers('odom') >= 3
                           and n.count_subscribers('cmd_vel') >= 2
                           and n.count_subscribers('velocity_reference') >= 1
                           and n.count_subscribers('reference_trajectory') >= 2
                           and w.sw1.service_is_ready()), 60.0, 'the graph to connect')
            # time zero of the figure eight is the reference's first publication: the robot
            # starts on it, at rest
            group.start(specs['reference_publisher'])
            until(lambda: w.first_ref_ns is not None, 30.0, 'the reference')
            t0 = w.first_ref_ns
            until(lambda: time.time_ns() >= t0 + SWITCH_AT * NS, SWITCH_AT + 5.0, 'Sw1 time')
            future = w.sw1.call_async(SetBool.Request(data=True))
            until(future.done, 10.0, 'smnac_controller/sw1')
            assert future.result().success, future.result().message
            t_switch = time.time_ns()
            until(lambda: time.time_ns() >= t0 + END * NS, END + 5.0, 'the end of the run')
            n_diag = len(w.sim_diag)
            until(lambda: len(w.sim_diag) > n_diag, 5.0, "pioneer_sim's diagnostics")
        finally:
            group.stop()
    settled = t_switch + SETTLE * NS
    err = np.array([e for t, e in w.errors if t >= settled])
    before = np.array([e for t, e in w.errors if t_switch - 2 * NS <= t < t_switch])
    cmds = np.array([(u, om) for rx, u, om in w.cmds if rx >= t0])
    after = np.array([om for rx, u, om in w.cmds if rx >= settled])
    odom = [t for t in w.odom if t0 <= t <= t0 + END * NS]
    return {'err': err, 'before': before, 'cmds': cmds, 'omega_after': after,
            'odom_rate': (len(odom) - 1) / ((odom[-1] - odom[0]) / NS),
            'diag': w.sim_diag[-1], 'switch_s': (t_switch - t0) / NS}


@pytest.mark.parametrize('plant', sorted(CASES))
def test_the_graph_tracks_a_robot_that_is_not_eq2(tmp_path, plant):
    plant_params, scenario_fields, domain = CASES[plant]
    if plant == 'mujoco' and not mujoco_available():
        skip_or_fail('mujoco is not installed (pip install mujoco, or `make venv`)')
    offline, offline_rms = offline_errors(scenario_fields)
    bound = BOUND_FACTOR * offline
    t_start = time.monotonic()
    r = _run(tmp_path, plant_params, domain)
    wall = time.monotonic() - t_start
    err, cmds, diag = r['err'], r['cmds'], r['diag']
    steps = np.abs(np.diff(r['omega_after']))
    rms = float(np.sqrt(np.mean(err ** 2)))
    print(f'\n{plant}: Sw1 at {r["switch_s"]:.2f} s; odometry-frame error of point h in the '
          f'2 s before Sw1 max {1e3 * r["before"].max():.2f} mm; from {SETTLE:g} s after it '
          f'max {1e3 * err.max():.3f} mm, RMS {1e3 * rms:.3f} mm ({len(err)} samples; '
          f'offline {1e3 * offline:.3f} mm, RMS {1e3 * offline_rms:.3f}; ratios '
          f'{err.max() / offline:.2f}, {rms / offline_rms:.2f}); '
          f'largest omega step after {steps.max():.4f} rad/s; |u| <= '
          f'{np.abs(cmds[:, 0]).max():.3f}, |omega| <= {np.abs(cmds[:, 1]).max():.3f}; '
          f'odometry {r["odom_rate"]:.2f} Hz; plant step {diag.get("step_wall_ms_mean")} ms '
          f'mean, {diag.get("step_wall_ms_max")} ms max, load {diag.get("load")}; '
          f'{wall:.1f} s wall')
    assert len(err) >= 0.9 * ODOM_RATE * (END - SWITCH_AT - SETTLE - 1.0)
    assert err.max() <= bound
    assert rms <= RMS_FACTOR * offline_rms
    assert np.isfinite(cmds).all()
    assert (np.abs(cmds[:, 0]) <= LIMITS[0] + 1e-9).all()
    assert (np.abs(cmds[:, 1]) <= LIMITS[1] + 1e-9).all()
    assert steps.max() <= MAX_OMEGA_STEP
    # the sim kept real time, and its plant costs a small share of it
    assert r['odom_rate'] >= 0.9 * ODOM_RATE
    assert 'overruns' not in diag and 'rejected_commands' not in diag
    assert float(diag['load']) < MAX_LOAD
    if plant == 'mujoco':
        assert float(diag['payload_kg']) == 0.0 and 'setpoint' in diag


def test_plant_mujoco_without_mujoco_is_one_line(tmp_path, repo_root):
    """Where mujoco cannot be imported pioneer_sim says so in one line, exit 2."""
    shim = tmp_path / 'no_mujoco' / 'mujoco'
    shim.mkdir(parents=True)
    (shim / '__init__.py').write_text(
        'raise ModuleNotFoundError("No module named \'mujoco\'", name="mujoco")\n')
    env = graph_env(79)
    env['PYTHONPATH'] = os.pathsep.join(
        [str(shim.parent), str(repo_root), *filter(None, [os.environ.get('PYTHONPATH')])])
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.pioneer_sim', '--ros-args',
                           '-p', 'plant:=mujoco'], env=env, capture_output=True, text=True,
                          timeout=60, cwd=str(Path(repo_root)))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == ['pioneer_sim: error: the mujoco plant needs `pip install mujoco` (or the '
                     "smnac_ros[mujoco] extra): No module named 'mujoco'"], proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr
