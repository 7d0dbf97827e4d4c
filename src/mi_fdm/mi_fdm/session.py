"""The FDM node's flight session without ROS: the simulator and the policy around it.

`FlightSession` holds what `mi_fdm.fdm_node` used to keep in node attributes: the Simulator
started in level trim, the last accepted command and its clamping to the actuator limits, the
realtime stamp check and the lockstep step/ack bookkeeping, the failsafe phases
(mi_fdm.failsafe), the counters of FdmStatus (mi_fdm.checkpoint.COUNTERS), and checkpoint /
restore (mi_fdm.checkpoint.FdmCheckpoint). The node converts messages, makes one session call
and turns its result into publications, health drops and log lines (as ros2/examples' nodes
wrap a plain object).

Inputs the session refuses come back as a `Drop` naming the message field (`step`,
`header.stamp`, `node`), the reason and whether it is worth a warning; the node prefixes its
topic (`controls.step`, ...). Step numbers are Simulator step indices, stamps integer
nanoseconds of sim time (step k is stamped k * dt_ns). Wall time (the lockstep timeout) comes
from the injected `wall_clock` [s, monotonic].

Pacing `realtime`: a command stamped before the last accepted one is dropped; the node steps on
its timer. Pacing `lockstep`: a command must answer the current step; step k+1 is due once it
and, when k is a multiple of `ack_period` (the sensor's and planner's decision period in steps),
a LockstepAck of step k from every node of `lockstep_acks` are in (`Outcome.answered`), and
once the first state has been offered with every expected subscriber listening.

Failsafe: once a command was accepted, `command_timeout` sim seconds without another switch to
holding the last command for `failsafe_hold` s, then to the wings-level safe trim of the start
trim; a command accepted again returns to COMMANDED. `step` reports a phase change through its
callback before it integrates.
"""

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_common.frames import euler_to_quat
from mi_fdm.checkpoint import COUNTERS, FdmCheckpoint
from mi_fdm.errors import FdmError
from mi_fdm.failsafe import FailsafePhase, FailsafeSettings, failsafe_phase, safe_trim_controls
from mi_fdm.simulator import Simulator, body_to_ned
from mi_fdm.trim import trim

PACINGS = ('realtime', 'lockstep')
# [s] wall: lockstep re-offers the first state this often until every node has answered it (a
# state published before a subscriber's side of the DDS match is complete is lost to it)
REOFFER_PERIOD = 0.1
# [s] wall: the first state counts as offered to every subscriber once all of them have been
# matched for this long (re-offered in between): the FDM sees a subscriber before the
# subscriber's side of the match is complete, and under load that took longer than one
# REOFFER_PERIOD (a recorder missed state 0's /clock in 2 of ~8 two-runs-at-once tests)
MATCH_SETTLE = 0.5


@dataclass(frozen=True)
class SessionSettings:
    """What shapes a flight session (the FdmNodeSettings fields of the same names)."""

    rate_hz: float = 100.0               # [Hz] integration rate (dt = 1 / rate_hz)
    pacing: str = 'realtime'             # 'realtime' or 'lockstep'
    lockstep_timeout: float = 0.5        # [s] wall time to wait for the answers of a step
    lockstep_acks: tuple[str, ...] = ()  # lockstep: nodes whose LockstepAck a step waits for
    ack_period: int = 1                  # [steps] lockstep: the acks on every N-th step only
    initial_airspeed: float = 22.0       # [m/s] start in level trim at this airspeed
    initial_altitude: float = 100.0      # [m] above the ground
    initial_north: float = 0.0           # [m] start position, world NED x
    initial_east: float = 0.0            # [m] start position, world NED y
    initial_heading: float = 0.0         # [rad] clockwise from north
    max_steps: int = 0                   # stop integrating after this many steps (0 = never)
    command_timeout: float = 0.5         # [s] sim without a command before the failsafe
    failsafe_hold: float = 1.0           # [s] sim the failsafe holds the last command

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise FdmError(f'rate_hz must be positive, got {self.rate_hz}')
        if self.pacing not in PACINGS:
            raise FdmError(f'pacing must be one of {PACINGS}, got {self.pacing!r}')
        if not self.lockstep_timeout > 0:
            raise FdmError(f'lockstep_timeout must be positive, got {self.lockstep_timeout}')
        if self.max_steps < 0:
            raise FdmError(f'max_steps must be >= 0, got {self.max_steps}')
        if self.ack_period < 1:
            raise FdmError(f'ack_period must be >= 1 step, got {self.ack_period}')


