"""Algorithm 1 (mi_planner.interruption) on constructed scenarios with the synthetic library."""

import itertools

import numpy as np
import pytest
from support.synthetic_library import STRAIGHT, WEIGHTS

from mi_planner.errors import PlanningError
from mi_planner.hybrid_astar import HybridAStar
from mi_planner.interruption import (
    ANCHOR_SEGMENT,
    PRIORITY_EARLIEST,
    PRIORITY_T_AB,
    REPLAN_FROM_FLOWN,
    TRIGGER_EXTENDED,
    TRIGGER_LITERAL,
    Corridor,
    DecisionKind,
    FlownState,
    Replanner,
    ReplannerSettings,
    connection_queue,
)
from mi_planner.plan import (
    Plan,
    junction_gaps,
    maneuver_segment,
    reference_pose,
    sample_plan,
    trim_segment,
)
from mi_sensor.geometry import Circle, ObstacleSet

CORRIDOR = Corridor(goal_x=750.0, x_min=0.0, y_min=-200.0, y_max=200.0)
START = np.array([0.0, 0.0, -50.0])
DT = 0.1


@pytest.fixture(scope='module')
def planner(library):
    return HybridAStar(library)


def fake_clock():
    """1 us per reading: decisions do not depend on the machine's speed."""
    ticks = itertools.count()
    return lambda: next(ticks) * 1e-6


def replanner(library, connections, planner, **changes) -> Replanner:
    return Replanner(library, connections, CORRIDOR, ReplannerSettings(**changes),
                     clock=fake_clock(), planner=planner)


def long_maneuver_plan(library, name: str, now: float, position, heading: float,
                       plan_id: int = 1) -> Plan:
    """Fly maneuver `name` from the pose, then straight for 20 s."""
    m = next(m for m in library.maneuvers if m.name == name)
    first = maneuver_segment(library, m.id, 0, m.samples - 1, 0.0, position, heading)
    end = first.origin + np.r_[np.cos(heading) * m.position[-1, 0]
                               - np.sin(heading) * m.position[-1, 1],
                               np.sin(heading) * m.position[-1, 0]
                               + np.cos(heading) * m.position[-1, 1], m.position[-1, 2]]
    rest = trim_segment(library, STRAIGHT, first.end_time, 20.0, end,
                        heading + m.heading[-1])
    return Plan((first, rest), now, library.library_id, library.sample_period, False, plan_id)


def sidestep_scenario(library):
    """The aircraft flies a 7.3 s sidestep; at t = 1 s a column appears on its path at 5 s."""
    plan = long_maneuver_plan(library, 'sidestep_right_1.5s', 0.0, START, 0.0)
    m = library.maneuvers[plan.segments[0].primitive_id]
    column = Circle(7, *m.position[50, :2], 12.0)
    return plan, m, column


def clear(obstacles: ObstacleSet, path: np.ndarray, bumper: float) -> bool:
    return (not obstacles.collides(path, bumper).any()
            and not obstacles.swept_collides(path, bumper).any())


def test_switches_through_a_connection_when_the_maneuver_is_cut(library, connections, planner):
    plan, m, column = sidestep_scenario(library)
    mi = replanner(library, connections, planner)
    mi.set_plan(plan)
    assert mi.step(0.5, ObstacleSet(), revision=0).kind is DecisionKind.KEPT
    known = ObstacleSet([column])
    decision = mi.step(1.0, known, revision=1)
    assert decision.kind is DecisionKind.INTERRUPTED
    assert decision.obstacle_ids == (7,)
    assert decision.from_maneuver == m.id and decision.from_sample >= 10
    assert decision.to_maneuver != m.id and decision.connections_tried >= 1
    assert decision.plan_id_after != decision.plan_id_before == plan.plan_id
    new = mi.plan
    assert new.start_time == 1.0
    # prefix of the current maneuver up to the switch sample, then the connection target
    first, second = new.segments[0], new.segments[1]
    if decision.from_sample > 10:
        assert (first.primitive_id, first.first_sample, first.last_sample) == (
            m.id, 10, decision.from_sample)
    else:
        second = first
    assert (second.primitive_id, second.first_sample) == (decision.to_maneuver,
                                                          decision.to_sample)
    assert second.t_ab == pytest.approx(decision.t_ab) and decision.t_ab < 1.0
    assert decision.switch_time == pytest.approx(1.0 + (decision.from_sample - 10) * DT)
    jumps, turns, _ = junction_gaps(new, library)
    assert jumps.max() < 1e-6 and turns.max() < 1e-9
    # the new plan starts where the aircraft is and is clear of the column with the bumper
    np.testing.assert_allclose(mi.trajectory.position[0], reference_pose(
        sample_plan(plan, library), 1.0).position, atol=1e-9)
    assert clear(known, mi.trajectory.position, 10.0)


