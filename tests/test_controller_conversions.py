"""mi_controller.conversions: MotionPlan, AircraftState and TrackingError messages."""

import pytest
from geometry_msgs.msg import Point
from numpy.testing import assert_allclose

from mi_common.conversions import aircraft_state_msg, flight_state_from_msg
from mi_common.errors import InvalidMessageError, InvalidStateError, MiError
from mi_common.frames import ned_to_enu
from mi_controller.controller import DEFAULT_SETTINGS, outer_loop
from mi_controller.conversions import (
    MAX_PLAN_SAMPLES,
    reference_from_msg,
    tracking_error_msg,
)
from mi_controller.scenarios import build_scenario, flight_state
from mi_controller.settling import offset_state
from mi_fdm.simulator import observe_state
from mi_fdm.trim import trim
from mi_interfaces.msg import MotionPlan, PrimitiveSegment, ReferenceSample


def _plan(reference):
    plan = MotionPlan(plan_id=7, sample_period=0.02,
                      segments=[PrimitiveSegment(last_sample=len(reference.time) - 1)])
    for k, (t, p, x, c) in enumerate(zip(reference.time, ned_to_enu(reference.position),
                                         reference.state, reference.controls, strict=True)):
        plan.samples.append(ReferenceSample(
            time=float(t), sample=k, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            alpha=x[0], beta=x[1], roll=x[2], pitch=x[3], heading=x[4], u=x[5],
            roll_rate=x[6], pitch_rate=x[7], yaw_rate=x[8], elevator=c[0], aileron=c[1],
            rudder=c[2], throttle=c[3]))
    return plan


def test_motion_plan_round_trip():
    reference = build_scenario('transition', duration=8.0).reference
    back = reference_from_msg(_plan(reference))
    for name in ('time', 'position', 'state', 'controls'):
        assert_allclose(getattr(back, name), getattr(reference, name), atol=1e-12)
    with pytest.raises(MiError, match='samples'):
        reference_from_msg(MotionPlan(plan_id=3))


@pytest.mark.parametrize(('field', 'spoil'), [
    ('samples.roll', lambda plan: setattr(plan.samples[5], 'roll', float('nan'))),
    ('samples.time', lambda plan: setattr(plan.samples[5], 'time', plan.samples[4].time)),
    ('samples.segment', lambda plan: setattr(plan.samples[3], 'segment', 1)),
    ('samples.sample', lambda plan: setattr(plan.samples[3], 'sample', 10_000)),
    ('segments', lambda plan: plan.segments.clear()),
    ('segments.origin.x', lambda plan: setattr(plan.segments[0].origin, 'x', float('inf'))),
    ('samples', lambda plan: plan.samples.extend(plan.samples[-1:] * MAX_PLAN_SAMPLES)),
    ('sample_period', lambda plan: setattr(plan, 'sample_period', -0.02)),
])
def test_malformed_plans_are_refused_naming_the_field(field, spoil):
    plan = _plan(build_scenario('transition', duration=2.0).reference)
    spoil(plan)
    with pytest.raises(InvalidMessageError) as caught:
        reference_from_msg(plan)
    assert caught.value.field == field


def test_aircraft_state_gives_the_same_flight_state_as_the_fdm():
    level = trim(22.0)
    state = offset_state(offset_state(level.state, 2, 0.3), 1, 0.05)  # banked, sideslipping
    state[:3] = [10.0, -20.0, -120.0]
    observation = observe_state(state)
    msg = aircraft_state_msg(state, observation, level.controls, 5, 0, 'map', 'base_link')
    got, want = flight_state_from_msg(msg), flight_state(observation)
    for name in ('position', 'velocity', 'state'):
        assert_allclose(getattr(got, name), getattr(want, name), atol=1e-12)
    msg.alpha = float('nan')
    with pytest.raises(InvalidStateError, match='non-finite'):
        flight_state_from_msg(msg)


def test_tracking_error_message_is_enu():
    scenario = build_scenario('line', duration=4.0)  # 20 m right (east), 10 m below
    aircraft = flight_state(observe_state(scenario.state))
    tracking = outer_loop(DEFAULT_SETTINGS, 0.0, aircraft, scenario.reference).tracking
    msg = tracking_error_msg(tracking, plan_id=7, stamp_ns=1_500_000_000, frame_id='map')
    # Reference minus aircraft: 20 m west and 10 m up in ENU.
    assert (msg.position_error.x, msg.position_error.y, msg.position_error.z) == \
        pytest.approx((-20.0, 0.0, 10.0), abs=1e-9)
    assert msg.cross_track_error == pytest.approx(20.0)
    assert msg.header.stamp.sec == 1 and msg.header.stamp.nanosec == 500_000_000
    assert list(msg.state_error) == pytest.approx(list(tracking.state_error))
