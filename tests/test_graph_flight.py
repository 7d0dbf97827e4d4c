"""The four nodes (FDM, sensor, planner, controller) as four OS processes fly a field.

Lockstep pacing waits for the controller's command and for the sensor's and the planner's
acknowledgement of every state, so the planner's decisions land at the sim time they were made.
Field seed 3 is one that needs maneuver interruption: the kinematic harness with interruption
off collides at about 310 m, with it on the aircraft crosses (tests/test_harness.py covers the
harness itself). Here the real graph, lockstep-paced, must plan, interrupt at least once and
cross the 750 m field without touching an obstacle.
"""

import numpy as np
import pytest
from support.flight import LATCHED

from mi_common.frames import enu_to_ned
from mi_interfaces.msg import AircraftState, InterruptionEvent, MotionPlan
from mi_sensor.field import field_from_seed

pytestmark = [pytest.mark.graph, pytest.mark.slow]

FIELD_SEED = 3
ALTITUDE = 50.0  # [m] the field's start altitude
MAX_STEPS = 6000  # 60 s of sim time at 100 Hz


def test_four_node_graph_crosses_a_field_with_an_interruption(graph):
    field = field_from_seed(FIELD_SEED)
    assert field.start_altitude == ALTITUDE
    states = graph.collect('/aircraft/state', AircraftState)
    plans = graph.collect('/plan', MotionPlan, LATCHED)
    events = graph.collect('/interruptions', InterruptionEvent)
    graph.start(graph.module('mi_sensor.sensor_node', '--ros-args', '-p',
                             f'field_seed:={FIELD_SEED}', '-p', 'lockstep_ack:=true'), 'sensor')
    planner = graph.start(graph.module('mi_planner.planner_node', '--ros-args', '-p',
                                       'lockstep_ack:=true'), 'planner')
    controller = graph.start(graph.module('mi_controller.controller_node'), 'controller')
    graph.wait_for_publishers('/plan')
    graph.wait_for_subscribers('/aircraft/state', count=4)  # sensor, planner, controller, test
    fdm = graph.start(graph.module('mi_fdm.fdm_node', '--ros-args', '-p', 'pacing:=lockstep',
                                   '-p', f'initial_altitude:={ALTITUDE}', '-p',
                                   f'max_steps:={MAX_STEPS}', '-p',
                                   'lockstep_acks:=[mi_sensor_node,mi_planner]'), 'fdm')

    def crossed() -> bool:
        return bool(states) and states[-1][0].position.y >= field.length

    graph.spin_until(lambda: crossed() or fdm.returncode is not None, 240, 'the goal line')
    for process in (fdm, planner, controller):
        assert process.returncode is None, process.describe()
    assert crossed()
    assert plans, 'no plan was published'
    successes = [m for m, _ in events if m.success]
    assert successes, 'no maneuver interruption happened'
    assert all(m.t_ab < 2.5 for m in successes)
    # the flown path never touched a true obstacle of the field
    path = enu_to_ned(np.array([[m.position.x, m.position.y, m.position.z]
                                for m, _ in states]))
    assert field.obstacle_set().first_collision(path, 0.0) is None
    assert np.all(-path[:, 2] > 10.0)  # and stayed well above the ground
