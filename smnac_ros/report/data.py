"""
Extract a run from a rosbag2 bag into arrays, and compute its metrics.

The report needs only what a real robot's run records: ``odom`` (nav_msgs/Odometry),
``reference_trajectory`` (trajectory_msgs/MultiDOFJointTrajectory), ``cmd_vel`` (Twist or
TwistStamped) and ``smnac_controller/sw1_state`` (std_msgs/Bool). It uses, when present,
``pioneer_sim/ground_truth`` (the noise-free pose, preferred for the error),
``velocity_reference``, ``smnac_controller/state`` and ``pioneer_sim/true_theta`` (the simulated
robot's theta in force, latched: the truth the learning figure compares g^ and f^ with).

Messages are read as the nodes read them (:mod:`smnac_ros.core.messages`: one yaw formula, a
reference message with a bad point left out whole), the references joined by
:func:`smnac_ros.bag.reference.join_references` and interpolated by
:mod:`smnac_ros.core.reference`, the run evaluated by :func:`smnac_ros.core.evaluation.evaluate`.

Time base: odometry and references by their header stamps (the kinematic controller evaluates
the reference at the odometry stamp, so does the report); topics without a header by the
bag's receive time. Sim-time runs keep their clock; wall-clock (epoch) runs are shifted so that
the first odometry message is at 0 s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from typing import Any

import numpy as np

from smnac_ros.bag.reader import open_bag
from smnac_ros.bag.reference import join_references, REFERENCE_TYPE
from smnac_ros.core.errors import BagError, SampleError
from smnac_ros.core.evaluation import evaluate
from smnac_ros.core.messages import odometry_to_state
from smnac_ros.core.metrics import LEARNING_WINDOW_S, windowed_rms
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import seconds, stamp_ns

__all__ = ['RunData', 'load_run', 'analyse', 'switch_time', 'REQUIRED_TOPICS',
           'EPOCH_THRESHOLD_S', 'LEARNING_WINDOW_S', 'Learning', 'learning', 'windowed_rms',
           'theta_at', 'theta_changes', 'true_f', 'true_g']

#: topics a bag must hold (relative names; a namespace is prepended)
REQUIRED_TOPICS = {
    'odom': 'nav_msgs/msg/Odometry',
    'reference_trajectory': REFERENCE_TYPE,
    'cmd_vel': ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped'),
    'smnac_controller/sw1_state': 'std_msgs/msg/Bool',
}
OPTIONAL_TOPICS = {
    'pioneer_sim/ground_truth': 'nav_msgs/msg/Odometry',
    'velocity_reference': 'geometry_msgs/msg/TwistStamped',
    'smnac_controller/state': 'std_msgs/msg/Float64MultiArray',
    'pioneer_sim/true_theta': 'std_msgs/msg/Float64MultiArray',
}
#: stamps above this many seconds are wall-clock (epoch) time
EPOCH_THRESHOLD_S = 1e6


@dataclass
class RunData:
    """A recorded run as arrays; times in seconds on the run's clock."""

    t: np.ndarray            # pose samples
    pose: np.ndarray         # x, y, yaw of base_link
    twist: np.ndarray        # u, omega (odometry)
    reference: Reference     # the reference points received, joined (core.reference.merge)
    cmd_t: np.ndarray
    cmd: np.ndarray
    sw1_t: np.ndarray
    sw1: np.ndarray
    vref_t: np.ndarray | None = None
    vref: np.ndarray | None = None
    state_t: np.ndarray | None = None
    state: dict[str, np.ndarray] = field(default_factory=dict)
    pose_source: str = 'odom'
    t0: float = 0.0          # subtracted from every stamp (0 for sim time)
    path: str = ''
    theta_t: np.ndarray | None = None  # receive times of pioneer_sim/true_theta
    theta: np.ndarray | None = None    # (N, 6): theta1..theta6 in force from each time on
    #: reference_trajectory messages left out whole (a bad point, as the nodes reject them)
    rejected_references: int = 0


