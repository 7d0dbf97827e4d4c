"""Replay determinism: a recorded flight's decision states and /obstacles, fed to a FRESH planner
process in lockstep, must make the same plans and InterruptionEvents as in the recording.

The driver publishes the recorded CDR bytes unchanged, for every decision state k (the states of
/aircraft/state stamped at a multiple of the planner's `step_period`, as the FDM publishes them
on /aircraft/decision_state; a bag of any version has /aircraft/state): first every obstacle map
the sensor stamped at or before state k (the live planner decided on state k with the sensor's
map of it), and, in the sensor's place (the run's `sensor_node`), its LockstepAck of state k
naming the latest map's revision; then state k on /aircraft/decision_state; then it waits for
the planner's LockstepAck of step k (resending state k, and the sensor's ack, after a timeout: a
duplicate is a no-op for the planner). The planner runs
with the run's parameters (summary.json beside the bag), with its budgets on the counting clock.
Compared: per plan its id, stamp and primitive ids; per event its stamp, success, plan ids,
primitives and switch samples.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from mi_bringup.bag_io import project_typestore, read_messages
from mi_bringup.flight_report import RecordedEvent, load_flight
from mi_common.cadence import NS_PER_S, Cadence
from mi_common.conversions import time_msg
from mi_common.errors import MiError
from mi_common.ros_runtime import LATCHED, ros_session
from mi_interfaces.msg import (
    AircraftState,
    InterruptionEvent,
    LockstepAck,
    MotionPlan,
    ObstacleArray,
)

ACK_TIMEOUT = 5.0   # [s] wall before state k is sent again
MAX_RESENDS = 3
QUIET_TIME = 0.5    # [s] wall without planner output after the last ack
START_TIMEOUT = 60.0  # [s] wall for the planner to load its libraries and match


class ReplayError(MiError):
    """The replay could not be driven (the planner did not start, match or answer)."""


@dataclass(frozen=True)
class ReplayReport:
    """Recorded and replayed plan keys (plan_id, stamp, primitives) and event keys."""

    recorded_plans: tuple
    replayed_plans: tuple
    recorded_events: tuple
    replayed_events: tuple
    states: int
    wall_time: float

    @property
    def identical(self) -> bool:
        return (self.recorded_plans == self.replayed_plans
                and self.recorded_events == self.replayed_events)

    def lines(self) -> list[str]:
        rate = self.states / max(self.wall_time, 1e-9)
        out = [f'{self.states} states replayed in {self.wall_time:.1f} s ({rate:.0f} states/s)',
               f'plans: {len(self.recorded_plans)} recorded, {len(self.replayed_plans)} replayed',
               f'interruption events: {len(self.recorded_events)} recorded, '
               f'{len(self.replayed_events)} replayed']
        for what, a, b in (('plan', self.recorded_plans, self.replayed_plans),
                           ('event', self.recorded_events, self.replayed_events)):
            for k, (x, y) in enumerate(zip(a, b, strict=False)):
                if x != y:
                    out.append(f'first differing {what} #{k}: recorded {x}, replayed {y}')
                    break
        out.append('identical' if self.identical else 'DIFFERENT')
        return out


def plan_key(plan_id: int, stamp: float, primitives: tuple[int, ...]) -> tuple:
    return (int(plan_id), round(stamp, 6), tuple(int(p) for p in primitives))


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class ReplayDriver(Node):
    """Publishes states and obstacle maps; collects the planner's acks, plans and events."""

    def __init__(self, **kwargs) -> None:
        super().__init__('mi_replay_driver', **kwargs)
        self.state_pub = self.create_publisher(AircraftState, '/aircraft/decision_state', 10)
        self.obstacles_pub = self.create_publisher(ObstacleArray, '/obstacles', LATCHED)
        self.acked = -1
        self.plans: list[tuple] = []
        self.events: list[tuple] = []
        self.last_output = time.monotonic()
        self.ack_sub = self.create_subscription(LockstepAck, '/lockstep/ack', self._ack, 100)
        self.sensor_ack_pub = self.create_publisher(LockstepAck, '/lockstep/ack', 100)
        self.plan_sub = self.create_subscription(
            MotionPlan, '/plan', self._plan, QoSProfile(depth=100))
        self.event_sub = self.create_subscription(
            InterruptionEvent, '/interruptions', self._event, 100)

    def ready(self) -> bool:
        """The planner's endpoints are matched with ours."""
        return (self.state_pub.get_subscription_count() >= 1
                and self.obstacles_pub.get_subscription_count() >= 1
                and self.ack_sub.get_publisher_count() >= 1
                and self.plan_sub.get_publisher_count() >= 1
                and self.event_sub.get_publisher_count() >= 1)

    def _ack(self, msg: LockstepAck) -> None:
        if msg.node == 'mi_planner':
            self.acked = max(self.acked, int(msg.step))

    def _plan(self, msg: MotionPlan) -> None:
        self.last_output = time.monotonic()
        self.plans.append(plan_key(msg.plan_id, _stamp(msg.header),
                                   tuple(s.primitive_id for s in msg.segments)))

    def _event(self, msg: InterruptionEvent) -> None:
        self.last_output = time.monotonic()
        self.events.append(RecordedEvent(
            _stamp(msg.header), bool(msg.success), msg.plan_id_before, msg.plan_id_after,
            msg.from_primitive, msg.from_sample, msg.to_primitive, msg.to_sample).key())


