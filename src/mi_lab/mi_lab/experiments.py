"""The paper's FDM-in-the-loop experiments (Sec. IV.D and IV.E) as plain functions.

Sec. IV.D (`run_field`, `summarize`): random paper-like fields (mi_sensor.field, 750 m, 3
circles, 4 walls; 100 m sensor) flown by the Drift FDM under the primitive tracker, with and
without maneuver interruption; per flight the success, the distance reached along the field, and
the mean distance between the FDM and the plan (`FdmTracker`). The planners' wall-time budgets
run on a counting clock (the profile's `clock_tick`), so a field's result depends on its seed
only, never on the machine's load or the number of worker processes.

Sec. IV.E (`fighter_connection`, `fighter_plan`, `fly_reference`): maneuver interruption between
the basic fighter maneuvers (library kind 'fighter'). The eq. 1 connections are searched among
the fighter maneuvers only (stride 1, the weights of the product connection library); the paper
picks the connection points "by hand", here the rule is: of the connections from maneuver a into
b whose source sample lies in the middle third of a, the one with the smallest t_ab (ties: the
earlier source sample, then the earlier target sample); connections on a shared prefix (a and b
identical up to the switch: the loop and the Immelmann begin with the same pull-up) change
nothing and are skipped; when the middle third has none, the window is the whole of a but its
first and last samples. The spliced plan holds a's start trim for
`lead_in` seconds, flies a up to the switch sample, b from the connection's target sample on, and
holds b's end trim for `lead_out` seconds; the FDM flies it from the start trim.

World frame NED [m], headings clockwise from north [rad], times [s].
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mi_controller.controller import DEFAULT_SETTINGS, ControllerSettings
from mi_fdm.backends import simulator_factory
from mi_lab.connection_search import find_connections
from mi_lab.fdm_tracker import (
    FdmFlight,
    FdmTracker,
    fly_fdm,
    trim_start_state,
)
from mi_lab.harness import HarnessSettings, Outcome, fly
from mi_planner.clock import CountingClock
from mi_planner.connections import ConnectionLibrary, ConnectionSettings
from mi_planner.errors import PlanningError
from mi_planner.interruption import DecisionKind
from mi_planner.library import KIND_FIGHTER, Library, rotate_z
from mi_planner.plan import (
    Plan,
    Trajectory,
    maneuver_segment,
    sample_plan,
    segment_end_pose,
    trim_segment,
)
from mi_planner.profile import REPORTED, FlightProfile
from mi_planner.weights import ConnectionWeights
from mi_sensor.field import field_from_seed

# The paper's Sec. IV.D numbers: success [%], mean distance [m], mean position error [m].
PAPER_WITH = (53.8, 588.0, 9.6)
PAPER_WITHOUT = (15.6, 362.0, 4.1)
# Issue 6 target with interruption: success [%] at least, mean position error [m] at most.
TARGET_SUCCESS = 80.0
TARGET_ERROR = 4.0


@dataclass(frozen=True)
class FieldFlightSettings:
    """One Sec. IV.D field flight: the flight profile (mi_planner.profile; default `reported`)
    and the controller; fdm False flies the kinematic (perfect tracking) loop instead, for
    comparison; backend the engine flying the FDM (mi_fdm.backends: 'mi_fdm' or 'jsbsim', the
    exported Drift)."""

    profile: FlightProfile = REPORTED
    controller: ControllerSettings = DEFAULT_SETTINGS
    fdm: bool = True
    backend: str = 'mi_fdm'


@dataclass(frozen=True)
class FieldResult:
    """One field, one mode. distance: x reached [m]; errors [m] FDM vs plan over the flight."""

    seed: int
    interruption: bool
    success: bool
    reason: str
    distance: float
    path_length: float
    flight_time: float
    interruptions: int
    replans: int
    failed_decisions: int
    mean_position_error: float
    max_position_error: float
    fdm_failure: bool

    def row(self) -> dict:
        return dataclasses.asdict(self)


def run_field(seed: int, interruption: bool, library: Library,
              connections: ConnectionLibrary | None,
              settings: FieldFlightSettings = FieldFlightSettings()):
    """Fly the paper-like field of `seed` with the FDM in the loop (or kinematically when
    settings.fdm is False); (FieldResult, FdmFlight)."""
    profile = settings.profile
    replanner = dataclasses.replace(profile.replanner, interruption=interruption)
    field = field_from_seed(seed, profile.field)
    # without interruption the flight uses only the connections' eq. 1 weights (the flown-state
    # re-plans of mi_lab.harness.fly)
    clock = CountingClock(profile.clock_tick)
    harness = HarnessSettings.of(profile)
    if settings.fdm:
        flight = fly_fdm(field, library, connections, replanner, profile.search,
                         harness=harness, controller=settings.controller, clock=clock,
                         make_simulator=simulator_factory(settings.backend))
    else:
        outcome = fly(field, library, connections, replanner, profile.search,
                      harness=harness, clock=clock)
        flight = FdmFlight(outcome=outcome, time=harness.dt * np.arange(
            len(outcome.path)), path=outcome.path, position_error=np.zeros(len(outcome.path)),
            mean_position_error=0.0, failure=None)
    o = flight.outcome
    result = FieldResult(
        seed=seed, interruption=interruption, success=o.success, reason=o.reason,
        distance=o.distance, path_length=o.path_length, flight_time=o.flight_time,
        interruptions=o.interruptions, replans=o.replans, failed_decisions=o.failures,
        mean_position_error=flight.mean_position_error,
        max_position_error=float(flight.position_error.max()),
        fdm_failure=flight.failure is not None)
    return result, flight


@dataclass(frozen=True)
class Summary:
    """Aggregate of one mode: success [%], mean distance over all flights and over the failed
    ones [m], mean of the flights' mean position errors and the largest error [m]."""

    interruption: bool
    fields: int
    success_rate: float
    mean_distance: float
    mean_distance_failed: float
    mean_position_error: float
    max_position_error: float
    interruptions: float
    fdm_failures: int


