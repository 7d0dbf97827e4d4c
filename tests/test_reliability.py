"""The four-node graph survives SIGKILLed nodes and malformed input (README "Reliability").

Each test flies field seed 3 (tests/test_graph_flight.py) in lockstep with a short lockstep
timeout (50 ms), so that while a node is dead and restarting the FDM steps on without it.
"""

import copy
import time

import numpy as np
import pytest
from support.flight import FUZZ_FRAME, LATCHED, NODE_NAMES, FourNodeFlight

from mi_common.conversions import CONTROL_FIELDS, STATE_FIELDS, nanoseconds
from mi_common.frames import enu_to_ned
from mi_interfaces.msg import (
    AircraftState,
    ControlSurfaces,
    FdmStatus,
    LockstepAck,
    MotionPlan,
    ObstacleArray,
    PrimitiveSegment,
    TrackingError,
)
from mi_interfaces.msg import Obstacle as ObstacleMsg
from mi_planner.planner_node import MAX_OBSTACLES
from mi_planner.profile import REPORTED
from mi_sensor.conversions import obstacles_from_msg
from mi_sensor.field import FieldSettings, field_from_seed
from mi_sensor.geometry import ObstacleSet

pytestmark = [pytest.mark.graph, pytest.mark.slow]

FIELD_SEED = 3
FUZZ_MESSAGES = 2500
FUZZ_STEPS = 2500  # [FDM steps] the fuzzing is spread over the first 25 s of the ~34 s flight
# the state topic each node takes: the sensor and the planner only the decision states
STATE_TOPIC = {'sensor': 'aircraft/decision_state', 'planner': 'aircraft/decision_state',
               'controller': 'aircraft/state'}
# A sensor, planner or controller restart lands at a step that depends on the machine's load,
# and with it how far the aircraft drifts off the plan, so the rest of such a flight is not
# reproducible; on a sparser field of the same seed (2 columns, 1 wall) the goal line without a
# collision tests the recovery, not the planner's dead ends. (An FDM resume is bit for bit.)
RESTART_FIELD = FieldSettings(circle_count=2, segment_count=1)


def _restart_flight(graph) -> FourNodeFlight:
    return FourNodeFlight(graph, field_seed=FIELD_SEED, sensor_params={
        'circle_count': RESTART_FIELD.circle_count,
        'segment_count': RESTART_FIELD.segment_count})


def _ned(points) -> np.ndarray:
    return enu_to_ned(np.array([[p.x, p.y, p.z] for p in points]))


def _finish(flight: FourNodeFlight, graph, field_settings: FieldSettings | None = None) -> None:
    """Fly on to the goal line with every process alive; the flown path never touched a true
    obstacle."""
    field = field_from_seed(FIELD_SEED, field_settings or FieldSettings())
    graph.spin_until(lambda: flight.crossed(field.length) or flight.fdm_stopped(), 240,
                     'the goal line')
    assert flight.crossed(field.length)
    for process in flight.processes.values():
        assert process.returncode is None, process.describe()
    path = _ned([m.position for m in flight.flown()])
    assert field.obstacle_set().first_collision(path, 0.0) is None
    assert np.all(-path[:, 2] > 10.0)


def _known(flight: FourNodeFlight) -> ObstacleSet:
    """Every obstacle any received map held (what the planner must keep knowing)."""
    known = {}
    for msg, _ in flight.maps:
        known.update((o.id, o) for o in obstacles_from_msg(msg))
    return ObstacleSet(known.values())


