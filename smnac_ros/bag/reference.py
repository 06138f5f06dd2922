"""
A reference recorded in a bag, read as the nodes read it: to report on, or to run again.

The ``reference_trajectory`` messages (trajectory_msgs/MultiDOFJointTrajectory) of a bag are
read by :func:`~smnac_ros.core.messages.trajectory_to_reference`, as the kinematic controller
reads them (a message with a bad point is left out whole), and joined by
:func:`~smnac_ros.core.reference.merge` (:func:`join_references`): the report
(:mod:`smnac_ros.report.data`) compares a run with what it joins, and :func:`load_reference`
gives it as a trajectory to re-run (``smnac sim --trajectory-bag``, the reference_publisher's
``trajectory: bag``).
"""

from __future__ import annotations

import os
from typing import Any

from smnac_ros.bag.reader import open_bag
from smnac_ros.core.errors import BagError, SampleError
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.reference import merge, Reference, ReferenceTrajectory

__all__ = ['REFERENCE_TYPE', 'join_references', 'load_reference']

#: the message type of ``reference_trajectory``
REFERENCE_TYPE = 'trajectory_msgs/msg/MultiDOFJointTrajectory'


def join_references(msgs: list[tuple[int, Any]], what: str) -> tuple[Reference, int]:
    """
    Join the MultiDOFJointTrajectory messages into one reference; return it and the rejects.

    Each message is read by :func:`~smnac_ros.core.messages.trajectory_to_reference`, as the
    nodes read it: a message with a bad point is left out whole. The messages are joined by
    :func:`~smnac_ros.core.reference.merge` (a later message re-plans the same instant).
    ``msgs`` are ``(receive_ns, message)`` pairs of rosbags message objects; ``what`` names
    the topic in an error.

    Raises
    ------
    BagError
        fewer than two reference points remain.

    """
    refs, rejected = [], 0
    for _, m in msgs:
        try:
            refs.append(trajectory_to_reference(m))
        except SampleError:
            rejected += 1
    ref = merge(refs) if refs else None
    if ref is None or len(ref) < 2:
        raise BagError(f'{what}: the bag holds fewer than two reference points on '
                       f'reference_trajectory' + (f' ({rejected} messages rejected)'
                                                  if rejected else ''))
    return ref, rejected


def load_reference(path: str | os.PathLike[str], namespace: str = '',
                   time_scale: float = 1.0) -> ReferenceTrajectory:
    """
    Return the reference recorded on ``reference_trajectory`` as a trajectory starting at 0 s.

    This is how a run recorded on a real robot is re-run (``smnac sim --trajectory-bag``, the
    reference_publisher's ``trajectory: bag``): the messages are read as the nodes read them
    and joined as the report joins them (:func:`join_references`), shifted so that the first
    point is at t = 0 and replayed by
    :class:`~smnac_ros.core.reference.ReferenceTrajectory` (the Hermite interpolation of
    :meth:`~smnac_ros.core.reference.Reference.evaluate`).

    Raises
    ------
    BagError
        the bag is unreadable, or has no reference_trajectory of the right type, or fewer
        than two reference points.

    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    topic = f'{ns}/reference_trajectory'
    with open_bag(path) as bag:
        info = bag.info
        meta = info.topics.get(topic)
        if meta is None:
            raise BagError(f'{info.path}: no topic {topic} in the bag')
        if meta.msgtype != REFERENCE_TYPE:
            raise BagError(f'{info.path}: topic {topic} has type {meta.msgtype}, expected '
                           f'{REFERENCE_TYPE}')
        msgs = bag.read_messages([topic], plain=False)[topic]
    ref, _ = join_references(msgs, f'{info.path}: {topic}')
    try:
        return ReferenceTrajectory(ref, time_scale=time_scale, source=f'{info.path}:{topic}')
    except SampleError as exc:
        raise BagError(f'{info.path}: {topic}: {exc}') from None
