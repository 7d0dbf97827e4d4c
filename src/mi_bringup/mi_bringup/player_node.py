"""Bag player node: publishes a bag's stored CDR bytes with the recorded timing.

Message k goes out at wall time t0 + (stamp_k - stamp_0) / rate (absolute schedule, so delays do
not accumulate). Each topic is published with QoS matching its recorded offered profiles
(reliable / transient-local where all recorded publishers were). Before the first message the
player waits, bounded by `wait_for_subscribers` [s], until every topic has a subscriber, so
nothing is lost to discovery. With `clock`, rosgraph_msgs/Clock carries the bag time on /clock at
`clock_frequency` [Hz] and before every message.
"""

from __future__ import annotations

import itertools
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock

from mi_bringup.bag_io import BagError, BagInfo, absolute_topic, read_info, read_messages
from mi_bringup.conversions import matching_qos, message_class
from mi_common.errors import MiError
from mi_common.ros_runtime import parameters_once, ros_session

CLOCK_TOPIC = '/clock'
_NS_PER_S = 1_000_000_000
_STOP_POLL_NS = 50_000_000  # [ns] longest sleep between checks for a stop request


@dataclass(frozen=True)
class PlayerSettings:
    """What to replay and how. rate: bag seconds per wall second; topics empty = all.

    wait_for_subscribers [s] bounds the wait for matching before the start; ack_timeout [s]
    bounds the wait for reliable deliveries at the end; queue_depth [messages] for volatile topics.
    """

    bag: str = ''
    rate: float = 1.0
    loop: bool = False
    clock: bool = False
    clock_frequency: float = 100.0
    topics: tuple[str, ...] = ()
    wait_for_subscribers: float = 3.0
    ack_timeout: float = 2.0
    queue_depth: int = 1000

    def __post_init__(self) -> None:
        object.__setattr__(self, 'topics', tuple(absolute_topic(t) for t in self.topics))
        if not self.rate > 0:
            raise BagError(f'rate must be > 0, got {self.rate}')
        if not self.clock_frequency > 0:
            raise BagError(f'clock_frequency must be > 0 Hz, got {self.clock_frequency}')


class BagPlayer(Node):
    """Holds one publisher per replayed topic (and /clock) and replays a bag through them."""

    def __init__(self, settings: PlayerSettings, info: BagInfo, **kwargs) -> None:
        super().__init__('mi_bag_player', **kwargs)
        self.settings = settings
        wanted = set(settings.topics)
        missing = wanted - {t.name for t in info.topics}
        if missing:
            raise BagError(f'bag {info.path} has no topic {sorted(missing)[0]}')
        self._outputs = {}
        for topic in info.topics:
            if wanted and topic.name not in wanted:
                continue
            qos = matching_qos(topic.offered_qos, settings.queue_depth)
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                # late joiners get what the original publisher kept, not the whole replay
                qos.depth = max([q.depth for q in topic.offered_qos] + [1])
            self._outputs[topic.name] = self.create_publisher(
                message_class(topic.msgtype), topic.name, qos)
        self._clock_output = (self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
                              if settings.clock else None)
        self.counts = dict.fromkeys(self._outputs, 0)

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(self._outputs)

    def all_matched(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in self._outputs.values())

    def publish_clock(self, bag_ns: int) -> None:
        if self._clock_output is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, _NS_PER_S)
            self._clock_output.publish(msg)

    def publish(self, topic: str, data: bytes) -> None:
        self._outputs[topic].publish(data)
        self.counts[topic] += 1

    def wait_for_acks(self, timeout: float) -> bool:
        """Wait up to `timeout` [s] until every reliable reader acknowledged every message
        (the replayed topics and /clock): exiting earlier can lose the last ones."""
        deadline = time.monotonic() + timeout
        publishers = [*self._outputs.values(), *filter(None, [self._clock_output])]
        return all(p.wait_for_all_acked(Duration(nanoseconds=max(
            int((deadline - time.monotonic()) * _NS_PER_S), 0)))
            for p in publishers)


def play(settings: PlayerSettings, args: Sequence[str] | None = None) -> dict[str, int]:
    """Replay `settings.bag` once (or until SIGINT/SIGTERM when looping); messages per topic."""
    info = read_info(settings.bag)  # a damaged bag fails here, before ROS starts
    with ros_session(args) as (context, stop):
        player = BagPlayer(settings, info, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(player)
        try:
            deadline = time.monotonic() + settings.wait_for_subscribers
            while not player.all_matched() and time.monotonic() < deadline and not stop.is_set():
                executor.spin_once(timeout_sec=0.02)
            if not player.all_matched():
                player.get_logger().warning('starting before every topic has a subscriber')
            while not stop.is_set():
                _play_once(player, settings, info, stop.is_set)
                if not settings.loop:
                    break
            player.wait_for_acks(settings.ack_timeout)
        finally:
            executor.shutdown()
            player.destroy_node()
        return player.counts


def _play_once(player: BagPlayer, settings: PlayerSettings, info: BagInfo,
               stopped: Callable[[], bool]) -> None:
    """One pass through the bag on the absolute schedule; returns early once `stopped()`."""
    clock_period_ns = int(_NS_PER_S / settings.clock_frequency)
    messages = read_messages(info.path, player.topics)
    first = next(messages, None)  # opening the bag takes time: start the schedule after it
    if first is None:
        return
    wall0 = time.monotonic_ns()
    for topic, _, stamp, data in itertools.chain([first], messages):
        target = wall0 + int((stamp - info.start_ns) / settings.rate)
        while (remaining := target - time.monotonic_ns()) > 0:
            if stopped():
                return
            step = min(remaining, clock_period_ns if settings.clock else _STOP_POLL_NS)
            time.sleep(step / _NS_PER_S)
            if settings.clock and target - time.monotonic_ns() > 0:
                elapsed = time.monotonic_ns() - wall0
                player.publish_clock(info.start_ns + int(elapsed * settings.rate))
        player.publish_clock(stamp)
        player.publish(topic, data)


def main(args: Sequence[str] | None = None) -> int:
    """Console script `mi_bag_player`: settings from ROS parameters (`--ros-args -p bag:=...`)."""
    try:
        settings = parameters_once('mi_bag_player', PlayerSettings(), args)
        if not settings.bag:
            raise BagError('set the parameter bag (bag directory)')
        counts = play(settings, args)
    except MiError as error:  # BagError, or a parameter of the wrong type
        print(f'mi_bag_player: error: {error}', file=sys.stderr)
        return 2
    print(f'played {sum(counts.values())} messages from {settings.bag}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
