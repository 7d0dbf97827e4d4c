"""Hybrid A* over the primitives (mi_planner.hybrid_astar), on the synthetic kinematic library."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.synthetic_library import STRAIGHT, synthetic_library

from mi_controller.reference import Reference
from mi_planner.collision import PackedObstacles, edge_bounds, edges_invalid, mark_invalid
from mi_planner.hybrid_astar import (
    HybridAStar,
    ManeuverStart,
    NoPathError,
    SearchSettings,
    SearchTimeoutError,
    StartInCollisionError,
    TrimStart,
    Workspace,
)
from mi_planner.plan import Plan, junction_gaps, sample_plan
from mi_sensor.field import field_from_seed
from mi_sensor.geometry import Circle, ObstacleSet, Segment

BUMPER = 10.0
START = np.array([0.0, 0.0, -50.0])


@pytest.fixture(scope='module')
def library():
    return synthetic_library()


@pytest.fixture(scope='module')
def planner(library):
    # a generous wall-time budget: results must not depend on how busy the machine is
    return HybridAStar(library, SearchSettings(time_budget=10.0))


def workspace(obstacles, y=200.0) -> Workspace:
    return Workspace(ObstacleSet(obstacles), BUMPER, -y, y, 0.0, -150.0, -20.0)


def as_plan(library, result) -> Plan:
    return Plan(result.segments, 0.0, library.library_id, library.sample_period, False)


def brute_force_clear(obstacles: ObstacleSet, path: np.ndarray, bumper: float) -> bool:
    """Every sample and every piece between samples clear, by mi_sensor's ObstacleSet."""
    return (not obstacles.collides(path, bumper).any()
            and not obstacles.swept_collides(path, bumper).any())


def test_finds_a_path_around_a_wall(library, planner):
    wall = Segment(0, 150.0, -80.0, 150.0, 80.0)
    space = workspace([wall])
    result = planner.search(TrimStart(STRAIGHT, START, 0.0), space, 250.0)
    trajectory = sample_plan(as_plan(library, result), library)
    assert trajectory.position[-1, 0] >= 250.0
    assert result.end_position[0] >= 250.0
    # Where the path crosses the wall's line it passes beyond an end, outside the bumper.
    crossing = np.argmin(np.abs(trajectory.position[:, 0] - 150.0))
    assert abs(trajectory.position[crossing, 1]) > 80.0 + BUMPER
    assert brute_force_clear(space.obstacles, trajectory.position, BUMPER)


def test_open_space_goes_straight_for_the_goal(library, planner):
    result = planner.search(TrimStart(STRAIGHT, START, 0.0), workspace([]), 200.0)
    trajectory = sample_plan(as_plan(library, result), library)
    assert result.end_position[0] >= 200.0
    # never worse than coasting 10 s straight (200 m at 22 m/s in 1, 2, 4 s edges)
    assert result.cost <= 10.0 + 1e-9
    assert np.abs(trajectory.position[:, 1]).max() < 2.0
    assert np.all(np.diff(trajectory.position[:, 0]) > 0)


def test_start_in_collision_is_a_typed_error(planner):
    space = workspace([Circle(0, 0.0, 15.0, 8.0)])  # 7 m from the start, bumper 10 m
    with pytest.raises(StartInCollisionError):
        planner.search(TrimStart(STRAIGHT, START, 0.0), space, 250.0)
    with pytest.raises(StartInCollisionError):  # outside the altitude band
        planner.search(TrimStart(STRAIGHT, np.array([0.0, 0.0, -10.0]), 0.0), workspace([]),
                       250.0)


def test_no_path_is_a_typed_error(library):
    # A 60 m wide corridor closed by a wall: turning around needs more room than that.
    search = HybridAStar(library, SearchSettings(time_budget=30.0, max_expansions=10**6))
    space = workspace([Segment(0, 120.0, -40.0, 120.0, 40.0)], y=30.0)
    with pytest.raises(NoPathError):
        search.search(TrimStart(STRAIGHT, START, 0.0), space, 250.0)


def test_timeout_and_cancel_are_typed_errors(library):
    wall = Segment(0, 150.0, -80.0, 150.0, 80.0)
    ticks = itertools.count()
    search = HybridAStar(library, SearchSettings(time_budget=5.0))
    with pytest.raises(SearchTimeoutError):  # a clock that advances 1 s per reading
        search.search(TrimStart(STRAIGHT, START, 0.0), workspace([wall]), 250.0,
                      clock=lambda: float(next(ticks)))
    with pytest.raises(SearchTimeoutError):
        search.search(TrimStart(STRAIGHT, START, 0.0), workspace([wall]), 250.0,
                      cancel=lambda: True)
    tight = HybridAStar(library, SearchSettings(max_expansions=3))
    with pytest.raises(SearchTimeoutError):
        tight.search(TrimStart(STRAIGHT, START, 0.0), workspace([wall]), 250.0)


