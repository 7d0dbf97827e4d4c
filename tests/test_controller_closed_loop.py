"""mi_controller on the Drift FDM: recovery from offsets in each eq. 1 state, and path tracking.

Settling criterion (mi_controller.settling): all nine state errors back inside 10 % of the nominal
offsets (5 deg alpha/beta, 20 deg phi/psi, 10 deg theta, 3 m/s u, 60/30/30 deg/s p/q/r) and
staying there over a 20 s run at the 22 m/s level trim, pure eq. 2 state feedback.
Tracking: references from trim kinematics (mi_controller.scenarios), 100 Hz, full controller.
"""

import numpy as np
import pytest

from mi_controller.controller import DEFAULT_SETTINGS
from mi_controller.scenarios import (
    TURN_BANK,
    build_scenario,
    fly_closed_loop,
    reference_start,
    trim_transition_reference,
)
from mi_controller.settling import STATE_NAMES, offset_state, settling_time
from mi_fdm.simulator import observe_state
from mi_fdm.trim import trim

G = 9.80665
# Settling-time bounds [s]; measured 0.22 1.18 0.68 0.94 4.18 1.82 0.02 0.04 0.17.
SETTLING_BOUNDS = dict(alpha=0.5, beta=2.0, phi=1.5, theta=1.5, psi=6.0, u=3.0, p=0.5, q=0.5,
                       r=0.5)


@pytest.fixture(scope='module')
def trims():
    return dict(level=trim(22.0),
                right30=trim(22.0, turn_rate=G * np.tan(TURN_BANK) / 22.0))


@pytest.mark.parametrize('index', range(9), ids=STATE_NAMES)
def test_recovers_from_an_offset_in_each_state(index):
    t = settling_time(index, horizon=20.0)
    assert 0.0 <= t <= SETTLING_BOUNDS[STATE_NAMES[index]]


def test_offset_state_moves_only_the_named_state(trims):
    base = observe_state(trims['level'].state).eq1_state
    for index in range(9):
        moved = observe_state(offset_state(trims['level'].state, index, 0.05)).eq1_state
        change = moved - base
        assert change[index] == pytest.approx(0.05, abs=1e-9)
        # alpha and beta rotate the body velocity, so u follows them; u moves alpha slightly.
        coupled = {0: [5], 1: [5], 5: [0]}.get(index, [])
        others = np.delete(change, [index, *coupled])
        assert np.max(np.abs(others)) < 1e-9


def _fly(name):
    scenario = build_scenario(name)
    return fly_closed_loop(scenario.reference, scenario.state, scenario.controls,
                           scenario.duration, DEFAULT_SETTINGS)


def test_tracks_a_straight_line_from_an_offset():
    run = _fly('line')  # starts 20 m right of and 10 m below the path
    late = run.time >= 20.0
    assert run.position_error.max() <= np.hypot(20.0, 10.0) + 0.5
    assert run.time[run.position_error > 5.0].max() < 6.0  # inside 5 m within 6 s
    assert run.position_error[late].mean() < 2.0  # measured 1.55 m
    assert run.position_error[late].max() < 2.5  # measured 1.68 m
    assert np.abs(run.state_error[late][:, 2:5]).max() < np.radians(1.0)


def test_tracks_a_coordinated_turn_from_an_offset():
    run = _fly('turn')  # 30 deg right turn, starts 15 m outside and 5 m below
    late = run.time >= 20.0
    assert run.position_error[late].mean() < 1.5  # measured 1.07 m
    assert run.position_error[late].max() < 2.0  # measured 1.14 m
    assert np.abs(run.cross_track[late]).max() < 0.5  # measured 0.29 m


def test_tracks_a_trim_to_trim_transition(trims):
    run = _fly('transition')  # level, then a 2 s blend at t = 5 s into the 30 deg right turn
    assert run.position_error.mean() < 0.5  # measured 0.22 m
    assert run.position_error.max() < 1.5  # measured 0.79 m
    assert run.eq1[-1, 2] == pytest.approx(trims['right30'].phi, abs=np.radians(0.5))
    assert run.blend.max() == 0.0  # never needed L1


def test_closed_loop_is_deterministic(trims):
    ref = trim_transition_reference(trims['level'], trims['right30'], 0.5, 0.5, 2.0)
    start = reference_start(ref)
    start[1] += 3.0
    a, b = (fly_closed_loop(ref, start, trims['level'].controls, 2.0) for _ in range(2))
    np.testing.assert_array_equal(a.states, b.states)