def _odometry(msgs: list[tuple[int, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Parse Odometry messages with :func:`~smnac_ros.core.messages.odometry_to_state`.

    A message the controllers would reject (non-finite, not a rotation) is skipped, and so is
    a repeat of an instant already read (a lockstep sim waiting for its graph).
    """
    t, pose, twist = [], [], []
    seen: set[int] = set()
    for _, m in msgs:
        stamp = stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec)
        if stamp in seen:
            continue
        seen.add(stamp)
        try:
            _, s = odometry_to_state(m)
        except SampleError:
            continue
        t.append(s.t)
        pose.append((s.x, s.y, s.psi))
        twist.append((s.u, s.omega))
    order = np.argsort(t, kind='stable')
    return (np.array(t, dtype=float)[order], np.array(pose, dtype=float).reshape(-1, 3)[order],
            np.array(twist, dtype=float).reshape(-1, 2)[order])


def _twists(msgs: list[tuple[int, Any]], stamped: bool) -> tuple[np.ndarray, np.ndarray]:
    t, v = [], []
    for receive_ns, m in msgs:
        tw = m.twist if stamped else m
        t.append(seconds(stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec)) if stamped
                 else seconds(receive_ns))
        v.append((tw.linear.x, tw.angular.z))
    # in stamp order; of several messages with one stamp the last received stays last
    order = np.argsort(t, kind='stable')
    return np.array(t, dtype=float)[order], np.array(v, dtype=float).reshape(-1, 2)[order]


def _state(msgs: list[tuple[int, Any]]) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Parse Float64MultiArray state messages whose layout labels name the fields."""
    if not msgs:
        return None, {}
    dims = msgs[0][1].layout.dim
    labels: list[str] = []
    if len(dims) == 1 and ',' in dims[0].label:
        labels = [s.strip() for s in dims[0].label.split(',')]
    elif dims:
        labels = [d.label for d in dims]
    n = len(np.asarray(msgs[0][1].data))
    if len(labels) != n:
        labels = [f'x{i}' for i in range(n)]
    t = np.array([seconds(s) for s, _ in msgs])
    data = np.array([np.asarray(m.data, dtype=float) for _, m in msgs
                     if len(m.data) == n])
    if len(data) != len(t):
        return None, {}
    fields = {name: data[:, i] for i, name in enumerate(labels)}
    if 't' in fields and np.all(np.isfinite(fields['t'])):
        t = fields['t']  # the sample's own stamp (the receive time may lag in lockstep)
    return t, fields


def _thetas(msgs: list[tuple[int, Any]]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """
    Parse ``pioneer_sim/true_theta`` into the times and the thetas in force from then on.

    A message holds ``t, theta1..theta6`` (``t`` in seconds); six numbers alone (an older bag)
    are timed by their receive time; a non-finite message is skipped.
    """
    t, rows = [], []
    for receive_ns, m in msgs:
        data = np.asarray(m.data, dtype=float)
        if data.shape not in ((6,), (7,)) or not np.all(np.isfinite(data)):
            continue
        t.append(float(data[0]) if data.size == 7 else seconds(receive_ns))
        rows.append(data[-6:])
    if not t:
        return None, None
    order = np.argsort(t, kind='stable')
    return np.array(t)[order], np.array(rows).reshape(-1, 6)[order]


def load_run(path: str | os.PathLike[str], namespace: str = '') -> RunData:
    """
    Read a run from the bag at ``path``; topics under ``namespace`` (e.g. ``/robot1``).

    Raises
    ------
    BagError
        the bag is unreadable, a required topic is missing or has another type.

    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''

    def full(name: str) -> str:
        return f'{ns}/{name}'

    with open_bag(path) as bag:  # one open: the summary and the messages
        info = bag.info
        wanted = []
        for name, types in REQUIRED_TOPICS.items():
            meta = info.topics.get(full(name))
            types = types if isinstance(types, tuple) else (types,)
            if meta is None:
                raise BagError(f'{info.path}: no topic {full(name)} in the bag (a report needs '
                               f'{", ".join(full(n) for n in REQUIRED_TOPICS)})')
            if meta.msgtype not in types:
                raise BagError(f'{info.path}: topic {full(name)} has type {meta.msgtype}, '
                               f'expected {" or ".join(types)}')
            wanted.append(full(name))
        for name, msgtype in OPTIONAL_TOPICS.items():
            meta = info.topics.get(full(name))
            if meta is not None and meta.msgtype == msgtype:
                wanted.append(full(name))
        msgs = bag.read_messages(wanted, plain=False)
    gt = msgs.get(full('pioneer_sim/ground_truth'))
    source = 'pioneer_sim/ground_truth' if gt else 'odom'
    t, pose, twist = _odometry(gt if gt else msgs[full('odom')])
    if len(t) < 2:
        raise BagError(f'{info.path}: fewer than two finite odometry messages on {full(source)}')
    if gt:  # velocities as the controllers saw them
        t_odom, _, tw = _odometry(msgs[full('odom')])
        if len(t_odom) >= 2:
            twist = np.stack([np.interp(t, t_odom, tw[:, i]) for i in range(2)], axis=1)
    reference, rejected = join_references(msgs[full('reference_trajectory')],
                                          f'{info.path}: {full("reference_trajectory")}')
    stamped = info.topics[full('cmd_vel')].msgtype.endswith('TwistStamped')
    cmd_t, cmd = _twists(msgs[full('cmd_vel')], stamped)
    if len(cmd_t) == 0:
        raise BagError(f'{info.path}: no message on {full("cmd_vel")}')
    sw = msgs[full('smnac_controller/sw1_state')]
    sw1_t = np.array([seconds(s) for s, _ in sw])
    sw1 = np.array([bool(m.data) for _, m in sw], dtype=bool)
    vref_t = vref = None
    if msgs.get(full('velocity_reference')):
        vref_t, vref = _twists(msgs[full('velocity_reference')], True)
    state_t, state = _state(msgs.get(full('smnac_controller/state'), []))
    theta_t, theta = _thetas(msgs.get(full('pioneer_sim/true_theta'), []))
    t0 = float(t[0]) if t[0] > EPOCH_THRESHOLD_S else 0.0
    shift = (lambda a: None if a is None else a - t0)
    return RunData(t=t - t0, pose=pose, twist=twist,
                   reference=reference if t0 == 0.0 else reference.shifted(-t0),
                   cmd_t=cmd_t - t0, cmd=cmd, sw1_t=sw1_t - t0, sw1=sw1,
                   vref_t=shift(vref_t), vref=vref, state_t=shift(state_t), state=state,
                   pose_source=source, t0=t0, path=str(info.path), theta_t=shift(theta_t),
                   theta=theta, rejected_references=rejected)


def switch_time(run: RunData) -> float | None:
    """
    Return when Sw1 went on (first on after off, or on from the start), else None.

    From ``smnac_controller/state`` when the bag has it: the stamp of the first sample the
    SMNAC was in the loop (its ``sw1`` field), the controller's own time. Otherwise the time
    the recorder received ``smnac_controller/sw1_state`` (a latched std_msgs/Bool, which has
    no stamp): late by the recorder's delay, which on a loaded machine in lockstep at 15x real
    time is a second of sim time or more.
    """
    sw1 = run.state.get('sw1') if run.state else None
    if sw1 is not None and run.state_t is not None and len(sw1) == len(run.state_t):
        return _first_on(run.state_t, sw1 > 0.5)
    return _first_on(run.sw1_t, run.sw1)


def _first_on(t: np.ndarray, on: np.ndarray) -> float | None:
    prev = None
    for ti, oni in zip(t, on):
        if oni and prev is not True:
            return float(ti)
        prev = bool(oni)
    return None


def analyse(run: RunData, a: float = 0.2, start: float | None = None,
            until: float | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """
    Return the summary (the keys of :func:`smnac_ros.core.metrics.summarize`) and the series.

    The evaluation is :func:`smnac_ros.core.evaluation.evaluate`'s: the distance error
    ``|h_ref(t) - h(t)|`` at each pose stamp inside the reference's points, ``h`` the point
    ``a`` ahead of the axle and ``h_ref`` the reference received, interpolated as the
    kinematic controller does (Fig. 7); the command held from each ``cmd_vel`` message to the
    next. ``start`` and ``until`` (s on the run's clock, as ``run.t``; 1 us slack) keep only
    the poses between them, e.g. the duration of a demo whose recorder ran a few steps longer.

    Raises
    ------
    BagError
        fewer than two poses inside the reference (and ``[start, until]``).

    """
    ts = switch_time(run)
    ev = evaluate(run.t, run.pose, run.reference, a, cmd=run.cmd, cmd_t=run.cmd_t,
                  switch_time=ts, start=start, until=until, learning_window=LEARNING_WINDOW_S)
    if len(ev.t) < 2:
        raise BagError(f'{run.path}: odometry and reference do not overlap in time'
                       + ('' if start is None and until is None else
                          f' between {start} s and {until} s'))
    summary = ev.metrics
    finite = summary.pop('finite')
    if run.theta is not None:
        summary['true_theta_change_times_s'] = theta_changes(run.theta_t, run.theta)
    summary['pose_source'] = run.pose_source
    summary['a_m'] = a
    summary['finite'] = finite
    series = {'t': ev.t, 'h': ev.h, 'h_ref': ev.h_ref, 'error': ev.error, 'cmd': ev.cmd,
              'twist': run.twist[ev.keep]}
    return summary, series


# -- learning: the error in windows after Sw1, g^ and f^ against the simulated robot's truth --


def theta_changes(theta_t: np.ndarray | None, theta: np.ndarray | None) -> list[float]:
    """Return the times at which the recorded theta differs from the one before it."""
    if theta_t is None or theta is None or len(theta_t) < 2:
        return []
    changed = np.any(theta[1:] != theta[:-1], axis=1)
    return [float(v) for v in np.asarray(theta_t)[1:][changed]]


def theta_at(theta_t: np.ndarray, theta: np.ndarray, t: np.ndarray) -> np.ndarray:
    """
    Return the theta in force at each time of ``t``: ``(len(t), 6)``.

    The last recorded theta at or before each time (1 us slack); before the first message, the
    first one (the simulator publishes it at start, a recorder may get it a little later).
    """
    idx = np.searchsorted(np.asarray(theta_t, dtype=float), np.asarray(t, dtype=float) + 1e-6,
                          side='right') - 1
    return np.asarray(theta, dtype=float)[np.clip(idx, 0, None)]


def true_g(theta: np.ndarray) -> np.ndarray:
    """Return the input gains ``g = (1/theta1, 1/theta2)`` of Eq. 9, row by row."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    return np.stack([1.0 / theta[:, 0], 1.0 / theta[:, 1]], axis=1)


def true_f(theta: np.ndarray, u: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """
    Return ``f(x)`` of Eq. 9 at ``x = (u, omega)``, row by row: ``(N, 2)``.

    ``f1 = (theta3 omega^2 - theta4 u) / theta1``, ``f2 = (-theta5 u omega - theta6 omega) /
    theta2``, so that ``dx/dt = f(x) + g u_cmd`` (Eq. 2 without disturbances).
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    u = np.asarray(u, dtype=float)
    w = np.asarray(omega, dtype=float)
    t1, t2, t3, t4, t5, t6 = (theta[:, i] for i in range(6))
    return np.stack([(t3 * w * w - t4 * u) / t1, (-t5 * u * w - t6 * w) / t2], axis=1)


@dataclass
class Learning:
    """What the learning figure draws: estimates from the SMNAC state, truth when recorded."""

    t: np.ndarray                    # state samples (s)
    x: np.ndarray                    # measured (u, omega) of each sample
    g_hat: np.ndarray | None         # (N, 2), or None when the state has no g_hat
    f_hat: np.ndarray | None         # (N, 2), NaN while Sw1 is off
    g_true: np.ndarray | None = None  # (N, 2) from pioneer_sim/true_theta
    f_true: np.ndarray | None = None  # (N, 2): Eq. 9 at the same x with the theta in force
    #: (N, 2): (f^ + g^ u_cmd) - (f + g u_cmd), the error of the acceleration the SMNAC
    #: models for the command it sends; small when the network absorbs a g^ that is off
    model_error: np.ndarray | None = None
    changes: list[float] = field(default_factory=list)   # times the true theta changed
    windows: list[list[float]] = field(default_factory=list)  # [t_start, t_end, rms]


def _pair_of(state: dict[str, np.ndarray], a: str, b: str) -> np.ndarray | None:
    if a in state and b in state:
        return np.stack([state[a], state[b]], axis=1)
    return None


def learning(run: RunData, summary: dict[str, Any], start: float | None = None,
             until: float | None = None) -> Learning | None:
    """
    Return the learning series of ``run`` over ``[start, until]``, None without SMNAC state.

    From ``smnac_controller/state``: ``u``, ``omega``, ``g_hat1, g_hat2``, ``f_hat1, f_hat2``
    (the SMNAC's f^ at the visited x). With ``pioneer_sim/true_theta`` in the bag: the true
    ``g`` and the true ``f`` of Eq. 9 at the same measured x, with the theta in force at
    each sample's time, and (with ``u_cmd``, ``omega_cmd`` in the state) the error of the
    modelled acceleration ``(f^ + g^ u_cmd) - (f + g u_cmd)``. The windows come from
    ``summary['windowed_rms_after_switch_m']`` (:func:`analyse`).
    """
    if not run.state or run.state_t is None:
        return None
    keep = np.ones(len(run.state_t), dtype=bool)
    if start is not None:
        keep &= run.state_t >= start - 1e-6
    if until is not None:
        keep &= run.state_t <= until + 1e-6
    if not keep.any():
        return None
    st = {k: v[keep] for k, v in run.state.items()}
    t = run.state_t[keep]
    x = _pair_of(st, 'u', 'omega')
    if x is None:
        x = np.full((len(t), 2), np.nan)
    out = Learning(t=t, x=x, g_hat=_pair_of(st, 'g_hat1', 'g_hat2'),
                   f_hat=_pair_of(st, 'f_hat1', 'f_hat2'),
                   windows=list(summary.get('windowed_rms_after_switch_m') or []))
    if run.theta is not None and run.theta_t is not None:
        theta = theta_at(run.theta_t, run.theta, t)
        out.g_true = true_g(theta)
        out.f_true = true_f(theta, x[:, 0], x[:, 1])
        out.changes = theta_changes(run.theta_t, run.theta)
        cmd = _pair_of(st, 'u_cmd', 'omega_cmd')
        if cmd is not None and out.f_hat is not None and out.g_hat is not None:
            out.model_error = (out.f_hat + out.g_hat * cmd) - (out.f_true + out.g_true * cmd)
    return out