@pytest.mark.parametrize('seed', [0, 1, 2, 3, 4, 5])
def test_every_sample_clear_on_random_fields(library, planner, seed):
    """These six paper-like fields are solved whole from the start: today each takes at most
    141 of the 3000 expansions (seeds 2 and 4; the others < 30). A clock that stands still
    leaves the expansion budget as the only limit, so the outcome does not depend on the
    machine's load, and a failure is a failure of the search, not skipped."""
    field = field_from_seed(seed)
    space = workspace(field.obstacles)
    result = planner.search(TrimStart(STRAIGHT, START, 0.0), space, field.length,
                            clock=lambda: 0.0)
    assert result.end_position[0] >= field.length
    trajectory = sample_plan(as_plan(library, result), library)
    assert trajectory.position[-1, 0] >= field.length
    assert brute_force_clear(space.obstacles, trajectory.position, BUMPER)
    assert np.all(np.abs(trajectory.position[:, 1]) <= 200.0)
    assert np.all((trajectory.position[:, 2] >= -150.0) & (trajectory.position[:, 2] <= -20.0))


def assert_continuous(library, plan: Plan) -> None:
    jumps, turns, gaps = junction_gaps(plan, library)
    np.testing.assert_allclose(jumps, 0.0, atol=1e-6)
    np.testing.assert_allclose(turns, 0.0, atol=1e-9)
    np.testing.assert_allclose(gaps, 0.0, atol=1e-9)
    trajectory = sample_plan(plan, library)
    step = np.linalg.norm(np.diff(trajectory.position, axis=0), axis=1)
    assert step.max() <= 22.0 * library.sample_period * 1.01  # no jumps between samples
    assert np.abs(np.diff(trajectory.heading)).max() < 0.2
    np.testing.assert_allclose(np.diff(trajectory.time), library.sample_period, atol=1e-9)


def test_plan_segments_chain_without_jumps(library, planner):
    space = workspace([Segment(0, 150.0, -80.0, 150.0, 80.0), Circle(1, 300.0, 60.0, 40.0)])
    result = planner.search(TrimStart(STRAIGHT, START, 0.0), space, 400.0)
    assert len(result.segments) >= 3
    assert_continuous(library, as_plan(library, result))


def test_start_inside_a_maneuver(library, planner):
    reversal = next(m for m in library.maneuvers if m.name == 'turn_180_right')
    origin, heading = np.array([100.0, -20.0, -60.0]), 0.3
    start = ManeuverStart(reversal.id, 20, origin, heading, t_ab=0.4)
    result = planner.search(start, workspace([]), 250.0, start_time=1.5)
    first = result.segments[0]
    assert (first.primitive_id, first.first_sample, first.last_sample) == (
        reversal.id, 20, reversal.samples - 1)
    assert first.t_ab == 0.4 and first.start_time == 1.5
    np.testing.assert_allclose(first.origin, origin)
    plan = Plan(result.segments, 0.0, library.library_id, library.sample_period, False)
    assert_continuous(library, plan)
    trajectory = sample_plan(plan, library)
    # the first sample is maneuver sample 20 placed by the given frame
    c, s = math.cos(heading), math.sin(heading)
    p = reversal.position[20]
    np.testing.assert_allclose(trajectory.position[0],
                               origin + [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]])
    assert trajectory.position[-1, 0] >= 250.0
    assert trajectory.index_at(1.5) == 0 and trajectory.index_at(1.5 + 0.35) == 3
    assert trajectory.sample[trajectory.index_at(1.8)] == 23
    # the controller's reference takes the sampled arrays as they are
    reference = Reference(trajectory.time, trajectory.position, trajectory.state,
                          trajectory.controls)
    np.testing.assert_allclose(reference.sample(2.0).position, trajectory.position[5])


def test_start_inside_a_maneuver_whose_rest_collides(library, planner):
    reversal = next(m for m in library.maneuvers if m.name == 'turn_180_right')
    end = reversal.position[-1]
    space = workspace([Circle(0, end[0], end[1] - 50.0, 5.0)])
    with pytest.raises(NoPathError):
        planner.search(ManeuverStart(reversal.id, 10, START, 0.0), space, 250.0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), psi=st.floats(-math.pi, math.pi),
       windy=st.booleans())
