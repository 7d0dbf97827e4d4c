"""rclpy <-> bag conversions: message classes from type names, QoS profiles to and from bags."""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from mi_bringup.bag_io import BagError

_NS_PER_S = 1_000_000_000


def message_class(type_name: str) -> type:
    """The rclpy message class of `pkg/msg/Type` (the form graph queries and bags use)."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise BagError(f'{type_name!r} is not a message type name of the form pkg/msg/Type')
    package, _, name = parts
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {type_name} is not installed in this environment') from None


def _time(duration: Duration) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, _NS_PER_S)
    return QosTime(sec, nsec)


def qos_to_bag(profile: QoSProfile) -> Qos:
    """An offered rclpy QoS profile as rosbags stores it (rmw enum values are shared)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=profile.depth,
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def matching_qos(offered: Sequence[Qos], depth: int) -> QoSProfile:
    """QoS that connects to every offered profile and keeps their guarantees where all agree.

    As rosbag2 does: reliable only if every publisher is reliable, transient-local only if every
    publisher is (so latched plans and maps are delivered); otherwise best-effort / volatile.
    Keep-last with `depth` [messages]. With nothing offered: reliable, volatile.
    """
    reliable = all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
