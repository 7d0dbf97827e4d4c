"""The in-process kinematic closed loop (mi_lab.harness) on paper-like and built fields."""

import itertools

import numpy as np
import pytest

from mi_lab.harness import HarnessSettings, fly
from mi_planner.interruption import DecisionKind, ReplannerSettings
from mi_planner.plan import AircraftPose, reference_pose
from mi_sensor.field import Field, field_from_seed
from mi_sensor.geometry import Circle, Segment


def fake_clock():
    ticks = itertools.count()
    return lambda: next(ticks) * 1e-6


def run(field, library, connections, interruption=True, **kwargs):
    return fly(field, library, connections if interruption else None,
               ReplannerSettings(interruption=interruption), clock=fake_clock(), **kwargs)


def test_open_field_is_crossed(library, connections):
    field = Field(750.0, 400.0, 50.0, ())
    outcome = run(field, library, connections)
    assert outcome.success and outcome.reason == 'goal'
    assert outcome.distance == 750.0
    assert outcome.interruptions == 0 and outcome.failures == 0
    # straight at 22 m/s: about 34 s, path length ~ distance
    assert outcome.flight_time == pytest.approx(750.0 / 22.0, abs=0.3)
    assert outcome.path_length == pytest.approx(outcome.path[-1, 0], rel=1e-3)
    assert outcome.replans >= 2  # the 250 m horizon is extended along the way


def test_deterministic_for_a_seed(library, connections):
    field = field_from_seed(1)
    a = run(field, library, connections)
    b = run(field, library, connections)
    np.testing.assert_array_equal(a.path, b.path)
    assert [d.kind for d in a.decisions] == [d.kind for d in b.decisions]
    assert (a.success, a.distance, a.interruptions) == (b.success, b.distance, b.interruptions)


@pytest.mark.parametrize('seed', [1, 2, 4])
def test_flown_path_respects_the_truth(library, connections, seed):
    field = field_from_seed(seed)
    for interruption in (True, False):
        outcome = run(field, library, connections, interruption)
        truth = field.obstacle_set()
        assert truth.first_collision(outcome.path) is None  # collisions end the flight first
        assert np.all(np.abs(outcome.path[:, 1]) <= field.width / 2)
        if outcome.reason == 'collision':
            assert outcome.collided_with
            assert outcome.distance < field.length


def constructed_field() -> Field:
    """A wall across the centreline at 230 m, seen only once the aircraft is committed."""
    return Field(750.0, 400.0, 50.0, (Segment(0, 230.0, -150.0, 230.0, 60.0),
                                      Circle(1, 420.0, 120.0, 40.0)))


def test_interruption_at_least_as_good(library, connections):
    for field in (constructed_field(), field_from_seed(1), field_from_seed(6)):
        with_mi = run(field, library, connections, True)
        without = run(field, library, connections, False)
        assert with_mi.distance >= without.distance
        assert with_mi.success or not without.success
    # on these two paper-like fields the baseline dies in a maneuver, interruption crosses
    for seed in (1, 6):
        with_mi = run(field_from_seed(seed), library, connections, True)
        without = run(field_from_seed(seed), library, connections, False)
        assert with_mi.success and with_mi.interruptions >= 1
        assert not without.success and without.reason == 'collision'
        assert any(d.kind is DecisionKind.FAILED for d in without.decisions)


class OffsetTracker:
    """A stand-in for FDM-in-the-loop: flies 3 m east of the reference."""

    def step(self, trajectory, plan_time, dt):
        pose = reference_pose(trajectory, plan_time + dt)
        return AircraftPose(pose.position + [0.0, 3.0, 0.0], pose.heading)


def test_tracker_is_pluggable(library, connections):
    outcome = run(Field(750.0, 400.0, 50.0, ()), library, connections, tracker=OffsetTracker(),
                  harness=HarnessSettings(max_time=5.0))
    assert outcome.reason == 'time limit'
    assert outcome.mean_position_error == pytest.approx(3.0)
    np.testing.assert_allclose(outcome.path[1:, 1], 3.0, atol=1e-6)


def test_plan_fly_command(library, connections, tmp_path, capsys):
    from mi_bringup.cli import main
    from mi_planner.connections import save_connections
    from mi_planner.library import save_library

    save_library(tmp_path / 'lib.npz', library)
    save_connections(tmp_path / 'con.npz', connections)
    out = tmp_path / 'fly.png'
    assert main(['plan', 'fly', '--field-seed', '6', '--library', str(tmp_path / 'lib.npz'),
                 '--connections', str(tmp_path / 'con.npz'), '--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'crossed' in capsys.readouterr().out
    # no library file: one clear line, no fallback to any other library
    assert main(['plan', 'fly', '--field-seed', '6', '--library', str(tmp_path / 'none.npz'),
                 '--out', str(tmp_path / 'x.png')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'no primitive library' in err
    assert not (tmp_path / 'x.png').exists()


class DriftTracker:
    """A tracker that leaves the reference: its east position is pulled from the reference's
    to the line y = `drift_to` [m] over the first `ramp` [s] of flight and held there."""

    def __init__(self, drift_to: float, ramp: float = 6.0) -> None:
        self.drift_to, self.ramp, self.time = drift_to, ramp, 0.0

    def step(self, trajectory, plan_time, dt):
        self.time += dt
        pose = reference_pose(trajectory, plan_time + dt)
        pull = min(self.time / self.ramp, 1.0)
        position = pose.position.copy()
        position[1] += pull * (self.drift_to - position[1])
        return AircraftPose(position, pose.heading)


@pytest.mark.parametrize('obstacle, contact_x', [
    (Circle(7, 301.0, 60.0, 25.0), 276.0),      # met at its west side, x = cx - r
    (Segment(8, 300.0, 40.0, 300.0, 80.0), 300.0),  # no thickness: only the swept check sees it
])
def test_a_path_that_leaves_a_clear_plan_hits_the_true_field(library, connections, obstacle,
                                                               contact_x):
    """The plans keep the bumper from the obstacle; the aircraft drifts onto y = 60 m and
    flies into it. Without the harness's collision check it would cross to the goal line."""
    from mi_planner.plan import sample_plan

    field = Field(750.0, 400.0, 50.0, (obstacle,))
    outcome = run(field, library, connections, tracker=DriftTracker(60.0))
    assert (outcome.success, outcome.reason) == (False, 'collision')
    assert outcome.collided_with == (obstacle.id,)
    # the flight ends on the step that reaches the obstacle: the last clear sample lies within
    # one step (22 m/s x 0.1 s) before the contact, on the drift line
    last = outcome.path[-1]
    assert contact_x - 2.3 <= last[0] < contact_x
    assert last[1] == pytest.approx(60.0)
    assert outcome.distance == pytest.approx(last[0])
    assert field.obstacle_set().first_collision(outcome.path) is None
    # every plan in force was clear of the obstacle by the bumper: the plan did not hit it
    truth = field.obstacle_set()
    assert outcome.plans
    for plan in outcome.plans:
        position = sample_plan(plan, library).position
        assert not truth.collides(position, 10.0).any()
        assert not truth.swept_collides(position, 10.0).any()
    assert outcome.mean_position_error > 10.0
