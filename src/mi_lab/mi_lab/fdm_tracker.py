"""FDM in the loop: the harness Tracker flown by the Drift flight model and the primitive tracker.

`FdmTracker` implements `mi_lab.harness.Tracker`. Each harness step of dt it runs the 6-DOF
RK4 simulator (mi_fdm) at its own step (10 ms) under `mi_controller.PrimitiveTracker`, which
tracks the harness's current reference trajectory at plan times plan_time .. plan_time + dt, and
returns the aircraft's actual pose. The Reference is rebuilt only when the trajectory object
changes (a new plan); the controller's integrators are kept across plan switches, as on the
aircraft. At every FDM step it records the aircraft position and its distance to the reference
position at the same plan time (the paper's "mean position error between the FDM and the plan",
Sec. IV.D).

A plan that reaches the goal ends just past the goal line, and the FDM, a few tenths of a metre
behind its reference, may not have crossed it when the harness finds the plan run out. `fly_fdm`
then flies on along the last reference (its final trim, continued along the end velocity) for at
most `FINISH_TIME`, checking the true obstacles, until the aircraft crosses.

A flight-model failure (ground contact, divergence, or a non-finite state the controller
rejects) does not raise out of the harness: the tracker records it and from then on returns the
last good pose. `fly_fdm` wraps `harness.fly` and turns such a flight into a failed `Outcome`
(reason 'fdm failure: ...'), cut at the failure time.

Frames: world NED [m], headings clockwise from north [rad]. The FDM starts in the trim the plan
starts in (`harness.straight_level_trim`), on the field's start point (origin, start altitude,
heading north), at the trim's speed, attitude and controls.
"""

import dataclasses
import functools
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_common.cadence import NS_PER_S
from mi_common.errors import MiError
from mi_common.frames import euler_to_quat, quat_to_euler, wrap_angle
from mi_controller.controller import DEFAULT_SETTINGS, ControllerSettings, PrimitiveTracker
from mi_controller.reference import Reference
from mi_controller.scenarios import flight_state
from mi_fdm.air import Air, AirSettings
from mi_fdm.params import DRIFT, DriftParams, perturbed_params
from mi_fdm.simulator import Simulator, body_to_ned
from mi_lab.harness import (
    AircraftPose,
    HarnessSettings,
    Outcome,
    fly,
    straight_level_trim,
)
from mi_planner.collision import PackedObstacles
from mi_planner.connections import ConnectionLibrary
from mi_planner.errors import PlanningError
from mi_planner.hybrid_astar import SearchSettings
from mi_planner.interruption import DecisionKind, FlownState, ReplannerSettings
from mi_planner.library import PSI, Library
from mi_planner.plan import CALM, Trajectory
from mi_sensor.field import Field
from mi_sensor.sensor import SensorSettings

FAILURE_PREFIX = 'fdm failure'
FINISH_TIME = 2.0  # [s] longest flight past the end of a plan that reaches the goal


def trim_start_state(library: Library, trim_id: int, position: np.ndarray,
                     heading: float) -> tuple[np.ndarray, np.ndarray]:
    """13-state and controls (4,) of library trim `trim_id` at position (3,) NED [m], heading
    [rad]: the trim's body velocity, rates, roll and pitch, turned to the heading."""
    trim = library.trims[trim_id]
    state = np.array(trim.state, dtype=float)
    phi, theta, _ = quat_to_euler(state[6:10])
    state[0:3] = position
    state[6:10] = euler_to_quat(phi, theta, heading)
    return state, np.array(trim.controls, dtype=float)