def test_baseline_cannot_leave_the_maneuver_and_collides(library, connections, planner):
    plan, m, column = sidestep_scenario(library)
    ma = replanner(library, None, planner, interruption=False)
    ma.set_plan(plan)
    decision = ma.step(1.0, ObstacleSet([column]), revision=1)
    assert decision.kind is DecisionKind.FAILED
    assert decision.plan.plan_id == plan.plan_id and decision.connections_tried == 0
    # flying on, the kept plan runs into the column
    truth = ObstacleSet([column])
    path = np.array([reference_pose(ma.trajectory, t).position for t in np.arange(0, 8, DT)])
    assert truth.first_collision(path) is not None


def fly_until(mi: Replanner, known: ObstacleSet, t0: float, t1: float) -> np.ndarray:
    """Perfect tracking from t0 to t1 with fixed known obstacles; the flown path (N, 3)."""
    path = []
    for t in np.arange(t0, t1, DT):
        mi.step(float(t), known, revision=1)
        path.append(reference_pose(mi.trajectory, t - mi.plan.start_time).position)
    return np.array(path)


def test_interruption_flies_past_the_column(library, connections, planner):
    plan, m, column = sidestep_scenario(library)
    mi = replanner(library, connections, planner)
    mi.set_plan(plan)
    path = fly_until(mi, ObstacleSet([column]), 1.0, 12.0)
    assert path[-1, 0] > column.cx + column.radius
    assert ObstacleSet([column]).first_collision(path) is None


def test_no_second_switch_within_t_h(library, connections, planner):
    plan, m, column = sidestep_scenario(library)
    mi = replanner(library, connections, planner, t_h=2.0)
    mi.set_plan(plan)
    first = mi.step(1.0, ObstacleSet([column]), revision=1)
    assert first.kind is DecisionKind.INTERRUPTED
    switch = first.switch_time

    def cut_long_maneuver(now: float, plan_id: int) -> ObstacleSet:
        """Put the aircraft into a fresh long maneuver at `now` and a column across it."""
        pose = reference_pose(mi.trajectory, now - mi.plan.start_time)
        new = long_maneuver_plan(library, 'sidestep_left_1.5s', now, pose.position,
                                 pose.heading, plan_id)
        mi.set_plan(new)
        ahead = reference_pose(mi.trajectory, 5.0).position
        return ObstacleSet([column, Circle(8, ahead[0], ahead[1], 12.0)])

    early = switch + 0.5  # within t_h of the switch
    decision = mi.step(early + DT, cut_long_maneuver(early, 100), revision=2)
    assert decision.kind is DecisionKind.FAILED and decision.connections_tried == 0
    late = switch + 2.5  # t_h has passed
    decision = mi.step(late + DT, cut_long_maneuver(late, 200), revision=3)
    assert decision.kind is DecisionKind.INTERRUPTED