@dataclass(frozen=True)
class Drop:
    """An input the session refused: the message `field`, why, and whether to warn (False for
    drops of normal operation, e.g. a late lockstep answer after a timeout)."""

    field: str
    reason: str
    warn: bool = True


@dataclass(frozen=True)
class Outcome:
    """What a received command or ack led to: `clamped` the command as received when it was
    out of the actuator limits (it was clamped and counted), `drop` when it was refused, and
    `answered` when, in lockstep, every answer of the step is in and the node is to step now."""

    clamped: np.ndarray | None = None
    drop: Drop | None = None
    answered: bool = False


NOTHING = Outcome()


class Watch(enum.Enum):
    """The lockstep watchdog's verdict."""

    WAIT = 'wait'        # within lockstep_timeout of the last publication (or stopped)
    REOFFER = 'reoffer'  # the first state is not answered yet: publish it again (every
    #                      REOFFER_PERIOD)
    STEP = 'step'        # timed out: step on the last command (counted in lockstep_timeouts)


@dataclass(frozen=True)
class WatchdogOutcome:
    """`action`, and for Watch.STEP the `step` that timed out and who did not answer in time
    ('controls' first if the command was missing, then the nodes of lockstep_acks)."""

    action: Watch
    step: int = 0
    missing: tuple[str, ...] = ()


@dataclass(frozen=True)
class PhaseChange:
    """The failsafe phase changed to `phase` at `step`, after `silence` [s sim] without an
    accepted command."""

    step: int
    phase: FailsafePhase
    silence: float


WAITING = WatchdogOutcome(Watch.WAIT)


