"""ROS node support shared by every node: parameters from settings dataclasses, a ROS
context whose SIGINT/SIGTERM ask the owner to stop instead of tearing rclpy down, and the
input-health counters every node publishes on `~/health`.

Tools that must finish cleanly on a signal (the bag recorder finalizes its file, the player waits
for acknowledgements) poll the returned event between `spin_once` calls and shut down themselves.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import fields, replace
from time import monotonic
from typing import TypeVar

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from mi_common.conversions import check_state_msg
from mi_common.errors import InvalidMessageError, MiError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SettingsT = TypeVar('SettingsT')
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
HEALTH_PERIOD = 1.0  # [s] wall, between two ~/health messages
# Publisher history [messages] of the per-step streams (states, commands, acks, tracking, clock):
# reliable keep-last drops what a subscriber has not acknowledged beyond it, so a bag recorder
# that falls a moment behind the lockstep graph (hundreds of steps a second) must catch up from
# here; 10 lost 35 states of a CI run.
STREAM_DEPTH = 1000
# Subscription of the sensor and the planner to aircraft/decision_state (the FDM's decision
# states, 10 Hz of sim time): reliable, so none is lost on the way, and keep last 1, so a node
# still busy with one decision when the next comes (real time) takes the latest one, not a
# backlog; in lockstep the next decision state waits for its ack, so every one is taken.
DECISION_STATES = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
SPIN_PERIOD = 0.1    # [s] wall, longest wait of one spin_once (the signal handlers run between)


@contextmanager
def ros_session(args: Sequence[str] | None = None) -> Iterator[tuple[Context, threading.Event]]:
    """Yield an initialised context and an event set by SIGINT/SIGTERM; shut down on exit."""
    stop = threading.Event()
    context = Context()
    rclpy.init(args=list(args) if args is not None else None, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in STOP_SIGNALS}
    try:
        yield context, stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if context.ok():
            context.try_shutdown()


def settings_from_parameters(node: Node, defaults: SettingsT) -> SettingsT:
    """Declare one ROS parameter per field of a settings dataclass (a tuple of floats as a
    double array, any other tuple as a string array).

    Raises MiError naming the parameter when a given value has the wrong type, or when the
    settings dataclass rejects the values.
    """
    values = {}
    for field in fields(defaults):
        default = getattr(defaults, field.name)
        try:
            if isinstance(default, tuple):  # an empty list would be typed as a byte array
                floats = bool(default) and all(isinstance(v, float) for v in default)
                kind = Parameter.Type.DOUBLE_ARRAY if floats else Parameter.Type.STRING_ARRAY
                value = node.declare_parameter(field.name, kind).value
                values[field.name] = default if value is None else tuple(value)
            else:
                values[field.name] = node.declare_parameter(field.name, default).value
        except ParameterException as error:
            raise MiError(f'parameter {field.name}: {error}') from None
    return replace(defaults, **values)


def parameters_once(node_name: str, defaults: SettingsT,
                    args: Sequence[str] | None = None) -> SettingsT:
    """The settings dataclass `defaults` with the command line's ROS parameters for `node_name`
    (`--ros-args -p ...`), read by a short-lived node: for tools that build their nodes later.

    Raises MiError as settings_from_parameters does.
    """
    with ros_session(args) as (context, _):
        probe = Node(node_name, context=context)
        try:
            return settings_from_parameters(probe, defaults)
        finally:
            probe.destroy_node()


class InputHealth:
    """A node's counters of dropped input and of published messages, with rate-limited warnings.

    `drop(reason, detail)` counts one rejected message under `reason` (`<topic>.<field>`, e.g.
    `aircraft/state.position`) and warns at most once per `warn_period` wall seconds per reason,
    naming the field and the count so far. The counters go out as JSON in a std_msgs/String on
    `~/health` (reliable, transient local) every HEALTH_PERIOD wall seconds and on `publish()`:
    `{"node", "dropped": {reason: n}, "published": {topic: n}, "received": {topic: n}}`.
    """

    def __init__(self, node: Node, warn_period: float) -> None:
        self.node = node
        self.warn_period = warn_period
        self.dropped: dict[str, int] = {}
        self.published: dict[str, int] = {}
        self.received: dict[str, int] = {}
        self._last_warning: dict[str, float] = {}
        self._pub = node.create_publisher(String, '~/health', LATCHED)
        node.create_timer(HEALTH_PERIOD, self.publish,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def drop(self, reason: str, detail: str, warn: bool = True) -> None:
        """Count one dropped message under `reason` and warn (rate-limited) with `detail`;
        warn=False for drops that are part of normal operation (counted only)."""
        count = self.dropped[reason] = self.dropped.get(reason, 0) + 1
        if warn:
            self.warn(reason, f'dropped {reason} ({count} so far): {detail}')

    def warn(self, key: str, text: str) -> bool:
        """Log a warning at most once per warn_period for each key; True if it was logged."""
        now = monotonic()
        if now - self._last_warning.get(key, -math.inf) < self.warn_period:
            return False
        self._last_warning[key] = now
        self.node.get_logger().warning(text)
        return True

    def count_received(self, topic: str) -> None:
        self.received[topic] = self.received.get(topic, 0) + 1

    def checked_state(self, msg, last_stamp_ns: int, topic: str = 'aircraft/state') -> int | None:
        """Count an AircraftState received on `topic` and check it
        (mi_common.conversions.check_state_msg): its stamp [ns], or None when it was dropped
        (counted as `<topic>.<field>`)."""
        self.count_received(topic)
        try:
            return check_state_msg(msg, last_stamp_ns)
        except InvalidMessageError as error:
            self.drop(f'{topic}.{error.field}', str(error))
            return None

    def count_published(self, topic: str, count: int = 1) -> None:
        self.published[topic] = self.published.get(topic, 0) + count

    def publish(self) -> None:
        self._pub.publish(String(data=json.dumps({
            'node': self.node.get_name(), 'dropped': self.dropped,
            'published': self.published, 'received': self.received}, sort_keys=True)))


class LatchedWait:
    """A node started mid-flight holds its first state unanswered until a latched input (the
    obstacle map, the plan) is in, at most `timeout` wall seconds: DDS takes a moment (1.4 s
    seen here) to bring a latched message to a new participant, and in lockstep no sim time
    passes while a state is unanswered, but the FDM's lockstep_timeout.

    `hold(msg)` keeps the latest held state (the timer starts with the first); `release()`,
    called when the input comes (the timer calls it when time is up), hands the held state to
    `answer` once. After that `done` is True and nothing more is held.
    """

    def __init__(self, node: Node, timeout: float, answer: Callable[[object], None]) -> None:
        self.node = node
        self.timeout = timeout
        self.answer = answer
        self.done = False
        self._held = None
        self._timer = None

    def hold(self, msg: object) -> None:
        self._held = msg
        if self._timer is None:
            self._timer = self.node.create_timer(
                self.timeout, self.release, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def release(self) -> None:
        self.done = True
        if self._timer is not None:
            self._timer.cancel()
        if self._held is not None:
            msg, self._held = self._held, None
            self.answer(msg)


class StateGate:
    """Lockstep: a decision state held unanswered until the word of the node before in the chain
    is in (the sensor's map for the planner, the planner's plan for the controller), at most
    `timeout` wall seconds; then it is answered anyway and `expired` counts it.

    `hold(msg)` holds a state (the latest one; it has a `step`); `ack` is the (step, revision)
    of that node's latest LockstepAck; `release_if_acked(revision)`, called when an ack or an
    input comes, hands the held state to `answer` once the ack is of the held state and names
    `revision`, the latest input in hand (the map's revision, the plan's id). `release()` hands
    it over unconditionally (the timer calls it when time is up). One steady-clock timer, reset
    per hold: no timer is created per state.
    """

    def __init__(self, node: Node, timeout: float, answer: Callable[[object], None]) -> None:
        self.answer = answer
        self.held = None
        self.ack = (-1, 0)  # (step, revision) of the node before's latest LockstepAck
        self.expired = 0
        self._timer = node.create_timer(timeout, self._expire,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._timer.cancel()

    def hold(self, msg: object) -> None:
        self.held = msg
        self._timer.reset()

    def release_if_acked(self, revision: int) -> None:
        """Release the held state if `ack` is of it and names `revision` (class docstring)."""
        if self.held is not None and self.ack == (self.held.step, revision):
            self.release()

    def release(self) -> None:
        self._timer.cancel()
        if self.held is not None:
            msg, self.held = self.held, None
            self.answer(msg)

    def drop(self) -> None:
        """Forget the held state unanswered (a later one superseded it)."""
        self._timer.cancel()
        self.held = None

    def _expire(self) -> None:
        if self.held is not None:
            self.expired += 1
        self.release()


def spin(node: Node) -> None:
    """Run the node's callbacks until the default context shuts down.

    With rclpy's EventsExecutor where it exists (rclpy.experimental, Kilted on): one
    C++ event queue instead of the Python wait-set executor, which rebuilds a wait set and
    several Python objects on every wake-up: in the lockstep graph it takes a third or more
    off each node's CPU per step (README "Development", bench/graph.py). Elsewhere (Jazzy)
    rclpy.spin. The events executor's own spin() busy-waits without running a callback
    (rclpy 9.1.2), so it spins in spin_once calls instead.
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        rclpy.spin(node)
        return
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    finally:
        executor.shutdown()


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """main() of a node: init, build the node, spin until Ctrl-C/SIGTERM, shut down quietly.

    A node that cannot start (MiError: bad parameter, bad file) logs one line and returns 1.
    A callback cut short by the shutdown itself is not an error: the exit status is then 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    try:
        node = make_node()
    except (MiError, ParameterException) as error:
        name = os.path.basename(sys.argv[0]) or 'node'
        rclpy.logging.get_logger(name).error(f'cannot start: {error}')
        rclpy.try_shutdown()
        return 1
    try:
        spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real failure, not the shutdown interrupting a callback
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
