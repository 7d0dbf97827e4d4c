"""In-process closed loop without ROS: fly a field with the sensor and the Replanner (Algorithm 1).

Each step of `dt`: the tracker advances the aircraft along the current plan's reference, the
aircraft's path piece is checked against the TRUE obstacles (no bumper), the range sensor updates
the known obstacles from the new position, and the Replanner decides (kept / re-planned /
interrupted / failed). The flight ends at the goal line (success), at a collision, when the plan
runs out with no new plan, or at `max_time`.

The tracker is pluggable (`Tracker`): `KinematicTracker` is perfect tracking, the paper's Monte
Carlo setting (Sec. IV.C), where the aircraft is exactly on the reference. An FDM-in-the-loop
tracker (flight model + controller, by their packages) implements the same `step`: given the
reference trajectory, the plan time at the start of the step and dt, advance its own aircraft
state by dt and return the actual pose. The Replanner keeps planning on the reference (plan
time), as the paper's planner does; the sensor and the collision check use the actual pose, and
the outcome records the position error between the two. With `ReplannerSettings.replan_from`
'flown' the harness hands the Replanner the tracker's flown state at each decision (a tracker
that has one implements `flown_state() -> FlownState | None`, as `FdmTracker` does; the
kinematic tracker has none, so its re-plans start from the reference).

`wind`: the steady wind NED [m/s] the Replanner plans in (`Replanner.wind`); the reference the
tracker follows then drifts with it (mi_planner.plan).
"""

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mi_planner.collision import PackedObstacles
from mi_planner.connections import ConnectionLibrary
from mi_planner.errors import PlanningError
from mi_planner.hybrid_astar import HybridAStar, SearchSettings
from mi_planner.interruption import (
    REPLAN_FROM_FLOWN,
    Decision,
    DecisionKind,
    Replanner,
    ReplannerSettings,
    corridor_of,
)
from mi_planner.library import Library
from mi_planner.plan import CALM, AircraftPose, Plan, Trajectory, reference_pose
from mi_planner.profile import FlightProfile
from mi_sensor.field import Field
from mi_sensor.sensor import RangeSensor, SensorSettings


class Tracker(Protocol):
    """What flies the aircraft along a reference between two decisions."""

    def step(self, trajectory: Trajectory, plan_time: float, dt: float) -> AircraftPose:
        """Advance the aircraft by dt [s] tracking `trajectory`, starting at plan time
        `plan_time` [s]; return the actual pose at the end of the step."""
        ...


class KinematicTracker:
    """Perfect tracking: the aircraft is at the reference (linear interpolation in time)."""

    def step(self, trajectory: Trajectory, plan_time: float, dt: float) -> AircraftPose:
        return reference_pose(trajectory, plan_time + dt)


@dataclass(frozen=True)
class HarnessSettings:
    """Closed-loop settings: dt [s] (a multiple of the library sample period), max_time [s]."""

    dt: float = 0.1
    max_time: float = 150.0

    @classmethod
    def of(cls, profile: FlightProfile) -> 'HarnessSettings':
        """The harness of a flight profile: its decision period and time limit."""
        return cls(dt=profile.decision_period, max_time=profile.max_time)


@dataclass(frozen=True)
class Outcome:
    """One flight. distance: x reached [m] (progress along the field, clipped to [0, length];
    the paper's 'distance travelled before a collision'); path_length: length flown [m];
    interruptions, replans (from trims, the initial plan not counted) and failures count the
    decisions of each kind;
    planning_times: wall time [s] of every decision that ran a search; path (N, 3) NED [m] flown;
    plans: every plan in force, in order; decisions: every step that was not KEPT."""

    success: bool
    reason: str
    distance: float
    path_length: float
    flight_time: float
    collided_with: tuple[int, ...]
    interruptions: int
    replans: int
    failures: int
    mean_position_error: float
    planning_times: np.ndarray
    path: np.ndarray
    plans: tuple[Plan, ...]
    decisions: tuple[Decision, ...]


