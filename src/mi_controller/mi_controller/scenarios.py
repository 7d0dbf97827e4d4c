"""Reference trajectories from Drift trims, and closed-loop flights of the tracker on the FDM.

References come from trim kinematics: in a trim the body velocity, attitude (except heading) and
body rates are constant and the heading turns at the trim's turn rate, so the path is a line,
circle or helix. A trim-to-trim transition blends the two trims' states and controls with a
smoothstep over `ramp` seconds (a kinematically consistent stand-in for a library maneuver):
Euler rates are the time derivatives of the blended angles and the body rates follow through the
eq. 2 matrix; positions integrate the inertial velocity. World NED, start at `position`.
"""

from dataclasses import dataclass

import numpy as np

from mi_common.flight_state import FlightState
from mi_common.frames import euler_to_quat
from mi_controller.controller import (
    DEFAULT_SETTINGS,
    GRAVITY,
    ControllerSettings,
    PrimitiveTracker,
    euler_rate_matrix,
)
from mi_controller.errors import ControllerError
from mi_controller.reference import Reference
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.simulator import Observation, Simulator, body_to_ned
from mi_fdm.trim import Trim, trim

START_POSITION = (0.0, 0.0, -100.0)  # [m] NED: the field origin at 100 m altitude


def flight_state(observation: Observation) -> FlightState:
    """The controller's input from an FDM observation."""
    return FlightState(position=observation.position_ned, velocity=observation.velocity_ned,
                       state=observation.eq1_state)


def trim_transition_reference(first: Trim, second: Trim, switch_time: float, ramp: float,
                              duration: float, period: float = 0.02,
                              position: tuple[float, float, float] = START_POSITION,
                              heading: float = 0.0) -> Reference:
    """Reference flying `first` until `switch_time` [s], blending into `second` over `ramp` [s].

    `duration` [s] and `period` [s] set the samples; `first is second` gives a pure trim.
    Returns the reference and starts at `position` (NED [m]) with heading `heading` [rad].
    """
    if duration <= 0 or period <= 0 or ramp < 0:
        raise ControllerError('duration and period must be > 0 and ramp >= 0')
    t = np.arange(0.0, duration + period / 2, period)
    s = np.clip((t - switch_time) / ramp, 0.0, 1.0) if ramp > 0 else (t >= switch_time) * 1.0
    w = s * s * (3 - 2 * s)
    w_dot = np.gradient(w, t)

    def blend(a: float, b: float) -> np.ndarray:
        return (1 - w) * a + w * b

    speed = blend(first.airspeed, second.airspeed)
    alpha, beta = blend(first.alpha, second.alpha), blend(first.beta, second.beta)
    phi, theta = blend(first.phi, second.phi), blend(first.theta, second.theta)
    turn_rate = blend(first.turn_rate, second.turn_rate)
    psi = heading + np.concatenate([[0.0], np.cumsum(0.5 * (turn_rate[1:] + turn_rate[:-1])
                                                     * np.diff(t))])
    phi_dot, theta_dot = w_dot * (second.phi - first.phi), w_dot * (second.theta - first.theta)
    body = np.column_stack([speed * np.cos(alpha) * np.cos(beta), speed * np.sin(beta),
                            speed * np.sin(alpha) * np.cos(beta)])
    velocity = np.empty_like(body)
    rates = np.empty_like(body)
    x = np.zeros(13)
    for k in range(len(t)):
        x[6:10] = euler_to_quat(phi[k], theta[k], psi[k])
        velocity[k] = body_to_ned(x) @ body[k]
        rates[k] = (euler_rate_matrix(phi[k], theta[k])[:3, :3]
                    @ [phi_dot[k], theta_dot[k], turn_rate[k]])
    steps = 0.5 * (velocity[1:] + velocity[:-1]) * np.diff(t)[:, None]
    path = np.asarray(position, float) + np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    state = np.column_stack([alpha, beta, phi, theta, psi, body[:, 0], rates])
    controls = (1 - w)[:, None] * first.controls + w[:, None] * second.controls
    return Reference(time=t, position=path, state=state, controls=controls)


def reference_start(reference: Reference) -> np.ndarray:
    """13-state that sits exactly on the reference at its first sample (still air)."""
    point = reference.sample(reference.time[0])
    alpha, beta, phi, theta, psi, _, p, q, r = point.state
    speed = point.speed
    x = np.zeros(13)
    x[0:3] = point.position
    x[3:6] = speed * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta),
                               np.sin(alpha) * np.cos(beta)])
    x[6:10] = euler_to_quat(phi, theta, psi)
    x[10:13] = p, q, r
    return x