def test_trim_segment_replans_from_the_current_trim(library, connections, planner):
    straight = trim_segment(library, STRAIGHT, 0.0, 30.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    for interruption in (True, False):
        r = replanner(library, connections if interruption else None, planner,
                      interruption=interruption)
        r.set_plan(plan)
        known = ObstacleSet([Circle(3, 120.0, 0.0, 20.0)])
        decision = r.step(2.0, known, revision=1)
        assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
        assert decision.obstacle_ids == (3,)
        np.testing.assert_allclose(r.trajectory.position[0], [44.0, 0.0, -50.0], atol=1e-9)
        assert clear(known, r.trajectory.position, 10.0)


@pytest.mark.parametrize('priority', [PRIORITY_EARLIEST, PRIORITY_T_AB])
def test_priority_order(library, connections, planner, priority):
    m = next(m for m in library.maneuvers if m.name == 'sidestep_right_1.5s')
    rows = connection_queue(connections, m.id, 10, 40, priority, 10**6)
    assert len(rows) > 20
    c = connections
    assert np.all((c.from_maneuver[rows] == m.id) & (c.from_sample[rows] >= 10)
                  & (c.from_sample[rows] <= 40))
    # one row per (switch sample, target maneuver): the one with the smallest t_ab
    everything = c.leaving(m.id, 10)
    everything = everything[c.from_sample[everything] <= 40]
    pairs = {(int(c.from_sample[r]), int(c.to_maneuver[r])) for r in everything}
    assert len(rows) == len(pairs)
    for r in rows:
        same = everything[(c.from_sample[everything] == c.from_sample[r])
                          & (c.to_maneuver[everything] == c.to_maneuver[r])]
        assert c.t_ab[r] == c.t_ab[same].min()
    primary, secondary = ((c.from_sample[rows], c.t_ab[rows]) if priority == PRIORITY_EARLIEST
                          else (c.t_ab[rows], c.from_sample[rows]))
    assert np.all(np.diff(primary) >= 0)
    ties = np.diff(primary) == 0
    assert np.all(np.diff(secondary)[ties] >= 0)
    # the decision pops the queue in that order: the connection used is the last one tried
    plan, _, column = sidestep_scenario(library)
    mi = replanner(library, connections, planner, priority=priority)
    mi.set_plan(plan)
    decision = mi.step(1.0, ObstacleSet([column]), revision=1)
    assert decision.kind is DecisionKind.INTERRUPTED
    # the switch sample must be reached before the path comes within the bumper of the column
    path = sample_plan(plan, library).position[10:]
    clear_until = 10 + ObstacleSet([column]).first_collision(path, 10.0) - 1
    queue = connection_queue(connections, m.id, 10, clear_until, priority, 40)
    assert np.all(c.from_sample[queue] <= clear_until)
    used = queue[decision.connections_tried - 1]
    assert (c.from_sample[used], c.to_maneuver[used], c.to_sample[used]) == (
        decision.from_sample, decision.to_maneuver, decision.to_sample)


def test_settings_are_validated():
    with pytest.raises(PlanningError):
        ReplannerSettings(priority='random')
    with pytest.raises(PlanningError):
        ReplannerSettings(horizon=0.0)


def test_baseline_replans_from_the_end_of_the_maneuver(library, planner):
    plan, m, _ = sidestep_scenario(library)
    trajectory = sample_plan(plan, library)
    after = trajectory.position[m.samples + 40]  # on the straight after the maneuver
    known = ObstacleSet([Circle(4, after[0], after[1], 15.0)])
    ma = replanner(library, None, planner, interruption=False)
    ma.set_plan(plan)
    decision = ma.step(1.0, known, revision=1)
    assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
    first = ma.plan.segments[0]
    # the rest of the current maneuver is kept as it was, the search starts at its end
    assert (first.primitive_id, first.first_sample, first.last_sample) == (m.id, 10,
                                                                            m.samples - 1)
    np.testing.assert_allclose(ma.trajectory.position[:m.samples - 10],
                               trajectory.position[10:m.samples], atol=1e-9)
    assert clear(known, ma.trajectory.position, 10.0)


def test_short_horizon_is_extended(library, connections, planner):
    straight = trim_segment(library, STRAIGHT, 0.0, 5.0, START, 0.0)  # 110 m
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    r = replanner(library, connections, planner)
    r.set_plan(plan)
    decision = r.step(1.0, ObstacleSet(), revision=0)
    assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM and 'horizon' in decision.reason
    assert r.trajectory.position[-1, 0] >= 22.0 + 250.0  # x now + horizon
    assert r.step(1.1, ObstacleSet(), revision=0).kind is DecisionKind.KEPT


def test_a_maneuver_cut_short_by_a_switch_is_not_replanned_from_its_end_trim(library, planner):
    # the same situation as above, but the maneuver segment is the prefix of an interrupted
    # maneuver (it ends at sample 60, not in the end trim): re-planning "from its end" would
    # start the search in a trim the aircraft is not in, so the step must keep the plan
    plan, m, _ = sidestep_scenario(library)
    prefix = maneuver_segment(library, m.id, 0, 60, 0.0, START, 0.0)
    rest = trim_segment(library, STRAIGHT, prefix.end_time, 20.0,
                        sample_plan(Plan((prefix,), 0.0, library.library_id,
                                         library.sample_period, False), library).position[-1],
                        float(m.heading[60]))
    cut_plan = Plan((prefix, rest), 0.0, library.library_id, library.sample_period, False, 1)
    trajectory = sample_plan(cut_plan, library)
    after = trajectory.position[80]  # on the straight after the switch
    known = ObstacleSet([Circle(4, after[0], after[1], 15.0)])
    ma = replanner(library, None, planner, interruption=False)
    ma.set_plan(cut_plan)
    decision = ma.step(1.0, known, revision=1)
    assert decision.kind is DecisionKind.FAILED
    assert 'ends at a switch' in decision.reason
    assert ma.plan is cut_plan


# --- trigger 'literal' (the paper's reading) beside the default 'extended' ------------------

def test_literal_switches_at_the_current_sample(library, connections, planner):
    plan, m, column = sidestep_scenario(library)
    mi = replanner(library, connections, planner, trigger=TRIGGER_LITERAL)
    mi.set_plan(plan)
    decision = mi.step(1.0, ObstacleSet([column]), revision=1)  # at sample 10, cut at ~50
    assert decision.kind is DecisionKind.INTERRUPTED
    assert (decision.from_maneuver, decision.from_sample) == (m.id, 10)
    assert decision.switch_time == pytest.approx(1.0)
    first = mi.plan.segments[0]  # no prefix: the switch is now
    assert (first.primitive_id, first.first_sample) == (decision.to_maneuver,
                                                        decision.to_sample)
    assert clear(ObstacleSet([column]), mi.trajectory.position, 10.0)


def test_literal_fires_only_on_a_cut_of_the_current_maneuver(library, connections, planner):
    # the column stands on the straight after the maneuver: 'extended' interrupts the
    # maneuver, 'literal' keeps it and re-plans from its end (the Maneuver Automaton's option)
    plan, m, _ = sidestep_scenario(library)
    after = sample_plan(plan, library).position[m.samples + 40]
    known = ObstacleSet([Circle(4, after[0], after[1], 15.0)])
    kinds = {}
    for trigger in (TRIGGER_EXTENDED, TRIGGER_LITERAL):
        r = replanner(library, connections, planner, trigger=trigger)
        r.set_plan(plan)
        decision = r.step(1.0, known, revision=1)
        kinds[trigger] = decision.kind
        if trigger == TRIGGER_LITERAL:
            first = r.plan.segments[0]
            assert (first.primitive_id, first.first_sample, first.last_sample) == (
                m.id, 10, m.samples - 1)
            assert decision.connections_tried == 0
        assert clear(known, r.trajectory.position, 10.0)
    assert kinds == {TRIGGER_EXTENDED: DecisionKind.INTERRUPTED,
                     TRIGGER_LITERAL: DecisionKind.REPLANNED_FROM_TRIM}


def test_literal_retries_a_failed_switch_at_the_next_sample(library, connections, planner):
    # a wall across the whole corridor: nothing succeeds; 'extended' waits retry_interval with
    # the same obstacles, 'literal' tries the next sample's connections at the next step
    plan, m, _ = sidestep_scenario(library)
    ahead = sample_plan(plan, library).position[50]
    wall = ObstacleSet([Circle(5, ahead[0] + 390.0, ahead[1], 400.0)])
    for trigger, second in ((TRIGGER_EXTENDED, DecisionKind.KEPT),
                            (TRIGGER_LITERAL, DecisionKind.FAILED)):
        r = replanner(library, connections, planner, trigger=trigger)
        r.set_plan(plan)
        assert r.step(1.0, wall, revision=1).kind is DecisionKind.FAILED
        decision = r.step(1.0 + 2 * DT, wall, revision=1)  # sources every second sample
        assert decision.kind is second
        if trigger == TRIGGER_LITERAL:
            assert decision.from_sample == 12 and decision.connections_tried >= 1


# --- replan_from 'flown' beside the default 'reference' --------------------------------------

def flown_replanner(library, connections, planner, **changes) -> Replanner:
    return Replanner(library, connections, CORRIDOR,
                     ReplannerSettings(replan_from=REPLAN_FROM_FLOWN, **changes),
                     clock=fake_clock(), planner=planner, weights=WEIGHTS)


def test_flown_replan_starts_at_the_aircraft_pose(library, connections, planner):
    straight = trim_segment(library, STRAIGHT, 0.0, 30.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    known = ObstacleSet([Circle(3, 120.0, 0.0, 20.0)])
    # the aircraft is 3 m right of and 1 m above its reference, 0.05 rad off its heading
    flown = FlownState(np.array([44.0, 3.0, -51.0]), 0.05, library.trims[STRAIGHT].x9.copy())
    for interruption in (True, False):
        r = flown_replanner(library, connections if interruption else None, planner,
                            interruption=interruption)
        r.set_plan(plan)
        decision = r.step(2.0, known, revision=1, flown=flown)
        assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
        assert 'flown' in decision.reason
        np.testing.assert_allclose(r.trajectory.position[0], flown.position, atol=1e-9)
        assert r.trajectory.heading[0] == pytest.approx(0.05)
        assert clear(known, r.trajectory.position, 10.0)
    # the default ignores the flown state: the re-plan starts on the reference
    r = replanner(library, connections, planner)
    r.set_plan(plan)
    r.step(2.0, known, revision=1, flown=flown)
    np.testing.assert_allclose(r.trajectory.position[0], [44.0, 0.0, -50.0], atol=1e-9)


def test_flown_replan_starts_at_the_nearest_library_sample(library, connections, planner):
    # the aircraft, on a straight reference, is in fact flying sample 30 of the sidestep: with
    # anchor 'library' (the default) the re-plan (a short horizon, no obstacle) starts in that
    # maneuver at that sample, placed at the aircraft's pose, and flies its rest before the
    # search's trims
    m = next(m for m in library.maneuvers if m.name == 'sidestep_right_1.5s')
    straight = trim_segment(library, STRAIGHT, 0.0, 5.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    flown = FlownState(np.array([22.0, 2.0, -50.0]), 0.3, m.state[30].copy())
    r = flown_replanner(library, connections, planner)
    r.set_plan(plan)
    decision = r.step(1.0, ObstacleSet(), revision=0, flown=flown)
    assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
    first = r.plan.segments[0]
    anchored = library.maneuvers[first.primitive_id]
    assert not first.is_trim and first.last_sample == anchored.samples - 1
    keep = np.arange(9) != 4  # psi: the placement aligns it
    np.testing.assert_allclose(anchored.state[first.first_sample][keep], m.state[30][keep],
                               atol=1e-12)
    np.testing.assert_allclose(r.trajectory.position[0], flown.position, atol=1e-9)
    assert r.trajectory.heading[0] == pytest.approx(0.3)
    # anchor 'segment', and interruption off with either anchor: the re-plan starts from the
    # flown trim (no primitive is left without a connection), at the aircraft's pose
    for changes in (dict(anchor=ANCHOR_SEGMENT), dict(interruption=False),
                    dict(interruption=False, anchor=ANCHOR_SEGMENT)):
        r = flown_replanner(library, None if 'interruption' in changes else connections,
                            planner, **changes)
        r.set_plan(plan)
        decision = r.step(1.0, ObstacleSet(), revision=0, flown=flown)
        assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
        first = r.plan.segments[0]
        assert first.start_trim == STRAIGHT and first.first_sample == 0, changes
        np.testing.assert_allclose(r.trajectory.position[0], flown.position, atol=1e-9)


def test_a_clear_plan_is_re_planned_from_the_aircraft_once_it_is_far_off_it(library,
                                                                          connections, planner):
    # a clear straight plan that reaches well ahead: kept, however far the aircraft is off it,
    # unless deviation_replan says how far is too far
    straight = trim_segment(library, STRAIGHT, 0.0, 30.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    off = FlownState(np.array([44.0, 25.0, -50.0]), 0.0, library.trims[STRAIGHT].x9.copy())
    near = FlownState(np.array([44.0, 15.0, -50.0]), 0.0, library.trims[STRAIGHT].x9.copy())
    r = flown_replanner(library, connections, planner)
    r.set_plan(plan)
    assert r.step(2.0, ObstacleSet(), revision=0, flown=off).kind is DecisionKind.KEPT
    r = flown_replanner(library, connections, planner, deviation_replan=20.0)
    r.set_plan(plan)
    assert r.step(2.0, ObstacleSet(), revision=0, flown=near).kind is DecisionKind.KEPT
    decision = r.step(2.0, ObstacleSet(), revision=0, flown=off)
    assert decision.kind is DecisionKind.REPLANNED_FROM_TRIM
    assert decision.reason.startswith('25.0 m off the plan (from the flown state)')
    np.testing.assert_allclose(r.trajectory.position[0], off.position, atol=1e-9)
    with pytest.raises(PlanningError, match='deviation_replan must be >= 0'):
        ReplannerSettings(deviation_replan=-1.0)


def test_a_re_plan_from_below_the_floor_fails_unless_the_band_widens_to_it(library,
                                                                          connections, planner):
    # an obstacle ahead cuts the plan while the aircraft has sunk to 15 m, below the 20 m floor
    straight = trim_segment(library, STRAIGHT, 0.0, 30.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    known = ObstacleSet([Circle(3, 120.0, 0.0, 20.0)])
    low = FlownState(np.array([44.0, 0.0, -15.0]), 0.0, library.trims[STRAIGHT].x9.copy())
    r = flown_replanner(library, connections, planner)
    r.set_plan(plan)
    decision = r.step(2.0, known, revision=1, flown=low)
    assert decision.kind is DecisionKind.FAILED and 'altitude band' in decision.reason
    r = flown_replanner(library, connections, planner, widen_band_to_flown=True)
    r.set_plan(plan)
    assert r.step(2.0, known, revision=1, flown=low).kind is DecisionKind.REPLANNED_FROM_TRIM
    altitude = -r.trajectory.position[:, 2]
    assert altitude[0] == pytest.approx(15.0) and altitude.min() >= 15.0 - 1e-9  # no lower
    assert clear(known, r.trajectory.position, 10.0)


def test_flown_needs_weights_and_names_are_checked(library, connections, planner):
    with pytest.raises(PlanningError):
        ReplannerSettings(trigger='paper')
    with pytest.raises(PlanningError):
        ReplannerSettings(replan_from='aircraft')
    with pytest.raises(PlanningError, match="anchor must be 'library' or 'segment'"):
        ReplannerSettings(anchor='everywhere')
    straight = trim_segment(library, STRAIGHT, 0.0, 5.0, START, 0.0)
    plan = Plan((straight,), 0.0, library.library_id, library.sample_period, False, 1)
    r = replanner(library, connections, planner, replan_from=REPLAN_FROM_FLOWN)
    r.set_plan(plan)  # the synthetic connections carry no weights metadata
    flown = FlownState(np.array([22.0, 0.0, -50.0]), 0.0, library.trims[STRAIGHT].x9.copy())
    with pytest.raises(PlanningError, match='weights'):
        r.step(1.0, ObstacleSet(), revision=0, flown=flown)
