"""Planning in a steady wind (issue 14 point 1): primitives flown in the air mass, displaced by
wind x time in the ground frame, in the search, the splices, the reference and the FDM loop."""

import itertools

import numpy as np
import pytest
from support.synthetic_library import AIRSPEED, STRAIGHT

from mi_planner.hybrid_astar import (
    HybridAStar,
    ManeuverStart,
    NoPathError,
    TrimStart,
    Workspace,
)
from mi_planner.interruption import Corridor, DecisionKind, Replanner, ReplannerSettings
from mi_planner.library import place
from mi_planner.plan import (
    Plan,
    junction_gaps,
    maneuver_segment,
    sample_plan,
    segment_end_pose,
    trim_segment,
)
from mi_sensor.geometry import Circle, ObstacleSet

START = np.array([0.0, 0.0, -50.0])
WIND = (0.0, 8.0, 0.0)  # [m/s] NED: towards east, across the northbound start
BUMPER = 10.0


@pytest.fixture(scope='module')
def planner(library):
    return HybridAStar(library)


def sidestep(library):
    return next(m for m in library.maneuvers if m.name == 'sidestep_right_1.5s')


def workspace(obstacles, wind) -> Workspace:
    return Workspace(ObstacleSet(obstacles), BUMPER, -200.0, 200.0, -50.0, -150.0, -20.0, wind)


def test_sample_plan_is_the_library_path_plus_wind_times_time(library):
    """A 2 s straight trim then a sidestep, hand values: the trim at (22 t, 8 t), the maneuver
    at its still-air placement + wind x (time since its start); no jump at the junction."""
    trim = trim_segment(library, STRAIGHT, 0.0, 2.0, START, 0.0)
    end, heading = segment_end_pose(trim, library, WIND)
    np.testing.assert_allclose(end, START + [2.0 * AIRSPEED, 16.0, 0.0], atol=1e-9)
    m = sidestep(library)
    man = maneuver_segment(library, m.id, 0, m.samples - 1, trim.end_time, end, heading)
    plan = Plan((trim, man), 5.0, library.library_id, library.sample_period, False, wind=WIND)
    trajectory = sample_plan(plan, library)
    t = trajectory.time
    first = t < 2.0 - 1e-9
    np.testing.assert_allclose(trajectory.position[first],
                               START + np.column_stack([AIRSPEED * t[first], 8.0 * t[first],
                                                        0 * t[first]]), atol=1e-9)
    still, _ = place(end, heading, m.position, m.heading)
    np.testing.assert_allclose(trajectory.position[~first],
                               still + np.outer(m.time - m.time[0], WIND), atol=1e-9)
    # headings and the eq. 1 states stay the library's (air-relative)
    calm = sample_plan(Plan((trim, man), 5.0, library.library_id, library.sample_period,
                            False), library)
    np.testing.assert_array_equal(trajectory.state, calm.state)
    jumps, turns, _ = junction_gaps(plan, library)
    assert jumps.max() < 1e-9 and turns.max() < 1e-12


def test_the_search_checks_the_displaced_path(library, planner):
    """The forced rest of a sidestep in an 8 m/s crosswind: a column only on the displaced path
    blocks it, a column only on the still-air path does not (and in still air the reverse)."""
    m = sidestep(library)
    still, _ = place(START, 0.0, m.position, m.heading)
    blown = still + np.outer(m.time, WIND)
    k = len(m.time) - 5  # late in the maneuver: about 50 m downwind of the still-air path

    def gap(point, path):
        return np.hypot(*(path[:, :2] - point[:2]).T).min()

    assert gap(blown[k], still) > 25.0 and gap(still[k], blown) > 25.0
    on_blown, on_still = Circle(1, *blown[k, :2], 3.0), Circle(2, *still[k, :2], 3.0)
    start = ManeuverStart(m.id, 0, START, 0.0)
    goal = 10.0  # the search ends with the forced edge
    with pytest.raises(NoPathError, match='rest of maneuver'):
        planner.search(start, workspace([on_blown], WIND), goal)
    result = planner.search(start, workspace([on_still], WIND), goal)
    with pytest.raises(NoPathError, match='rest of maneuver'):
        planner.search(start, workspace([on_still], (0.0, 0.0, 0.0)), goal)
    planner.search(start, workspace([on_blown], (0.0, 0.0, 0.0)), goal)
    # the search's end node is where the plan's reference ends
    plan = Plan(result.segments, 0.0, library.library_id, library.sample_period, False,
                wind=WIND)
    np.testing.assert_allclose(result.end_position, blown[-1], atol=1e-9)
    np.testing.assert_allclose(sample_plan(plan, library).position[-1], blown[-1], atol=1e-9)