def test_collision_kernel_matches_brute_force(seed, psi, windy):
    """The numba kernel against mi_sensor's ObstacleSet on random wiggly paths and obstacles,
    in still air or displaced by a random steady wind x the samples' times."""
    rng = np.random.default_rng(seed)
    n_edges = 4
    rel = np.concatenate([np.cumsum(rng.normal(0, 3, (12, 3)), axis=0) for _ in range(n_edges)])
    tau = np.tile(np.arange(12) * 0.5, n_edges)
    wind = rng.normal(0, 4, 3) * windy
    sample_edge = np.repeat(np.arange(n_edges), 12)
    obstacles = ObstacleSet(
        [Circle(i, *rng.uniform(-60, 60, 2), rng.uniform(1, 10)) for i in range(3)]
        + [Segment(3 + i, *rng.uniform(-60, 60, 4)) for i in range(3)])
    packed = PackedObstacles(obstacles)
    x, y, z = rng.uniform(-5, 5, 3)
    reach = float(np.hypot(rel[:, 0], rel[:, 1]).max())
    bad = edges_invalid(rel, tau, sample_edge, n_edges, reach, x, y, z, psi, wind,
                        packed.centers, packed.radii, packed.starts, packed.ends, 2.0, -1e9, 1e9,
                        -1e9, -1e9, 1e9)
    c, s = math.cos(psi), math.sin(psi)
    world = np.column_stack([x + c * rel[:, 0] - s * rel[:, 1], y + s * rel[:, 0] + c * rel[:, 1]])
    world += wind[:2] * tau[:, np.newaxis]
    expected = [not brute_force_clear(obstacles, world[sample_edge == e], 2.0)
                for e in range(n_edges)]
    assert bad.tolist() == expected
    # the plan-cut check: first colliding sample and the obstacles met
    first, ids = packed.path_hits(world, 2.0)
    assert first == obstacles.first_collision(world, 2.0)
    near = obstacles.clearance(world).min(axis=0) <= 2.0  # a sample close to it, or
    crossed = [o.id for o in obstacles if ObstacleSet([o]).swept_collides(world, 2.0).any()]
    assert set(ids) == set(obstacles.ids[near].tolist()) | set(crossed)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 10**6), psi=st.floats(-math.pi, math.pi),
       width=st.floats(20.0, 400.0), bumper=st.floats(0.0, 15.0),
       wind=st.sampled_from(['calm', 'horizontal', 'any']))
def test_bounded_kernel_matches_the_sample_kernel(seed, psi, width, bumper, wind):
    """mark_invalid (bounding circles first) gives edges_invalid's answer, edge by edge, with
    obstacles near, far and crossing, corridors and bands that cut some edges, in still air
    and in a steady wind (horizontal, or with an up/down part)."""
    rng = np.random.default_rng(seed)
    n_edges = 6
    lengths = rng.integers(1, 30, n_edges)
    rel = np.concatenate([np.cumsum(rng.normal(0, 4, (n, 3)), axis=0) for n in lengths])
    tau = np.concatenate([np.arange(n) * 0.3 for n in lengths])
    w = rng.normal(0, 5, 3) * {'calm': 0.0, 'horizontal': np.array([1, 1, 0]), 'any': 1.0}[wind]
    sample_edge = np.repeat(np.arange(n_edges), lengths)
    obstacles = ObstacleSet(
        [Circle(i, *rng.uniform(-150, 150, 2), rng.uniform(1, 40)) for i in range(3)]
        + [Segment(3 + i, *rng.uniform(-150, 150, 4)) for i in range(4)])
    packed = PackedObstacles(obstacles)
    x, y, z = rng.uniform(-20, 20, 3)
    y_min, y_max, x_min = -width / 2, width / 2, -rng.uniform(0, 100)
    z_min, z_max = z - rng.uniform(0, 60), z + rng.uniform(0, 60)
    reach = float(np.hypot(rel[:, 0], rel[:, 1]).max())
    expected = edges_invalid(rel, tau, sample_edge, n_edges, reach, x, y, z, psi, w,
                             packed.centers, packed.radii, packed.starts, packed.ends, bumper,
                             y_min, y_max, x_min, z_min, z_max)
    bad = np.ones(n_edges, bool)
    mark_invalid(bad, rel, tau, *edge_bounds(rel, tau, sample_edge, n_edges), x, y, z, psi, w,
                 packed.circle_table, packed.wall_table,
                 np.array([bumper, y_min, y_max, x_min, z_min, z_max]))
    assert bad.tolist() == expected.tolist()
