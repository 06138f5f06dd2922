"""
Convert QoS profiles between rclpy and rosbags (bag metadata), and choose one for a replay.

The recorder stores the profiles each topic's publishers offered (:func:`qos_from_rclpy`);
the player and the recorder subscribe or publish with one profile compatible with all of
them (:func:`adapt_qos`, as ``ros2 bag`` does), given to rclpy by :func:`qos_to_rclpy`.
:mod:`rclpy` is imported only by :func:`qos_to_rclpy`, which returns an rclpy
:class:`~rclpy.qos.QoSProfile`; the rest is pure.
"""

from __future__ import annotations

from typing import Any, Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from smnac_ros.core.stamps import split_ns, stamp_ns

__all__ = ['qos_from_rclpy', 'qos_to_rclpy', 'adapt_qos', 'qos_is_transient_local']

_NS_INFINITE = 2**63 - 1


def _time_from_ns(nanoseconds: int) -> QosTime:
    """Split nanoseconds into a rosbags QosTime (sec, nsec)."""
    return QosTime(*split_ns(nanoseconds))


def _enum_by_name(enum_cls: Any, name: str, default: Any) -> Any:
    """Return the member of ``enum_cls`` called ``name`` (case-insensitive), else default."""
    return enum_cls.__members__.get(name.upper(), default)


def qos_from_rclpy(profile: Any) -> Qos:
    """Convert an rclpy QoSProfile (e.g. from ``get_publishers_info_by_topic``) to rosbags Qos."""
    return Qos(
        history=_enum_by_name(QosHistory, profile.history.name, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=_enum_by_name(QosReliability, profile.reliability.name,
                                  QosReliability.UNKNOWN),
        durability=_enum_by_name(QosDurability, profile.durability.name,
                                 QosDurability.UNKNOWN),
        deadline=_time_from_ns(profile.deadline.nanoseconds),
        lifespan=_time_from_ns(profile.lifespan.nanoseconds),
        liveliness=_enum_by_name(QosLiveliness, profile.liveliness.name, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_time_from_ns(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_is_transient_local(profiles: Sequence[Qos]) -> bool:
    """Return True when every offered profile is transient-local (and there is at least one)."""
    return bool(profiles) and all(
        p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)


def adapt_qos(profiles: Sequence[Qos], default_depth: int = 10) -> Qos:
    """
    Choose one profile compatible with all offered ``profiles``, as ``ros2 bag`` does.

    Reliable only if every publisher is reliable, transient-local only if every publisher is
    transient-local; keep-last with the largest offered depth (at least 1, ``default_depth``
    when nothing is known). Deadline, lifespan and liveliness are left at their defaults so
    that the result never conflicts with a publisher or subscriber.
    """
    reliable = bool(profiles) and all(
        p.reliability == QosReliability.RELIABLE for p in profiles)
    depths = [p.depth for p in profiles if p.depth > 0]
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=max(depths) if depths else default_depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=(QosDurability.TRANSIENT_LOCAL if qos_is_transient_local(profiles)
                    else QosDurability.VOLATILE),
        deadline=QosTime(0, 0),
        lifespan=QosTime(0, 0),
        liveliness=QosLiveliness.SYSTEM_DEFAULT,
        liveliness_lease_duration=QosTime(0, 0),
        avoid_ros_namespace_conventions=False,
    )


def qos_to_rclpy(qos: Qos, depth: int | None = None) -> Any:
    """
    Convert a rosbags Qos into an rclpy QoSProfile (``depth`` overrides the depth).

    Unknown or ``best_available`` history/reliability/durability become the ROS defaults
    (keep-last, reliable, volatile); zero or infinite times become 'unspecified'.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def duration(t: QosTime) -> Duration:
        ns = stamp_ns(t.sec, t.nsec)
        if ns <= 0 or ns >= _NS_INFINITE or t.sec >= 9223372036:
            return Duration(nanoseconds=0)
        return Duration(nanoseconds=ns)

    history = {QosHistory.KEEP_ALL: HistoryPolicy.KEEP_ALL}.get(
        qos.history, HistoryPolicy.KEEP_LAST)
    reliability = {QosReliability.BEST_EFFORT: ReliabilityPolicy.BEST_EFFORT}.get(
        qos.reliability, ReliabilityPolicy.RELIABLE)
    durability = {QosDurability.TRANSIENT_LOCAL: DurabilityPolicy.TRANSIENT_LOCAL}.get(
        qos.durability, DurabilityPolicy.VOLATILE)
    liveliness = {
        QosLiveliness.AUTOMATIC: LivelinessPolicy.AUTOMATIC,
        QosLiveliness.MANUAL_BY_TOPIC: LivelinessPolicy.MANUAL_BY_TOPIC,
    }.get(qos.liveliness, LivelinessPolicy.SYSTEM_DEFAULT)
    depth = depth if depth is not None else qos.depth
    return QoSProfile(
        history=history,
        depth=max(1, int(depth)),
        reliability=reliability,
        durability=durability,
        deadline=duration(qos.deadline),
        lifespan=duration(qos.lifespan),
        liveliness=liveliness,
        liveliness_lease_duration=duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )
