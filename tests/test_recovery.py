"""Reliability pieces without a graph: the FDM failsafe and a restarted planner's start trim."""

import math

import numpy as np
import pytest

from mi_fdm.failsafe import FailsafePhase, FailsafeSettings, failsafe_phase, safe_trim_controls
from mi_fdm.simulator import Simulator
from mi_fdm.trim import trim
from mi_planner.library import DEFAULT_LIBRARY, load_library
from mi_planner.recovery import nearest_trim, turn_rate_of


def test_failsafe_phases_follow_the_silence():
    s = FailsafeSettings(command_timeout=0.5, hold=1.0)
    assert failsafe_phase(s, 0.5) is FailsafePhase.COMMANDED
    assert failsafe_phase(s, 0.51) is FailsafePhase.HOLD
    assert failsafe_phase(s, 1.5) is FailsafePhase.HOLD
    assert failsafe_phase(s, 1.51) is FailsafePhase.SAFE_TRIM


@pytest.mark.parametrize('turn_rate', [0.44575681818181806, -0.25735781897038373])
def test_safe_trim_levels_the_wings_of_a_turning_aircraft(turn_rate):
    """From a 45 deg (30 deg) banked turn trim the safe trim is wings level at 22 m/s in 3 s."""
    level, turning = trim(22.0, altitude=100.0), trim(22.0, turn_rate=turn_rate, altitude=100.0)
    assert abs(turning.phi) > math.radians(25)
    sim = Simulator(dt=0.01)
    sim.reset(turning.state, turning.controls)
    settings = FailsafeSettings()
    for _ in range(300):
        o = sim.observe()
        sim.step(safe_trim_controls(settings, level.controls, level.theta, o.phi, o.theta,
                                    o.p, o.q))
    o = sim.observe()
    assert abs(o.phi) < math.radians(1.0)
    assert abs(o.theta - level.theta) < math.radians(1.0)
    assert o.airspeed == pytest.approx(22.0, abs=0.5)
    assert -sim.state[2] == pytest.approx(100.0, abs=3.0)  # no height lost worth the name


def test_safe_trim_of_the_level_trim_is_the_level_trim():
    level = trim(22.0)
    o_phi, o_theta = 0.0, level.theta
    got = safe_trim_controls(FailsafeSettings(), level.controls, level.theta, o_phi, o_theta,
                             0.0, 0.0)
    np.testing.assert_allclose(got, level.controls)


def test_turn_rate_of_a_coordinated_turn_trim():
    turning = trim(22.0, turn_rate=0.3)
    p, q, r = turning.state[10:13]
    assert turn_rate_of(turning.phi, turning.theta, q, r) == pytest.approx(0.3, rel=1e-6)


@pytest.mark.parametrize(('airspeed', 'gamma', 'turn', 'name'), [
    (22.0, 0.0, 0.0, 'level_v22'),
    (23.4, 0.01, 0.02, 'level_v22'),
    (27.0, 0.0, 0.0, 'level_v28'),
    (21.0, 0.0, 0.40, 'turn_r45_v22'),
    (22.0, 0.0, -0.22, 'turn_l30_v22'),
    (22.0, 0.08, 0.0, 'climb4_v22'),
    (22.0, -0.12, 0.0, 'descend6_v22'),
])
def test_nearest_trim_of_the_default_library(airspeed, gamma, turn, name):
    library = load_library(DEFAULT_LIBRARY)
    trim_id = nearest_trim(library.trims, airspeed, gamma, turn)
    assert library.trims[trim_id].name == name