@dataclass(frozen=True)
class ClosedLoopRun:
    """Histories of a closed-loop flight, one row per controller step (time 0 .. end).

    `states` (K, 13) FDM states; `eq1` (K, 9) eq. 1 states; `position` (K, 3) NED [m];
    `reference_position` (K, 3); `reference_state` (K, 9); `controls` (K, 4) commanded;
    `position_error` (K,) norm [m]; `cross_track` (K,) [m]; `blend` (K,); `state_error` (K, 9).
    """

    time: np.ndarray
    states: np.ndarray
    eq1: np.ndarray
    position: np.ndarray
    reference_position: np.ndarray
    reference_state: np.ndarray
    controls: np.ndarray
    position_error: np.ndarray
    cross_track: np.ndarray
    blend: np.ndarray
    state_error: np.ndarray


def fly_closed_loop(reference: Reference, state: np.ndarray, controls: np.ndarray,
                    duration: float, settings: ControllerSettings = DEFAULT_SETTINGS,
                    params: DriftParams = DRIFT) -> ClosedLoopRun:
    """Fly the FDM from (state (13,), actual controls (4,)) under the tracker for `duration` [s].

    Plan time equals simulation time; the FDM steps at `settings.sample_period`. FDM errors
    (divergence, ground contact) propagate.
    """
    simulator = Simulator(params=params, dt=settings.sample_period)
    simulator.reset(state, controls)
    tracker = PrimitiveTracker(settings)
    steps = int(round(duration / settings.sample_period))
    rows: dict[str, list] = {name: [] for name in ClosedLoopRun.__dataclass_fields__}
    for _ in range(steps + 1):
        t = simulator.time
        observation = simulator.observe()
        aircraft = flight_state(observation)
        command, tracking = tracker.command(t, aircraft, reference)
        point = reference.sample(t)
        for name, value in (
                ('time', t), ('states', simulator.state), ('eq1', aircraft.state),
                ('position', aircraft.position), ('reference_position', point.position),
                ('reference_state', point.state), ('controls', command),
                ('position_error', tracking.position_error_norm),
                ('cross_track', tracking.cross_track_error), ('blend', tracking.blend),
                ('state_error', tracking.state_error)):
            rows[name].append(value)
        if len(rows['time']) > steps:
            break
        simulator.step(command)
    return ClosedLoopRun(**{name: np.array(values) for name, values in rows.items()})


@dataclass(frozen=True)
class Scenario:
    """A closed-loop test flight: reference, initial FDM state (13,) and actual controls (4,)."""

    name: str
    reference: Reference
    state: np.ndarray
    controls: np.ndarray
    duration: float  # [s]


SCENARIOS = ('line', 'turn', 'transition')
TURN_BANK = 0.5236  # [rad] 30 deg right bank of the turn trim


def build_scenario(name: str, duration: float = 40.0, airspeed: float = 22.0,
                   params: DriftParams = DRIFT) -> Scenario:
    """The named closed-loop flight at `airspeed` [m/s] (trims from mi_fdm.trim).

    line: level trim, starting 20 m right of and 10 m below the path; turn: the 30 deg right
    turn trim, starting 15 m outside (left) of and 5 m below the circle; transition: level trim,
    then a 2 s blend at t = 5 s into the 30 deg right turn, starting on the path.
    """
    level = trim(airspeed, params=params)
    turn = trim(airspeed, turn_rate=GRAVITY * np.tan(TURN_BANK) / airspeed, params=params)
    if name == 'line':
        first, second, switch, ramp, offset = level, level, 0.0, 0.0, (0.0, 20.0, 10.0)
    elif name == 'turn':
        first, second, switch, ramp, offset = turn, turn, 0.0, 0.0, (0.0, -15.0, 5.0)
    elif name == 'transition':
        first, second, switch, ramp, offset = level, turn, 5.0, 2.0, (0.0, 0.0, 0.0)
    else:
        raise ControllerError(f'unknown scenario {name!r}; choose one of {", ".join(SCENARIOS)}')
    reference = trim_transition_reference(first, second, switch, ramp, duration)
    state = reference_start(reference)
    state[:3] += offset
    return Scenario(name=name, reference=reference, state=state, controls=first.controls.copy(),
                    duration=duration)


def level_hold_reference(position: np.ndarray, heading: float, airspeed: float = 22.0,
                         params: DriftParams = DRIFT) -> Reference:
    """Level trim at `airspeed` [m/s] straight along `heading` [rad] from `position` (NED [m]).

    Two seconds of samples; past them the reference continues along its end velocity, so it
    holds the line for ever (what the controller flies before the first plan arrives).
    """
    level = trim(airspeed, params=params)
    return trim_transition_reference(level, level, 0.0, 0.0, 2.0, position=tuple(position),
                                     heading=heading)
