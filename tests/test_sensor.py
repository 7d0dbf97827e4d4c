"""mi_sensor.sensor: detection at the 100 m boundary, memory, growing walls, news."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mi_sensor.errors import InvalidPositionError, SensorError
from mi_sensor.field import Field, field_from_seed
from mi_sensor.geometry import Circle, Segment
from mi_sensor.sensor import RangeSensor, SensorSettings

COLUMN = Circle(0, 200.0, 0.0, 50.0)
WALL = Segment(1, 400.0, -150.0, 400.0, 150.0)  # across the corridor, 300 m long


def _sensor(*obstacles, step=0.0):
    field = Field(750.0, 400.0, 50.0, obstacles)
    return RangeSensor(field, SensorSettings(sensing_range=100.0, wall_growth_step=step))


def test_circle_detected_exactly_at_100_m_and_revealed_whole():
    sensor = _sensor(COLUMN)
    assert not sensor.update([49.999, 0.0])  # surface 100.001 m away
    assert len(sensor.known) == 0
    assert sensor.update([50.0, 0.0, -50.0])  # surface exactly 100 m away
    assert sensor.known.obstacles == (COLUMN,)


def test_memory_news_only_once_and_revision():
    sensor = _sensor(COLUMN)
    assert sensor.update([60.0, 0.0])
    assert not sensor.update([70.0, 0.0])  # nothing new
    assert not sensor.update([-500.0, 0.0])  # far away: still remembered
    assert sensor.known.obstacles == (COLUMN,)
    assert sensor.revision == 1


def test_wall_is_revealed_only_inside_the_disc_and_grows_with_its_id():
    sensor = _sensor(WALL)
    assert not sensor.update([300.0, 0.0])  # 100 m away: a tangent point, no length
    assert sensor.update([300.5, 0.0])
    half = math.sqrt(100.0**2 - 99.5**2)  # half chord of the disc at 99.5 m: 9.99 m
    seen = sensor.known.get(1)
    assert_allclose([seen.x0, seen.y0, seen.x1, seen.y1], [400.0, -half, 400.0, half])
    previous = seen.length
    for x in (320.0, 360.0, 399.0):
        assert sensor.update([x, 0.0])
        grown = sensor.known.get(1)
        assert grown.id == 1 and grown.length > previous
        previous = grown.length
    assert sensor.update([400.0, 60.0])  # the disc now reaches the true end y = 150
    seen = sensor.known.get(1)
    assert (seen.x1, seen.y1) == (400.0, 150.0)
    assert seen.y0 == pytest.approx(-math.sqrt(100.0**2 - 1.0))  # hull keeps what (399, 0) saw
    assert len(sensor.known) == 1


def test_hull_of_parts_seen_at_both_ends_is_the_true_wall():
    sensor = _sensor(WALL)
    assert sensor.update([400.0, -120.0])
    assert sensor.update([400.0, 120.0])
    assert sensor.known.obstacles == (WALL,)


def test_small_growth_is_not_news_until_it_adds_up_to_the_step():
    sensor = _sensor(WALL, step=1.0)
    assert sensor.update([350.0, 0.0])
    length = sensor.known.get(1).length  # 2 sqrt(100^2 - 50^2) = 173.2 m
    assert length == pytest.approx(2 * math.sqrt(7500.0))
    assert not sensor.update([350.1, 0.0])  # +0.12 m of wall: not news, not stored
    assert sensor.known.get(1).length == length
    grew = [sensor.update([350.1 + 0.1 * k, 0.0]) for k in range(1, 10)]
    assert any(grew)
    assert sensor.known.get(1).length - length >= 1.0


def test_reaching_the_true_end_is_news_even_below_the_step():
    short = Segment(1, 400.0, -10.0, 400.0, 10.0)
    sensor = _sensor(short, step=5.0)
    assert sensor.update([300.0 + 1e-3, 0.0])  # a tiny first piece
    assert sensor.update([305.0, 0.0])  # grows to the whole 20 m wall
    assert sensor.known.obstacles == (short,)


def test_start_of_generated_fields_sees_nothing():
    for seed in range(50):
        sensor = RangeSensor(field_from_seed(seed))
        assert not sensor.update([0.0, 0.0, -50.0])
        assert len(sensor.known) == 0


def test_known_is_a_subset_of_the_truth_seen_within_range_along_a_flight():
    field = field_from_seed(4)
    truth = {o.id: o for o in field.obstacles}
    sensor = RangeSensor(field, SensorSettings(wall_growth_step=0.0))
    rng = np.random.default_rng(0)
    track = np.cumsum(np.column_stack([np.full(1500, 0.5), rng.normal(0.0, 0.5, 1500)]), axis=0)
    news = [sensor.update(p) for p in track]
    assert sum(news) == sensor.revision > 0
    ids = list(field.obstacle_set().ids)
    clearance = field.obstacle_set().clearance(track)  # (positions, obstacles)
    for known in sensor.known:
        true = truth[known.id]
        assert clearance[:, ids.index(known.id)].min() <= 100.0
        if isinstance(known, Circle):
            assert known == true
            continue
        for x, y in ((known.x0, known.y0), (known.x1, known.y1)):
            # Each end lies on the true wall and was within range of a visited position.
            on_wall = Field(1.0, 1.0, 0.0, (true,)).obstacle_set().min_clearance([x, y])[0]
            assert on_wall < 1e-9
            assert np.hypot(*(track - (x, y)).T).min() <= 100.0 + 1e-6
    for i in truth:
        if i not in sensor.known:
            assert clearance[:, ids.index(i)].min() > 100.0 - 1e-9


@pytest.mark.parametrize('position', [[math.nan, 0.0], [0.0, math.inf, 0.0], [1.0],
                                      [1.0, 2.0, 3.0, 4.0]])
def test_bad_positions_raise_and_change_nothing(position):
    sensor = _sensor(COLUMN)
    with pytest.raises(InvalidPositionError):
        sensor.update(position)
    assert len(sensor.known) == 0 and sensor.revision == 0


def test_settings_validation():
    with pytest.raises(SensorError, match='sensing_range must be finite and > 0'):
        SensorSettings(sensing_range=0.0)
    with pytest.raises(SensorError, match='sensing_range'):
        SensorSettings(sensing_range=math.nan)
    with pytest.raises(SensorError, match='wall_growth_step'):
        SensorSettings(wall_growth_step=-1.0)