class FdmTracker:
    """The harness Tracker on the Drift FDM under the primitive tracker (module docstring).

    state (13,) and controls (4,): the FDM's start; settings.sample_period is the FDM step [s].
    `make_simulator(params=..., dt=...)` builds the flight model (Simulator, or another engine
    of mi_fdm.backends, e.g. JSBSim's).
    After a flight: `time` (K,) sim time [s], `path` (K, 3) NED [m] and `position_error` (K,)
    [m] at every FDM step (row 0 the start), `failure` the FDM's error message or None.
    """

    def __init__(self, state: np.ndarray, controls: np.ndarray,
                 settings: ControllerSettings = DEFAULT_SETTINGS,
                 params: DriftParams = DRIFT,
                 make_simulator: Callable[..., Simulator] = Simulator) -> None:
        self.settings = settings
        self._simulator = make_simulator(params=params, dt=settings.sample_period)
        self._simulator.reset(state, controls)
        self._controller = PrimitiveTracker(settings)
        self._trajectory: Trajectory | None = None
        self._reference: Reference | None = None
        self._time: list[float] = [0.0]
        self._path: list[np.ndarray] = [self._simulator.state[0:3]]
        self._errors: list[float] = [0.0]
        self._last_heading = float(quat_to_euler(np.asarray(state, float)[6:10])[2])
        self.failure: str | None = None
        self.failure_time: float | None = None
        self.references_built = 0

    @classmethod
    def at_field_start(cls, field: Field, library: Library,
                       settings: ControllerSettings = DEFAULT_SETTINGS,
                       params: DriftParams = DRIFT,
                      make_simulator: Callable[..., Simulator] = Simulator) -> 'FdmTracker':
        """A tracker in the cruise trim at the field's start (origin, start altitude, north)."""
        state, controls = trim_start_state(library, straight_level_trim(library),
                                           np.array([0.0, 0.0, -field.start_altitude]), 0.0)
        return cls(state, controls, settings, params, make_simulator)

    @property
    def trajectory(self) -> Trajectory | None:
        """The trajectory of the last step (the current plan's reference)."""
        return self._trajectory

    @property
    def time(self) -> np.ndarray:
        return np.array(self._time)

    @property
    def path(self) -> np.ndarray:
        return np.array(self._path)

    @property
    def position_error(self) -> np.ndarray:
        return np.array(self._errors)

    @property
    def mean_position_error(self) -> float:
        """Mean FDM-to-plan distance [m] over the FDM steps flown (the start excluded)."""
        return float(np.mean(self._errors[1:])) if len(self._errors) > 1 else math.nan

    def _pose(self) -> AircraftPose:
        observation = self._simulator.observe()
        return AircraftPose(observation.position_ned, observation.psi)

    def flown_state(self) -> FlownState | None:
        """The aircraft's pose and eq. 1 state now (mi_planner.interruption.FlownState), where
        a `replan_from='flown'` re-plan starts; None after an FDM failure."""
        if self.failure is not None:
            return None
        observation = self._simulator.observe()
        return FlownState(np.array(observation.position_ned, float), float(observation.psi),
                          observation.eq1_state)

    def step(self, trajectory: Trajectory, plan_time: float, dt: float) -> AircraftPose:
        """Fly dt [s] (whole FDM steps) tracking `trajectory` from plan time `plan_time` [s]."""
        if self.failure is not None:
            return AircraftPose(self._path[-1].copy(), self._last_heading)
        if trajectory is not self._trajectory:  # headings wrapped as Reference takes them (and
            state = trajectory.state.copy()      # the MotionPlan carries them: the same bits)
            state[:, PSI] = wrap_angle(state[:, PSI])
            self._reference = Reference(trajectory.time, trajectory.position, state,
                                        trajectory.controls)
            self._trajectory = trajectory
            self.references_built += 1
        h = self._simulator.dt
        steps = round(dt / h)
        if steps < 1 or abs(steps * h - dt) > 1e-9:
            raise PlanningError(f'harness dt {dt} s is not a whole number of FDM steps '
                                f'of {h} s')
        # plan times from integer ns, as the controller node computes them from the stamps
        h_ns, start_ns = round(h * NS_PER_S), round(plan_time * NS_PER_S)
        for k in range(steps):
            observation = self._simulator.observe()
            self._last_heading = observation.psi
            try:
                controls, _ = self._controller.command((start_ns + k * h_ns) * 1e-9,
                                                       flight_state(observation),
                                                       self._reference)
                self._simulator.step(controls)
            except MiError as error:
                self.failure = str(error)
                self.failure_time = self._time[-1]
                return AircraftPose(self._path[-1].copy(), self._last_heading)
            position = self._simulator.state[0:3]
            target = self._reference.position_at(plan_time + (k + 1) * h)
            self._time.append(self._time[-1] + h)
            self._path.append(position)
            self._errors.append(float(np.linalg.norm(position - target)))
        return self._pose()


@dataclass(frozen=True)
class FdmFlight:
    """A flight with the FDM in the loop: the harness Outcome (cut at an FDM failure) and the
    FDM's records at every FDM step: time (K,) [s], path (K, 3) NED [m], position_error (K,) [m];
    mean_position_error [m] their mean; failure: the FDM's error message or None."""

    outcome: Outcome
    time: np.ndarray
    path: np.ndarray
    position_error: np.ndarray
    mean_position_error: float
    failure: str | None


