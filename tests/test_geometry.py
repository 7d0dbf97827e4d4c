"""mi_sensor.geometry: clearances and collisions against hand values and brute-force references."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from mi_common.errors import MiError
from mi_sensor.errors import InvalidObstacleError
from mi_sensor.geometry import (
    Circle,
    ObstacleSet,
    Segment,
    point_circle_clearance,
    point_segment_distance,
    segment_segment_distance,
)

coord = st.floats(-100.0, 100.0)
point = st.tuples(coord, coord)


def _dense(a, b, n=4001):
    """n points evenly along the segment a -> b."""
    t = np.linspace(0.0, 1.0, n)[:, np.newaxis]
    return np.asarray(a) + t * (np.asarray(b) - np.asarray(a))


def _brute_point_segment(p, a, b, n=4001):
    """Distance from p to the segment by dense sampling; error <= length / (2 (n - 1))."""
    samples = _dense(a, b, n)
    return float(np.min(np.hypot(*(samples - np.asarray(p)).T)))


def _crosses(p0, p1, a, b):
    """Reference: the two segments cross, from the 2x2 linear system of their parameters."""
    d1 = np.subtract(p1, p0)
    d2 = np.subtract(b, a)
    m = np.array([d1, -d2]).T
    if abs(np.linalg.det(m)) < 1e-9:
        return None  # parallel: not a clean reference case
    t, u = np.linalg.solve(m, np.subtract(a, p0))
    return (0.0 <= t <= 1.0) and (0.0 <= u <= 1.0)


def test_circle_clearance_hand_values():
    clearance = point_circle_clearance(np.array([[5.0, 0.0], [1.0, 0.0], [3.0, 4.0]]),
                                       np.array([[0.0, 0.0]]), np.array([2.0]))
    assert_allclose(clearance[:, 0], [3.0, -1.0, 3.0])


def test_segment_distance_hand_values():
    # Wall along y from (10, -5) to (10, 5): beside it, beyond its end, on it.
    distance = point_segment_distance(np.array([[7.0, 0.0], [10.0, 9.0], [13.0, 9.0],
                                                [10.0, 2.0]]),
                                      np.array([[10.0, -5.0]]), np.array([[10.0, 5.0]]))
    assert_allclose(distance[:, 0], [3.0, 4.0, 5.0, 0.0])


@given(point, point, st.floats(0.1, 80.0))
def test_point_circle_clearance_matches_definition(p, c, r):
    clearance = point_circle_clearance(np.array([p]), np.array([c]), np.array([r]))[0, 0]
    assert clearance == pytest.approx(math.dist(p, c) - r, abs=1e-9)


@given(point, point, point)
def test_point_segment_distance_matches_dense_sampling(p, a, b):
    length = math.dist(a, b)
    distance = point_segment_distance(np.array([p]), np.array([a]), np.array([b]))[0, 0]
    reference = _brute_point_segment(p, a, b)
    assert reference - length / 8000 - 1e-9 <= distance <= reference + 1e-9


@given(point, point, point, point)
@settings(max_examples=200)
def test_segment_segment_distance_matches_dense_sampling(p0, p1, a, b):
    distance = segment_segment_distance(np.array([p0]), np.array([p1]),
                                        np.array([a]), np.array([b]))[0, 0]
    samples = _dense(p0, p1, 2001)
    reference = point_segment_distance(samples, np.array([a]), np.array([b])).min()
    # The distance to the wall is 1-Lipschitz along the piece: sampling errs by <= spacing / 2.
    assert reference - math.dist(p0, p1) / 4000 - 1e-9 <= distance <= reference + 1e-9


@given(point, point, point, point)
@settings(max_examples=300)
def test_swept_crossing_matches_linear_solve(p0, p1, a, b):
    assume(math.dist(a, b) > 1.0)
    crosses = _crosses(p0, p1, a, b)
    assume(crosses is not None)
    # Keep clear of grazing contacts, where rounding decides either way.
    ends = np.array([p0, p1])
    assume(point_segment_distance(ends, np.array([a]), np.array([b])).min() > 1e-6)
    assume(point_segment_distance(np.array([a, b]), ends[:1], ends[1:]).min() > 1e-6)
    obstacles = ObstacleSet([Segment(0, *a, *b)])
    assert obstacles.swept_collides(np.array([p0, p1]))[0] == crosses


def test_thin_wall_between_samples_is_not_tunnelled():
    wall = ObstacleSet([Segment(7, 10.0, -5.0, 10.0, 5.0)])
    path = np.array([[8.5, 0.0], [9.5, 0.0], [10.5, 0.0], [11.5, 0.0]])  # 1 m spacing
    assert not wall.collides(path).any()  # no sample touches the wall
    assert wall.swept_collides(path).tolist() == [False, True, False]
    assert wall.first_collision(path) == 2


def test_chord_through_a_circle_between_samples_collides():
    column = ObstacleSet([Circle(0, 50.0, 0.0, 3.0)])
    path = np.array([[0.0, 1.0], [100.0, -1.0]])
    assert not column.collides(path).any()
    assert column.first_collision(path) == 1


def test_first_collision_reports_a_colliding_first_sample_and_none_when_clear():
    obstacles = ObstacleSet([Circle(0, 0.0, 0.0, 5.0), Segment(1, 50.0, -5.0, 50.0, 5.0)])
    assert obstacles.first_collision(np.array([[1.0, 0.0], [20.0, 0.0]])) == 0
    assert obstacles.first_collision(np.array([[0.0, 20.0], [60.0, 20.0]])) is None
    # 5 m bumper: passing 5 m from the wall's end counts as a collision (clearance <= bumper).
    assert obstacles.first_collision(np.array([[20.0, 10.0], [60.0, 10.0]]), bumper=5.0) == 1
    assert obstacles.first_collision(np.array([[20.0, 10.0], [60.0, 10.0]]), bumper=4.9) is None


def _random_set(rng):
    obstacles = [Circle(i, *rng.uniform(-80, 80, 2), rng.uniform(2, 20)) for i in range(3)]
    obstacles += [Segment(3 + i, *rng.uniform(-80, 80, 4)) for i in range(4)]
    return ObstacleSet(obstacles)


def test_prefiltered_queries_match_brute_force_loops():
    rng = np.random.default_rng(1)
    for _ in range(20):
        obstacles = _random_set(rng)
        points = rng.uniform(-100, 100, (300, 2))
        bumper = rng.uniform(0, 10)
        reference = [min(_brute_point_segment((x, y), (o.x0, o.y0), (o.x1, o.y1), 2001)
                         if isinstance(o, Segment) else math.hypot(x - o.cx, y - o.cy) - o.radius
                         for o in obstacles) for x, y in points]
        # Sampling 2001 points of a wall <= 230 m long errs by <= 0.06 m.
        assert_allclose(obstacles.min_clearance(points), reference, atol=0.08)
        clear_margin = np.abs(np.asarray(reference) - bumper) > 0.2
        assert (obstacles.collides(points, bumper)[clear_margin]
                == (np.asarray(reference) <= bumper)[clear_margin]).all()
        # A small query box exercises the prefilter: same answer as the unfiltered clearance.
        local = rng.uniform(-10, 10, (50, 2)) + rng.uniform(-80, 80, 2)
        assert (obstacles.collides(local, bumper)
                == (obstacles.min_clearance(local) <= bumper)).all()


@given(st.integers(0, 2**31), st.floats(0.0, 20.0), st.floats(0.0, 20.0))
@settings(max_examples=50)
def test_bumper_monotonicity(seed, b1, b2):
    small, large = sorted((b1, b2))
    rng = np.random.default_rng(seed)
    obstacles = _random_set(rng)
    path = np.cumsum(rng.uniform(-3, 3, (200, 2)), axis=0)
    assert (obstacles.collides(path, small) <= obstacles.collides(path, large)).all()
    assert (obstacles.swept_collides(path, small)
            <= obstacles.swept_collides(path, large)).all()
    first_small = obstacles.first_collision(path, small)
    first_large = obstacles.first_collision(path, large)
    if first_small is not None:
        assert first_large is not None and first_large <= first_small


def test_add_replaces_by_id_and_queries_see_the_change():
    obstacles = ObstacleSet([Segment(4, 10.0, -1.0, 10.0, 1.0)])
    path = np.array([[0.0, 3.0], [20.0, 3.0]])
    assert obstacles.first_collision(path) is None
    obstacles.add(Segment(4, 10.0, -1.0, 10.0, 5.0))  # the wall grew
    assert len(obstacles) == 1 and obstacles.get(4).y1 == 5.0
    assert obstacles.first_collision(path) == 1
    assert obstacles.ids.tolist() == [4]


def test_empty_set_and_three_column_points():
    empty = ObstacleSet()
    assert not empty.collides(np.zeros((4, 3))).any()
    assert empty.swept_collides(np.zeros((4, 2))).shape == (3,)
    assert empty.first_collision(np.zeros((4, 2))) is None
    assert np.isinf(empty.min_clearance(np.zeros((2, 2)))).all()
    column = ObstacleSet([Circle(0, 0.0, 0.0, 1.0)])
    assert column.collides(np.array([[0.5, 0.0, -50.0]]))[0]  # NED z ignored


@pytest.mark.parametrize(('make', 'words'), [
    (lambda: Circle(0, math.nan, 0.0, 1.0), 'cx must be finite'),
    (lambda: Circle(0, 0.0, math.inf, 1.0), 'cy must be finite'),
    (lambda: Circle(0, 0.0, 0.0, 0.0), 'radius must be > 0'),
    (lambda: Circle(0, 0.0, 0.0, -3.0), 'radius must be > 0'),
    (lambda: Circle(0, 0.0, 0.0, '2'), 'radius must be a number'),
    (lambda: Circle(True, 0.0, 0.0, 1.0), 'id: must be an integer'),
    (lambda: Circle(-1, 0.0, 0.0, 1.0), 'id: must be in'),
    (lambda: Segment(2, 1.0, 1.0, 1.0, 1.0), 'zero length'),
    (lambda: Segment(2, 0.0, 0.0, -math.inf, 1.0), 'x1 must be finite'),
])
def test_invalid_obstacles_raise_typed_errors(make, words):
    with pytest.raises(InvalidObstacleError, match=words) as caught:
        make()
    assert isinstance(caught.value, MiError)


def test_obstacle_set_rejects_other_objects():
    with pytest.raises(InvalidObstacleError, match='Circle or a Segment'):
        ObstacleSet([(0.0, 0.0, 1.0)])


def test_batched_first_collisions_equal_the_per_path_answers():
    rng = np.random.default_rng(3)
    obstacles = _random_set(rng)
    paths = np.cumsum(rng.uniform(-2, 2, (40, 30, 2)), axis=1) + rng.uniform(-60, 60, (40, 1, 2))
    single = [obstacles.first_collision(path, 2.0) for path in paths]
    assert obstacles.first_collisions(paths, 2.0).tolist() == [
        -1 if i is None else i for i in single]
    assert any(i is None for i in single) and any(i is not None for i in single)
    assert ObstacleSet().first_collisions(paths).tolist() == [-1] * 40


def test_negative_bumper_is_refused():
    with pytest.raises(ValueError, match='bumper must be >= 0'):
        ObstacleSet([Circle(0, 0.0, 0.0, 1.0)]).collides(np.zeros((1, 2)), -1.0)
