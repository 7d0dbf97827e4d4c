"""The planner node: Hybrid A* over the Maneuver Automaton with Algorithm 1 (interruption).

Holds the primitive and connection libraries; subscribes `aircraft/decision_state` (the FDM's
decision states, AircraftState; mi_common.ros_runtime.DECISION_STATES QoS) and `obstacles`
(ObstacleArray, LATCHED); every `step_period` of sim time runs one Algorithm 1 step
(mi_planner.interruption.Replanner, with the node's start, failsafe and obstacle-merge policy
in mi_planner.planner_session.PlannerSession) and publishes, when the plan changes, `plan`
(MotionPlan, reliable + transient local), `plan/path` (nav_msgs/Path) and `plan/markers`; and
`interruptions` (InterruptionEvent) whenever connections were tried. The steps fall on the
decision states (mi_common.cadence: stamped at multiples of `step_period`), as the harness's.
With `lockstep_ack` it answers each decision state on `lockstep/ack` (LockstepAck, `revision`
the id of the plan in force after it) once it has decided and published; with `sensor_node`
set (lockstep) it decides on a decision state only once that node's LockstepAck of the state is
in and so is the map of the revision it names, so it plans on what the state revealed, as the
harness does (at most SENSOR_WAIT wall seconds, then on what it has). A planner started
mid-flight holds its first state unanswered until the LATCHED obstacle map has arrived, at most
MAP_WAIT wall seconds (mi_common.ros_runtime.LatchedWait); without a map by then it plans on
what it has, and replans when the map comes. `fdm/status` says when the FDM flies its failsafe.

A map of a restarted planner arrives at once (LATCHED). Bad input is dropped and counted on
`~/health` (mi_common.ros_runtime.InputHealth): states with a non-finite field
(`aircraft/decision_state.<field>`) or a stamp before the last state used
(`aircraft/decision_state.header.stamp`), which are then not acknowledged; maps with an invalid
obstacle (`obstacles.obstacles.<field>`) or more than MAX_OBSTACLES obstacles
(`obstacles.obstacles`).
"""

import math
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path as FilePath

from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from mi_common.conversions import flight_state_from_msg, nanoseconds
from mi_common.errors import MiError
from mi_common.fileio import package_path
from mi_common.frames import enu_to_ned
from mi_common.ros_runtime import (
    DECISION_STATES,
    LATCHED,
    STREAM_DEPTH,
    InputHealth,
    LatchedWait,
    StateGate,
    run_node,
    settings_from_parameters,
)
from mi_fdm.params import DRIFT, params_hash
from mi_interfaces.msg import (
    AircraftState,
    FdmStatus,
    InterruptionEvent,
    LockstepAck,
    MotionPlan,
    ObstacleArray,
)
from mi_planner import conversions
from mi_planner.clock import CountingClock
from mi_planner.connections import load_connections
from mi_planner.errors import PlanningError
from mi_planner.interruption import REPLAN_FROM_FLOWN, Corridor, DecisionKind, Replanner
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library
from mi_planner.planner_session import Measured, PlannerSession
from mi_planner.profile import REPORTED
from mi_sensor.conversions import obstacles_from_msg

MAX_OBSTACLES = 10_000  # an obstacle map with more is refused as malformed
MAP_WAIT = 3.0  # [s] wall a planner started mid-flight waits for the LATCHED map before planning
SENSOR_WAIT = 10.0  # [s] wall a decision state waits for the sensor's map of it (lockstep; as
#                     the controller's PLANNER_WAIT, a later decision state supersedes it)


@dataclass(frozen=True)
class PlannerNodeSettings:
    """ROS parameters of the node itself; Algorithm 1's are those of ReplannerSettings, the
    search's those of SearchSettings, all defaulting to the `reported` flight profile
    (mi_planner.profile), as graph.yaml writes them."""

    library_file: str = ''        # primitive library (a path or package://...); '' = committed
    connections_file: str = ''    # connection library; '' = the full one `make setup` builds
    start_trim: str = 'level_v22'  # trim of the first plan
    field_length: float = REPORTED.field.length  # [m] goal line at x north = field_length
    field_width: float = REPORTED.field.width    # [m] corridor |y east| <= width / 2
    step_period: float = REPORTED.decision_period  # [s] sim time between Algorithm 1 steps
    frame_id: str = 'map'
    warn_period: float = 2.0      # [s] wall, minimum spacing of repeated warnings
    lockstep_ack: bool = False    # answer each decision state on lockstep/ack (lockstep pacing)
    sensor_node: str = ''         # lockstep: decide with this node's map of the state ('' = no)
    clock_tick: float = 0.0       # [s] > 0: the wall-time budgets run on a counting clock that
    #                               advances this much per call (deterministic; 0 = wall clock)
    wind: tuple[float, ...] = (0.0, 0.0, 0.0)  # [m/s] steady wind, ENU (where the air moves
    #                               to), known to the planner: its plans, and so the reference
    #                               the controller tracks, drift with it (mi_planner.plan)

    def __post_init__(self) -> None:
        if len(self.wind) != 3 or not all(math.isfinite(w) for w in self.wind):
            raise PlanningError(f'wind must be [east, north, up] in m/s, got {list(self.wind)}')


