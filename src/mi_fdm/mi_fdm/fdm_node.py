"""The Drift flight-model node: integrates the FDM and publishes its state, odometry and /clock.

The flight itself (simulator, command clamping, stamp and step checks, failsafe, counters,
checkpoint contents) is a ROS-free mi_fdm.session.FlightSession; this node wires it to
parameters, topics and timers, converts the messages and reports on /fdm/status and ~/health.

Decision states: a state stamped at a multiple of `decision_period` (the sensor's and the
planner's decision period, mi_common.cadence; 0.1 s, every 10th state at 100 Hz) goes out on
`aircraft/decision_state` too, the sensor's and the planner's only state input, so they are not
woken by the 9 states in 10 they do not act on.

Pacing `realtime`: a wall timer steps at `rate_hz` with the latest command. Pacing `lockstep`:
step k+1 is integrated as soon as the ControlSurfaces answering state k (its `step` field) has
arrived and, on a decision state, every node named in `lockstep_acks` has answered state k on
`lockstep/ack` (LockstepAck); if that takes longer than `lockstep_timeout` wall seconds the
model steps on the last command and warns, and awaits the node that did not answer on every
state until it answers again (a node away holds the sim as it did before the decision period).
Until `wait_for_subscribers` subscriptions take the states (those of `aircraft/state` and
`aircraft/decision_state` together) and `wait_for_recorders` take each of `aircraft/odom`, `/tf`
and `/clock` (when published), and have for 0.5 s (mi_fdm.session.MATCH_SETTLE),
and until every node has answered it (at most `lockstep_timeout` after that, and never before a
first command), the node re-publishes state 0 every 0.1 s (mi_fdm.session.REOFFER_PERIOD): a
subscriber whose side of the DDS match was not complete misses a state, so a re-offered state 0
may be recorded more than once.
The node is the clock source: it never uses sim time itself. It announces the sim time of every
`clock_period`-th step on /clock, just before that state (default 10: 10 Hz of sim time at
100 Hz, the rate gazebo_ros publishes its /clock at by default): each /clock costs every node
with use_sim_time a message, and the planner and controller stamp and decide by the states'
stamps, not by their clocks. The pose for viewers and bags, `aircraft/odom` (nav_msgs/Odometry)
and `/tf` (`frame_id` -> `child_frame_id`, map -> base_link), is built and published only while
something subscribes to it; `aircraft/marker` (latched) draws the Drift in `child_frame_id`, so
RViz and Foxglove show it where /tf puts the aircraft.

Failsafe (mi_fdm.failsafe): once commands have started, `command_timeout` sim seconds without an
accepted command switch to holding the last command for `failsafe_hold` s, then to the
wings-level safe trim at `initial_airspeed`; /fdm/status says FAILSAFE (with the phase) until a
command is accepted again, then RUNNING.

Bad input is dropped and counted on `~/health` (mi_common.ros_runtime.InputHealth): non-finite
controls (`controls.<field>`), realtime commands stamped before the last accepted one
(`controls.header.stamp`), lockstep commands answering another step (`controls.step`: counted
without a warning, late answers after a timeout are normal), acks of nodes not awaited
(`lockstep/ack.node`) or of steps not published yet (`lockstep/ack.step`).

Checkpoint and resume (mi_fdm.checkpoint): with `checkpoint` set to a file, every
`checkpoint_period`-th state is written to it before it is published (a crash leaves a whole
one; a new flight refuses an existing file). Started with `resume` true and that file present,
the node continues its flight instead of starting one: same step numbering, sim time and /clock,
the simulator bit for bit, the last command and the failsafe state as they were; the first state
it publishes is the checkpointed one, re-offered (lockstep) until `wait_for_subscribers` listen.
The other nodes take a state with the stamp they last saw as a repeat (the controller answers it
again, the sensor and planner acknowledge it); states stamped before it are dropped (README
"Reliability"). A checkpoint of other FDM parameters or flight settings (IDENTITY_FIELDS),
truncated or corrupt, stops the start with one line of error.

Backend (mi_fdm.backends): `backend` 'mi_fdm' flies our RK4 Simulator, 'jsbsim' JSBSim
(mi_fdm.jsbsim_backend: the Drift exported from DriftParams, or the aircraft file
`jsbsim_aircraft`, whose controls take the exported Drift's properties; still air), behind
the same topics, start trim, actuator limits and failsafe. A file JSBSim cannot load stops the
start with one line of error. A JSBSim flight resumes from its checkpoint, but not bit for bit:
JSBSim's multistep integrators restart there (about 0.3 mm after 5 s; docs/reliability.md).
"""