def test_search_plans_in_wind_are_clear_and_continuous(library, planner):
    """A search through a field of columns in a crosswind: the plan's reference (drifting
    with the wind) keeps the bumper from every column and has no jumps."""
    columns = [Circle(i, x, y, 15.0) for i, (x, y) in enumerate(
        [(120.0, 10.0), (200.0, 80.0), (260.0, -40.0), (330.0, 40.0)])]
    space = workspace(columns, WIND)
    result = planner.search(TrimStart(STRAIGHT, START, 0.0), space, 400.0)
    plan = Plan(result.segments, 0.0, library.library_id, library.sample_period, False,
                wind=WIND)
    path = sample_plan(plan, library).position
    obstacles = ObstacleSet(columns)
    assert not obstacles.collides(path, BUMPER).any()
    assert not obstacles.swept_collides(path, BUMPER).any()
    jumps, _, _ = junction_gaps(plan, library)
    assert jumps.max(initial=0.0) < 1e-6
    np.testing.assert_allclose(path[-1], result.end_position, atol=1e-6)


def test_interruption_in_wind_splices_on_the_displaced_path(library, connections, planner):
    """A sidestep cut by a column in a crosswind: the Replanner switches through a connection,
    the new plan starts where the drifting reference is and has no jump at the splice."""
    m = sidestep(library)
    first = maneuver_segment(library, m.id, 0, m.samples - 1, 0.0, START, 0.0)
    end, heading = segment_end_pose(first, library, WIND)
    rest = trim_segment(library, STRAIGHT, first.end_time, 20.0, end, heading)
    plan = Plan((first, rest), 0.0, library.library_id, library.sample_period, False, 1, WIND)
    ticks = itertools.count()
    mi = Replanner(library, connections, Corridor(750.0, 0.0, -200.0, 200.0),
                   ReplannerSettings(), clock=lambda: next(ticks) * 1e-6, planner=planner,
                   wind=WIND)
    mi.set_plan(plan)
    before = sample_plan(plan, library)
    column = Circle(7, *before.position[50, :2], 12.0)
    decision = mi.step(1.0, ObstacleSet([column]), revision=1)
    assert decision.kind is DecisionKind.INTERRUPTED
    assert mi.plan.wind == WIND
    jumps, turns, _ = junction_gaps(mi.plan, library)
    assert jumps.max() < 1e-6 and turns.max() < 1e-9
    np.testing.assert_allclose(mi.trajectory.position[0], before.position[10], atol=1e-9)
    assert not ObstacleSet([column]).swept_collides(mi.trajectory.position, BUMPER).any()


def test_a_bad_wind_is_a_one_line_error(library, connections, planner):
    with pytest.raises(Exception, match='wind must be 3 finite'):
        Replanner(library, connections, Corridor(750.0, 0.0, -200.0, 200.0), planner=planner,
                  wind=(1.0, float('nan'), 0.0))


def test_fdm_flight_in_a_known_steady_wind_tracks_its_plan():
    """The Drift in a steady 5 m/s headwind and 3 m/s crosswind, no turbulence: with the wind
    known to the planner (fly_fdm's default) the FDM stays within centimetres of the drifting
    reference; with it unknown, metres behind the still-air one within 3 s."""
    from mi_fdm.air import AirSettings
    from mi_lab.fdm_tracker import fly_fdm
    from mi_lab.harness import HarnessSettings
    from mi_planner.clock import CountingClock
    from mi_planner.library import DEFAULT_LIBRARY, load_library
    from mi_planner.plan import CALM
    from mi_sensor.field import Field

    library = load_library(DEFAULT_LIBRARY)
    air = AirSettings(wind_ned=(-5.0, 3.0, 0.0))
    known, unknown = (fly_fdm(Field(750.0, 400.0, 50.0, ()), library, None,
                              ReplannerSettings(interruption=False),
                              harness=HarnessSettings(max_time=3.0),
                              clock=CountingClock(50e-6), air=air, wind=wind)
                      for wind in (None, CALM))
    assert known.failure is None and unknown.failure is None
    assert known.outcome.plans[0].wind == air.wind_ned
    assert known.position_error.max() < 0.1
    assert unknown.mean_position_error > 2.0


def test_mi_run_gives_the_planner_the_wind_unless_unknown():
    """`mi run --wind E,N,U`: the FDM's wind and the planner's (ENU, graph.yaml's `wind`);
    --wind-unknown keeps the planner in still air. A malformed wind is a one-line error."""
    from mi_bringup.run_commands import RunOptions, _load_field, node_parameters
    from mi_common.errors import MiError
    from mi_planner.planner_node import PlannerNodeSettings

    for known, planner_wind in ((True, [3.0, -1.0, 0.0]), (False, [0.0, 0.0, 0.0])):
        options = RunOptions(wind=(3.0, -1.0, 0.0), wind_known=known)
        parameters = node_parameters(options, _load_field(options))
        assert parameters['fdm']['wind'] == [3.0, -1.0, 0.0]
        assert parameters['planner']['wind'] == planner_wind
    with pytest.raises(MiError, match=r'wind must be \[east, north, up\]'):
        PlannerNodeSettings(wind=(1.0, 2.0))


def test_the_matrix_says_whether_the_wind_is_known():
    from mi_lab.matrix import MatrixSettings, _protocol

    assert 'steady wind is known to the planner' in ' '.join(
        _protocol(MatrixSettings(wind_known=True), ['gentle']))
    assert 'do not know the wind' in ' '.join(
        _protocol(MatrixSettings(wind_known=False), ['gentle']))
