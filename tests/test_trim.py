"""mi_fdm.trim: the envelope of issue 3, that the FDM holds each trim, and the limit errors."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mi_bringup.cli import main as mi_main
from mi_fdm.errors import TrimError
from mi_fdm.model import stall_angle, state_derivative
from mi_fdm.simulator import Simulator
from mi_fdm.trim import level_airspeed_limits, max_flight_path_angle, trim

G = 9.80665


def _turn_rate(bank_deg: float, airspeed: float = 22.0) -> float:
    return G * math.tan(math.radians(bank_deg)) / airspeed


ENVELOPE = (
    [(v, 0.0, 0.0) for v in (16.0, 19.0, 22.0, 25.0, 28.0)]
    + [(22.0, 0.0, _turn_rate(b)) for b in (30.0, -30.0, 45.0, -45.0)]
    + [(22.0, math.radians(g), 0.0) for g in (5.0, -5.0, -10.0)]
)

# Bounds after 10 s of open-loop flight at the trim controls. Every mode of the model is stable
# at these trims (see test_linearize), so the drift comes only from the density change with
# altitude in climbs and descents (about 0.4 % over 38 m) and round-off.
AIRSPEED_BOUND = 0.1  # [m/s]
ATTITUDE_BOUND = math.radians(0.2)  # [rad] phi, theta, and psi against psi0 + turn_rate t
POSITION_BOUND = 1.0  # [m] against the trim's invariant motion (straight trims)


@pytest.mark.parametrize(('airspeed', 'gamma', 'turn_rate'), ENVELOPE)
def test_fdm_holds_each_trim_for_ten_seconds(airspeed, gamma, turn_rate):
    t = trim(airspeed, gamma, turn_rate)
    assert_allclose(state_derivative(t.state, t.controls)[3:6], 0.0, atol=1e-8)
    assert_allclose(state_derivative(t.state, t.controls)[10:13], 0.0, atol=1e-8)
    sim = Simulator(dt=0.01)
    sim.reset(t.state, t.controls)
    start = sim.observe()
    for _ in range(1000):
        sim.step(t.controls)
        assert abs(sim.observe().beta) < 1e-4  # stays coordinated
    end = sim.observe()
    assert abs(end.airspeed - airspeed) < AIRSPEED_BOUND
    assert abs(end.phi - start.phi) < ATTITUDE_BOUND
    assert abs(end.theta - start.theta) < ATTITUDE_BOUND
    heading_error = math.remainder(end.psi - (start.psi + turn_rate * 10.0), 2 * math.pi)
    assert abs(heading_error) < ATTITUDE_BOUND
    if turn_rate == 0.0:
        expected = start.position_ned + 10.0 * np.array([t.dx, t.dy, t.dz])
        assert_allclose(end.position_ned, expected, atol=POSITION_BOUND)
    else:  # a circle of radius V cos(gamma) / turn_rate about the centre to the turn's side
        radius = airspeed / abs(turn_rate)
        centre = np.array([0.0, math.copysign(radius, turn_rate)])
        assert np.linalg.norm(end.position_ned[:2] - centre) == pytest.approx(radius, rel=0.01)


@pytest.mark.parametrize('bank', [30.0, 45.0])
def test_right_turn_banks_right_with_physical_bank_angle(bank):
    right, left = trim(22.0, 0.0, _turn_rate(bank)), trim(22.0, 0.0, -_turn_rate(bank))
    assert right.phi > 0 > left.phi
    assert right.phi == pytest.approx(-left.phi, abs=1e-9)
    # tan(phi) = V turn_rate / g, less the small rudder side force (about 1 deg more bank).
    assert math.degrees(right.phi) == pytest.approx(bank, abs=1.5)
    assert right.beta == 0.0 and right.dpsi == _turn_rate(bank)
    assert right.controls[2] < 0  # rudder trailing edge right holds the yaw rate against N_r


def test_straight_trims_motion_and_angles():
    climb = trim(22.0, math.radians(5.0))
    assert climb.dx == pytest.approx(22.0 * math.cos(math.radians(5.0)), rel=1e-9)
    assert climb.dz == pytest.approx(-22.0 * math.sin(math.radians(5.0)), rel=1e-9)
    assert climb.dy == pytest.approx(0.0, abs=1e-9) and climb.dpsi == 0.0
    assert climb.theta == pytest.approx(climb.alpha + climb.gamma, abs=1e-9)
    assert climb.state.shape == (13,) and climb.controls.shape == (4,)
    faster = trim(28.0)
    assert faster.controls[3] > trim(22.0).controls[3] > trim(16.0).controls[3]
    assert faster.alpha < trim(16.0).alpha  # less lift coefficient needed


def test_steepest_climb_at_22_m_s_is_at_full_throttle():
    gamma_max = max_flight_path_angle(22.0)
    assert math.radians(5.0) < gamma_max < math.radians(10.0)
    assert trim(22.0, gamma_max).controls[3] == pytest.approx(1.0, abs=1e-4)
    with pytest.raises(TrimError, match='thrust limit'):
        trim(22.0, gamma_max + 1e-3)


def test_level_airspeed_limits_are_set_by_elevator_and_thrust():
    v_min, v_max = level_airspeed_limits()
    assert 4.0 < v_min < 16.0 and 28.0 < v_max < 35.0
    assert trim(v_min).controls[0] == pytest.approx(-0.4363, abs=2e-3)
    assert trim(v_max).controls[3] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize(('airspeed', 'gamma_deg', 'reason'), [
    (4.0, 0.0, 'stall'),  # more lift than CL_max gives
    (4.6, 0.0, 'stall'),  # alpha at or past the critical angle
    (32.0, 0.0, 'thrust limit'),
    (22.0, 10.0, 'thrust limit'),
    (22.0, -15.0, 'thrust limit'),  # steeper than the idle glide
])
def test_trim_outside_the_envelope_names_the_limit(airspeed, gamma_deg, reason):
    with pytest.raises(TrimError, match=reason):
        trim(airspeed, math.radians(gamma_deg))


def test_deflection_limit_at_slow_flight_before_the_stall():
    v_min, _ = level_airspeed_limits()
    with pytest.raises(TrimError, match='deflection limit: .* elevator'):
        trim(v_min - 0.05)
    assert trim(v_min).alpha < stall_angle()


def test_non_positive_airspeed_is_refused():
    with pytest.raises(TrimError, match='positive'):
        trim(0.0)


def test_cli_trim_prints_controls_or_the_one_line_error(capsys):
    assert mi_main(['fdm', 'trim', '--airspeed', '22', '--gamma', '0', '--turn-rate',
                    '10']) == 0
    out = capsys.readouterr().out
    assert 'throttle' in out and 'turn rate 10.000 deg/s' in out
    assert mi_main(['fdm', 'trim', '--airspeed', '22', '--gamma', '12']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('mi: error: thrust limit')
