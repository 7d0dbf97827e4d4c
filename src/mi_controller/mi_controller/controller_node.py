"""The controller node: tracks the latest MotionPlan, answering every AircraftState with controls.

Subscribes `plan` (MotionPlan, latched) and `aircraft/state` (AircraftState, taken raw and read
by mi_common.conversions.aircraft_state_from_cdr); publishes `controls` (ControlSurfaces, `step` =
the state's step, for lockstep pacing; serialized by controls_cdr) and `tracking_error`
(TrackingError, built only while something subscribes) once per state. Plan time is the state
stamp minus the plan's stamp. Before the first plan it holds level flight at `hold_airspeed`
along the first state's heading. A plan is tracked from the state it is stamped with (the
planner decided it on that state), as the harness does, when it is in before that state is
answered, else from the next state. With `planner_node` set (lockstep) a decision state
(mi_common.cadence, every `step_period` of sim time) is answered only once that node's
LockstepAck of it is in and the plan it names (`revision`) has arrived, so a plan decided on
state k is always flown from step k (at most PLANNER_WAIT wall seconds, then on what it has).

A restarted controller gets the latest plan at once (latched) and resumes tracking it: started
mid-flight (its first state past step 0), it holds that state unanswered until the plan is in,
at most PLAN_WAIT wall seconds (mi_common.ros_runtime.LatchedWait), instead of flying the level
hold meanwhile; in lockstep the sim then waits too. With
`library_file` set (graph.yaml: the planner's library), plans are also checked against that
primitive library's catalogue (mi_common.catalogue). Bad input is dropped and counted on
`~/health` (mi_common.ros_runtime.InputHealth), by reason: plans that fail
mi_controller.conversions.check_plan_msg or check_plan_library (`plan.<field>`, e.g.
`plan.library_id`, `plan.segments.primitive_id`) or are stamped before the current plan
(`plan.header.stamp`), while the last good plan is flown on; states with a non-finite field
(`aircraft/state.<field>`) or a stamp before the last state answered
(`aircraft/state.header.stamp`). A dropped state is not answered (in lockstep the FDM steps on
after its timeout). A state re-offered with the last answered stamp (the lockstep FDM re-offers
its first state, 0 or a resumed one, until everyone listens) gets the same answer again, without
stepping the tracker's integrators: the flight does not depend on how often.
"""

import sys
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from mi_common.cadence import Cadence
from mi_common.catalogue import read_catalogue
from mi_common.conversions import (
    AircraftStateView,
    aircraft_state_from_cdr,
    controls_cdr,
    flight_state_from_msg,
    nanoseconds,
)
from mi_common.errors import InvalidMessageError, MiError
from mi_common.fileio import package_path
from mi_common.ros_runtime import (
    STREAM_DEPTH,
    InputHealth,
    LatchedWait,
    StateGate,
    run_node,
    settings_from_parameters,
)
from mi_controller import conversions
from mi_controller.compile_kernels import compile_kernels
from mi_controller.controller import DEFAULT_SETTINGS, PrimitiveTracker
from mi_controller.scenarios import level_hold_reference
from mi_interfaces.msg import (
    AircraftState,
    ControlSurfaces,
    LockstepAck,
    MotionPlan,
    TrackingError,
)

PLAN_WAIT = 3.0  # [s] wall a controller started mid-flight waits for the latched plan
PLANNER_WAIT = 10.0  # [s] wall a decision state waits for the planner's word on it (lockstep;
#                      more than mi run's 5 s lockstep timeout: a slow first plan is waited for,
#                      a planner away is passed by the FDM's timeout and a later state)


@dataclass(frozen=True)
class ControllerNodeSettings:
    """ROS parameters of the node itself (the tracker's are those of ControllerSettings)."""

    hold_airspeed: float = 22.0  # [m/s] level flight flown until the first plan
    frame_id: str = 'map'
    warn_period: float = 2.0     # [s] wall, minimum spacing of repeated warnings
    library_file: str = ''       # primitive library plans must be of ('' = not checked);
                                 # a path or package://<package>/<file>
    planner_node: str = ''       # lockstep: answer decision states after its plan ('' = no)
    step_period: float = 0.1     # [s] sim time between the planner's decisions


