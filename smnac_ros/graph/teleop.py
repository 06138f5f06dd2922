"""
A run of smnac_controller under a teleop-like source: ``smnac demo --source teleop``.

:func:`run_teleop` starts ``pioneer_sim`` (real time, 10 Hz odometry as a real Pioneer's, the
robot given) and ``smnac_controller`` with ``velocity_source:=twist`` as processes, the way
``ros2 run`` would; this process is the velocity source: it publishes a
:class:`~smnac_ros.core.source_profiles.SourceProfile` (default
:data:`~smnac_ros.core.source_profiles.TELEOP`: key presses at 10 Hz, a smoother's ramp at
20 Hz, presses at 5 Hz) as geometry_msgs/Twist on ``velocity_reference`` with Nav2's cmd_vel
QoS (reliable, volatile, keep last 1), switches Sw1 on at ``switch_at`` through the service,
and collects the odometry and ``cmd_vel``. Real time, not lockstep: a source on its own clock
and rate is what this mode is for. :func:`teleop_summary` is the velocity error before and
after the switch over windows of the same phase of the profile.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
import time
from typing import Any, Callable

from smnac_ros.core.config import config_file, load_params
from smnac_ros.core.model import Theta
from smnac_ros.core.source_profiles import SourceProfile, TELEOP, velocity_error
from smnac_ros.core.stamps import NS
from smnac_ros.graph.processes import DemoError, graph_env, NodeProcess, ProcessGroup
from smnac_ros.graph.readiness import call_service, STOP, wait

__all__ = ['TeleopRun', 'run_teleop', 'teleop_processes', 'teleop_summary', 'TELEOP_ODOM_RATE']

#: odometry rate of the teleop run (Hz): a real Pioneer's
TELEOP_ODOM_RATE = 10.0

Row = tuple[float, float, float]


@dataclass
class TeleopRun:
    """What :func:`run_teleop` collected; times in s from the source's first publication."""

    #: (t, u, omega) of each odometry, on its stamp
    odom: list[Row] = field(default_factory=list)
    #: (t, u_ref, omega_ref) of each reference published
    sent: list[Row] = field(default_factory=list)
    #: (t received, u, omega) of each cmd_vel
    cmds: list[Row] = field(default_factory=list)
    #: the last /diagnostics key-values of smnac_controller (its counters: back-offs, ...)
    diagnostics: dict[str, str] = field(default_factory=dict)
    #: when Sw1 went on (s; the service's answer came), None without a switch
    switch_time_s: float | None = None
    switch_response: str | None = None
    wall_time_s: float = 0.0
    exit_codes: dict[str, int | None] = field(default_factory=dict)


def teleop_processes(robot: Theta, log_level: str | None = None) -> list[NodeProcess]:
    """Return pioneer_sim (``robot``, 10 Hz) and smnac_controller (``velocity_source`` twist)."""
    args = ['--log-level', log_level] if log_level else []
    return [
        NodeProcess('pioneer_sim', 'pioneer_sim',
                    {'theta': list(robot.as_tuple()), 'odom_rate': TELEOP_ODOM_RATE},
                    config_file('pioneer_sim'), ros_args=list(args)),
        NodeProcess('smnac_controller', 'smnac_controller', {'velocity_source': 'twist'},
                    config_file('smnac_controller'), ros_args=list(args)),
    ]