def test_sensor_and_planner_restarts_keep_the_flight_going(graph):
    flight = _restart_flight(graph)
    flight.start()
    graph.spin_until(lambda: flight.step() >= 300 and any(m.obstacles for m, _ in flight.maps),
                     60, 'a map with obstacles')

    # Sensor: killed, dead for 40 steps, restarted: it starts over from an empty map, the
    # planner keeps what it knew (its plans stay clear of the obstacles seen before).
    known_before = _known(flight)
    received = flight.health('planner').get('received', {}).get('obstacles', 0)
    flight.restart('sensor', lambda: flight.spin_until_step(flight.step() + 40))
    graph.spin_until(lambda: flight.health('planner').get('received', {}).get('obstacles', 0)
                     > received, 30, 'the restarted sensor\'s first map at the planner')
    assert flight.maps[-1][0].revision >= 0  # the restarted sensor publishes again

    # Planner: killed and restarted mid-flight; its first plan starts at the aircraft's pose of
    # the first state it answered, within 1 s of sim time, and clears every known obstacle.
    # Killed at step 600, 90 m before the wall it must plan around: a planner killed while the
    # aircraft passes within the bumper of an obstacle cannot plan until it is out of it (README
    # Reliability), which is the planner's limit, not this recovery.
    flight.spin_until_step(600)
    plans_before = len(flight.plans)
    restarted_ns = time.time_ns()  # the receive stamps are of the system clock
    planner = flight.restart('planner')

    def answered() -> list:
        return [m for m, received in flight.acks
                if m.node == 'mi_planner' and received > restarted_ns]

    graph.spin_until(lambda: len(flight.plans) > plans_before and answered(), 60,
                     'a plan and an ack after the restart')
    plan, _ = flight.plans[plans_before]
    stamp = nanoseconds(plan.header.stamp) * 1e-9
    assert stamp - nanoseconds(answered()[0].header.stamp) * 1e-9 <= 1.0
    assert any('started mid-flight' in line for line in planner.stderr().splitlines())
    state = next(m for m in flight.flown() if m.step == round(stamp * 100))
    start = _ned([plan.samples[0].position])[0]
    assert np.linalg.norm(start - _ned([state.position])[0]) < 1.0
    for obstacles in (known_before, _known(flight)):
        assert obstacles.first_collision(_ned([s.position for s in plan.samples]), 0.0) is None
    _finish(flight, graph, RESTART_FIELD)


def test_controller_kill_flies_the_failsafe_and_recovers(graph):
    flight = _restart_flight(graph)
    errors = graph.collect('/tracking_error', TrackingError)
    flight.start()
    flight.spin_until_step(300)

    def failsafe_steps() -> list[tuple[int, str, int]]:
        return [(m.status, m.message.split(':')[0], m.step) for m, _ in flight.statuses
                if 'failsafe' in m.message or 'resumed' in m.message]

    def planned_in_failsafe() -> bool:
        steps = failsafe_steps()
        return bool(steps) and any(round(nanoseconds(p.header.stamp) * 1e-7) >= steps[0][2]
                                   for p, _ in flight.plans)

    def failsafe_replanned() -> None:
        # The safe trim flies level, off the plan: once the aircraft is half the bumper off the
        # reference, the planner re-plans from its pose (README Reliability). The restart
        # waits for that plan, so the restarted controller finds a plan near the aircraft
        # however long the start of its process takes on this machine.
        graph.spin_until(lambda: any('safe_trim' in m.message for m, _ in flight.statuses)
                         and planned_in_failsafe(), 60, 'the failsafe safe trim and a plan '
                         'from the aircraft\'s pose')

    controller = flight.restart('controller', failsafe_replanned)
    graph.spin_until(lambda: any('commands resumed' in m.message for m, _ in flight.statuses),
                     60, 'commands resumed')
    (hold, hold_text, hold_step), (trim, trim_text, trim_step), (back, _, back_step) = \
        failsafe_steps()[:3]
    assert (hold, hold_text) == (FdmStatus.FAILSAFE, 'failsafe hold')
    assert (trim, trim_text) == (FdmStatus.FAILSAFE, 'failsafe safe_trim')
    assert back == FdmStatus.RUNNING and back_step > trim_step
    assert trim_step - hold_step == 100  # failsafe_hold 1 s at 100 Hz
    # the last command answered a state 0.5 s (command_timeout) before the hold began
    assert 299 <= hold_step - 51 <= flight.step()  # killed after state 300 was seen
    # the restarted controller gets the latched plan as a late joiner (it holds its first state
    # unanswered until then: mi_common.ros_runtime.LatchedWait)
    graph.spin_until(lambda: any(']: plan ' in line for line in controller.stderr().splitlines()),
                     15, 'the restarted controller to log the latched plan')
    _finish(flight, graph, RESTART_FIELD)
    assert 'FDM failsafe at step' in flight.processes['planner'].stderr()
    # From 10 s after the commands resumed on, the aircraft is back within half the bumper of
    # its reference, where the planner plans from the reference again, not from the aircraft's
    # pose. (Where a restart lands depends on the machine's load, and with it the rest of the
    # route; the steady error of a route's maneuvers ranged from 0.9 m to 2.2 m over runs.)
    after = [m.position_error_norm for m, _ in errors
             if nanoseconds(m.header.stamp) * 1e-9 >= back_step * 0.01 + 10.0]
    half_bumper = 0.5 * REPORTED.replanner.bumper
    assert len(after) >= 100 and max(after) < half_bumper, np.percentile(after, [50, 90, 100])