def summarize(results: list[FieldResult], interruption: bool) -> Summary:
    """Summary of the results of one mode."""
    mine = [r for r in results if r.interruption == interruption]
    if not mine:
        raise PlanningError(f'no results with interruption {interruption}')
    failed = [r.distance for r in mine if not r.success]
    return Summary(
        interruption=interruption, fields=len(mine),
        success_rate=100.0 * float(np.mean([r.success for r in mine])),
        mean_distance=float(np.mean([r.distance for r in mine])),
        mean_distance_failed=float(np.mean(failed)) if failed else math.nan,
        mean_position_error=float(np.mean([r.mean_position_error for r in mine])),
        max_position_error=float(np.max([r.max_position_error for r in mine])),
        interruptions=float(np.mean([r.interruptions for r in mine])),
        fdm_failures=sum(r.fdm_failure for r in mine))


def plan_paths(outcome: Outcome, library: Library) -> list[np.ndarray]:
    """World positions (N, 3) NED [m] of every plan the flight had in force, in order."""
    return [sample_plan(plan, library).position for plan in outcome.plans]


def switch_points(outcome: Outcome, library: Library) -> np.ndarray:
    """World positions (k, 3) NED [m] of a flight's interruptions (the switch samples)."""
    points = []
    for d in outcome.decisions:
        if d.kind is DecisionKind.INTERRUPTED:
            trajectory = sample_plan(d.plan, library)
            k = trajectory.index_at(d.switch_time - d.plan.start_time)
            points.append(trajectory.position[k])
    return np.array(points).reshape(-1, 3)


# --- Sec. IV.E: basic fighter maneuvers -------------------------------------------------------

def fighter_library(library: Library) -> tuple[Library, tuple[int, ...]]:
    """The library cut to its fighter maneuvers (renumbered 0..k-1) and their original ids."""
    ids = tuple(m.id for m in library.maneuvers if m.kind == KIND_FIGHTER)
    if len(ids) < 2:
        raise PlanningError(f'the library has {len(ids)} fighter maneuvers; need at least 2')
    maneuvers = tuple(dataclasses.replace(library.maneuvers[i], id=k)
                      for k, i in enumerate(ids))
    return dataclasses.replace(library, maneuvers=maneuvers), ids


def fighter_connections(library: Library, weights: ConnectionWeights,
                        threshold: float = 2.5) -> ConnectionLibrary:
    """Eq. 1 connections among the fighter maneuvers (stride 1), in the library's maneuver ids."""
    sub, ids = fighter_library(library)
    found = find_connections(sub, weights, ConnectionSettings(threshold=threshold, stride=1))
    ids = np.array(ids, dtype=found.from_maneuver.dtype)
    return dataclasses.replace(found, library_id=library.library_id,
                               from_maneuver=ids[found.from_maneuver],
                               to_maneuver=ids[found.to_maneuver])


@dataclass(frozen=True)
class Connection:
    """A chosen switch: maneuver a at sample i into maneuver b at sample j; t_ab [s];
    translation (3,) [m] and yaw [rad] place b's frame in a's (connections.splice)."""

    a: int
    i: int
    b: int
    j: int
    t_ab: float
    translation: np.ndarray
    yaw: float


def shared_prefix(library: Library, a: int, i: int, b: int, j: int) -> bool:
    """Whether a up to sample i and b up to sample j are the same flight (the BFMs that begin
    with the same pull-up), so switching there changes nothing."""
    ma, mb = library.maneuvers[a], library.maneuvers[b]
    return i == j and bool(np.allclose(ma.state[:i + 1], mb.state[:j + 1], atol=1e-9)
                           and np.allclose(ma.position[:i + 1], mb.position[:j + 1], atol=1e-6))