import dataclasses
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from mi_common import conversions as codec
from mi_common.errors import InvalidMessageError, MiError
from mi_common.frames import enu_to_ned
from mi_common.ros_runtime import (
    LATCHED,
    STREAM_DEPTH,
    InputHealth,
    run_node,
    settings_from_parameters,
)
from mi_fdm import conversions
from mi_fdm.air import Air, AirSettings
from mi_fdm.backends import check_backend, simulator_factory
from mi_fdm.checkpoint import load_checkpoint, pending_path, save_checkpoint
from mi_fdm.errors import FdmError, GroundContactError
from mi_fdm.failsafe import FailsafePhase
from mi_fdm.flightgear import FlightGearError, FlightGearSender, FlightGearSettings
from mi_fdm.params import DRIFT, DriftParams, params_hash, perturbed_params
from mi_fdm.session import REOFFER_PERIOD, FlightSession, PhaseChange, SessionSettings, Watch
from mi_interfaces.msg import AircraftState, ControlSurfaces, FdmStatus, LockstepAck


@dataclass(frozen=True)
class FdmNodeSettings:
    """ROS parameters of the FDM node (one parameter per field, same name)."""

    rate_hz: float = 100.0               # [Hz] integration rate (dt = 1 / rate_hz)
    backend: str = 'mi_fdm'              # engine: 'mi_fdm' (RK4) or 'jsbsim' (mi_fdm.backends)
    jsbsim_aircraft: str = ''            # jsbsim: aircraft XML file ('' = the exported Drift)
    pacing: str = 'realtime'             # 'realtime' or 'lockstep'
    lockstep_timeout: float = 0.5        # [s] wall time to wait for the answering command
    lockstep_acks: tuple[str, ...] = ()  # lockstep: also wait for these nodes' LockstepAck
    decision_period: float = 0.1         # [s] sim: states stamped at its multiples also go out on
    #                                      aircraft/decision_state; lockstep acks only on them
    wait_for_subscribers: int = 0        # lockstep: hold state 0 until this many subscriptions
    #                                      (aircraft/state and aircraft/decision_state) take it
    wait_for_recorders: int = 0          # lockstep: and this many take each of aircraft/odom,
    #                                      /tf and /clock (bag recorders: the pose goes out only
    #                                      when subscribed, and a recorder matches each topic
    #                                      on its own)
    aircraft_marker_scale: float = 1.0   # [-] aircraft/marker's size, times the Drift's
    initial_airspeed: float = 22.0       # [m/s] start in level trim at this airspeed
    initial_altitude: float = 100.0      # [m] above the ground
    initial_north: float = 0.0           # [m] start position, world NED x
    initial_east: float = 0.0            # [m] start position, world NED y
    initial_heading: float = 0.0         # [rad] clockwise from north
    max_steps: int = 0                   # stop integrating after this many steps (0 = never)
    frame_id: str = 'map'
    child_frame_id: str = 'base_link'
    publish_clock: bool = True
    clock_period: int = 10               # [steps] /clock on every N-th step (1 = every step)
    warn_period: float = 2.0             # [s] wall, minimum spacing of repeated warnings
    flightgear_enabled: bool = False     # stream FGNetFDM packets to FlightGear over UDP
    flightgear_host: str = '127.0.0.1'   # a non-loopback host is the user's explicit choice
    flightgear_port: int = 5550
    flightgear_rate_hz: float = 30.0     # [Hz] of simulation time
    command_timeout: float = 0.5         # [s] sim without a command before the failsafe
    failsafe_hold: float = 1.0           # [s] sim the failsafe holds the last command
    checkpoint: str = ''                 # checkpoint file of the flight ('' = none)
    checkpoint_period: int = 1           # [steps] between checkpoints (1 = every state)
    resume: bool = False                 # continue the flight of an existing `checkpoint`
    wind: tuple[float, ...] = (0.0, 0.0, 0.0)  # [m/s] steady wind, ENU: where the air moves to
    turbulence: str = 'none'             # Dryden: none, light, moderate, severe (mi_fdm.air)
    air_seed: int = 0                    # seed of the turbulence stream (as mi_lab's fly_fdm)
    mismatch_seed: int = -1              # >= 0: fly perturbed_params of this seed (-1: nominal)


