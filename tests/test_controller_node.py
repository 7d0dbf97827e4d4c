"""mi_controller_node as a process: lockstep flight with the FDM node, bad input, plans."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point
from support.flight import LATCHED

from mi_common.conversions import aircraft_state_msg, time_msg
from mi_common.frames import ned_to_enu
from mi_controller.scenarios import build_scenario
from mi_fdm.simulator import observe_state
from mi_fdm.trim import trim
from mi_interfaces.msg import (
    AircraftState,
    ControlSurfaces,
    MotionPlan,
    PrimitiveSegment,
    ReferenceSample,
    TrackingError,
)

pytestmark = pytest.mark.graph
STEPS = 2000  # 20 s of sim time at 100 Hz


def _controller(graph):
    return graph.start(graph.module('mi_controller.controller_node'), 'controller')


def test_fdm_and_controller_processes_hold_level_flight_for_20_s(graph):
    fdm = graph.start(graph.module('mi_fdm.fdm_node', '--ros-args', '-p', 'pacing:=lockstep',
                                   '-p', f'max_steps:={STEPS}'), 'fdm')
    states = graph.collect('/aircraft/state', AircraftState)
    errors = graph.collect('/tracking_error', TrackingError)
    graph.wait_for_match(states)
    controller = _controller(graph)
    graph.spin_until(lambda: states and states[-1][0].step >= STEPS, 120, f'state {STEPS}')
    graph.spin_until(lambda: errors and errors[-1][0].header.stamp.sec >= 19, 10, 'errors')
    assert fdm.returncode is None and controller.returncode is None
    msgs = [m for m, _ in states]
    assert msgs[-1].header.stamp.sec == 20
    up = np.array([m.position.z for m in msgs])
    east = np.array([m.position.x for m in msgs])
    airspeed = np.array([m.airspeed for m in msgs])
    roll = np.array([m.roll for m in msgs])
    assert np.abs(up - 100.0).max() < 0.5
    assert np.abs(east).max() < 0.5
    assert np.abs(airspeed - 22.0).max() < 0.2
    assert np.abs(roll).max() < math.radians(1.0)
    assert max(m.position_error_norm for m, _ in errors) < 0.5


def _state_msg(step, state, controls):
    return aircraft_state_msg(state, observe_state(state), controls, step, step * 10_000_000,
                              'map', 'base_link')


def test_bad_states_and_plans_are_ignored_and_plans_are_tracked(graph):
    controller = _controller(graph)
    level = trim(22.0)
    states = graph.node.create_publisher(AircraftState, '/aircraft/state', 10)
    plans = graph.node.create_publisher(MotionPlan, '/plan', LATCHED)
    controls = graph.collect('/controls', ControlSurfaces)
    errors = graph.collect('/tracking_error', TrackingError)
    graph.wait_for_match(states)
    graph.wait_for_match(plans)
    graph.wait_for_match(controls)

    bad = _state_msg(1, level.state, level.controls)
    bad.alpha = math.nan
    states.publish(bad)
    states.publish(_state_msg(2, level.state, level.controls))
    graph.spin_until(lambda: len(controls) >= 1, 10, 'the answer to state 2')
    graph.spin_for(0.2)
    assert [m.step for m, _ in controls] == [2]  # state 1 was not answered
    # Before any plan: level hold at 22 m/s from the first state, so the trim is answered
    # with the trim controls.
    first = controls[0][0]
    assert [first.elevator, first.aileron, first.rudder, first.throttle] == pytest.approx(
        list(level.controls), abs=1e-6)

    plans.publish(MotionPlan(plan_id=4))  # no samples: ignored
    # A plan of the line scenario, stamped at 0.02 s: the aircraft is 20 m left of it.
    reference = build_scenario('line', duration=4.0).reference
    plan = MotionPlan(plan_id=5, sample_period=0.02, segments=[PrimitiveSegment()])
    plan.header.stamp = time_msg(20_000_000)
    for t, p, x in zip(reference.time, ned_to_enu(reference.position + [0.0, 20.0, 0.0]),
                       reference.state, strict=True):
        plan.samples.append(ReferenceSample(
            time=float(t), position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            alpha=x[0], beta=x[1], roll=x[2], pitch=x[3], heading=x[4], u=x[5],
            roll_rate=x[6], pitch_rate=x[7], yaw_rate=x[8], elevator=level.controls[0],
            throttle=level.controls[3]))
    plans.publish(plan)
    graph.spin_until(lambda: any('plan 5' in line for line in controller.stderr().splitlines()),
                     10, 'the plan logged')
    states.publish(_state_msg(3, level.state, level.controls))
    graph.spin_until(lambda: any(m.step == 3 for m, _ in controls)
                     and any(m.header.stamp.nanosec == 30_000_000 for m, _ in errors),
                     10, 'the answer to state 3 and its tracking error')
    answer = next(m for m, _ in controls if m.step == 3)
    error = next(m for m, _ in errors if m.header.stamp.nanosec == 30_000_000)
    assert error.plan_id == 5 and error.reference_time == pytest.approx(0.01)
    assert error.cross_track_error == pytest.approx(20.0, abs=0.3)
    assert error.blend == 1.0
    assert answer.aileron > 0.0  # the path is to the right: roll right
    assert controller.returncode is None
    log = controller.stderr()
    assert 'dropped aircraft/state.alpha' in log and 'dropped plan.samples' in log
