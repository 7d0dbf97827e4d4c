"""FDM in the loop (mi_lab.fdm_tracker): the harness flown by the Drift FDM and the tracker.

Uses the product primitive library (committed) and its connection library (built by
`make setup`); the planners run on a counting clock, so every flight is reproducible.
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from mi_fdm.params import DRIFT
from mi_lab.fdm_tracker import (
    FAILURE_PREFIX,
    FINISH_TIME,
    FdmTracker,
    _finish,
    fly_fdm,
    trim_start_state,
)
from mi_lab.harness import HarnessSettings, Outcome, fly, straight_level_trim
from mi_planner.clock import CountingClock
from mi_planner.connections import load_connections
from mi_planner.interruption import DecisionKind, ReplannerSettings
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library
from mi_planner.plan import CALM, AircraftPose, sample_plan
from mi_planner.profile import REPORTED
from mi_sensor.field import Field, field_from_seed
from mi_sensor.geometry import Circle, Segment

TICK = 50e-6  # [s] per clock call: about the wall time per call measured on this machine


@pytest.fixture(scope='module')
def library():
    return load_library(DEFAULT_LIBRARY)


@pytest.fixture(scope='module')
def connections(library):
    if not DEFAULT_CONNECTIONS.is_file():
        pytest.skip(f'{DEFAULT_CONNECTIONS} missing: run `make setup`')
    return load_connections(DEFAULT_CONNECTIONS, library.library_id)


def open_field() -> Field:
    return Field(750.0, 400.0, 50.0, ())


def wall_field() -> Field:
    """A wall across the centreline at 230 m (seen at 130 m), a circle beyond it."""
    return Field(750.0, 400.0, 50.0, (Segment(0, 230.0, -150.0, 230.0, 60.0),
                                      Circle(1, 420.0, 120.0, 40.0)))


def test_start_state_is_the_cruise_trim_at_the_field_start(library):
    trim = library.trims[straight_level_trim(library)]
    state, controls = trim_start_state(library, trim.id, np.array([0.0, 0.0, -50.0]), 0.0)
    np.testing.assert_allclose(state[0:3], [0.0, 0.0, -50.0])
    assert np.linalg.norm(state[3:6]) == pytest.approx(trim.airspeed, rel=1e-9)
    np.testing.assert_array_equal(controls, trim.controls)
    tracker = FdmTracker.at_field_start(open_field(), library)
    np.testing.assert_allclose(tracker.path[0], [0.0, 0.0, -50.0])


def test_open_field_flown_on_the_fdm_tracks_the_plan(library):
    flight = fly_fdm(open_field(), library, None, ReplannerSettings(interruption=False),
                     clock=CountingClock(TICK))
    outcome = flight.outcome
    assert outcome.success and outcome.reason == 'goal' and flight.failure is None
    # 100 Hz records, one per FDM step, up to the harness's last step
    assert len(flight.time) == round(outcome.flight_time / 0.01) + 1
    np.testing.assert_allclose(np.diff(flight.time), 0.01, atol=1e-12)
    # straight and level at 22 m/s: the FDM stays within a metre of the plan
    assert flight.mean_position_error < 0.5
    assert flight.position_error.max() < 1.5
    assert abs(flight.path[:, 1]).max() < 2.0  # the plan holds the centreline
    # the harness's own error (every 0.1 s) measures the same thing
    assert outcome.mean_position_error == pytest.approx(flight.mean_position_error, abs=0.05)
    np.testing.assert_allclose(outcome.path[-1], flight.path[-1])


def test_interruption_flown_on_the_fdm_stays_within_the_bumper(library, connections):
    settings = ReplannerSettings()
    flight = fly_fdm(wall_field(), library, connections, settings,
                     clock=CountingClock(TICK))
    outcome = flight.outcome
    assert outcome.success
    assert outcome.interruptions >= 1
    # the state jump at the switch costs a few metres at most, well inside the 10 m bumper
    assert flight.position_error.max() < 0.5 * settings.bumper
    assert flight.mean_position_error < 2.0
    # the FDM's own 100 Hz path never touches the true obstacles
    assert wall_field().obstacle_set().first_collision(flight.path) is None
    # the kinematic loop takes the same first decision on this field
    kinematic = fly(wall_field(), library, connections, settings, clock=CountingClock(TICK))
    first = next(d for d in kinematic.decisions if d.kind is DecisionKind.INTERRUPTED)
    fdm_first = next(d for d in outcome.decisions if d.kind is DecisionKind.INTERRUPTED)
    assert (fdm_first.from_maneuver, fdm_first.to_maneuver) == (first.from_maneuver,
                                                                 first.to_maneuver)


def test_fdm_flight_is_deterministic_for_a_seed(library, connections):
    field = field_from_seed(4)
    a = fly_fdm(field, library, connections, clock=CountingClock(TICK))
    b = fly_fdm(field, library, connections, clock=CountingClock(TICK))
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.position_error, b.position_error)
    assert [(d.kind, d.time, d.to_maneuver) for d in a.outcome.decisions] == \
        [(d.kind, d.time, d.to_maneuver) for d in b.outcome.decisions]
    assert (a.outcome.success, a.outcome.distance) == (b.outcome.success, b.outcome.distance)


def test_ground_contact_is_a_failed_outcome(library):
    # terrain 0.5 m above the start altitude: the first FDM step touches it
    params = dataclasses.replace(DRIFT, ground_altitude=50.5)
    flight = fly_fdm(open_field(), library, None, ReplannerSettings(interruption=False),
                     harness=HarnessSettings(max_time=5.0), params=params,
                     clock=CountingClock(TICK))
    outcome = flight.outcome
    assert not outcome.success
    assert outcome.reason.startswith(f'{FAILURE_PREFIX}: ground contact')
    assert 'ground contact' in flight.failure
    assert outcome.flight_time == 0.0 and len(outcome.path) == 1
    assert outcome.distance == 0.0 and outcome.path_length == 0.0
    assert len(outcome.decisions) == 1  # the initial plan; nothing after the failure


def test_tracker_keeps_the_last_pose_after_a_failure(library):
    state, controls = trim_start_state(library, straight_level_trim(library),
                                       np.array([0.0, 0.0, -50.0]), 0.0)
    params = dataclasses.replace(DRIFT, ground_altitude=50.5)
    tracker = FdmTracker(state, controls, params=params)
    plan = fly(open_field(), library, None, ReplannerSettings(interruption=False),
               harness=HarnessSettings(max_time=0.2), clock=CountingClock(TICK)).plans[0]
    reference = sample_plan(plan, library)
    first = tracker.step(reference, 0.0, 0.1)
    second = tracker.step(reference, 0.1, 0.1)
    np.testing.assert_array_equal(first.position, [0.0, 0.0, -50.0])
    np.testing.assert_array_equal(second.position, first.position)
    assert tracker.failure_time == 0.0


def test_plan_reaching_the_goal_is_flown_until_the_fdm_crosses(library, connections):
    # seed 67 (on the stride-5 connections; seed 11 on stride 10): the last plan ends just past
    # the goal line while the FDM is a few centimetres behind its reference, so the bare harness
    # stops with the plan run out short of 750 m (re-planning from the reference; from the
    # flown state this flight ends elsewhere)
    field = field_from_seed(67)
    settings = dataclasses.replace(REPORTED.replanner, replan_from='reference')
    tracker = FdmTracker.at_field_start(field, library)
    bare = fly(field, library, connections, settings, tracker=tracker,
               clock=CountingClock(TICK))
    assert bare.reason == 'plan ran out' and bare.plans[-1].reaches_goal
    assert 749.0 < bare.path[-1, 0] < 750.0
    # one Reference per plan flown, not one per step
    assert tracker.references_built == len(bare.plans) > 1
    flight = fly_fdm(field, library, connections, settings, clock=CountingClock(TICK))
    assert flight.outcome.success and flight.outcome.reason == 'goal'
    assert flight.outcome.path[-1, 0] >= 750.0
    assert flight.outcome.flight_time - bare.flight_time <= FINISH_TIME
    assert field.obstacle_set().first_collision(flight.path) is None


class _EndingTracker:
    """A Tracker whose first step past the plan ends the flight: into a circle, or an FDM
    failure."""

    trajectory = None

    def __init__(self, fails: bool) -> None:
        self.fails, self.failure = fails, None

    def step(self, trajectory, plan_time, dt):
        if self.fails:
            self.failure = 'ground contact at t = 34.00'
        return AircraftPose(np.array([745.0, 0.0, -50.0]), 0.0)


@pytest.mark.parametrize('fails', [False, True])
def test_a_finish_that_ends_on_its_first_step_keeps_the_flown_path(fails):
    """fdm_tracker._finish: flying on past a plan that reaches the goal, the first step hits a
    true obstacle (or the FDM fails): the outcome says so and keeps the path it had."""
    path = np.array([[0.0, 0.0, -50.0], [740.0, 0.0, -50.0]])
    outcome = Outcome(success=False, reason='plan ran out', distance=740.0, path_length=740.0,
                      flight_time=34.0, collided_with=(), interruptions=0, replans=0,
                      failures=0, mean_position_error=0.1, planning_times=np.array([]),
                      path=path, plans=(SimpleNamespace(start_time=0.0),), decisions=())
    field = Field(750.0, 400.0, 50.0, (Circle(1, 745.0, 0.0, 3.0),), None)
    finished = _finish(outcome, _EndingTracker(fails), field, 0.1)
    assert np.array_equal(finished.path, path) and finished.flight_time == 34.0
    assert not finished.success
    assert (finished.reason, finished.collided_with) == (
        ('plan ran out', ()) if fails else ('collision', (1,)))


def test_flight_in_wind_turbulence_and_mismatch_is_seeded(library):
    """fly_fdm(air=, air_seed=, mismatch_seed=): the FDM flies in a 3 m/s crosswind with light
    turbulence on a perturbed Drift; the same seeds fly the same flight, the planner is none
    the wiser (wind=CALM: its plans are the still-air ones), the FDM lags its still-air
    reference."""
    from mi_fdm.air import AirSettings

    air = AirSettings(wind_ned=(0.0, 3.0, 0.0), turbulence='light')
    harness = HarnessSettings(max_time=8.0)
    runs = [fly_fdm(open_field(), library, None, ReplannerSettings(interruption=False),
                    harness=harness, clock=CountingClock(TICK), air=air, air_seed=4,
                    mismatch_seed=5, wind=CALM) for _ in range(2)]
    calm = fly_fdm(open_field(), library, None, ReplannerSettings(interruption=False),
                   harness=harness, clock=CountingClock(TICK))
    assert runs[0].failure is None
    np.testing.assert_array_equal(runs[0].path, runs[1].path)
    assert runs[0].mean_position_error > calm.mean_position_error + 0.2
    assert not np.array_equal(runs[0].path, calm.path)