def run_teleop(robot: Theta, domain_id: int, duration: float, switch_at: float | None,
               *, profile: SourceProfile = TELEOP, log_dir: Path | None = None,
               timeout: float = 120.0, progress: Callable[[float], None] | None = None
               ) -> TeleopRun:
    """
    Run the teleop graph in ``domain_id`` for ``duration`` s of wall (= ROS) time.

    Raises
    ------
    DemoError
        a process died, the graph did not connect, or the run did not finish in ``timeout``.

    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_srvs.srv import SetBool

    from smnac_ros.graph.context import ros_context
    from smnac_ros.nodes.qos import DATA_QOS

    wall0 = time.monotonic()
    deadline = wall0 + timeout
    group = ProcessGroup(graph_env(domain_id), log_dir)
    res = TeleopRun()
    raw: dict[str, list[tuple[int, float, float]]] = {'odom': [], 'cmds': []}
    with ros_context(domain_id) as ctx:
        node = rclpy.create_node('smnac_demo_source', context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)

        def now() -> int:
            return node.get_clock().now().nanoseconds

        def on_odom(msg: Any) -> None:
            st, tw = msg.header.stamp, msg.twist.twist
            raw['odom'].append((st.sec * NS + st.nanosec, tw.linear.x, tw.angular.z))

        pub = node.create_publisher(Twist, 'velocity_reference', QoSProfile(depth=1))
        node.create_subscription(Odometry, 'odom', on_odom, DATA_QOS)
        node.create_subscription(
            Twist, 'cmd_vel', lambda m: raw['cmds'].append((now(), m.linear.x, m.angular.z)),
            DATA_QOS)
        sw1 = node.create_client(SetBool, 'smnac_controller/sw1')

        def on_diag(msg: Any) -> None:
            for status in msg.status:
                if status.name.endswith('smnac_controller'):
                    res.diagnostics = {kv.key: kv.value for kv in status.values}

        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        try:
            for spec in teleop_processes(robot):
                group.start(spec)
            wait(executor, [group], lambda: (
                node.count_subscribers('velocity_reference') >= 1
                and node.count_subscribers('cmd_vel') >= 1 and sw1.service_is_ready()
                and node.count_subscribers('odom') >= 2  # this process's and the node's
                and len(raw['odom']) > 3), min(deadline, time.monotonic() + 60.0),
                'the teleop graph to connect')
            # three odometry periods more, so that smnac_controller holds odometry before the
            # first reference arms its watchdog (else its first check counts a stop)
            settle_until = time.monotonic() + 0.3
            wait(executor, [group], lambda: time.monotonic() > settle_until, deadline,
                 'the odometry to reach smnac_controller')
            schedule = list(profile.schedule(duration))
            t0 = now()
            start = time.monotonic()
            msg = Twist()
            while True:
                if STOP.is_set():
                    raise KeyboardInterrupt
                t = (now() - t0) / NS
                if t >= duration:
                    break
                while schedule and schedule[0][0] <= t:
                    xref = schedule.pop(0)[1]
                    msg.linear.x, msg.angular.z = float(xref[0]), float(xref[1])
                    pub.publish(msg)
                    res.sent.append(((now() - t0) / NS, float(xref[0]), float(xref[1])))
                if switch_at is not None and res.switch_response is None and t >= switch_at:
                    res.switch_response = call_service(executor, [group], sw1, True, deadline)
                    res.switch_time_s = (now() - t0) / NS
                executor.spin_once(timeout_sec=0.002)
                group.check()
                if time.monotonic() > deadline:
                    raise DemoError(f'the teleop run did not finish within {timeout:g} s of '
                                    f'wall time (at {t:.1f} s of {duration:g} s)')
                if progress is not None:
                    progress(t)
            res.wall_time_s = time.monotonic() - start
            # the next /diagnostics (1 s period), the last reference held meanwhile at 10 Hz
            # (a source going silent here would be counted as a stale-reference stop)
            settled = time.monotonic() + 1.2
            last = [0.0]

            def settle() -> bool:
                if time.monotonic() - last[0] >= 0.1:
                    last[0] = time.monotonic()
                    pub.publish(msg)
                return time.monotonic() > settled

            wait(executor, [group], settle, deadline, "smnac_controller's diagnostics")
        finally:
            group.stop()
            executor.shutdown()
            node.destroy_node()
    end_ns = t0 + int(duration * NS)  # the run, not the wait for the last diagnostics
    res.odom = [((k - t0) / NS, u, w) for k, u, w in raw['odom'] if t0 <= k < end_ns]
    res.cmds = [((k - t0) / NS, u, w) for k, u, w in raw['cmds'] if t0 <= k < end_ns]
    res.exit_codes = group.exit_codes()
    return res


def teleop_summary(res: TeleopRun, duration: float, period: float = TELEOP.period
                   ) -> dict[str, Any]:
    """
    Return the velocity error of the base alone and with the SMNAC, and the command checks.

    The windows have the same phase of the profile where the run allows: the base alone over
    the last ``period`` before the switch, the SMNAC over the last ``period`` of the run (both
    cut to what there is: the switch plus the blend, the start). Without a switch, one window.
    """
    blend = float(load_params('smnac_controller').get('switch_blend_time', 1.0))
    limits = (float(load_params('smnac_controller').get('max_linear_speed', 0.75)),
              float(load_params('smnac_controller').get('max_angular_speed', 1.75)))
    t_sw = res.switch_time_s
    out: dict[str, Any] = {'switch_time_s': t_sw, 'switch_response': res.switch_response,
                           'duration_s': duration, 'odometry_samples': len(res.odom),
                           'references_sent': len(res.sent), 'commands': len(res.cmds)}
    if t_sw is None:
        windows = {'base_alone': (0.0, duration)}
    else:
        windows = {'base_alone': (max(0.0, t_sw - period), t_sw),
                   'smnac': (max(t_sw + blend, duration - period), duration)}
    for name, (a, b) in windows.items():
        u, w = velocity_error(res.odom, res.sent, a, b)
        out[f'{name}_window_s'] = [round(a, 3), round(b, 3)]
        out[f'{name}_rms_u_error_m_s'] = u
        out[f'{name}_rms_omega_error_rad_s'] = w
    if t_sw is not None:
        out['ratio_u'] = out['smnac_rms_u_error_m_s'] / out['base_alone_rms_u_error_m_s']
        out['ratio_omega'] = (out['smnac_rms_omega_error_rad_s']
                              / out['base_alone_rms_omega_error_rad_s'])
    out['commands_within_limits'] = bool(res.cmds) and all(
        math.isfinite(u) and math.isfinite(w) and abs(u) <= limits[0] and abs(w) <= limits[1]
        for _, u, w in res.cmds)
    diag = res.diagnostics
    for key in ('backoffs', 'rejected_velocity_references', 'stale_input_stops',
                'clipped_commands'):
        out[key] = int(diag.get(key, 0))
    out['wall_time_s'] = round(res.wall_time_s, 3)
    return out