def fly_fdm(field: Field, library: Library, connections: ConnectionLibrary | None,
            settings: ReplannerSettings | None = None,
            search_settings: SearchSettings | None = None,
            sensor_settings: SensorSettings | None = None,
            harness: HarnessSettings | None = None,
            controller: ControllerSettings = DEFAULT_SETTINGS, params: DriftParams = DRIFT,
            clock: Callable[[], float] = _time.perf_counter,
            make_simulator: Callable[..., Simulator] = Simulator,
            air: AirSettings | None = None, air_seed: int = 0,
            mismatch_seed: int | None = None,
            wind: tuple[float, float, float] | None = None) -> FdmFlight:
    """`harness.fly` with an `FdmTracker` started at the field start (module docstring);
    `make_simulator` builds the flight model (mi_fdm.backends.simulator_factory: JSBSim's).

    `air`: the FDM flies in that wind / turbulence / gusts, the stream of `air_seed`
    (mi_fdm.air.Air.from_seed at the controller's step; `make_simulator` must take `air=`).
    `mismatch_seed`: the FDM flies mi_fdm.params.perturbed_params(params, default_rng(seed))
    while library, controller and planner keep theirs. Neither is known to the planner. In
    `air` the FDM starts in the cruise trim relative to the air mass (its steady wind added to
    the ground velocity).
    `wind`: the steady wind NED [m/s] known to the planner (its plans, and so the reference
    the controller tracks, drift with it; harness.fly); None: `air`'s steady wind (still air
    without `air`); mi_planner.plan.CALM flies the wind unknown."""
    harness = harness or HarnessSettings()
    if mismatch_seed is not None:
        params = perturbed_params(params, np.random.default_rng(mismatch_seed))
    if air is None:
        tracker = FdmTracker.at_field_start(field, library, controller, params, make_simulator)
    else:  # start in the trim relative to the air mass: ground velocity = trim's + wind
        state, controls = trim_start_state(library, straight_level_trim(library),
                                           np.array([0.0, 0.0, -field.start_altitude]), 0.0)
        state[3:6] += body_to_ned(state).T @ np.array(air.wind_ned)
        tracker = FdmTracker(state, controls, controller, params, functools.partial(
            make_simulator, air=Air.from_seed(air, controller.sample_period, air_seed)))
    if wind is None:
        wind = CALM if air is None else air.wind_ned
    outcome = fly(field, library, connections, settings, search_settings, sensor_settings,
                  harness, tracker, clock, wind=wind)
    if (outcome.reason == 'plan ran out' and outcome.plans[-1].reaches_goal
            and tracker.failure is None):
        outcome = _finish(outcome, tracker, field, harness.dt)
    if tracker.failure is not None:
        outcome = _cut_at_failure(outcome, tracker, harness.dt)
    return FdmFlight(outcome=outcome, time=tracker.time, path=tracker.path,
                     position_error=tracker.position_error,
                     mean_position_error=tracker.mean_position_error, failure=tracker.failure)


def _finish(outcome: Outcome, tracker: FdmTracker, field: Field, dt: float) -> Outcome:
    """Fly on past the end of a plan that reaches the goal (module docstring)."""
    truth = PackedObstacles(field.obstacle_set())
    path = [outcome.path[-1]]
    plan_time = outcome.flight_time - outcome.plans[-1].start_time
    reason, collided = outcome.reason, ()
    for k in range(int(round(FINISH_TIME / dt))):
        pose = tracker.step(tracker.trajectory, plan_time + k * dt, dt)
        if tracker.failure is not None:
            break
        index, ids = truth.path_hits(np.vstack([path[-1], pose.position]), 0.0)
        if index is not None:
            reason, collided = 'collision', tuple(ids)
            break
        path.append(pose.position)
        if pose.position[0] >= field.length:
            reason = 'goal'
            break
    flown = np.vstack([outcome.path, np.reshape(path[1:], (-1, 3))])  # none on a first-step end
    return dataclasses.replace(
        outcome, success=reason == 'goal', reason=reason, collided_with=collided,
        distance=float(np.clip(flown[:, 0].max(), 0.0, field.length)),
        path_length=float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum()),
        flight_time=outcome.flight_time + (len(path) - 1) * dt, path=flown)


def _cut_at_failure(outcome: Outcome, tracker: FdmTracker, dt: float) -> Outcome:
    """The outcome as if the flight had ended at the FDM failure (the harness flew on with the
    frozen pose): decisions, plans and the flown path after it are dropped."""
    end = float(tracker.failure_time)
    steps = int(math.floor(end / dt + 1e-9))
    path = outcome.path[:steps + 1]
    decisions = tuple(d for d in outcome.decisions if d.time <= end + 1e-9)
    plans = tuple(p for p in outcome.plans if p.start_time <= end + 1e-9)
    kinds = [d.kind for d in decisions[1:]]
    return dataclasses.replace(
        outcome, success=False, reason=f'{FAILURE_PREFIX}: {tracker.failure}',
        distance=float(np.clip(path[:, 0].max(), 0.0, None)),
        path_length=float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
        flight_time=end, collided_with=(),
        interruptions=kinds.count(DecisionKind.INTERRUPTED),
        replans=kinds.count(DecisionKind.REPLANNED_FROM_TRIM),
        failures=kinds.count(DecisionKind.FAILED),
        mean_position_error=tracker.mean_position_error,
        planning_times=np.array([d.planning_time for d in decisions if d.searches]),
        path=path, plans=plans, decisions=decisions)