def test_fdm_kill_resumes_the_flight_from_its_checkpoint(graph, tmp_path):
    # The same command line for the first start and the restart: resume a checkpoint if any.
    checkpoint = tmp_path / 'fdm.checkpoint'
    # the planner's budgets on mi run's counting clock: a lockstep flight resumed bit for bit
    # is the flight without the kill, whatever the machine's load
    flight = FourNodeFlight(graph, field_seed=FIELD_SEED,
                            fdm_params={'checkpoint': str(checkpoint), 'resume': 'true'},
                            planner_params={'clock_tick': REPORTED.clock_tick})
    flight.start()
    flight.spin_until_step(600)
    before = []

    def drained() -> None:  # what reached us from the killed FDM
        graph.spin_for(0.5)
        before.extend(flight.flown())

    fdm = flight.restart('fdm', drained)
    seen = {m.step: m for m in before}
    last = max(seen)
    graph.spin_until(lambda: flight.step() > last + 200, 60, 'the resumed flight')
    assert any('resumed from checkpoint' in line for line in fdm.stderr().splitlines())
    after = flight.flown()[len(before):]
    first = after[0]
    # The checkpoint is written before its state goes out: the flight goes on from the last
    # state anyone saw (or the one after it, if the kill fell between the two)...
    assert last <= first.step <= last + 2, (last, first.step)
    assert nanoseconds(first.header.stamp) == first.step * 10_000_000
    gap = np.linalg.norm(_ned([first.position])[0] - _ned([seen[last].position])[0])
    assert gap <= 0.5 * (first.step - last) + 1e-9  # 22 m/s: 0.22 m per step
    # ...bit for bit: a state published again after the restart is the one sent before
    for m in after:
        if m.step in seen:
            assert (m.position, m.velocity, m.orientation) == \
                (seen[m.step].position, seen[m.step].velocity, seen[m.step].orientation)
    steps = sorted({m.step for m in after})
    assert steps == list(range(first.step, steps[-1] + 1))  # numbering goes on, no gaps
    print(f'FDM killed after state {last}, resumed at {first.step}, position gap {gap:.3f} m')
    _finish(flight, graph)
    # nobody saw time go back
    for name, topic in STATE_TOPIC.items():
        assert f'{topic}.header.stamp' not in flight.health(name).get('dropped', {})