def fighter_connection(library: Library, connections: ConnectionLibrary, a: int,
                       b: int) -> Connection:
    """The connection a -> b picked by the module docstring's rule."""
    c = connections
    rows = np.flatnonzero((c.from_maneuver == a) & (c.to_maneuver == b))
    rows = rows[[not shared_prefix(library, a, int(c.from_sample[r]), b, int(c.to_sample[r]))
                 for r in rows]]
    n = library.maneuvers[a].samples
    middle = rows[(c.from_sample[rows] >= n // 3) & (c.from_sample[rows] < 2 * n // 3)]
    rows = middle if len(middle) else rows[(c.from_sample[rows] > 0)
                                           & (c.from_sample[rows] < n - 1)]
    if not len(rows):
        raise PlanningError(f'no connection from inside {library.maneuvers[a].name} into '
                            f'{library.maneuvers[b].name}')
    best = rows[np.lexsort((c.to_sample[rows], c.from_sample[rows], c.t_ab[rows]))[0]]
    return Connection(a=a, i=int(c.from_sample[best]), b=b, j=int(c.to_sample[best]),
                      t_ab=float(c.t_ab[best]), translation=np.array(c.translation[best], float),
                      yaw=float(c.yaw[best]))


def fighter_plan(library: Library, a: int, b: int | None = None,
                 connection: Connection | None = None, position: np.ndarray | None = None,
                 heading: float = 0.0, lead_in: float = 1.0, lead_out: float = 2.0) -> Plan:
    """Start trim of a for lead_in [s], then a (whole, or up to the connection's sample i), then
    b from sample j on (with a connection), then the last maneuver's end trim for lead_out [s];
    placed at position (3,) NED [m] (default 100 m up) and heading [rad]."""
    position = np.array([0.0, 0.0, -100.0]) if position is None else np.asarray(position, float)
    ma = library.maneuvers[a]
    segments = [trim_segment(library, ma.start_trim, 0.0, lead_in, position, heading)]
    origin, _ = segment_end_pose(segments[0], library)
    last = ma.samples - 1 if connection is None else connection.i
    segments.append(maneuver_segment(library, a, 0, last, segments[-1].end_time, origin,
                                     heading))
    end_trim = ma.end_trim
    if connection is not None:
        mb = library.maneuvers[connection.b]
        b_origin = np.empty(3)
        b_origin[:2] = origin[:2] + rotate_z(heading, connection.translation[:2])
        b_origin[2] = origin[2] + connection.translation[2]
        segments.append(maneuver_segment(library, connection.b, connection.j, mb.samples - 1,
                                         segments[-1].end_time, b_origin,
                                         heading + connection.yaw, connection.t_ab))
        end_trim = mb.end_trim
    end, end_heading = segment_end_pose(segments[-1], library)
    segments.append(trim_segment(library, end_trim, segments[-1].end_time, lead_out, end,
                                 end_heading))
    return Plan(segments=tuple(segments), start_time=0.0, library_id=library.library_id,
                sample_period=library.sample_period, reaches_goal=False)


@dataclass(frozen=True)
class ReferenceFlight:
    """The FDM flying a fixed reference: time (K,) [s], path (K, 3) NED [m], position_error
    (K,) [m] to the reference at the same time; failure: the FDM's error or None."""

    trajectory: Trajectory
    time: np.ndarray
    path: np.ndarray
    position_error: np.ndarray
    failure: str | None


def fly_reference(plan: Plan, library: Library,
                  controller: ControllerSettings = DEFAULT_SETTINGS) -> ReferenceFlight:
    """Fly `plan` on the FDM from its first segment's trim, at the plan's start pose."""
    trajectory = sample_plan(plan, library)
    first = plan.segments[0]
    state, controls = trim_start_state(library, first.start_trim, trajectory.position[0],
                                       float(trajectory.heading[0]))
    tracker = FdmTracker(state, controls, controller)
    dt = library.sample_period
    for k in range(len(trajectory) - 1):
        tracker.step(trajectory, k * dt, dt)
        if tracker.failure is not None:
            break
    return ReferenceFlight(trajectory=trajectory, time=tracker.time, path=tracker.path,
                           position_error=tracker.position_error, failure=tracker.failure)


def window_error(flight: ReferenceFlight, start: float, end: float) -> tuple[float, float]:
    """Mean and max position error [m] of the flight for times in [start, end] [s]."""
    mask = (flight.time >= start - 1e-9) & (flight.time <= end + 1e-9)
    values = flight.position_error[mask]
    return float(values.mean()), float(values.max())
