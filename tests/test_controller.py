"""mi_controller: eq. 2, L1 guidance, the blend, anti-windup and the reference, on hand values."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from mi_common.errors import InvalidStateError
from mi_common.flight_state import FlightState
from mi_controller.controller import (
    ControllerSettings,
    PrimitiveTracker,
    blend_weight,
    euler_rate_matrix,
    l1_acceleration,
    l1_distance,
    outer_loop,
    state_feedback,
)
from mi_controller.errors import ControllerError
from mi_controller.reference import Reference

V = 22.0
G = 9.80665
DEG = np.pi / 180


def straight_reference(duration=20.0, period=0.1, heading=0.0, speed=V):
    """Level straight flight along `heading` from the origin at 100 m altitude."""
    t = np.arange(0.0, duration + period / 2, period)
    direction = np.array([np.cos(heading), np.sin(heading), 0.0])
    position = t[:, None] * speed * direction + np.array([0.0, 0.0, -100.0])
    state = np.tile([0.03, 0.0, 0.0, 0.03, heading, speed, 0.0, 0.0, 0.0], (len(t), 1))
    controls = np.tile([0.01, 0.0, 0.0, 0.3], (len(t), 1))
    return Reference(time=t, position=position, state=state, controls=controls)


def circle_reference(radius=80.0, duration=20.0, period=0.05, speed=V):
    """Level right-hand circle about the origin: starts at (0, -radius) heading north."""
    t = np.arange(0.0, duration + period / 2, period)
    omega = speed / radius
    angle = omega * t  # clockwise seen from above: NED (north, east) turns right
    position = np.column_stack([radius * np.sin(angle), -radius * np.cos(angle),
                                np.full_like(t, -100.0)])
    phi = np.arctan(speed * omega / G)
    psi = np.arctan2(np.sin(angle), np.cos(angle))
    state = np.column_stack([
        np.full_like(t, 0.05), np.zeros_like(t), np.full_like(t, phi), np.full_like(t, 0.05),
        psi, np.full_like(t, speed), np.zeros_like(t), np.full_like(t, omega * np.sin(phi)),
        np.full_like(t, omega * np.cos(phi))])
    controls = np.tile([0.0, 0.0, 0.0, 0.4], (len(t), 1))
    return Reference(time=t, position=position, state=state, controls=controls)


def flight(position, heading, speed=V, state=None, climb=0.0):
    velocity = speed * np.array([np.cos(heading) * np.cos(climb),
                                 np.sin(heading) * np.cos(climb), -np.sin(climb)])
    if state is None:
        state = [0.03, 0.0, 0.0, 0.03, heading, speed, 0.0, 0.0, 0.0]
    return FlightState(position=np.asarray(position, float), velocity=velocity,
                       state=np.asarray(state, float))


# --- eq. 2 ---

def test_eq2_matrix_hand_values():
    m = euler_rate_matrix(30 * DEG, 20 * DEG)
    s20, c20 = 0.3420201433, 0.9396926208
    assert_allclose(m, [[1, 0, -s20, 0],
                        [0, np.sqrt(3) / 2, 0.5 * c20, 0],
                        [0, -0.5, np.sqrt(3) / 2 * c20, 0],
                        [0, 0, 0, 1]], atol=1e-9)
    assert_allclose(euler_rate_matrix(0.0, 0.0), np.eye(4))


def test_eq2_maps_euler_rates_to_body_rates_of_a_level_turn():
    # Level turn at bank phi, turn rate psi_dot: q = psi_dot sin phi, r = psi_dot cos phi.
    phi, psi_dot = 40 * DEG, 0.3
    body = euler_rate_matrix(phi, 0.0) @ [0.0, 0.0, psi_dot, 0.0]
    assert_allclose(body[:3], [0.0, psi_dot * np.sin(phi), psi_dot * np.cos(phi)])


def test_state_feedback_hand_values_and_heading_wrap():
    gains = np.array([4.0, 3.0, 1.0, 0.5])
    out = state_feedback(gains, 30 * DEG, 20 * DEG, [0.1, 0.05, 0.2, 2.0])
    s20, c20 = 0.3420201433, 0.9396926208
    assert_allclose(out, [4 * (0.1 - s20 * 0.2),
                          3 * (np.sqrt(3) / 2 * 0.05 + 0.5 * c20 * 0.2),
                          1 * (-0.5 * 0.05 + np.sqrt(3) / 2 * c20 * 0.2),
                          0.5 * 2.0])
    # psi_d = 179 deg, psi = -179 deg: the error is -2 deg, not +358 deg.
    wrapped = state_feedback(gains, 0.0, 0.0, [0.0, 0.0, 358 * DEG, 0.0])
    assert_allclose(wrapped, [0.0, 0.0, -2 * DEG, 0.0], atol=1e-12)


# --- L1 ---

def test_l1_distance_matches_autopilot_numbers():
    assert l1_distance(22.0, 20.0, 0.75) == pytest.approx(105.04, abs=0.01)
    assert l1_distance(22.0, 15.0, 0.75) == pytest.approx(78.78, abs=0.01)
    assert l1_distance(22.0, 10.0, 0.75) == pytest.approx(52.52, abs=0.01)
    assert l1_distance(0.0, 10.0, 0.75, minimum=10.0) == 10.0
    assert l1_distance(50.0, 20.0, 0.75, maximum=95.0) == 95.0
    # The defaults keep the look-ahead point inside the 100 m sensing radius at any speed.
    d = ControllerSettings()
    for speed in (22.0, 30.0, 60.0):
        assert l1_distance(speed, d.l1_period, d.l1_damping, d.l1_min, d.l1_max) < 100.0


def test_l1_offset_from_straight_path():
    l1 = l1_distance(V, 10.0, 0.75)
    # 10 m right of the path, flying parallel: sin(eta) = 10 / L1, so a = -K V^2 10 / L1^2.
    assert l1_acceleration(10.0, 0.0, V, l1, 0.75) == pytest.approx(
        -4 * 0.75**2 * V**2 * 10.0 / l1**2)
    # On the path, heading 30 deg right of it: a = -K V^2 / L1 sin 30 deg.
    assert l1_acceleration(0.0, 30 * DEG, V, l1, 0.75) == pytest.approx(
        -4 * 0.75**2 * V**2 / l1 * 0.5)
    # Damping 1/sqrt(2) is Park's original law a = 2 V^2 / L1 sin(eta); left offset steers right.
    assert l1_acceleration(-5.0, 0.0, V, 50.0, 2**-0.5) == pytest.approx(2 * V**2 / 50 * 0.1)
    # Farther than L1 and pointing away: eta clamps at 90 deg.
    assert l1_acceleration(200.0, 20 * DEG, V, l1, 0.75) == pytest.approx(
        -4 * 0.75**2 * V**2 / l1)


def test_outer_loop_on_a_circle_keeps_reference_roll_and_corrects_an_offset():
    ref = circle_reference(radius=80.0)
    settings = ControllerSettings(blend_low=0.0, blend_high=1e-3)  # lambda = 1 for any error
    t = 5.0
    point = ref.sample(t)
    on = flight(point.position, point.course, state=point.state)
    out = outer_loop(settings, t, on, ref)
    assert out.tracking.path_distance == pytest.approx(0.0, abs=0.05)
    assert out.targets[0] == pytest.approx(np.arctan(V**2 / 80.0 / G), abs=1e-3)
    # 6 m outside the circle (to the left of a right turn): roll further right by
    # atan(K V^2 e / L1^2 / g), e the offset measured on the local tangent.
    normal_left = np.array([np.sin(point.course), -np.cos(point.course), 0.0])
    outside = flight(point.position + 6.0 * normal_left, point.course, state=point.state)
    out = outer_loop(settings, t, outside, ref)
    l1 = l1_distance(V, settings.l1_period, settings.l1_damping)
    expected = np.arctan(V**2 / 80.0 / G) + np.arctan(4 * 0.75**2 * V**2 * 6.0 / l1**2 / G)
    assert out.tracking.cross_track_error == pytest.approx(-6.0, abs=0.05)
    assert out.targets[0] == pytest.approx(expected, abs=0.01)
    # The heading target turns towards the look-ahead point by asin(6 / L1).
    assert float(np.angle(np.exp(1j * (out.targets[2] - point.state[4])))) == pytest.approx(
        np.arcsin(6.0 / l1), abs=0.01)


def test_outer_loop_vertical_law_pitches_up_below_the_path():
    ref = straight_reference()
    settings = ControllerSettings(blend_low=0.0, blend_high=1e-3)
    below = flight([100.0, 0.0, -90.0], 0.0)  # 10 m below the path
    out = outer_loop(settings, 100.0 / V, below, ref)
    l1 = l1_distance(V, settings.l1_period, settings.l1_damping)
    assert out.tracking.vertical_error == pytest.approx(-10.0)
    # Pure L1 (lambda = 1): the pitch-rate feed-forward is K V^2 10 / L1^2 / V, no roll change.
    assert out.rate_feed_forward[1] == pytest.approx(4 * 0.75**2 * V * 10 / l1**2, rel=1e-6)
    # ... and the pitch target aims at the look-ahead point: theta_ref + asin(10 / L1).
    assert out.targets[1] == pytest.approx(0.03 + np.arcsin(10 / l1))
    assert out.targets[0] == pytest.approx(0.0, abs=1e-12)
    assert out.targets[2] == pytest.approx(0.0, abs=1e-12)


def test_energy_pitch_climbs_when_idle_throttle_cannot_slow_the_aircraft():
    ref = straight_reference()
    on = flight([2.0 * V, 0.0, -100.0], 0.0)  # on the path: no L1 or climb aim
    s = ControllerSettings(energy_pitch_fraction=0.5)
    # 0.34 throttle below its minimum is a speed rate of -0.34 / throttle_kp = -1 m/s^2 the
    # throttle could not give: half of it becomes a climb of 0.5 * 1 / g rad.
    too_fast = outer_loop(s, 2.0, on, ref, throttle_excess=-s.throttle_kp * 1.0)
    assert too_fast.targets[1] == pytest.approx(0.03 + 0.5 / G)
    too_slow = outer_loop(s, 2.0, on, ref, throttle_excess=s.throttle_kp * 1.0)
    assert too_slow.targets[1] == pytest.approx(0.03 - 0.5 / G)
    huge = outer_loop(s, 2.0, on, ref, throttle_excess=-100.0)
    assert huge.targets[1] == pytest.approx(0.03 + s.max_climb_aim)
    # off by default, and nothing without an excess
    assert outer_loop(ControllerSettings(), 2.0, on, ref,
                      throttle_excess=-0.34).targets[1] == pytest.approx(0.03)
    assert outer_loop(s, 2.0, on, ref).targets[1] == pytest.approx(0.03)
    with pytest.raises(ControllerError, match='energy_pitch_fraction must be >= 0'):
        ControllerSettings(energy_pitch_fraction=-0.1)


def test_tracker_feeds_the_throttle_excess_of_its_last_command_back():
    ref = straight_reference()
    # 6 m/s too fast on the path: the throttle saturates at 0 ...
    fast = flight([2.0 * V, 0.0, -100.0], 0.0, speed=V + 6.0,
                  state=[0.03, 0.0, 0.0, 0.03, 0.0, V + 6.0, 0.0, 0.0, 0.0])
    elevator = {}
    for fraction in (0.0, 0.5):
        tracker = PrimitiveTracker(ControllerSettings(energy_pitch_fraction=fraction))
        controls, _ = tracker.command(2.0, fast, ref)
        assert controls[3] == 0.0
        assert tracker.throttle_excess < 0
        elevator[fraction] = tracker.command(2.01, fast, ref)[0][0]
        tracker.reset()
        assert tracker.throttle_excess == 0.0
    # ... and the next command pitches up (elevator trailing edge up) only with the term on
    assert elevator[0.5] < elevator[0.0]


# --- blend ---

def test_blend_endpoints_and_midpoint():
    assert blend_weight(0.0, 2.0, 15.0) == 0.0
    assert blend_weight(2.0, 2.0, 15.0) == 0.0
    assert blend_weight(8.5, 2.0, 15.0) == pytest.approx(0.5)
    assert blend_weight(15.0, 2.0, 15.0) == 1.0
    assert blend_weight(1e6, 2.0, 15.0) == 1.0


@given(st.floats(0.0, 50.0), st.floats(0.0, 50.0))
def test_blend_is_monotone_and_bounded(a, b):
    lo, hi = sorted((a, b))
    wa, wb = blend_weight(lo, 2.0, 15.0), blend_weight(hi, 2.0, 15.0)
    assert 0.0 <= wa <= wb <= 1.0


def test_blend_weight_reported_from_the_path_distance():
    ref = straight_reference()
    s = ControllerSettings(blend_low=2.0, blend_high=15.0)
    for offset, weight in ((1.0, 0.0), (8.5, 0.5), (30.0, 1.0)):
        out = outer_loop(s, 2.0, flight([2.0 * V, offset, -100.0], 0.0), ref)
        assert out.tracking.cross_track_error == pytest.approx(offset)
        assert out.tracking.blend == pytest.approx(weight)
    off = outer_loop(ControllerSettings(position_feedback=False), 2.0,
                     flight([2.0 * V, 30.0, -100.0], 0.0), ref)
    assert off.tracking.blend == 0.0
    assert off.targets[0] == 0.0  # no roll correction without position feedback


# --- inner loop ---

def test_anti_windup_integrator_stops_in_saturation():
    ref = straight_reference()
    settings = ControllerSettings(position_feedback=False)
    tracker = PrimitiveTracker(settings)
    # Rolling left at 3 rad/s: the aileron integrator winds up until the aileron saturates.
    state = [0.03, 0.0, 0.0, 0.03, 0.0, V, -3.0, 0.0, 0.0]
    integrator, aileron = [], []
    for k in range(300):
        aircraft = flight([0.01 * k * V, 0, -100], 0.0, state=state)
        controls, _ = tracker.command(0.01 * k, aircraft, ref)
        integrator.append(tracker.integrator[1])
        aileron.append(controls[1])
    saturated = np.flatnonzero(np.isclose(aileron, settings.surface_limit))
    assert saturated.size > 0 and np.all(np.diff(saturated) == 1)
    first = saturated[0]
    assert 0 < first < 100
    # From saturation on the integrator does not move; unclamped it would have reached
    # ki * 3 rad/s * 3 s = 1.8 rad.
    assert np.ptp(integrator[first:]) == 0.0
    assert integrator[-1] < settings.surface_limit
    # When the error reverses, the aileron leaves the limit at once (no wound-up delay).
    reverse = [0.03, 0.0, 0.0, 0.03, 0.0, V, 3.0, 0.0, 0.0]
    controls, _ = tracker.command(3.0, flight([3.0 * V, 0, -100], 0.0, state=reverse), ref)
    assert controls[1] < settings.surface_limit - 0.1


def test_inner_loop_signs_follow_control_surfaces_msg():
    ref = straight_reference()
    tracker = PrimitiveTracker(ControllerSettings(position_feedback=False))
    trim = ref.state[0]
    ff = ref.controls[0]
    # Rolling right too fast -> negative aileron (left-wing-down moment); pitching up too
    # fast -> positive elevator (nose-down); yawing right too fast -> positive rudder (nose-left).
    for index, control, sign in ((6, 1, -1.0), (7, 0, 1.0), (8, 2, 1.0)):
        state = trim.copy()
        state[index] += 0.2
        tracker.reset()
        controls, _ = tracker.command(0.0, flight([0, 0, -100], 0.0, state=state), ref)
        assert np.sign(controls[control] - ff[control]) == sign
    slow = trim.copy()
    slow[5] -= 3.0
    tracker.reset()
    controls, _ = tracker.command(0.0, flight([0, 0, -100], 0.0, speed=V - 3, state=slow), ref)
    assert controls[3] > ff[3]


def test_tracker_rejects_non_finite_input():
    with pytest.raises(InvalidStateError, match='velocity'):
        FlightState(position=np.zeros(3), velocity=np.array([np.nan, 0, 0]), state=np.zeros(9))
    with pytest.raises(ControllerError, match='blend_low'):
        ControllerSettings(blend_low=5.0, blend_high=2.0)
    with pytest.raises(ControllerError, match='roll_rate_kp'):
        ControllerSettings(roll_rate_kp=-0.1)
    with pytest.raises(ControllerError, match='not finite'):
        ControllerSettings(gain_roll=float('nan'))


# --- reference ---

def test_reference_interpolates_and_wraps_heading():
    t = np.array([0.0, 1.0])
    state = np.zeros((2, 9))
    state[:, 4] = [179 * DEG, -179 * DEG]
    ref = Reference(time=t, position=[[0, 0, 0], [22, 0, 0]], state=state,
                    controls=np.zeros((2, 4)))
    mid = ref.sample(0.5)
    assert abs(mid.state[4]) == pytest.approx(np.pi)
    assert ref.sample(0.25).state[4] == pytest.approx(179.5 * DEG)
    assert_allclose(mid.position, [11, 0, 0])
    # Past the end the position continues along the end velocity; states are held.
    assert_allclose(ref.sample(3.0).position, [66, 0, 0])
    assert ref.sample(3.0).state[4] == pytest.approx(-179 * DEG)
    for t in (-2.0, 0.0, 0.3, 1.0, 3.0):  # the position alone: the same bits
        assert np.array_equal(ref.position_at(t), ref.sample(t).position)


def test_reference_closest_time_on_a_line_and_circle():
    ref = straight_reference(duration=10.0)
    assert ref.closest_time(np.array([44.0, 7.0, -100.0]), 1.0, 5.0) == pytest.approx(2.0)
    assert ref.closest_time(np.array([300.0, 0.0, -100.0]), 9.0, 5.0) == pytest.approx(300 / V)
    # past either end the path goes on along the end velocity
    assert ref.closest_time(np.array([-44.0, 3.0, -100.0]), 0.5, 5.0) == pytest.approx(-2.0)
    assert ref.closest_time(np.array([22.0 * 12, 0.0, -100.0]), 9.5, 5.0) == pytest.approx(12.0)
    circle = circle_reference(radius=80.0, duration=30.0)
    # A circle passes the same point every 2 pi R / V = 22.8 s; the window picks the right pass.
    lap = 2 * np.pi * 80.0 / V
    point = circle.sample(3.0).position
    assert circle.closest_time(point, 3.2, 3.0) == pytest.approx(3.0, abs=0.01)
    assert circle.closest_time(point, lap + 3.2, 3.0) == pytest.approx(lap + 3.0, abs=0.01)


def test_reference_validation():
    good = dict(time=[0.0, 1.0], position=np.zeros((2, 3)), state=np.zeros((2, 9)),
                controls=np.zeros((2, 4)))
    with pytest.raises(ControllerError, match='increase'):
        Reference(**{**good, 'time': [1.0, 1.0]})
    with pytest.raises(ControllerError, match='shape'):
        Reference(**{**good, 'state': np.zeros((2, 8))})
    with pytest.raises(ControllerError, match='non-finite'):
        Reference(**{**good, 'controls': np.full((2, 4), np.nan)})
    with pytest.raises(ControllerError, match='at least 2'):
        Reference(time=[0.0], position=np.zeros((1, 3)), state=np.zeros((1, 9)),
                  controls=np.zeros((1, 4)))


def test_mi_controller_fly_command_writes_png_and_csv(tmp_path):
    from mi_bringup.cli import main
    from mi_controller import commands
    from mi_controller.scenarios import SCENARIOS

    assert commands.SCENARIO_CHOICES == SCENARIOS
    png, csv = tmp_path / 'fly.png', tmp_path / 'fly.csv'
    assert main(['controller', 'fly', '--scenario', 'line', '--duration', '2',
                 '--out', str(png), '--csv', str(csv)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    table = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert table.shape == (201, 32)
    # Starts 20 m right of and 10 m below the path: position error hypot(20, 10) at t = 0.
    assert table[0, 29] == pytest.approx(np.hypot(20.0, 10.0), abs=1e-3)
    assert main(['controller', 'fly', '--scenario', 'line', '--duration', '-1',
                 '--out', str(png)]) == 2
    # An existing file is replaced only when asked.
    assert main(['controller', 'fly', '--scenario', 'line', '--duration', '1',
                 '--out', str(png)]) == 2
    assert main(['controller', 'fly', '--scenario', 'line', '--duration', '1',
                 '--out', str(png), '--overwrite']) == 0
