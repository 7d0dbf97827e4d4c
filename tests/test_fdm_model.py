"""mi_fdm model, atmosphere and simulator: forces against hand values, conservation, limits."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mi_common.frames import euler_to_quat
from mi_fdm import atmosphere
from mi_fdm.errors import DivergedError, GroundContactError, InvalidCommandError
from mi_fdm.model import forces_and_moments, lift_drag_coefficients, params_array, stall_angle
from mi_fdm.model import state_derivative as f
from mi_fdm.params import DRIFT
from mi_fdm.simulator import Simulator, StepStatus, fly
from mi_fdm.trim import trim

G0 = 9.80665
VACUUM = dataclasses.replace(DRIFT, wing_area=1e-12)  # aerodynamic forces vanish


def _state(u=20.0, v=0.0, w=0.0, phi=0.0, theta=0.0, psi=0.0, p=0.0, q=0.0, r=0.0, h=0.0):
    x = np.zeros(13)
    x[2] = -h
    x[3:6] = u, v, w
    x[6:10] = euler_to_quat(phi, theta, psi)
    x[10:13] = p, q, r
    return x


# --- atmosphere -----------------------------------------------------------------------------

def test_isa_sea_level_and_1000_m_table_values():
    assert atmosphere.temperature(0.0) == pytest.approx(288.15)
    assert atmosphere.pressure(0.0) == pytest.approx(101325.0)
    assert atmosphere.density(0.0) == pytest.approx(1.2250, abs=1e-4)
    # ICAO standard atmosphere table, 1000 m geometric altitude.
    assert atmosphere.temperature(1000.0) == pytest.approx(281.651, abs=1e-3)
    assert atmosphere.pressure(1000.0) == pytest.approx(89876.0, rel=1e-4)
    assert atmosphere.density(1000.0) == pytest.approx(1.1117, abs=1e-4)
    # 15 km geometric (14965 m geopotential, stratosphere): 216.65 K, 12111 Pa, 0.19476 kg/m^3.
    assert atmosphere.temperature(15000.0) == pytest.approx(216.65)
    assert atmosphere.pressure(15000.0) == pytest.approx(12111.0, rel=1e-4)
    assert atmosphere.density(15000.0) == pytest.approx(0.19476, rel=1e-4)


def test_gravity_falls_with_the_inverse_square_of_the_radius():
    assert atmosphere.gravity(0.0) == G0
    assert atmosphere.gravity(10000.0) == pytest.approx(9.7759, abs=1e-4)


# --- forces and moments against hand values -------------------------------------------------

def test_level_zero_alpha_forces_by_hand():
    # Sea level, u = 20 m/s: qbar S = 0.5 * 1.225 * 400 * 0.18 = 44.1 N.
    # CL = CL0 = 0.1 -> L = 4.41 N. AR = 0.87^2 / 0.18 = 4.205; CD = 0.008 + 0.1^2/(pi 0.85 4.205)
    # = 0.0088906 -> D = 0.39208 N. Half throttle: T = 0.5 * 0.3 * 0.25 * 9.80665 = 0.36775 N.
    # Weight 2.45166 N down. Cm = Cm0 = -0.005 -> M = 44.1 * 0.2069 * -0.005 = -0.045621 N m.
    force, moment = forces_and_moments(_state(), [0.0, 0.0, 0.0, 0.5])
    assert_allclose(force, [0.36775 - 0.39208, 0.0, 2.45166 - 4.41], atol=2e-5)
    assert_allclose(moment, [0.0, -0.045621, 0.0], atol=1e-6)


def test_gravity_components_in_body_axes():
    phi, theta = math.radians(20.0), math.radians(10.0)
    force, moment = forces_and_moments(_state(u=0.0, phi=phi, theta=theta), [0.0] * 4)
    weight = DRIFT.mass * G0
    assert_allclose(force, weight * np.array([-math.sin(theta), math.cos(theta) * math.sin(phi),
                                              math.cos(theta) * math.cos(phi)]), atol=1e-12)
    assert_allclose(moment, 0.0, atol=1e-15)


def test_alpha_rotates_lift_and_drag_into_body_axes():
    va, alpha = 22.0, math.radians(5.0)
    x = _state(u=va * math.cos(alpha), w=va * math.sin(alpha), theta=alpha)
    cl, cd = lift_drag_coefficients(alpha, params_array())
    qs = 0.5 * 1.225 * va ** 2 * DRIFT.wing_area
    lift, drag = qs * cl, qs * cd
    weight = DRIFT.mass * G0
    force, moment = forces_and_moments(x, [0.0] * 4)
    # Lift is perpendicular, drag opposite to the relative wind; weight along world down.
    assert_allclose(force[0], lift * math.sin(alpha) - drag * math.cos(alpha)
                    - weight * math.sin(alpha), rtol=1e-6)
    assert_allclose(force[2], -lift * math.cos(alpha) - drag * math.sin(alpha)
                    + weight * math.cos(alpha), rtol=1e-6)
    assert_allclose(moment[1], qs * DRIFT.wing_chord
                    * (DRIFT.Cm0 + DRIFT.Cm_alpha * math.sin(alpha)), rtol=1e-6)


@pytest.mark.parametrize(('index', 'value', 'row', 'expected'), [
    # Body rates enter through the nondimensional rates b p / (2 Va), c q / (2 Va).
    ('p', 0.5, 'l', lambda qs: qs * DRIFT.wing_span * DRIFT.Cl_p * DRIFT.wing_span * 0.5 / 44.0),
    ('p', 0.5, 'n', lambda qs: qs * DRIFT.wing_span * DRIFT.Cn_p * DRIFT.wing_span * 0.5 / 44.0),
    ('q', 0.5, 'm', lambda qs: qs * DRIFT.wing_chord * DRIFT.Cm_q * DRIFT.wing_chord * 0.5 / 44.),
    ('r', 0.5, 'n', lambda qs: qs * DRIFT.wing_span * DRIFT.Cn_r * DRIFT.wing_span * 0.5 / 44.0),
    ('r', 0.5, 'l', lambda qs: qs * DRIFT.wing_span * DRIFT.Cl_r * DRIFT.wing_span * 0.5 / 44.0),
    ('de', 0.1, 'm', lambda qs: qs * DRIFT.wing_chord * DRIFT.Cm_de * 0.1),
    ('de', 0.1, 'z', lambda qs: -qs * DRIFT.CL_de * 0.1),
    ('da', 0.1, 'l', lambda qs: qs * DRIFT.wing_span * DRIFT.Cl_da * 0.1),
    ('da', 0.1, 'n', lambda qs: qs * DRIFT.wing_span * DRIFT.Cn_da * 0.1),
    ('dr', 0.1, 'n', lambda qs: qs * DRIFT.wing_span * DRIFT.Cn_dr * 0.1),
    ('dr', 0.1, 'y', lambda qs: qs * DRIFT.CY_dr * 0.1),
    ('beta', 0.05, 'n', lambda qs: qs * DRIFT.wing_span * DRIFT.Cn_beta * math.asin(0.05)),
    ('beta', 0.05, 'l', lambda qs: qs * DRIFT.wing_span * DRIFT.Cl_beta * math.asin(0.05)),
])
def test_increment_of_one_input_matches_beard_mclain_coefficients(index, value, row, expected):
    va = 22.0
    qs = 0.5 * 1.225 * va ** 2 * DRIFT.wing_area
    base_x, base_c = _state(u=va), np.zeros(4)
    x, c = base_x.copy(), base_c.copy()
    if index == 'beta':  # same airspeed, v = Va sin(beta)
        x[3], x[4] = va * math.sqrt(1 - value ** 2), va * value
    elif index in ('p', 'q', 'r'):
        x[10 + 'pqr'.index(index)] = value
    else:
        c[('de', 'da', 'dr').index(index)] = value
    f0, m0 = forces_and_moments(base_x, base_c)
    f1, m1 = forces_and_moments(x, c)
    delta = dict(zip('xyzlmn', np.concatenate((f1 - f0, m1 - m0)), strict=True))
    assert delta[row] == pytest.approx(expected(qs), rel=1e-6)


def test_lift_curve_breaks_past_the_critical_angle_and_drag_rises():
    P = params_array()
    alpha_crit = stall_angle()
    assert math.radians(11.0) < alpha_crit < math.radians(15.0)
    cl_crit = lift_drag_coefficients(alpha_crit, P)[0]
    assert 0.9 < cl_crit < 1.3
    # Past the break the lift falls well below the peak, towards the flat plate 2 sin^2 a cos a.
    assert lift_drag_coefficients(alpha_crit + math.radians(5), P)[0] < 0.75 * cl_crit
    a = math.radians(40.0)
    assert lift_drag_coefficients(a, P)[0] == pytest.approx(
        2 * math.sin(a) ** 2 * math.cos(a), rel=1e-6)
    drags = [lift_drag_coefficients(math.radians(d), P)[1] for d in (0, 20, 45, 90)]
    assert drags == sorted(drags) and drags[-1] == pytest.approx(2.0 + DRIFT.CD0, rel=1e-6)
    # Symmetric for negative alpha in the flat-plate part.
    assert lift_drag_coefficients(-a, P)[0] == pytest.approx(-2 * math.sin(a) ** 2 * math.cos(a))


# --- rigid body -----------------------------------------------------------------------------

def test_zero_airspeed_thrust_off_accelerates_at_g_only():
    dx = f(_state(u=0.0, h=200.0), [0.0] * 4)
    g = atmosphere.gravity(200.0)
    assert_allclose(dx, [0, 0, 0, 0, 0, g, 0, 0, 0, 0, 0, 0, 0], atol=1e-14)


def test_free_fall_in_vacuum_follows_half_g_t_squared():
    sim = Simulator(VACUUM, dt=0.01)
    sim.reset(_state(u=0.0, h=500.0), [0.0] * 4)
    for _ in range(200):
        sim.step(np.zeros(4))
    g = atmosphere.gravity(490.0)  # mean over the 19.6 m fall, to 3e-6
    assert sim.time == pytest.approx(2.0)
    assert sim.state[2] == pytest.approx(-500.0 + 0.5 * g * 4.0, abs=1e-4)
    assert sim.state[5] == pytest.approx(g * 2.0, abs=1e-4)


def test_thrust_alone_accelerates_along_body_x():
    dx = f(_state(u=0.0, h=0.5), [0.0, 0.0, 0.0, 1.0], VACUUM)
    rho = atmosphere.density(0.5)
    assert dx[3] == pytest.approx(0.3 * G0 * rho / atmosphere.SEA_LEVEL_DENSITY, rel=1e-12)


def test_torque_free_tumble_conserves_energy_and_inertial_angular_momentum():
    inertia = np.array([[DRIFT.Ixx, 0, -DRIFT.Ixz], [0, DRIFT.Iyy, 0], [-DRIFT.Ixz, 0, DRIFT.Izz]])
    x0 = _state(u=0.0, phi=0.3, theta=-0.2, psi=1.0, p=4.0, q=-2.0, r=3.0, h=1e5)
    flight = fly(x0, np.zeros(4), np.zeros((500, 4)), VACUUM, dt=0.01)
    assert flight.status == StepStatus.OK

    def invariants(x):
        w = x[10:13]
        e0, e1, e2, e3 = x[6:10]
        rot = np.array([
            [e0**2 + e1**2 - e2**2 - e3**2, 2 * (e1*e2 - e0*e3), 2 * (e1*e3 + e0*e2)],
            [2 * (e1*e2 + e0*e3), e0**2 - e1**2 + e2**2 - e3**2, 2 * (e2*e3 - e0*e1)],
            [2 * (e1*e3 - e0*e2), 2 * (e2*e3 + e0*e1), e0**2 - e1**2 - e2**2 + e3**2]])
        return 0.5 * w @ inertia @ w, rot @ (inertia @ w)

    energy0, momentum0 = invariants(flight.states[0])
    energy1, momentum1 = invariants(flight.states[-1])
    assert energy1 == pytest.approx(energy0, rel=1e-6)
    assert_allclose(momentum1, momentum0, rtol=1e-6, atol=1e-9)
    assert not np.allclose(flight.states[-1][10:13], x0[10:13], atol=0.1)  # it did tumble


def test_quaternion_stays_unit_through_a_loop_and_a_roll():
    t = trim(22.0)
    commands = np.tile(t.controls, (400, 1))
    commands[:, 0] = -0.4363  # full up elevator: loop
    commands[200:, 1] = 0.4363  # then full aileron: roll
    flight = fly(t.state, t.controls, commands)
    assert flight.status == StepStatus.OK
    assert_allclose(np.linalg.norm(flight.states[:, 6:10], axis=1), 1.0, atol=1e-12)
    assert np.max(np.abs(flight.states[:, 10:13])) > 2.0  # it did manoeuvre hard


def test_rk4_error_shrinks_with_the_fourth_power_of_dt():
    t = trim(22.0)
    x0 = t.state.copy()
    x0[10:13] = 0.6, 0.8, -0.4

    def final(dt):
        n = round(1.0 / dt)
        return fly(x0, t.controls, np.tile(t.controls, (n, 1)), dt=dt).states[-1]

    reference = final(0.00125)
    errors = [np.linalg.norm(final(dt)[3:] - reference[3:]) for dt in (0.02, 0.01)]
    assert 10.0 < errors[0] / errors[1] < 22.0  # 2^4 = 16


# --- simulator ------------------------------------------------------------------------------

def test_actuators_follow_commands_at_the_rate_limit_then_clamp():
    t = trim(22.0)
    sim = Simulator(dt=0.01)
    sim.reset(t.state, t.controls)
    start = sim.controls
    sim.step(np.array([1.0, -1.0, 0.1, 0.0]))
    step = DRIFT.surface_rate_limit * 0.01
    assert_allclose(sim.controls, [start[0] + step, start[1] - step, start[2] + step,
                                   start[3] - DRIFT.throttle_rate_limit * 0.01], atol=1e-12)
    for _ in range(30):
        sim.step(np.array([1.0, -1.0, 0.1, 0.0]))
    assert_allclose(sim.controls, [0.4363, -0.4363, 0.1, 0.0], atol=1e-12)
    assert sim.clamped_count == 31  # elevator and aileron beyond +-0.4363 every step
    assert sim.step_index == 31 and sim.time == pytest.approx(0.31)


def test_non_finite_command_raises_and_leaves_the_state_alone():
    t = trim(22.0)
    sim = Simulator()
    sim.reset(t.state, t.controls)
    sim.step(t.controls)
    before, controls = sim.state, sim.controls
    for bad in ([math.nan, 0, 0, 0.5], [0, 0, 0, math.inf], [0, -math.inf, 0, 0]):
        with pytest.raises(InvalidCommandError, match='non-finite'):
            sim.step(np.array(bad))
    with pytest.raises(InvalidCommandError, match='shape'):
        sim.step(np.zeros(3))
    assert_allclose(sim.state, before, rtol=0, atol=0)
    assert_allclose(sim.controls, controls, rtol=0, atol=0)
    assert sim.step_index == 1
    sim.step([0.0, 0.0, 0.0, 0.5])  # lists are accepted and integration goes on
    assert sim.step_index == 2


def test_ground_contact_raises_and_keeps_the_last_airborne_state():
    t = trim(22.0)
    x = t.state.copy()
    x[6:10] = euler_to_quat(0.0, math.radians(-30), 0.0)
    x[2] = -3.0
    sim = Simulator()
    sim.reset(x, t.controls)
    with pytest.raises(GroundContactError, match='ground contact'):
        for _ in range(1000):
            sim.step(t.controls)
    assert 0.0 < -sim.state[2] < 0.5  # last good altitude, within one step of the ground
    steps = sim.step_index
    with pytest.raises(GroundContactError):
        sim.step(t.controls)
    assert sim.step_index == steps


def test_divergence_raises_and_keeps_the_last_finite_state():
    unstable = dataclasses.replace(DRIFT, Iyy=1e-9)  # absurd inertia: pitch blows up
    t = trim(22.0)
    x = t.state.copy()
    x[11] = 1.0
    sim = Simulator(unstable)
    sim.reset(x, t.controls)
    with pytest.raises(DivergedError, match='non-finite'):
        for _ in range(100):
            sim.step(t.controls)
    assert np.all(np.isfinite(sim.state))


def test_batch_flight_equals_stepping_and_stops_at_ground():
    t = trim(22.0)
    rng = np.random.default_rng(3)
    commands = t.controls + rng.normal(0.0, 0.1, (300, 4))
    commands[:, 3] = np.clip(commands[:, 3], -0.2, 1.2)  # also exercises throttle clamping
    flight = fly(t.state, t.controls, commands)
    sim = Simulator()
    sim.reset(t.state, t.controls)
    for k, command in enumerate(commands):
        sim.step(command)
        assert_allclose(flight.states[k + 1], sim.state, rtol=0, atol=0)
        assert_allclose(flight.controls[k + 1], sim.controls, rtol=0, atol=0)
    low = t.state.copy()
    low[2] = -20.0
    low[6:10] = euler_to_quat(0.0, math.radians(-45), 0.0)
    crashed = fly(low, t.controls, np.tile(t.controls, (3000, 1)))
    assert crashed.status == StepStatus.GROUND_CONTACT
    assert len(crashed.states) < 3001 and -crashed.states[-1][2] > 0.0
    bad = commands.copy()
    bad[10, 2] = math.nan
    stopped = fly(t.state, t.controls, bad)
    assert stopped.status == StepStatus.INVALID_COMMAND and len(stopped.states) == 11


def test_observation_of_a_banked_eastbound_state():
    x = _state(u=20.0, w=1.0, v=0.5, phi=0.2, theta=0.05, psi=math.pi / 2, p=0.1, q=0.2,
               r=0.3, h=50.0)
    sim = Simulator()
    sim.reset(x, [0.0, 0.0, 0.0, 0.5])
    o = sim.observe()
    va = math.sqrt(20.0 ** 2 + 1.0 + 0.25)
    assert o.airspeed == pytest.approx(va)
    assert o.alpha == pytest.approx(math.atan2(1.0, 20.0))
    assert o.beta == pytest.approx(math.asin(0.5 / va))
    assert (o.phi, o.theta, o.psi) == pytest.approx((0.2, 0.05, math.pi / 2))
    assert_allclose(o.eq1_state, [o.alpha, o.beta, 0.2, 0.05, math.pi / 2, 20.0, 0.1, 0.2, 0.3])
    assert_allclose(o.position_ned, [0.0, 0.0, -50.0])
    assert np.linalg.norm(o.velocity_ned) == pytest.approx(va)
    assert o.velocity_ned[1] > 19.0  # heading east


def test_reset_refuses_controls_outside_the_actuator_limits():
    sim = Simulator()
    with pytest.raises(InvalidCommandError, match='outside the actuator limits'):
        sim.reset(_state(h=100.0), [0.5, 0.0, 0.0, 0.5])
    with pytest.raises(InvalidCommandError, match='not finite'):
        sim.reset(_state(h=math.nan), [0.0, 0.0, 0.0, 0.5])