# The settings a resumed flight must share with its checkpoint (they shape the motion).
IDENTITY_FIELDS = ('rate_hz', 'initial_airspeed', 'initial_altitude', 'initial_north',
                   'initial_east', 'initial_heading', 'command_timeout', 'failsafe_hold',
                   'backend', 'jsbsim_aircraft', 'wind', 'turbulence', 'air_seed',
                   'mismatch_seed')


def air_settings(settings: FdmNodeSettings) -> AirSettings:
    """The air of the flight (mi_fdm.air, at its default formation altitude and airspeed, as
    the in-process harness takes it); raises FdmError naming a bad value."""
    if len(settings.wind) != 3:
        raise FdmError(f'wind must be [east, north, up] in m/s, got {list(settings.wind)}')
    return AirSettings(wind_ned=tuple(enu_to_ned(np.asarray(settings.wind, float))),
                       turbulence=settings.turbulence)


def flown_params(settings: FdmNodeSettings) -> DriftParams:
    """The Drift parameters the FDM flies: nominal, or perturbed by `mismatch_seed`."""
    if settings.mismatch_seed < 0:
        return DRIFT
    return perturbed_params(DRIFT, np.random.default_rng(settings.mismatch_seed))


def make_simulator(settings: FdmNodeSettings):
    """The node's simulator factory: the backend's engine, in the flight's air, flying
    `flown_params`; `make_simulator(dt=...)` as FlightSession calls it."""
    air = air_settings(settings)
    if settings.backend != 'mi_fdm' and not air.calm:
        raise FdmError(f'backend {settings.backend} flies in still air only: wind '
                       f'{list(settings.wind)}, turbulence {settings.turbulence!r}')
    factory = simulator_factory(settings.backend, settings.jsbsim_aircraft)

    def build(dt: float):
        return factory(params=flown_params(settings), dt=dt,
                       air=None if air.calm else Air.from_seed(air, dt, settings.air_seed))

    return build


def session_settings(settings: FdmNodeSettings) -> SessionSettings:
    """The flight session's settings among the node's (decision_period in steps as its
    ack_period); raises FdmError naming a bad one."""
    session = SessionSettings(**{f.name: getattr(settings, f.name)
                                 for f in fields(SessionSettings) if f.name != 'ack_period'})
    steps = settings.decision_period * settings.rate_hz
    if not (steps >= 1 and abs(steps - round(steps)) < 1e-6):
        raise FdmError(f'decision_period must be a whole number of steps of '
                       f'{1 / settings.rate_hz:g} s, got {settings.decision_period} s')
    return dataclasses.replace(session, ack_period=round(steps))


def validate(settings: FdmNodeSettings) -> None:
    """Raise FdmError naming the first bad parameter."""
    session_settings(settings)
    check_backend(settings.backend, settings.jsbsim_aircraft)
    air_settings(settings)
    if settings.clock_period < 1:
        raise FdmError(f'clock_period must be >= 1, got {settings.clock_period}')
    if settings.checkpoint_period < 1:
        raise FdmError(f'checkpoint_period must be >= 1, got {settings.checkpoint_period}')
    if not settings.aircraft_marker_scale > 0:
        raise FdmError(f'aircraft_marker_scale must be > 0, got {settings.aircraft_marker_scale}')