def straight_level_trim(library: Library) -> int:
    """Id of the trim with the least |turn rate| + |flight-path angle| (the cruise trim)."""
    return min(library.trims, key=lambda t: abs(t.turn_rate) + abs(t.flight_path_angle)).id


def fly(field: Field, library: Library, connections: ConnectionLibrary | None,
        settings: ReplannerSettings | None = None,
        search_settings: SearchSettings | None = None,
        sensor_settings: SensorSettings | None = None,
        harness: HarnessSettings = HarnessSettings(), tracker: Tracker | None = None,
        clock: Callable[[], float] = _time.perf_counter,
        planner: HybridAStar | None = None,
        wind: tuple[float, float, float] = CALM, start_trim: int | None = None) -> Outcome:
    """Fly `field` from its start (origin, heading north, start altitude, cruise trim) to its
    goal line; see the module docstring. None settings: the defaults. planner: a HybridAStar of
    `library` to reuse across flights (its settings replace `search_settings`; building one
    costs a few ms). wind: NED [m/s] known to the planner (module docstring). start_trim: the
    trim id of the first plan (None: the cruise trim, `straight_level_trim`)."""
    settings = settings or ReplannerSettings()
    steps_per_sample = harness.dt / library.sample_period
    if harness.dt <= 0 or abs(steps_per_sample - round(steps_per_sample)) > 1e-6:
        raise PlanningError(f'harness dt {harness.dt} s must be a positive multiple of the '
                            f'library sample period {library.sample_period} s')
    tracker = tracker or KinematicTracker()
    sensor = RangeSensor(field, sensor_settings or SensorSettings())
    truth = PackedObstacles(field.obstacle_set())
    replanner = Replanner(library, connections, corridor_of(field), settings, search_settings,
                          clock, planner, wind=wind)
    flown_state = (getattr(tracker, 'flown_state', None)
                   if settings.replan_from == REPLAN_FROM_FLOWN else None)
    position = np.array([0.0, 0.0, -field.start_altitude])
    sensor.update(position)
    first = replanner.start(0.0, straight_level_trim(library) if start_trim is None
                            else start_trim, position, 0.0, sensor.known)
    decisions = [first]
    path = [position]
    plans = [] if first.plan is None else [first.plan]
    errors = []
    t = 0.0
    reason, success, collided = 'time limit', False, ()
    if first.plan is None:
        reason = first.reason
    while first.plan is not None and t < harness.max_time - 1e-9:
        plan, trajectory = replanner.plan, replanner.trajectory
        plan_time = t - plan.start_time
        if plan_time + harness.dt > trajectory.time[-1] + 1e-9:
            reason = 'plan ran out'
            break
        pose = tracker.step(trajectory, plan_time, harness.dt)
        errors.append(float(np.linalg.norm(
            pose.position - reference_pose(trajectory, plan_time + harness.dt).position)))
        t += harness.dt
        index, ids = truth.path_hits(np.vstack([path[-1], pose.position]), 0.0)
        if index is not None:
            reason, collided = 'collision', tuple(ids)
            break
        path.append(pose.position)
        if pose.position[0] >= field.length:
            reason, success = 'goal', True
            break
        sensor.update(pose.position)
        decision = replanner.step(t, sensor.known, sensor.revision,
                                  None if flown_state is None else flown_state())
        if decision.kind is not DecisionKind.KEPT:
            decisions.append(decision)
            if decision.success:
                plans.append(decision.plan)
    flown = np.array(path)
    kinds = [d.kind for d in decisions[1:]]  # the initial plan is not a re-plan
    return Outcome(
        success=success, reason=reason,
        distance=float(np.clip(flown[:, 0].max(), 0.0, field.length)),
        path_length=float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum()),
        flight_time=t, collided_with=collided,
        interruptions=kinds.count(DecisionKind.INTERRUPTED),
        replans=kinds.count(DecisionKind.REPLANNED_FROM_TRIM),
        failures=kinds.count(DecisionKind.FAILED),
        mean_position_error=float(np.mean(errors)) if errors else math.nan,
        planning_times=np.array([d.planning_time for d in decisions if d.searches]),
        path=flown, plans=tuple(plans), decisions=tuple(decisions))
