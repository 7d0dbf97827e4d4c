"""The planner node's policy without a graph (mi_planner.planner_session): pacing, the start of
a fresh and of a restarted planner, re-planning from the aircraft during the FDM failsafe, and
the merge of obstacle maps by id."""

import itertools
import math

import numpy as np
import pytest
from support.synthetic_library import LEVEL_BANKS, STRAIGHT, WEIGHTS

from mi_common.flight_state import FlightState
from mi_planner.interruption import Corridor, DecisionKind, Replanner, ReplannerSettings
from mi_planner.plan import reference_pose
from mi_planner.planner_session import Measured, PlannerSession
from mi_sensor.geometry import Circle

CORRIDOR = Corridor(goal_x=750.0, x_min=0.0, y_min=-200.0, y_max=200.0)
V = 22.0
G = 9.80665


def session(library, connections, step_period: float = 0.1,
            settings: ReplannerSettings | None = None) -> PlannerSession:
    ticks = itertools.count()
    replanner = Replanner(library, connections, CORRIDOR, settings or ReplannerSettings(),
                          clock=lambda: next(ticks) * 1e-6, weights=WEIGHTS)
    return PlannerSession(replanner, STRAIGHT, step_period)


def measured(step: int, position=(0.0, 0.0, -50.0), heading: float = 0.0,
             bank_deg: float = 0.0) -> Measured:
    """A level state at 22 m/s; a banked one turns at g tan(phi) / V (r = psi_dot cos phi)."""
    phi = math.radians(bank_deg)
    psi_dot = G * math.tan(phi) / V
    velocity = V * np.array([math.cos(heading), math.sin(heading), 0.0])
    state = np.array([0.02, 0.0, phi, 0.02, heading, V, 0.0, psi_dot * math.sin(phi),
                      psi_dot * math.cos(phi)])
    return Measured(step=step, time=step * 0.01, flight=FlightState(
        position=np.array(position, float), velocity=velocity, state=state), airspeed=V)


def test_steps_come_once_per_step_period(library, connections):
    s = session(library, connections)
    steps = [k for k in range(61) if k != 20]  # state 20 lost (real time): decided at 21
    decisions = {k: s.step(measured(k)) for k in steps}
    due = [k for k, d in decisions.items() if d is not None]
    # the states stamped at multiples of 100 ms of sim time (the harness's), in integer ns
    assert due == [0, 10, 21, 30, 40, 50, 60]
    assert decisions[0].kind is DecisionKind.REPLANNED_FROM_TRIM
    assert s.planning and s.first_trim == STRAIGHT


def test_a_restarted_planner_starts_from_the_trim_of_the_motion_at_the_pose(library,
                                                                         connections):
    s = session(library, connections)
    position = (120.0, 15.0, -60.0)
    decision = s.step(measured(500, position=position, heading=0.3, bank_deg=30.0))
    assert decision is not None and s.first_trim == LEVEL_BANKS.index(30)
    first = s.replanner.plan.segments[0]
    assert first.start_trim == LEVEL_BANKS.index(30)
    np.testing.assert_allclose(first.origin, position)
    assert first.heading == pytest.approx(0.3)


def test_failsafe_replans_from_the_aircraft_only_when_it_is_off_the_plan(library, connections):
    s = session(library, connections)
    s.step(measured(0))
    plan_id = s.replanner.plan.plan_id
    assert s.set_failsafe(True) and not s.set_failsafe(True)  # True only when it begins
    # on the reference (straight north at 22 m/s): the plan stays
    s.step(measured(10, position=(0.1 * V, 0.0, -50.0)))
    assert s.replanner.plan.plan_id == plan_id
    # 8 m east of it, more than half the 10 m bumper: re-planned from where the aircraft is
    s.step(measured(20, position=(0.2 * V, 8.0, -50.0)))
    assert s.replanner.plan.plan_id > plan_id
    np.testing.assert_allclose(s.replanner.plan.segments[0].origin, (0.2 * V, 8.0, -50.0))
    replanned = s.replanner.plan.plan_id
    assert not s.set_failsafe(False)
    s.step(measured(30, position=(0.3 * V, 30.0, -50.0)))  # far off, but commands are back
    assert s.replanner.plan.plan_id == replanned


@pytest.mark.parametrize(('replan_from', 'east'), [('reference', 0.0), ('flown', 3.0)])
def test_a_replan_starts_from_the_state_as_flown_with_replan_from_flown(library, connections,
                                                                        replan_from, east):
    s = session(library, connections, settings=ReplannerSettings(replan_from=replan_from))
    s.step(measured(0))
    first = s.replanner.plan.plan_id
    s.merge_obstacles([Circle(id=1, cx=150.0, cy=0.0, radius=20.0)])  # cuts the plan ahead
    s.step(measured(10, position=(0.1 * V, 3.0, -50.0)))  # 3 m east of the reference
    plan = s.replanner.plan
    assert plan.plan_id > first
    # the new plan's reference now: at the aircraft (flown), or on the old reference
    now = reference_pose(s.replanner.trajectory, 0.1 - plan.start_time).position
    np.testing.assert_allclose(now[:2], (0.1 * V, east), atol=0.05)


def test_obstacle_maps_merge_by_id(library, connections):
    s = session(library, connections)
    a = Circle(id=1, cx=300.0, cy=0.0, radius=20.0)
    b = Circle(id=2, cx=400.0, cy=50.0, radius=30.0)
    assert s.merge_obstacles([a, b]) and s.revision == 1
    assert not s.merge_obstacles([a])           # a map without b takes nothing away
    assert {o.id for o in s.obstacles} == {1, 2} and s.revision == 1
    moved = Circle(id=1, cx=310.0, cy=0.0, radius=20.0)
    assert s.merge_obstacles([moved]) and s.revision == 2
    assert s.known[1] == moved
