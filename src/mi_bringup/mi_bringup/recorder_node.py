"""Bag recorder node: subscribes raw (serialized) to chosen or all topics and writes a bag.

Each message is written as the CDR bytes received, stamped with its receive time (rmw
`received_timestamp`, system clock [ns], as rosbag2 does; not the header stamp). Topics are found
in the graph as their publishers appear, typed from the graph, and subscribed with QoS matching
the offered profiles (reliable / transient-local when every publisher is), which are stored in
the bag metadata. SIGINT/SIGTERM stop the recording after the queued messages are taken, and the
bag is closed readable.
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.subscription import MessageInfo, Subscription

from mi_bringup.bag_io import BagError, BagWriter, absolute_topic
from mi_bringup.conversions import matching_qos, message_class, qos_to_bag
from mi_common.errors import MiError
from mi_common.ros_runtime import parameters_once, ros_session

# Topics every rclpy node creates; recorded only when named explicitly.
INFRASTRUCTURE_TOPICS = frozenset({'/rosout', '/parameter_events'})


@dataclass(frozen=True)
class RecorderSettings:
    """What and how long to record. `topics` empty means every topic (see INFRASTRUCTURE_TOPICS).

    duration [s] and max_messages (all topics together) stop the recording; 0 = no limit.
    discovery_period [s] between graph scans for new topics; queue_depth [messages] per topic.
    """

    output: str = ''
    topics: tuple[str, ...] = ()
    overwrite: bool = False
    duration: float = 0.0
    max_messages: int = 0
    discovery_period: float = 0.25
    queue_depth: int = 1000

    def __post_init__(self) -> None:
        object.__setattr__(self, 'topics', tuple(absolute_topic(t) for t in self.topics))


class BagRecorder(Node):
    """Writes the messages of the selected topics into a BagWriter as they arrive."""

    def __init__(self, settings: RecorderSettings, writer: BagWriter, **kwargs) -> None:
        super().__init__('mi_bag_recorder', **kwargs)
        self.settings = settings
        self._writer = writer
        self._wanted = frozenset(settings.topics)
        self._skipped: set[str] = set()
        self._subscriptions_by_topic: dict[str, Subscription] = {}
        self.total = 0
        self._discovery_timer = self.create_timer(settings.discovery_period,
                                                  self._discovery_callback)
        self._discovery_callback()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._writer.counts)

    def full(self) -> bool:
        return 0 < self.settings.max_messages <= self.total

    def _selected(self, topic: str) -> bool:
        if self._wanted:
            return topic in self._wanted
        return topic not in INFRASTRUCTURE_TOPICS

    def _discovery_callback(self) -> None:
        for topic, _ in self.get_topic_names_and_types():
            known = self._writer.has_topic(topic) or topic in self._skipped
            if known or not self._selected(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, publishers)

    def _subscribe(self, topic: str, publishers: Sequence) -> None:
        msgtype = publishers[0].topic_type
        if any(p.topic_type != msgtype for p in publishers):
            self.get_logger().warning(f'{topic} is published with several types; '
                                      f'recording {msgtype} only')
        offered = [qos_to_bag(p.qos_profile) for p in publishers]
        try:
            msg_class = message_class(msgtype)
            self._writer.add_topic(topic, msgtype, offered)
        except BagError as error:
            self._skipped.add(topic)
            self.get_logger().error(f'not recording {topic}: {error}')
            return
        qos = matching_qos(offered, self.settings.queue_depth)
        callback = functools.partial(self._message_callback, topic)
        self._subscriptions_by_topic[topic] = self.create_subscription(
            msg_class, topic, callback, qos, raw=True)
        self.get_logger().info(f'recording {topic} ({msgtype}, {qos.reliability.name.lower()}, '
                               f'{qos.durability.name.lower()})')

    def _message_callback(self, topic: str, data: bytes, info: MessageInfo) -> None:
        self._write(topic, data, info)
        # Take what else is queued on this topic right here: one executor pass per message
        # costs more than the write itself and caps the recordable rate.
        subscription = self._subscriptions_by_topic[topic]
        with subscription.handle:
            for _ in range(self.settings.queue_depth):
                taken = subscription.handle.take_message(subscription.msg_type, True)
                if taken is None:
                    break
                self._write(topic, *taken)

    def _write(self, topic: str, data: bytes, info: MessageInfo) -> None:
        if self.full():
            return
        self._writer.write(topic, info['received_timestamp'] or time.time_ns(), data)
        self.total += 1


def record(settings: RecorderSettings, args: Sequence[str] | None = None) -> dict[str, int]:
    """Record until a limit of `settings` or SIGINT/SIGTERM; return messages per topic.

    The bag directory is created before ROS starts, so a refused path fails fast.
    """
    with BagWriter(settings.output, overwrite=settings.overwrite) as writer, \
            ros_session(args) as (context, stop):
        recorder = BagRecorder(settings, writer, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        end = time.monotonic() + settings.duration if settings.duration > 0 else float('inf')
        try:
            while not stop.is_set() and not recorder.full() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            _drain(executor, recorder)
        finally:
            executor.shutdown()
            recorder.destroy_node()
        return recorder.counts


def _drain(executor: SingleThreadedExecutor, recorder: BagRecorder) -> None:
    """Take the messages still queued after the stop request, until a pass brings none."""
    before = -1
    while recorder.total != before and not recorder.full():
        before = recorder.total
        for _ in range(20):
            executor.spin_once(timeout_sec=0.005)


def main(args: Sequence[str] | None = None) -> int:
    """Console script `mi_bag_recorder`: settings from ROS parameters (`--ros-args -p ...`)."""
    try:
        settings = parameters_once('mi_bag_recorder', RecorderSettings(), args)
        if not settings.output:
            raise BagError('set the parameter output (bag directory)')
        counts = record(settings, args)
    except MiError as error:  # BagError, or a parameter of the wrong type
        print(f'mi_bag_recorder: error: {error}', file=sys.stderr)
        return 2
    print(f'recorded {sum(counts.values())} messages into {settings.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
