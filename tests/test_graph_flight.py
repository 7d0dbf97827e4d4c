"""The four nodes (FDM, sensor, planner, controller) as four OS processes fly a field.

Lockstep pacing waits for the controller's command on every state and, on the decision states
(every 10th), for the sensor's and the planner's acknowledgement, wired as `mi run` does: the
planner decides on the sensor's map of the state, the controller flies that plan from it.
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
                                       'lockstep_ack:=true', '-p',
                                       'sensor_node:=mi_sensor_node'), 'planner')
    controller = graph.start(graph.module('mi_controller.controller_node', '--ros-args', '-p',
                                          'planner_node:=mi_planner'), 'controller')
    graph.wait_for_publishers('/plan', timeout=60)  # the planner loads its libraries
    graph.wait_for_subscribers('/aircraft/state', count=2)  # controller, test
    graph.wait_for_subscribers('/aircraft/decision_state', count=2)  # sensor, planner
    graph.wait_for_subscribers('/lockstep/ack', count=2)  # planner, controller
    fdm = graph.start(graph.module('mi_fdm.fdm_node', '--ros-args', '-p', 'pacing:=lockstep',
                                   '-p', f'initial_altitude:={ALTITUDE}', '-p',
                                   f'max_steps:={MAX_STEPS}', '-p',
                                   'lockstep_acks:=[mi_sensor_node,mi_planner]', '-p',
                                   'wait_for_subscribers:=4'), 'fdm')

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
