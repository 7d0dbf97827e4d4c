"""mi_bringup.flight_report: the end of a recorded flight and its numbers, on hand-made flights."""

import dataclasses
import math

import numpy as np
import pytest

from mi_bringup.flight_report import FlightRecord, RecordedEvent, assess, describe
from mi_sensor.field import Field
from mi_sensor.geometry import Circle, Segment

DT = 0.01  # [s]


def _field() -> Field:
    # a wall across x = 100 m for y in [20, 60] m, a column at (200, -50) m of radius 10 m
    return Field(length=300.0, width=400.0, start_altitude=50.0,
                 obstacles=(Segment(0, 100.0, 20.0, 100.0, 60.0), Circle(1, 200.0, -50.0, 10.0)))


def _record(path: np.ndarray, events=(), errors=None) -> FlightRecord:
    n = len(path)
    times = np.arange(n) * DT
    errors = np.ones(n) if errors is None else errors
    return FlightRecord(steps=np.arange(n), times=times, path=path, plans=(),
                        events=tuple(events), tracking_times=times, tracking_errors=errors,
                        counts={})


def _straight(y: float, x_end: float, step: float = 0.25, altitude: float = 50.0) -> np.ndarray:
    x = np.arange(0.0, x_end + 1e-9, step)
    return np.column_stack([x, np.full_like(x, y), np.full_like(x, -altitude)])


def _event(time: float, success: bool = True) -> RecordedEvent:
    return RecordedEvent(time, success, 1, 2 if success else 1, 5, 10, 6, 3)


def test_a_clear_flight_ends_at_the_first_state_past_the_goal_line():
    path = _straight(0.0, 310.0)  # x = 0, 0.25, ... : 300.0 is sample 1200
    record = _record(path, events=[_event(1.0), _event(2.0, success=False), _event(20.0)],
                     errors=np.r_[np.full(1201, 2.0), np.full(len(path) - 1201, 50.0)])
    outcome = assess(record, _field())
    assert outcome.crossed and outcome.reason == 'crossed'
    assert outcome.end_step == 1200
    assert outcome.distance == pytest.approx(300.0)
    assert outcome.progress == pytest.approx(300.0)
    # the failed attempt is no interruption; the one at 20 s comes after the end (12 s)
    assert outcome.interruptions == 1
    np.testing.assert_allclose(outcome.interruption_points, [[25.0, 0.0, -50.0]])
    assert outcome.mean_tracking_error == pytest.approx(2.0)  # errors after the end left out
    assert describe(outcome).startswith('crossed the goal line after 300.0 m flown (12.0 s')


def test_a_piece_through_a_wall_between_two_states_is_a_collision():
    # y = 40 m passes the wall at x = 100 m; states 1.5 m apart straddle it (99.0, 100.5)
    path = _straight(40.0, 310.0, step=1.5)
    outcome = assess(_record(path), _field())
    assert outcome.reason == 'collision' and not outcome.crossed
    assert outcome.collided_with == (0,)
    assert path[outcome.end_step - 1, 0] < 100.0 <= path[outcome.end_step, 0]
    assert outcome.distance == pytest.approx(path[outcome.end_step, 0])


def test_the_column_is_hit_and_named():
    outcome = assess(_record(_straight(-45.0, 310.0)), _field())
    assert outcome.reason == 'collision' and outcome.collided_with == (1,)
    # first sample inside the circle (x - 200)^2 + 5^2 <= 10^2: x >= 200 - sqrt(75)
    assert _straight(-45.0, 310.0)[outcome.end_step, 0] == pytest.approx(
        math.ceil((200.0 - math.sqrt(75.0)) / 0.25) * 0.25)


def test_the_ground_ends_the_flight_before_the_goal_line():
    path = _straight(0.0, 310.0)
    path[:, 2] = np.linspace(-50.0, 10.0, len(path))  # descends through the ground
    outcome = assess(_record(path), _field())
    first_below = int(np.flatnonzero(-path[:, 2] <= 0.0)[0])
    assert outcome.reason == 'ground' and outcome.end_step == first_below


def test_a_flight_cut_at_the_time_limit_says_so():
    path = _straight(0.0, 100.0 - 0.25)[:-1]  # never reaches the wall or the goal
    record = _record(path)
    limit = record.times[-1]
    assert assess(record, _field(), max_time=limit).reason == 'max time'
    assert assess(record, _field(), max_time=limit + 1.0).reason == 'stopped'
    untracked = dataclasses.replace(record, tracking_times=np.array([]),
                                    tracking_errors=np.array([]))
    assert math.isnan(assess(untracked, _field()).mean_tracking_error)
    assert 'mean tracking error n/a' in describe(assess(untracked, _field()))