class PlannerNode(Node):
    """Adapter between the Replanner and the topics aircraft/decision_state, obstacles, plan."""

    def __init__(self) -> None:
        super().__init__('mi_planner')
        self.settings = settings_from_parameters(self, PlannerNodeSettings())
        replanner_settings = settings_from_parameters(self, REPORTED.replanner)
        search_settings = settings_from_parameters(self, REPORTED.search)
        s = self.settings
        library = load_library(package_path(s.library_file) if s.library_file
                               else DEFAULT_LIBRARY, fdm_hash=params_hash(DRIFT))
        # the connections for interruption, their eq. 1 weights for re-plans from the flown state
        connections = None
        if replanner_settings.interruption or replanner_settings.replan_from == REPLAN_FROM_FLOWN:
            connections = load_connections(FilePath(s.connections_file or DEFAULT_CONNECTIONS),
                                           library.library_id)
        names = {t.name: t.id for t in library.trims}
        if s.start_trim not in names:
            raise PlanningError(f'start_trim {s.start_trim!r} is not a trim of the library '
                                f'({", ".join(names)})')
        corridor = Corridor(goal_x=s.field_length, x_min=0.0, y_min=-s.field_width / 2,
                            y_max=s.field_width / 2)
        clock = CountingClock(s.clock_tick) if s.clock_tick > 0 else time.perf_counter
        replanner = Replanner(library, connections, corridor, replanner_settings,
                              search_settings, clock=clock, wind=tuple(enu_to_ned(s.wind)))
        self.session = PlannerSession(replanner, names[s.start_trim], s.step_period)
        self.library = library
        self.map_wait = LatchedWait(self, MAP_WAIT, self.decide)
        self.sensor_wait = StateGate(self, SENSOR_WAIT, self.answer)  # ack revision: the map's
        self.map_revision = 0      # ObstacleArray.revision of the latest map received
        self.last_state_ns = -1
        self.published_plan_id = 0
        self.counters = {'interruptions': 0, 'replans': 0, 'failed_decisions': 0}
        self.health = InputHealth(self, s.warn_period)

        self.plan_pub = self.create_publisher(MotionPlan, 'plan', LATCHED)
        self.path_pub = self.create_publisher(Path, 'plan/path', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, 'plan/markers', LATCHED)
        self.event_pub = self.create_publisher(InterruptionEvent, 'interruptions', STREAM_DEPTH)
        self.ack_pub = (self.create_publisher(LockstepAck, 'lockstep/ack', STREAM_DEPTH)
                        if s.lockstep_ack else None)
        # depth 10: a burst of maps from more than one publisher must not push the sensor's
        # latest out of the queue before it is taken (the publisher side keeps 1 for late joiners)
        self.create_subscription(ObstacleArray, 'obstacles', self.obstacles_callback,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_subscription(AircraftState, 'aircraft/decision_state', self.state_callback,
                                 DECISION_STATES)
        self.create_subscription(FdmStatus, 'fdm/status', self.status_callback, LATCHED)
        if s.sensor_node:
            self.create_subscription(LockstepAck, 'lockstep/ack', self.ack_callback, 100)
        mode = 'with' if replanner_settings.interruption else 'without'
        self.get_logger().info(
            f'{len(library.trims)} trims, {len(library.maneuvers)} maneuvers, '
            f'{0 if connections is None else len(connections)} connections; Algorithm 1 '
            f'{mode} interruption, t_h {replanner_settings.t_h:g} s, bumper '
            f'{replanner_settings.bumper:g} m')

    def obstacles_callback(self, msg: ObstacleArray) -> None:
        self.health.count_received('obstacles')
        if len(msg.obstacles) > MAX_OBSTACLES:
            self.health.drop('obstacles.obstacles', f'{len(msg.obstacles)} obstacles, more '
                                                    f'than {MAX_OBSTACLES}')
            return
        try:
            obstacles = obstacles_from_msg(msg)
        except MiError as error:
            field = re.sub(r'\[\d+\]', '', str(error).split(':', 1)[0])
            self.health.drop(f'obstacles.{field}', str(error))
            return
        self.session.merge_obstacles(obstacles)
        self.map_revision = msg.revision
        self.map_wait.release()
        self.release_when_mapped()

    def ack_callback(self, msg: LockstepAck) -> None:
        if msg.node == self.settings.sensor_node:
            self.sensor_wait.ack = (msg.step, msg.revision)
            self.release_when_mapped()

    def release_when_mapped(self) -> None:
        """Decide on the held decision state once the sensor's map of it is in."""
        self.sensor_wait.release_if_acked(self.map_revision)

    def status_callback(self, msg: FdmStatus) -> None:
        self.health.count_received('fdm/status')
        if self.session.set_failsafe(msg.status == FdmStatus.FAILSAFE):
            self.get_logger().info(f'FDM failsafe at step {msg.step}: planning from the '
                                   'aircraft\'s pose while it lasts')

    def state_callback(self, msg: AircraftState) -> None:
        if self.health.checked_state(msg, self.last_state_ns,
                                     'aircraft/decision_state') is None:
            return  # not acknowledged
        if not self.session.planning and msg.step > 0 and not self.map_wait.done:
            self.map_wait.hold(msg)  # started mid-flight: the LATCHED map is on its way
            return
        self.decide(msg)

    def decide(self, msg: AircraftState) -> None:
        """Answer a checked state; a decision state, with `sensor_node`, once the sensor's map of
        it is in (module docstring)."""
        if not self.settings.sensor_node or not self.session.cadence.on_grid(
                nanoseconds(msg.header.stamp)):
            self.answer(msg)
            return
        self.sensor_wait.hold(msg)
        self.release_when_mapped()

    def answer(self, msg: AircraftState) -> None:
        """Process one checked state and acknowledge a decision state (lockstep)."""
        expired = self.sensor_wait.expired
        self.process_state(msg)
        if expired:
            self.sensor_wait.expired = 0
            self.health.warn('sensor', f'state {msg.step}: no map of it from '
                                       f'{self.settings.sensor_node} within {SENSOR_WAIT:g} s: '
                                       'deciding on the obstacles known')
        if self.ack_pub is not None and self.session.cadence.on_grid(self.last_state_ns):
            plan = self.session.replanner.plan
            self.ack_pub.publish(LockstepAck(header=msg.header, node=self.get_name(),
                                             step=msg.step,
                                             revision=0 if plan is None else plan.plan_id))
            self.health.count_published('lockstep/ack')

    def process_state(self, msg: AircraftState) -> None:
        """One Algorithm 1 step when due, from a checked state."""
        self.last_state_ns = nanoseconds(msg.header.stamp)
        state = Measured(step=msg.step, time=self.last_state_ns * 1e-9,
                         flight=flight_state_from_msg(msg), airspeed=msg.airspeed)
        first = not self.session.planning
        decision = self.session.step(state)
        if decision is None:
            return
        if first and msg.step > 0:
            self.get_logger().info(f'started mid-flight (step {msg.step}): planning from trim '
                                   f'{self.library.trims[self.session.first_trim].name} at '
                                   'the current pose')
        self.publish(decision)

    def publish(self, decision) -> None:
        kind = decision.kind
        if kind is DecisionKind.INTERRUPTED:
            self.counters['interruptions'] += 1
        elif kind is DecisionKind.REPLANNED_FROM_TRIM:
            self.counters['replans'] += 1
        elif kind is DecisionKind.FAILED:
            self.counters['failed_decisions'] += 1
            self.health.warn('failed', f'planning failed at t = {decision.time:.1f} s: '
                                       f'{decision.reason}')
        if decision.connections_tried > 0:
            self.event_pub.publish(conversions.interruption_msg(decision, self.settings.frame_id))
            self.health.count_published('interruptions')
        replanner = self.session.replanner
        plan, trajectory = replanner.plan, replanner.trajectory
        if plan is None or plan.plan_id == self.published_plan_id:
            return
        frame = self.settings.frame_id
        self.plan_pub.publish(conversions.plan_msg(plan, trajectory, frame))
        self.path_pub.publish(conversions.path_msg(plan, trajectory, frame))
        self.markers_pub.publish(conversions.plan_markers(plan, trajectory, frame))
        self.health.count_published('plan')
        self.published_plan_id = plan.plan_id
        self.get_logger().info(f'plan {plan.plan_id} ({kind.value}): {len(plan.segments)} '
                               f'segments, {plan.duration:.1f} s; {decision.reason}')


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