def flight_identity(settings: FdmNodeSettings, params: DriftParams = DRIFT) -> dict:
    """What a checkpoint of the flight must match to be resumed: the hash of the Drift
    parameters flown and the settings of IDENTITY_FIELDS."""
    return {'fdm_hash': params_hash(params),
            **{name: list(value) if isinstance(value := getattr(settings, name), tuple)
               else value for name in IDENTITY_FIELDS}}


class FdmNode(Node):
    """Adapter between a FlightSession and the topics /controls, /aircraft/state,
    /aircraft/decision_state, /clock, /aircraft/odom, /tf, /aircraft/marker."""

    def __init__(self) -> None:
        super().__init__('mi_fdm')
        self.settings = settings_from_parameters(self, FdmNodeSettings())
        validate(self.settings)
        s = self.settings
        self.session = FlightSession(  # JSBSim: JsbsimLoadError (one line) for a bad file
            session_settings(s), make_simulator(s), wall_clock=time.monotonic)
        self.checkpoint_path = Path(s.checkpoint) if s.checkpoint else None
        self.identity = flight_identity(s, self.session.sim.params)
        resumed = self.resume_or_start()
        self.health = InputHealth(self, s.warn_period)

        self.state_pub = self.create_publisher(AircraftState, 'aircraft/state', STREAM_DEPTH)
        self.decision_pub = self.create_publisher(AircraftState, 'aircraft/decision_state',
                                                  STREAM_DEPTH)
        self.odom_pub = self.create_publisher(Odometry, 'aircraft/odom', STREAM_DEPTH)
        self.tf_pub = self.create_publisher(TFMessage, '/tf', STREAM_DEPTH)
        # one message of each, refilled every step (a publish copies it): skips building
        # their nested messages anew, about 30 us of the node's CPU per step
        self.state_msg, self.odom_msg = AircraftState(), Odometry()
        self.tf_msg = conversions.tf_msg(self.state_msg)
        self.marker_pub = self.create_publisher(Marker, 'aircraft/marker', LATCHED)
        self.marker_pub.publish(conversions.aircraft_marker(
            self.session.sim.params, s.child_frame_id, s.aircraft_marker_scale))
        self.status_pub = self.create_publisher(FdmStatus, 'fdm/status', LATCHED)
        self.clock_pub = (self.create_publisher(Clock, '/clock', STREAM_DEPTH)
                          if s.publish_clock else None)
        self.flightgear = None
        if s.flightgear_enabled:
            self.flightgear = FlightGearSender(FlightGearSettings(
                s.flightgear_host, s.flightgear_port, s.flightgear_rate_hz, allow_remote=True))
            where = 'loopback' if self.flightgear.loopback else 'NOT loopback, as set'
            self.get_logger().info(f'FlightGear native FDM to {s.flightgear_host}:'
                                   f'{s.flightgear_port} ({where}) at {s.flightgear_rate_hz:g} Hz')
        self.create_subscription(ControlSurfaces, 'controls', self.controls_callback, 10)
        if s.lockstep_acks:
            self.create_subscription(LockstepAck, 'lockstep/ack', self.ack_callback, 100)
        if s.pacing == 'realtime':
            self.timer = self.create_timer(1.0 / s.rate_hz, self.realtime_callback)
        else:
            self.timer = self.create_timer(min(s.lockstep_timeout / 4, REOFFER_PERIOD),
                                           self.lockstep_watchdog_callback)
        engine = ('' if s.backend == 'mi_fdm' else
                  f' on JSBSim ({s.jsbsim_aircraft or "the exported Drift"})')
        air = air_settings(s)
        world = ('still air' if air.calm else f'wind ENU {list(s.wind)} m/s, turbulence '
                 f'{s.turbulence} (air seed {s.air_seed})')
        model = (f'nominal parameters {params_hash(DRIFT)[:16]}' if s.mismatch_seed < 0 else
                 f'parameters perturbed by seed {s.mismatch_seed}: '
                 f'{params_hash(self.session.sim.params)[:16]} (nominal '
                 f'{params_hash(DRIFT)[:16]})')
        self.get_logger().info(
            f'Drift FDM{engine} at {s.rate_hz:g} Hz, pacing {s.pacing}, level trim '
            f'{s.initial_airspeed:g} m/s at {s.initial_altitude:g} m; {world}; {model}')
        self.publish_state()
        if resumed:
            text = (f'resumed from checkpoint {self.checkpoint_path} at step '
                    f'{self.session.step_index} (t = {self.session.sim.time:.2f} s)')
            self.publish_status(self.status, text)
            self.get_logger().info(text)
            if self.session.reached_max_steps:
                self.stop(FdmStatus.RUNNING, f'reached max_steps {s.max_steps}')
        else:
            self.publish_status(FdmStatus.RUNNING, 'running')

    @property
    def status(self) -> int:
        """FdmStatus RUNNING, or FAILSAFE while the failsafe flies."""
        return (FdmStatus.RUNNING if self.session.phase is FailsafePhase.COMMANDED
                else FdmStatus.FAILSAFE)

    # --- checkpoints ---

    def resume_or_start(self) -> bool:
        """Continue the flight of the checkpoint when asked to (True), else start a new one and
        write its first checkpoint; raises FdmError (one line) for a checkpoint it must not use
        or overwrite."""
        path = self.checkpoint_path
        if path is None:
            return False
        exists = path.exists() or pending_path(path).exists()
        if exists and not self.settings.resume:
            raise FdmError(f'checkpoint {path} exists: set resume:=true to continue its flight, '
                           'or remove it (or name another file) for a new one')
        if not exists:
            if self.settings.resume:
                self.get_logger().info(f'no checkpoint {path} yet: starting a new flight')
            try:
                self.write_checkpoint(overwrite=False)
            except OSError as error:
                raise FdmError(f'checkpoint {path} cannot be written: {error}') from None
            return False
        self.session.restore(load_checkpoint(path, self.identity))
        return True

    def write_checkpoint(self, overwrite: bool = True) -> None:
        save_checkpoint(self.checkpoint_path, self.session.checkpoint(self.identity),
                        overwrite=overwrite)

    # --- callbacks ---

    def controls_callback(self, msg: ControlSurfaces) -> None:
        self.health.count_received('controls')
        try:
            command = codec.controls_from_msg(msg)
        except InvalidMessageError as error:
            self.session.receive_invalid()
            self.health.drop(f'controls.{error.field}', str(error))
            return
        outcome = self.session.receive(command, msg.step, codec.nanoseconds(msg.header.stamp))
        if outcome.clamped is not None:
            self.warn('clamped', f'command out of range, clamped: {outcome.clamped.tolist()}')
        if outcome.drop is not None:
            drop = outcome.drop
            self.health.drop(f'controls.{drop.field}', drop.reason, warn=drop.warn)
        elif outcome.answered:
            self.advance()

    def ack_callback(self, msg: LockstepAck) -> None:
        self.health.count_received('lockstep/ack')
        outcome = self.session.receive_ack(msg.node, msg.step)
        if outcome.drop is not None:
            self.health.drop(f'lockstep/ack.{outcome.drop.field}', outcome.drop.reason)
        elif outcome.answered:
            self.advance()

    def subscribers_ready(self) -> bool:
        """Lockstep: enough subscriptions (the nodes, a bag recorder) see the first state before
        it moves: those of aircraft/state and aircraft/decision_state together."""
        s = self.settings
        return (self.state_pub.get_subscription_count()
                + self.decision_pub.get_subscription_count() >= s.wait_for_subscribers
                and all(pub.get_subscription_count() >= s.wait_for_recorders
                        for pub in (self.odom_pub, self.tf_pub, self.clock_pub)
                        if pub is not None))

    def realtime_callback(self) -> None:
        self.advance()

    def lockstep_watchdog_callback(self) -> None:
        watch = self.session.watchdog()
        if watch.action is Watch.REOFFER:
            self.publish_state()  # the first state is not answered yet: re-offer it
        elif watch.action is Watch.STEP:
            self.warn('timeout', f'step {watch.step}: no answer from {", ".join(watch.missing)} '
                                 f'within {self.settings.lockstep_timeout:g} s: stepping on the '
                                 'last command')
            self.advance()

    # --- flight ---

    def report_phase(self, change: PhaseChange) -> None:
        """Log and publish a failsafe phase change (module docstring)."""
        if change.phase is FailsafePhase.COMMANDED:
            self.get_logger().info(f'step {change.step}: commands resumed')
            self.publish_status(FdmStatus.RUNNING, 'commands resumed')
            return
        text = (f'step {change.step}: no command for {change.silence:.2f} s: ' + (
            'holding the last command' if change.phase is FailsafePhase.HOLD
            else f'safe trim, wings level at {self.settings.initial_airspeed:g} m/s'))
        self.get_logger().warning(text)
        self.publish_status(FdmStatus.FAILSAFE, f'failsafe {change.phase.value}: {text}')

    def advance(self) -> None:
        try:
            if not self.session.step(self.report_phase):
                return
        except GroundContactError as error:
            self.stop(FdmStatus.GROUND_CONTACT, str(error))
            return
        except FdmError as error:
            self.stop(FdmStatus.DIVERGED, str(error))
            return
        if self.checkpoint_path is not None and \
                self.session.step_index % self.settings.checkpoint_period == 0:
            try:
                self.write_checkpoint()
            except (OSError, MiError) as error:
                self.warn('checkpoint', f'checkpoint not written: {error}')
        self.publish_state()
        if self.session.reached_max_steps:
            self.stop(FdmStatus.RUNNING, f'reached max_steps {self.settings.max_steps}')

    def stop(self, status: int, message: str) -> None:
        self.session.stop()
        self.timer.cancel()
        self.publish_status(status, message)
        log = self.get_logger().info if status == FdmStatus.RUNNING else self.get_logger().error
        log(f'integration stopped at step {self.session.step_index}: {message}')

    def publish_state(self) -> None:
        sim = self.session.sim
        k = sim.step_index
        stamp_ns = self.session.stamp_ns
        state = sim.state
        msg = codec.aircraft_state_msg(
            state, sim.observe(), sim.controls, k, stamp_ns,
            self.settings.frame_id, self.settings.child_frame_id, out=self.state_msg)
        if self.clock_pub is not None and k % self.settings.clock_period == 0:
            self.clock_pub.publish(conversions.clock_msg(stamp_ns))
            self.health.count_published('/clock')
        self.state_pub.publish(msg)
        self.health.count_published('aircraft/state')
        if k % self.session.settings.ack_period == 0:  # a decision state (module docstring)
            self.decision_pub.publish(msg)
            self.health.count_published('aircraft/decision_state')
        if self.odom_pub.get_subscription_count():
            self.odom_pub.publish(conversions.odometry_msg(msg, state[3:6], out=self.odom_msg))
            self.health.count_published('aircraft/odom')
        if self.tf_pub.get_subscription_count():
            self.tf_pub.publish(conversions.tf_msg(msg, out=self.tf_msg))
            self.health.count_published('/tf')
        if self.flightgear is not None:
            try:
                self.flightgear.update(stamp_ns * 1e-9, state, sim.controls,
                                       air=sim.air_row())
            except FlightGearError as error:
                self.warn('flightgear', str(error))
        self.session.state_published(self.subscribers_ready)

    def publish_status(self, status: int, message: str) -> None:
        session = self.session
        msg = FdmStatus(status=status, message=message, step=session.step_index,
                        commands_received=session.commands_received,
                        commands_rejected=session.commands_rejected,
                        commands_clamped=session.commands_clamped,
                        lockstep_timeouts=session.lockstep_timeouts)
        msg.header.stamp = codec.time_msg(session.stamp_ns)
        self.status_pub.publish(msg)
        self.health.count_published('fdm/status')
        self.health.publish()

    def warn(self, key: str, text: str) -> None:
        """Log a warning (rate-limited per key) and publish it in the current status."""
        if self.health.warn(key, text):
            self.publish_status(self.status, text)


def main(args: list[str] | None = None) -> int:
    return run_node(FdmNode, args)


if __name__ == '__main__':
    sys.exit(main())
