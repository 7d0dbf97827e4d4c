"""The four-node graph survives SIGKILLed nodes and malformed input (README "Reliability").

Each test flies field seed 3 (tests/test_graph_flight.py) in lockstep with a short lockstep
timeout (50 ms), so that while a node is dead and restarting the FDM steps on without it.
"""

import time

import numpy as np
import pytest
from support.flight import FourNodeFlight

from mi_fdm.conversions import nanoseconds
from mi_fdm.frames import enu_to_ned
from mi_interfaces.msg import FdmStatus
from mi_sensor.conversions import obstacles_from_msg
from mi_sensor.field import field_from_seed
from mi_sensor.geometry import ObstacleSet

pytestmark = [pytest.mark.graph, pytest.mark.slow]

FIELD_SEED = 3


def _ned(points) -> np.ndarray:
    return enu_to_ned(np.array([[p.x, p.y, p.z] for p in points]))


def _finish(flight: FourNodeFlight, graph) -> None:
    """Fly on to the goal line; the flown path never touched a true obstacle."""
    field = field_from_seed(FIELD_SEED)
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
    flight = FourNodeFlight(graph, field_seed=FIELD_SEED)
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
    flight.spin_until_step(1000)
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
    _finish(flight, graph)


def test_controller_kill_flies_the_failsafe_and_recovers(graph):
    flight = FourNodeFlight(graph, field_seed=FIELD_SEED)
    flight.start()
    flight.spin_until_step(300)

    def safe_trim_reached() -> None:
        graph.spin_until(lambda: any('safe_trim' in m.message for m, _ in flight.statuses), 60,
                         'the failsafe safe trim')

    flight.restart('controller', safe_trim_reached)
    graph.spin_until(lambda: any('commands resumed' in m.message for m, _ in flight.statuses),
                     60, 'commands resumed')
    events = [(m.status, m.message.split(':')[0], m.step) for m, _ in flight.statuses
              if 'failsafe' in m.message or 'resumed' in m.message]
    (hold, hold_text, hold_step), (trim, trim_text, trim_step), (back, _, back_step) = events[:3]
    assert (hold, hold_text) == (FdmStatus.FAILSAFE, 'failsafe hold')
    assert (trim, trim_text) == (FdmStatus.FAILSAFE, 'failsafe safe_trim')
    assert back == FdmStatus.RUNNING and back_step > trim_step
    assert trim_step - hold_step == 100  # failsafe_hold 1 s at 100 Hz
    # the last command answered a state 0.5 s (command_timeout) before the hold began
    assert 300 <= hold_step - 51 <= flight.step()
    _finish(flight, graph)