class Fuzzer:
    """Seeded malformed messages on every topic the nodes subscribe to (never a valid one)."""

    def __init__(self, graph, flight: FourNodeFlight, seed: int) -> None:
        node = graph.node
        self.flight = flight
        self.rng = np.random.default_rng(seed)
        self.pubs = {
            'controls': node.create_publisher(ControlSurfaces, '/controls', 10),
            'lockstep/ack': node.create_publisher(LockstepAck, '/lockstep/ack', 10),
            'aircraft/state': node.create_publisher(AircraftState, '/aircraft/state', 10),
            'aircraft/decision_state': node.create_publisher(
                AircraftState, '/aircraft/decision_state', 10),
            'obstacles': node.create_publisher(ObstacleArray, '/obstacles', LATCHED),
            'plan': node.create_publisher(MotionPlan, '/plan', LATCHED),
        }
        self.sent = dict.fromkeys(self.pubs, 0)
        # plans and 10 002-obstacle maps are costly to check: they come less often
        self.kinds = [self.nan_controls, self.stale_controls, self.foreign_ack, self.future_ack,
                      self.nan_state, self.old_state] * 4 + [self.bad_map] * 3 + [self.bad_plan]
        self.oversized = ObstacleArray(revision=10**6, obstacles=[
            ObstacleMsg(id=900 + i, type=ObstacleMsg.CIRCLE, radius=10.0)
            for i in range(MAX_OBSTACLES + 2)])
        self.plans: list[MotionPlan] = []

    def total(self) -> int:
        return sum(self.sent.values())

    def publish(self) -> None:
        topic, msg = self.kinds[self.rng.integers(len(self.kinds))]()
        self.pubs[topic].publish(msg)
        self.sent[topic] += 1

    def _bad(self) -> float:
        return float(self.rng.choice([np.nan, np.inf, -np.inf]))

    def nan_controls(self):
        msg = ControlSurfaces(step=max(self.flight.step(), 0), throttle=0.5)
        setattr(msg, str(self.rng.choice(CONTROL_FIELDS)), self._bad())
        return 'controls', msg

    def stale_controls(self):  # finite, but answering a state long gone
        return 'controls', ControlSurfaces(step=max(self.flight.step() - 50, 0), elevator=0.4,
                                           throttle=1.0)

    def foreign_ack(self):
        return 'lockstep/ack', LockstepAck(node='mi_intruder', step=max(self.flight.step(), 0))

    def future_ack(self):
        return 'lockstep/ack', LockstepAck(node=str(self.rng.choice(['mi_planner',
                                                                     'mi_sensor_node'])),
                                           step=self.flight.step() + 1000)

    def _state(self) -> AircraftState:
        msg = copy.deepcopy(self.flight.flown()[-1])
        msg.child_frame_id = FUZZ_FRAME
        return msg

    def nan_state(self):
        msg = self._state()
        name = str(self.rng.choice(STATE_FIELDS))
        parent, _, leaf = name.rpartition('.')
        setattr(getattr(msg, parent) if parent else msg, leaf, self._bad())
        return self._state_topic(), msg

    def old_state(self):  # finite, stamped 2 s back: it must not move anybody
        msg = self._state()
        msg.header.stamp.sec = max(msg.header.stamp.sec - 2, 0)
        msg.position.y -= 200.0
        return self._state_topic(), msg

    def _state_topic(self) -> str:
        return str(self.rng.choice(['aircraft/state', 'aircraft/decision_state']))

    def bad_map(self):
        obstacles = [ObstacleMsg(id=900 + i, type=ObstacleMsg.CIRCLE, radius=10.0)
                     for i in range(3)]
        obstacles[0].center.y = 400.0  # would block the goal line if accepted
        spoil = self.rng.integers(5)
        if spoil == 0:
            obstacles[0].radius = -float(self.rng.uniform(1, 50))
        elif spoil == 1:
            obstacles[0].center.x = self._bad()
        elif spoil == 2:
            obstacles[1].type = 7
        elif spoil == 3:
            obstacles[2].id = obstacles[0].id
        else:
            return 'obstacles', self.oversized
        return 'obstacles', ObstacleArray(revision=10**6, obstacles=obstacles)

    def bad_plan(self):
        if not self.plans:  # from a replan stamped after 1 s (the planner's, not our own)
            real = [m for m, _ in self.flight.plans if 1 <= m.header.stamp.sec < 3600]
            if not real:
                return self.bad_map()
            self.plans = [self._spoiled(real[-1], spoil) for spoil in range(8)]
        return 'plan', self.plans[self.rng.integers(len(self.plans))]

    def _spoiled(self, plan: MotionPlan, spoil: int) -> MotionPlan:
        plan = copy.deepcopy(plan)
        if spoil == 0:
            plan.header.stamp.sec = 0  # an old plan, stamped before the current one
        elif spoil == 1:
            plan.samples[len(plan.samples) // 2].segment = len(plan.segments)
        elif spoil == 2:
            plan.samples[1].sample = plan.segments[plan.samples[1].segment].last_sample + 7
        elif spoil == 3:
            plan.samples[-1].roll = self._bad()
        elif spoil == 4:
            plan.samples = plan.samples[:1]
        elif spoil == 5:  # self-consistent, but of another library
            plan.library_id = 'f' * 16
        elif spoil == 6:  # a primitive the library has not
            plan.segments[-1].primitive_id = 60_000
        else:  # samples past the end of the library's maneuver (the plan's own check passes)
            segment = next((s for s in plan.segments if s.kind != PrimitiveSegment.TRIM), None)
            if segment is None:  # (a plan of trims only: refused for another reason)
                plan.library_id = 'f' * 16
            else:
                segment.last_sample = 100_000
        if spoil:
            plan.header.stamp.sec += 3600  # newest of all: only the content may refuse it
        return plan


def test_thousands_of_malformed_messages_do_not_stop_the_flight(graph):
    # the sparser field too: the planner's wall-clock budgets make its plans depend on the load
    # (and the fuzzing adds to it), and on the dense field one variant meets a dead end at the
    # wall (a CI dry run); the test is about the malformed input, not the planner's dead ends
    flight = _restart_flight(graph)
    fuzzer = Fuzzer(graph, flight, seed=8)
    flight.start()
    graph.spin_until(lambda: flight.step() >= 100 and flight.plans, 60, 'the first plan')
    field = field_from_seed(FIELD_SEED)

    def fuzzing() -> bool:
        # paced by the flight's steps, not by this process' spins: the graph's speed (about 10x
        # real time) and the host's load set how many spins a flight lasts
        due = min(FUZZ_MESSAGES, FUZZ_MESSAGES * flight.step() // FUZZ_STEPS)
        while fuzzer.total() < due:
            fuzzer.publish()
        return flight.crossed(field.length) or flight.fdm_stopped()

    graph.spin_until(fuzzing, 240, 'the goal line under fuzzing')
    assert fuzzer.total() >= 2000, fuzzer.sent
    _finish(flight, graph, RESTART_FIELD)
    graph.spin_for(1.5)  # one more ~/health period
    dropped = {name: flight.health(name).get('dropped', {}) for name in NODE_NAMES}
    assert {'controls.step', 'lockstep/ack.node', 'lockstep/ack.step'} <= set(dropped['fdm'])
    assert any(k.startswith('controls.') and k != 'controls.step' for k in dropped['fdm'])
    for name, topic in STATE_TOPIC.items():
        assert f'{topic}.header.stamp' in dropped[name], dropped[name]
        assert any(k.startswith(f'{topic}.') and k != f'{topic}.header.stamp'
                   for k in dropped[name]), dropped[name]
        assert sum(n for k, n in dropped[name].items() if k.startswith(f'{topic}.')) <= \
            fuzzer.sent[topic]
    assert {'obstacles.obstacles', 'obstacles.obstacles.radius', 'obstacles.obstacles.center.x',
            'obstacles.obstacles.type', 'obstacles.obstacles.id'} <= set(dropped['planner'])
    assert {'plan.header.stamp', 'plan.samples.segment', 'plan.samples.sample',
            'plan.samples.roll', 'plan.samples', 'plan.library_id', 'plan.segments.primitive_id',
            'plan.segments.last_sample'} <= set(dropped['controller'])
    print('fuzz messages sent:', fuzzer.sent, 'dropped:', dropped)