class FlightSession:
    """One flight of the Drift FDM node, without ROS (module docstring).

    `make_simulator(dt=...)` builds the Simulator at the session's step dt [s] (e.g.
    `functools.partial(Simulator, air=...)` for a flight in wind); `wall_clock` [s] times the
    lockstep watchdog. The simulator starts in level trim at `initial_airspeed` and
    `initial_altitude`, wings level, at the initial position and heading (in wind: that trim
relative to the air mass, its ground velocity the trim's plus the wind); the start trim's
    controls are the command until one is accepted.
    """

    def __init__(self, settings: SessionSettings = SessionSettings(),
                 make_simulator: Callable[..., Simulator] = Simulator,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        s = self.settings = settings
        self._wall_clock = wall_clock
        self.dt_ns = round(1e9 / s.rate_hz)  # [ns] one step; step k is stamped k * dt_ns
        self.sim = make_simulator(dt=self.dt_ns * 1e-9)
        start = trim(s.initial_airspeed, altitude=s.initial_altitude)
        state = start.state.copy()
        state[0:3] = [s.initial_north, s.initial_east, -s.initial_altitude]
        state[6:10] = euler_to_quat(start.phi, start.theta, s.initial_heading)
        if self.sim.air is not None:  # the trim relative to the air mass: ground = air + wind
            state[3:6] += body_to_ned(state).T @ np.array(self.sim.air.settings.wind_ned)
        self.sim.reset(state, start.controls)
        self.trim = start
        self.failsafe = FailsafeSettings(command_timeout=s.command_timeout, hold=s.failsafe_hold)
        self.lockstep = s.pacing == 'lockstep'
        p = self.sim.params
        self._limits = np.array([p.elevator_limit, p.aileron_limit, p.rudder_limit])
        self._awaited = frozenset(s.lockstep_acks)
        self.absent: set[str] = set()  # awaited nodes whose last awaited ack timed out
        self.phase = FailsafePhase.COMMANDED
        self.command = start.controls.copy()  # the last accepted command (4,)
        self.any_command = False     # a command was accepted (the failsafe is armed)
        self.last_command_step = 0   # step at which the latest command was accepted
        self.last_command_ns = -1    # realtime: stamp of the latest accepted command
        self.commanded_step = -1     # lockstep: step the latest accepted command answers
        self.acks: dict[int, set[str]] = {}  # lockstep: step -> nodes that answered it
        self.commands_received = 0
        self.commands_rejected = 0
        self.commands_clamped = 0
        self.lockstep_timeouts = 0
        self.running = True
        self.first_step = 0          # 0, or the step of the checkpoint resumed
        self.offered_to_all = False  # lockstep: the first state went out to every subscriber
        self.offered_to_all_wall = 0.0  # [s] wall: when it first did
        self._ready_since: float | None = None  # [s] wall: every subscriber matched since
        self.last_publish_wall = wall_clock()

    # --- the flight ---

    @property
    def step_index(self) -> int:
        return self.sim.step_index

    @property
    def stamp_ns(self) -> int:
        """[ns] sim time of the current state."""
        return self.sim.step_index * self.dt_ns

    @property
    def reached_max_steps(self) -> bool:
        return bool(self.settings.max_steps) and self.sim.step_index >= self.settings.max_steps

    def counters(self) -> dict[str, int]:
        """The FdmStatus counters (COUNTERS) by name."""
        return {name: getattr(self, name) for name in COUNTERS}

    def stop(self) -> None:
        """No more steps (the node stopped the flight)."""
        self.running = False

    def failsafe_transition(self) -> PhaseChange | None:
        """Update the failsafe phase for the current step; the change, if any."""
        if not self.any_command:
            return None
        silence = (self.sim.step_index - self.last_command_step) * self.dt_ns * 1e-9
        phase = failsafe_phase(self.failsafe, silence)
        if phase is self.phase:
            return None
        self.phase = phase
        return PhaseChange(self.sim.step_index, phase, silence)

    def applied_command(self) -> np.ndarray:
        """What the current step flies: the command, or the safe trim's controls (the phase of
        the last failsafe_transition)."""
        if self.any_command and self.phase is FailsafePhase.SAFE_TRIM:
            o = self.sim.observe()
            return safe_trim_controls(self.failsafe, self.trim.controls, self.trim.theta,
                                      o.phi, o.theta, o.p, o.q)
        return self.command

    def step(self, on_transition: Callable[[PhaseChange], None] | None = None) -> bool:
        """Integrate one step (False, nothing done, once stopped). A failsafe phase change
        goes to `on_transition` before the integration. Raises the Simulator's FdmError
        (GroundContactError, DivergedError), after which the session is stopped; stops by
        itself at max_steps."""
        if not self.running:
            return False
        change = self.failsafe_transition()
        if change is not None and on_transition is not None:
            on_transition(change)
        try:
            self.sim.step(self.applied_command())
        except FdmError:
            self.running = False
            raise
        if self.reached_max_steps:
            self.running = False
        return True

    def state_published(self, subscribers_ready: Callable[[], bool]) -> None:
        """The current state went out; `subscribers_ready()` tells, for the first state,
        whether every expected subscriber is matched (asked only until it went out to all)."""
        self.last_publish_wall = self._wall_clock()
        if self.sim.step_index == self.first_step and not self.offered_to_all:
            # offered to all once they were all matched for MATCH_SETTLE: a state sent before
            # a subscriber's side of the match is complete is lost to it (a recorder's bag
            # would start at step 1)
            if not subscribers_ready():
                self._ready_since = None
            elif self._ready_since is None:
                self._ready_since = self.last_publish_wall
            self.offered_to_all = (self._ready_since is not None
                                   and self.last_publish_wall - self._ready_since >= MATCH_SETTLE)
            self.offered_to_all_wall = self.last_publish_wall

    # --- input ---

    def clamp(self, command: np.ndarray) -> np.ndarray:
        """The command (4,) within the deflection limits [rad] and throttle 0..1."""
        return np.concatenate([np.clip(command[:3], -self._limits, self._limits),
                               [min(max(command[3], 0.0), 1.0)]])

    def receive_invalid(self) -> None:
        """Count a command message that failed validation (received and rejected)."""
        self.commands_received += 1
        self.commands_rejected += 1

    def receive(self, command: np.ndarray, step: int, stamp_ns: int) -> Outcome:
        """A command (4,) [elevator aileron rudder throttle] answering state `step` (lockstep)
        stamped `stamp_ns` (realtime); clamped to the limits, then accepted or dropped."""
        self.commands_received += 1
        clamped = self.clamp(command)
        out_of_range = None
        if not np.array_equal(clamped, command):
            self.commands_clamped += 1
            out_of_range = command
        k = self.sim.step_index
        if self.lockstep:
            if step != k:
                return Outcome(out_of_range, Drop(
                    'step', f'answers step {step}, the state is step {k}', warn=False))
            self._accept(clamped)
            self.commanded_step = step
            return Outcome(out_of_range, answered=self._answered())
        if stamp_ns < self.last_command_ns:
            return Outcome(out_of_range, Drop(
                'header.stamp',
                f'stamp {stamp_ns} ns before the last command\'s {self.last_command_ns} ns'))
        self.last_command_ns = stamp_ns
        self._accept(clamped)
        return NOTHING if out_of_range is None else Outcome(out_of_range)

    def receive_ack(self, node: str, step: int) -> Outcome:
        """A LockstepAck of `node` for state `step`."""
        if node not in self.settings.lockstep_acks:
            return Outcome(drop=Drop('node', f'{node!r} is not awaited'))
        k = self.sim.step_index
        if step > k:
            return Outcome(drop=Drop('step', f'step {step} is not published yet '
                                             f'(state is step {k})'))
        self.absent.discard(node)  # it answers again (a late ack too)
        if step == k:
            self.acks.setdefault(step, set()).add(node)
        return Outcome(answered=True) if self._answered() else NOTHING

    def watchdog(self) -> WatchdogOutcome:
        """Lockstep: what to do when the answers of a step are late (Watch)."""
        if not self.running:
            return WAITING
        now = self._wall_clock()
        timeout = self.settings.lockstep_timeout
        first = self.sim.step_index == self.first_step
        waited = now - (self.offered_to_all_wall if first else self.last_publish_wall)
        if first and (not self.any_command or not self.offered_to_all or waited < timeout):
            # the first state: re-offered until every node answered it, for lockstep_timeout
            # after it reached every subscriber (and never stepped on before a first command)
            if now - self.last_publish_wall < min(REOFFER_PERIOD, timeout):
                return WAITING
            return WatchdogOutcome(Watch.REOFFER)
        if waited < timeout:
            return WAITING
        self.lockstep_timeouts += 1
        k = self.sim.step_index
        missing = sorted(self.awaited(k) - self.acks.pop(k, set()))
        self.absent.update(missing)
        if self.commanded_step != k:
            missing.insert(0, 'controls')
        return WatchdogOutcome(Watch.STEP, k, tuple(missing))

    def awaited(self, step: int) -> frozenset[str]:
        """The nodes whose ack state `step` waits for: lockstep_acks on every ack_period-th
        step; on the others those whose last awaited ack timed out, until they answer again
        (a node away, e.g. restarting, holds the sim on every step as before the decision
        period, not on every ack_period-th only)."""
        if step % self.settings.ack_period == 0:
            return self._awaited
        return frozenset(self.absent)

    def _accept(self, command: np.ndarray) -> None:
        self.command = command
        self.any_command = True
        self.last_command_step = self.sim.step_index

    def _answered(self) -> bool:
        """Lockstep: the command and every awaited ack of this step are in (acks forgotten)."""
        k = self.sim.step_index
        if k == self.first_step and not self.offered_to_all:
            return False
        if self.commanded_step == k and self.awaited(k) <= self.acks.get(k, set()):
            self.acks.pop(k, None)
            return True
        return False

    # --- checkpoints ---

    def checkpoint(self, identity: dict) -> FdmCheckpoint:
        """The session as it is about to publish the current state, for a flight of
        `identity` (mi_fdm.checkpoint)."""
        sim = self.sim
        return FdmCheckpoint(
            identity=identity, step=sim.step_index, state=sim.state, controls=sim.controls,
            clamped_count=sim.clamped_count, command=self.command,
            any_command=self.any_command, last_command_step=self.last_command_step,
            last_command_ns=self.last_command_ns, commanded_step=self.commanded_step,
            phase=self.phase.value, counters=self.counters())

    def restore(self, checkpoint: FdmCheckpoint) -> None:
        """Continue the flight of a checkpoint: the simulator bit for bit, the command
        bookkeeping, failsafe phase and counters; its step becomes the first step (offered
        again before the flight moves on, as state 0 of a new flight)."""
        c = checkpoint
        self.sim.restore(c.state, c.controls, c.step, c.clamped_count)
        self.command = c.command.copy()
        self.any_command = c.any_command
        self.last_command_step = c.last_command_step
        self.last_command_ns = c.last_command_ns
        self.commanded_step = c.commanded_step
        self.phase = FailsafePhase(c.phase)
        for name in COUNTERS:
            if name in c.counters:
                setattr(self, name, c.counters[name])
        self.first_step = c.step
        self.offered_to_all, self._ready_since = False, None
        self.acks.clear()
        self.running = not self.reached_max_steps
