"""Minimum-time collocation (mi_lab.trajectory_optimization): one small transition, solved here."""

import math

import numpy as np
import pytest

from mi_common.frames import quat_to_euler
from mi_fdm.model import stall_angle
from mi_fdm.params import DRIFT
from mi_fdm.simulator import fly
from mi_fdm.trim import trim
from mi_lab.trajectory_optimization import (
    ManeuverOptimizer,
    ManeuverProblem,
    OptimizerSettings,
)

SETTINGS = OptimizerSettings(intervals=12)


@pytest.fixture(scope='module')
def roll_in():
    """Level 22 m/s into the 45 deg right turn, the optimum and its problem."""
    level = trim(22.0, altitude=150.0)
    turn = trim(22.0, turn_rate=9.80665 * math.tan(math.radians(45.0)) / 22.0, altitude=150.0)
    problem = ManeuverProblem('level_to_r45', level, turn, duration_guess=1.0)
    return problem, ManeuverOptimizer(SETTINGS).solve(problem)


def test_a_transition_is_solved_and_ends_in_its_trim(roll_in):
    problem, solution = roll_in
    assert solution.success, solution.status
    end = solution.states[-1]
    phi, theta, _ = quat_to_euler(end[6:10])
    assert phi == pytest.approx(problem.end.phi, abs=1e-6)
    assert theta == pytest.approx(problem.end.theta, abs=1e-6)
    np.testing.assert_allclose(end[10:13], problem.end.state[10:13], atol=1e-6)
    np.testing.assert_allclose(solution.controls[-1], problem.end.controls, atol=1e-6)
    # a roll to 45 deg with 8.7 rad/s servos and Cl_p -0.45 is a fraction of a second
    assert SETTINGS.time_min - 1e-6 <= solution.duration < 1.5


def test_the_limits_hold_on_the_collocation_points(roll_in):
    _, solution = roll_in
    rate = np.abs(np.diff(solution.controls[:, :3], axis=0)) / np.diff(solution.time)[:, None]
    assert rate.max() <= DRIFT.surface_rate_limit * (1 + 1e-6)
    assert np.all(np.abs(solution.controls[:, :3]) <= DRIFT.elevator_limit + 1e-9)
    alpha = np.arctan2(solution.states[:, 5], solution.states[:, 3])
    assert np.all(np.abs(alpha) <= stall_angle() - SETTINGS.alpha_margin + 1e-6)
    low, high = SETTINGS.load.planned(SETTINGS.load_margin)
    assert high == SETTINGS.load.positive - SETTINGS.load_margin < SETTINGS.load.positive
    assert np.all((low - 1e-6 <= solution.load_factor) & (solution.load_factor <= high + 1e-6))


def test_a_load_margin_leaving_no_room_for_level_flight_is_refused():
    with pytest.raises(ValueError, match='load_margin 3 g'):
        OptimizerSettings(load_margin=3.0)
    with pytest.raises(ValueError, match='load_margin -0.1 g'):
        OptimizerSettings(load_margin=-0.1)


def test_the_optimal_controls_fly_the_fdm_along_the_optimum(roll_in):
    """Open loop on the numeric FDM (RK4, rate-limited servos) the optimum's controls reproduce
    its path within a metre: the symbolic twin and the collocation agree with the simulator."""
    problem, solution = roll_in
    dt = 0.01
    t, states, controls = solution.sample(dt)
    flight = fly(problem.start.state, problem.start.controls, controls[1:], dt=dt)
    assert len(flight.states) == len(t)
    error = np.linalg.norm(flight.states[:, 0:3] - states[:, 0:3], axis=1)
    assert error.max() < 1.0
