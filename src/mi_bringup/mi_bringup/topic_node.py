"""`mi topic list/echo/pub`: graph inspection through rclpy, without ros2cli.

`echo` subscribes with a QoS every current publisher accepts and that keeps what they all offer
(reliable only if all are, transient-local only if all are, as `ros2 topic echo` chooses), so a
latched topic such as /obstacles delivers its last message to a late subscriber.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from mi_bringup.bag_io import absolute_topic
from mi_bringup.conversions import matching_qos, message_class, qos_to_bag
from mi_bringup.graph_nodes import LaunchError
from mi_bringup.yaml_conversions import message_to_yaml, set_message_fields
from mi_common.ros_runtime import ros_session

_RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
               'volatile': DurabilityPolicy.VOLATILE}


class TopicError(LaunchError):
    """A topic that cannot be inspected: no publisher in time, several types, unknown type."""


@dataclass(frozen=True)
class EchoSettings:
    """What `echo` subscribes to and when it stops."""

    topic: str
    count: int = 0                    # messages to print, 0 = until SIGINT/SIGTERM
    reliability: str | None = None    # 'reliable' | 'best_effort' | None = from the publishers
    durability: str | None = None     # 'transient_local' | 'volatile' | None = from publishers
    depth: int = 10
    wait: float = 10.0                # [s] for a publisher of the topic to appear

    def __post_init__(self) -> None:
        if self.count < 0 or self.depth < 1 or not self.wait >= 0:
            raise TopicError(f'echo settings: count >= 0, depth >= 1, wait >= 0 s, got '
                             f'{self.count}, {self.depth}, {self.wait}')


def _node_name(what: str) -> str:
    return f'mi_topic_{what}_{os.getpid()}'


def list_topics(spin_time: float) -> list[tuple[str, list[str]]]:
    """(name, types) of every topic discovered within `spin_time` [s], sorted by name."""
    with ros_session() as (context, stop):
        node = rclpy.create_node(_node_name('list'), context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + spin_time
        while not stop.is_set() and time.monotonic() < end:
            executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))
        topics = sorted(node.get_topic_names_and_types())
        executor.shutdown()
        node.destroy_node()
    return topics


def echo(settings: EchoSettings, write: Callable[[str], None]) -> int:
    """Write each message of the topic as YAML through `write`; returns how many were written."""
    topic = absolute_topic(settings.topic)
    printed = 0
    with ros_session() as (context, stop):
        node = rclpy.create_node(_node_name('echo'), context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + settings.wait
        while not (publishers := node.get_publishers_info_by_topic(topic)):
            if stop.is_set():
                return 0
            if time.monotonic() > deadline:
                raise TopicError(f'no publisher of {topic} appeared within {settings.wait:g} s')
            executor.spin_once(timeout_sec=0.05)
        types = sorted({p.topic_type for p in publishers})
        if len(types) != 1:
            raise TopicError(f'{topic} is published with several types: {", ".join(types)}')
        msg_class = message_class(types[0])
        qos = matching_qos([qos_to_bag(p.qos_profile) for p in publishers], settings.depth)
        if settings.reliability:
            qos.reliability = _RELIABILITY[settings.reliability]
        if settings.durability:
            qos.durability = _DURABILITY[settings.durability]

        def callback(msg: object) -> None:
            nonlocal printed
            if not settings.count or printed < settings.count:
                write(message_to_yaml(msg))
                printed += 1

        node.create_subscription(msg_class, topic, callback, qos)
        while not stop.is_set() and not (settings.count and printed >= settings.count):
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    return printed


@dataclass(frozen=True)
class PubSettings:
    """What `publish` sends, how often and to whom."""

    topic: str
    type_name: str                    # pkg/msg/Type (or pkg/Type)
    values: str = ''                  # YAML mapping of fields, e.g. '{elevator: 0.1}'
    times: int = 0                    # messages to publish, 0 = until SIGINT/SIGTERM
    rate: float = 1.0                 # [Hz]
    wait_matching: int = 0            # subscriptions to wait for before the first message
    wait: float = 10.0                # [s] for those subscriptions
    reliability: str = 'reliable'
    durability: str = 'volatile'
    depth: int = 10

    def __post_init__(self) -> None:
        if self.times < 0 or not self.rate > 0 or self.wait_matching < 0 or self.depth < 1:
            raise TopicError(f'pub settings: times >= 0, rate > 0 Hz, wait_matching >= 0, '
                             f'depth >= 1, got {self.times}, {self.rate}, '
                             f'{self.wait_matching}, {self.depth}')


def build_message(type_name: str, values: str) -> object:
    """A message of `type_name` filled from the YAML text `values` (TopicError if it does not
    parse as YAML)."""
    parts = type_name.split('/')
    msg = message_class('/'.join([parts[0], 'msg', parts[1]]) if len(parts) == 2
                        else type_name)()
    try:
        data = yaml.safe_load(values) if values.strip() else None
    except yaml.YAMLError as error:
        raise TopicError(f'values are not YAML: {" ".join(str(error).split())}') from None
    return set_message_fields(msg, data)


def publish(settings: PubSettings, report: Callable[[int], None]) -> int:
    """Publish the message `times` times (or until a stop signal); returns how many."""
    topic = absolute_topic(settings.topic)
    msg = build_message(settings.type_name, settings.values)
    qos = QoSProfile(depth=settings.depth, reliability=_RELIABILITY[settings.reliability],
                     durability=_DURABILITY[settings.durability])
    published = 0
    with ros_session() as (context, stop):
        node = rclpy.create_node(_node_name('pub'), context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        publisher = node.create_publisher(type(msg), topic, qos)
        deadline = time.monotonic() + settings.wait
        while publisher.get_subscription_count() < settings.wait_matching:
            if stop.is_set():
                return 0
            if time.monotonic() > deadline:
                raise TopicError(f'{settings.wait_matching} subscription(s) of {topic} did not '
                                 f'match within {settings.wait:g} s')
            executor.spin_once(timeout_sec=0.05)
        next_time = time.monotonic()
        while not stop.is_set() and not (settings.times and published >= settings.times):
            executor.spin_once(timeout_sec=max(0.0, next_time - time.monotonic()))
            if time.monotonic() < next_time:
                continue
            publisher.publish(msg)
            published += 1
            report(published)
            next_time += 1.0 / settings.rate
        if qos.reliability == ReliabilityPolicy.RELIABLE:
            publisher.wait_for_all_acked(Duration(seconds=1.0))
        executor.shutdown()
        node.destroy_node()
    return published