def _inputs(bag: Path) -> tuple[list[tuple[int, int, bytes]], list[tuple[int, int, bytes]]]:
    """(step, stamp [ns], cdr) of every state in step order, (stamp [ns], revision, cdr) of
    every obstacle map."""
    store = project_typestore()
    states, maps = {}, []
    for topic, msgtype, _, data in read_messages(bag, ('/aircraft/state', '/obstacles')):
        msg = store.deserialize_cdr(data, msgtype)
        stamp_ns = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec
        if topic == '/obstacles':
            maps.append((stamp_ns, int(msg.revision), data))
        else:
            states.setdefault(int(msg.step), (stamp_ns, data))
    return [(k, *states[k]) for k in sorted(states)], maps


def _spin_until(executor, condition, timeout: float, what: str, planner) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        early = [e for e in planner.poll() if e.early]
        if early:
            raise ReplayError(f'{early[0].describe()}: {"; ".join(early[0].log_tail[-3:])}')
        if time.monotonic() > deadline:
            raise ReplayError(f'timed out after {timeout:g} s waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


def replay_planner(bag: Path, planner_parameters: dict, log_dir: Path) -> ReplayReport:
    """Drive a fresh planner process through the bag's states (module docstring)."""
    from mi_bringup.launcher import GraphLaunch, Launcher, graph_processes, with_parameters

    record = load_flight(bag)
    states, maps = _inputs(bag)
    spec = with_parameters(graph_processes(GraphLaunch(nodes=('planner',)))[0],
                           dict(planner_parameters, lockstep_ack=True))
    cadence = Cadence(planner_parameters['step_period'])
    sensor = planner_parameters.get('sensor_node', '')
    with ros_session([]) as (context, _), Launcher([spec], log_dir) as planner:
        driver = ReplayDriver(context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(driver)
        try:
            _spin_until(executor, driver.ready, START_TIMEOUT, 'the planner to match', planner)
            started = time.monotonic()
            sent_maps, revision = 0, 0
            for step, stamp_ns, data in states:
                while sent_maps < len(maps) and maps[sent_maps][0] <= stamp_ns:
                    _, revision, map_data = maps[sent_maps]
                    driver.obstacles_pub.publish(map_data)
                    sent_maps += 1
                if not cadence.on_grid(stamp_ns):
                    continue  # not a decision state: the FDM sends it to the controller only
                ack = LockstepAck(node=sensor, step=step, revision=revision)
                ack.header.stamp = time_msg(stamp_ns)
                for attempt in range(MAX_RESENDS + 1):
                    if sensor:  # again on a resend: the first may have gone before a match
                        driver.sensor_ack_pub.publish(ack)
                    driver.state_pub.publish(data)
                    try:
                        _spin_until(executor, lambda s=step: driver.acked >= s, ACK_TIMEOUT,
                                    f'the ack of step {step}', planner)
                        break
                    except ReplayError:
                        if attempt == MAX_RESENDS:
                            raise
            wall = time.monotonic() - started
            _spin_until(executor, lambda: time.monotonic() - driver.last_output >= QUIET_TIME,
                        10.0, 'the planner to go quiet', planner)
        finally:
            executor.shutdown()
            driver.destroy_node()
    recorded_plans = tuple(plan_key(p.plan_id, p.time, p.primitives) for p in record.plans)
    return ReplayReport(recorded_plans, tuple(driver.plans),
                        tuple(e.key() for e in record.events), tuple(driver.events),
                        len(states), wall)