class ControllerNode(Node):
    """Adapter between PrimitiveTracker and the topics plan, aircraft/state, controls."""

    def __init__(self) -> None:
        super().__init__('mi_controller')
        compile_kernels()  # loads the path-match kernel now, not at the first state (~1 s)
        self.settings = settings_from_parameters(self, ControllerNodeSettings())
        self.tracker = PrimitiveTracker(settings_from_parameters(self, DEFAULT_SETTINGS))
        self.reference = None
        self.plan_id = 0
        self.plan_stamp_ns = 0
        self.last_state_ns = -1
        self.last_answer = None  # (controls, tracking) of the last state answered
        self.pending_plan = None  # (plan_id, stamp_ns, reference) until a later state comes
        self.catalogue = (read_catalogue(package_path(self.settings.library_file))
                          if self.settings.library_file else None)
        self.health = InputHealth(self, self.settings.warn_period)
        self.plan_wait = LatchedWait(self, PLAN_WAIT, self.after_planner)
        self.cadence = Cadence(self.settings.step_period)
        self.planner_wait = StateGate(self, PLANNER_WAIT, self.answer)  # ack revision: plan id
        # transient local: a (re)started controller gets the latest plan; depth 10: a burst of
        # plans from several publishers cannot push the latest good one out before it is taken
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.controls_pub = self.create_publisher(ControlSurfaces, 'controls', STREAM_DEPTH)
        self.tracking_pub = self.create_publisher(TrackingError, 'tracking_error', STREAM_DEPTH)
        self.create_subscription(MotionPlan, 'plan', self.plan_callback, latched)
        # raw: the controller takes every state, and decoding the CDR bytes itself
        # (mi_common.conversions.aircraft_state_from_cdr) costs a tenth of building the message
        self.create_subscription(AircraftState, 'aircraft/state', self.state_callback, 10,
                                 raw=True)
        if self.settings.planner_node:
            self.create_subscription(LockstepAck, 'lockstep/ack', self.ack_callback, 100)
        self.get_logger().info('tracking plans; holding level flight at '
                               f'{self.settings.hold_airspeed:g} m/s until the first one')
        if self.catalogue is not None:
            self.get_logger().info(f'plans must be of primitive library '
                                   f'{self.catalogue.library_id} ({self.settings.library_file})')

    def plan_callback(self, msg: MotionPlan) -> None:
        self.health.count_received('plan')
        stamp_ns = nanoseconds(msg.header.stamp)
        latest_ns = self.pending_plan[1] if self.pending_plan else self.plan_stamp_ns
        if (self.plan_id or self.pending_plan) and stamp_ns < latest_ns:
            self.health.drop('plan.header.stamp', f'plan {msg.plan_id} stamped {stamp_ns} ns, '
                                                  f'before plan {self.plan_id}')
            return
        try:
            if self.catalogue is not None:
                conversions.check_plan_library(msg, self.catalogue)
            reference = conversions.reference_from_msg(msg)
        except InvalidMessageError as error:
            self.health.drop(f'plan.{error.field}', f'plan {msg.plan_id}: {error}')
            return
        except MiError as error:
            self.health.drop('plan', f'plan {msg.plan_id}: {error}')
            return
        self.pending_plan = (msg.plan_id, stamp_ns, reference)
        self.get_logger().info(f'plan {msg.plan_id}: {len(msg.samples)} samples, '
                               f'{reference.duration:.1f} s')
        self.plan_wait.release()
        self.release_when_planned()

    def ack_callback(self, msg: LockstepAck) -> None:
        if msg.node == self.settings.planner_node:
            self.planner_wait.ack = (msg.step, msg.revision)
            self.release_when_planned()

    def release_when_planned(self) -> None:
        """Answer the held decision state once the planner's word and plan on it are in."""
        self.planner_wait.release_if_acked(
            self.pending_plan[0] if self.pending_plan else self.plan_id)

    def state_callback(self, data: bytes) -> None:
        """A serialized AircraftState (read as an AircraftStateView, the message's fields)."""
        try:
            msg = aircraft_state_from_cdr(data)
        except InvalidMessageError as error:
            self.health.count_received('aircraft/state')
            self.health.drop(f'aircraft/state.{error.field}', str(error))
            return
        if self.health.checked_state(msg, self.last_state_ns) is None:
            return
        if (self.reference is None and self.pending_plan is None and msg.step > 0
                and not self.plan_wait.done):
            self.plan_wait.hold(msg)  # started mid-flight: the latched plan is on its way
            return
        self.after_planner(msg)

    def after_planner(self, msg: AircraftStateView) -> None:
        """Answer a checked state; a new decision state, with `planner_node`, once the
        planner's plan on it is in (module docstring)."""
        stamp_ns = nanoseconds(msg.header.stamp)
        held = self.planner_wait.held
        if held is not None and nanoseconds(held.header.stamp) < stamp_ns:
            self.planner_wait.drop()  # the FDM timed out and moved on: answering it is moot
        if (not self.settings.planner_node or stamp_ns == self.last_state_ns
                or not self.cadence.on_grid(stamp_ns)):
            self.answer(msg)
            return
        self.planner_wait.hold(msg)
        self.release_when_planned()

    def answer(self, msg: AircraftStateView) -> None:
        """Answer one checked state with controls (module docstring)."""
        stamp_ns = nanoseconds(msg.header.stamp)
        if stamp_ns == self.last_state_ns and self.last_answer is not None:
            self.publish_answer(msg.step, stamp_ns, *self.last_answer)  # a re-offered state:
            return                                                      # integrators step once
        self.last_state_ns = stamp_ns
        if self.planner_wait.expired:
            self.planner_wait.expired = 0
            self.health.warn('planner', f'state {msg.step}: no word on it from '
                                        f'{self.settings.planner_node} within {PLANNER_WAIT:g} '
                                        's: answering with the plan in hand')
        if self.pending_plan is not None and self.pending_plan[1] <= stamp_ns:
            self.plan_id, self.plan_stamp_ns, self.reference = self.pending_plan
            self.pending_plan = None
        try:
            aircraft = flight_state_from_msg(msg)
            if self.reference is None:
                self.reference = level_hold_reference(
                    aircraft.position, aircraft.state[4], self.settings.hold_airspeed)
                self.plan_stamp_ns = stamp_ns
            t = (stamp_ns - self.plan_stamp_ns) * 1e-9
            controls, tracking = self.tracker.command(t, aircraft, self.reference)
        except MiError as error:
            self.health.drop('aircraft/state', f'state {msg.step} not answered: {error}')
            return
        self.last_answer = (controls, tracking)
        self.publish_answer(msg.step, stamp_ns, controls, tracking)

    def publish_answer(self, step: int, stamp_ns: int, controls, tracking) -> None:
        self.controls_pub.publish(controls_cdr(controls, step, stamp_ns))  # serialized here
        self.health.count_published('controls')
        if self.tracking_pub.get_subscription_count():
            self.tracking_pub.publish(conversions.tracking_error_msg(
                tracking, self.plan_id, stamp_ns, self.settings.frame_id))
            self.health.count_published('tracking_error')


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
