"""Fixed-step RK4 simulator of the Drift with actuator deflection and rate limits.

Each step: the command is checked (non-finite -> `InvalidCommandError`), clamped to the deflection
and throttle limits, the actual surface positions move towards it at most rate_limit * dt, and
the rigid body is integrated one RK4 step with the actual positions held (zero-order hold). A
non-finite result or ground contact raises and leaves state and controls at their last good
values. The whole step is one numba call; `fly` runs a whole open-loop sequence inside numba.

Wind: with an `mi_fdm.air.Air` stream that is not calm, step k flies in its row k (steady wind,
gust velocity and rates, held over the step; `mi_fdm.model` `*_air` kernels) and observations
report the air-relative alpha, beta, airspeed and u beside the ground velocity. Without one, or
with a calm one, the still-air kernels run: the results are those of the model before wind was
added, bit for bit.
"""

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numba import njit

from mi_common.frames import quat_to_euler
from mi_fdm.air import ROW, Air
from mi_fdm.errors import DivergedError, GroundContactError, InvalidCommandError
from mi_fdm.model import (
    DA_LIM,
    DE_LIM,
    DR_LIM,
    DT_MAX,
    DT_MIN,
    GROUND,
    STILL_AIR,
    SURF_RATE,
    THR_RATE,
    air_data,
    air_data_of,
    params_array,
    relative_motion,
    rk4_step,
    rk4_step_air,
)
from mi_fdm.params import DRIFT, DriftParams


class StepStatus(IntEnum):
    """Outcome of one integration step."""

    OK = 0
    INVALID_COMMAND = 1
    DIVERGED = 2
    GROUND_CONTACT = 3


@njit(cache=True)
def _clip(value: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, value))


@njit(cache=True)
def _step(x: np.ndarray, actual: np.ndarray, command: np.ndarray, P: np.ndarray, dt: float,
          x_out: np.ndarray, actual_out: np.ndarray) -> tuple[int, bool]:
    """Actuators then RK4 from (x, actual) into (x_out, actual_out); returns (status, clamped)."""
    return _step_in(x, actual, command, P, STILL_AIR, False, dt, x_out, actual_out)


@njit(cache=True)
def _step_air(x: np.ndarray, actual: np.ndarray, command: np.ndarray, P: np.ndarray,
              air: np.ndarray, dt: float, x_out: np.ndarray,
              actual_out: np.ndarray) -> tuple[int, bool]:
    """`_step` in the air row `air` (9,)."""
    return _step_in(x, actual, command, P, air, True, dt, x_out, actual_out)


@njit(cache=True)
def _step_in(x: np.ndarray, actual: np.ndarray, command: np.ndarray, P: np.ndarray,
             air: np.ndarray, in_air: bool, dt: float, x_out: np.ndarray,
             actual_out: np.ndarray) -> tuple[int, bool]:
    for i in range(4):
        if not math.isfinite(command[i]):
            return 1, False
    lo = (-P[DE_LIM], -P[DA_LIM], -P[DR_LIM], P[DT_MIN])
    hi = (P[DE_LIM], P[DA_LIM], P[DR_LIM], P[DT_MAX])
    clamped = False
    for i in range(4):
        target = _clip(command[i], lo[i], hi[i])
        clamped = clamped or target != command[i]
        rate = P[THR_RATE] if i == 3 else P[SURF_RATE]
        actual_out[i] = actual[i] + _clip(target - actual[i], -rate * dt, rate * dt)
    if in_air:
        rk4_step_air(x, actual_out, P, air, dt, x_out)
    else:
        rk4_step(x, actual_out, P, dt, x_out)
    for i in range(13):
        if not math.isfinite(x_out[i]):
            return 2, clamped
    if -x_out[2] <= P[GROUND]:
        return 3, clamped
    return 0, clamped


@njit(cache=True)
def _fly(x0: np.ndarray, c0: np.ndarray, commands: np.ndarray, P: np.ndarray, air: np.ndarray,
         in_air: bool, dt: float, states: np.ndarray, controls: np.ndarray) -> tuple[int, int]:
    """Open-loop run; rows 0..n of states/controls filled; returns (steps done, status).
    In air, step k flies in air[k]; in still air `air` is not read."""
    states[0] = x0
    controls[0] = c0
    for k in range(commands.shape[0]):
        if in_air:
            status, _ = _step_air(states[k], controls[k], commands[k], P, air[k], dt,
                                  states[k + 1], controls[k + 1])
        else:
            status, _ = _step(states[k], controls[k], commands[k], P, dt, states[k + 1],
                              controls[k + 1])
        if status != 0:
            return k, status
    return commands.shape[0], 0


_ERRORS = {
    StepStatus.INVALID_COMMAND: (InvalidCommandError, 'non-finite command {command}'),
    StepStatus.DIVERGED: (DivergedError, 'state became non-finite at t = {time:.3f} s'),
    StepStatus.GROUND_CONTACT: (GroundContactError, 'ground contact at t = {time:.3f} s'),
}


@dataclass(frozen=True)
class Observation:
    """Outputs of the model at one instant (angles [rad], rates [rad/s], speeds [m/s], NED [m]).

    alpha, beta, airspeed and u are relative to the air; p, q, r are the inertial body rates
    (what gyros measure); velocity_ned is the ground (inertial) velocity, wind_ned the local
    air velocity (steady wind plus gust, NED), so the air-relative velocity is their difference.
    """

    time: float  # [s]
    alpha: float  # angle of attack
    beta: float  # sideslip
    airspeed: float  # true airspeed
    phi: float  # roll, 3-2-1 Euler
    theta: float  # pitch
    psi: float  # heading, clockwise from north
    p: float  # FRD body rates
    q: float
    r: float
    u: float  # FRD forward body velocity relative to the air
    position_ned: np.ndarray  # (3,) [pn pe pd]
    velocity_ned: np.ndarray  # (3,) ground (inertial) velocity in NED
    wind_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) air velocity, NED

    @property
    def air_velocity_ned(self) -> np.ndarray:
        """(3,) velocity relative to the air, NED [m/s]: velocity_ned - wind_ned."""
        return self.velocity_ned - self.wind_ned

    @property
    def ground_speed(self) -> float:
        """Speed over the ground [m/s] (norm of velocity_ned)."""
        return float(np.linalg.norm(self.velocity_ned))

    @property
    def eq1_state(self) -> np.ndarray:
        """Non-invariant state of the paper's eq. 1: [alpha beta phi theta psi u p q r]."""
        return np.array([self.alpha, self.beta, self.phi, self.theta, self.psi, self.u,
                         self.p, self.q, self.r])


def observe_state(state: np.ndarray, time: float = 0.0,
                  air: np.ndarray | None = None) -> Observation:
    """Observation of a 13-state in still air, or in the air row `air` (9,) of mi_fdm.air."""
    x = np.asarray(state, dtype=np.float64)
    phi, theta, psi = quat_to_euler(x[6:10])
    rotation = body_to_ned(x)
    if air is None:
        airspeed, alpha, beta = air_data(x)
        u, wind = float(x[3]), np.zeros(3)
    else:
        row = np.asarray(air, dtype=np.float64)
        u, v, w, _, _, _ = relative_motion(x, row)
        airspeed, alpha, beta = air_data_of(u, v, w)
        wind = row[0:3] + rotation @ row[3:6]
    p, q, r = x[10:13].tolist()
    return Observation(time=time, alpha=alpha, beta=beta, airspeed=airspeed, phi=phi, theta=theta,
                       psi=psi, p=p, q=q, r=r, u=float(u),
                       position_ned=x[0:3].copy(), velocity_ned=rotation @ x[3:6],
                       wind_ned=wind)


def body_to_ned(state: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) taking FRD body vectors to NED for the state's quaternion."""
    e0, e1, e2, e3 = np.asarray(state, dtype=float)[6:10].tolist()
    return np.array([
        [e1 * e1 + e0 * e0 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e3 * e0), 2 * (e1 * e3 + e2 * e0)],
        [2 * (e1 * e2 + e3 * e0), e2 * e2 + e0 * e0 - e1 * e1 - e3 * e3, 2 * (e2 * e3 - e1 * e0)],
        [2 * (e1 * e3 - e2 * e0), 2 * (e2 * e3 + e1 * e0), e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2],
    ])


class EngineState:
    """What every engine that flies the Drift keeps and shows the same way (Simulator, the
    JSBSim backend): the 13-state `_x`, the actual controls `_c`, the step dt [s], the steps
    since reset and how many of them were clamped."""

    dt: float
    _x: np.ndarray
    _c: np.ndarray
    _step_index: int
    _clamped_count: int

    @property
    def state(self) -> np.ndarray:
        """Copy of the 13-state [pn pe pd u v w e0 e1 e2 e3 p q r]."""
        return self._x.copy()

    @property
    def controls(self) -> np.ndarray:
        """Copy of the actual actuator positions (4,) after rate and deflection limits."""
        return self._c.copy()

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._step_index * self.dt

    @property
    def step_index(self) -> int:
        """Steps taken since reset."""
        return self._step_index

    @property
    def clamped_count(self) -> int:
        """Steps since reset whose command was clamped to a deflection or throttle limit."""
        return self._clamped_count


class Simulator(EngineState):
    """Deterministic fixed-step RK4 flight of the Drift with actuator limits.

    `step(command)` advances one dt [s]; command (4,) = [elevator aileron rudder throttle]
    [rad rad rad -]. `controls` are the actual (rate- and deflection-limited) positions.
    `air`: the stream of wind, turbulence and gusts (mi_fdm.air.Air at the same dt) step k
    flies in; None or calm: still air (module docstring).
    """

    def __init__(self, params: DriftParams = DRIFT, dt: float = 0.01,
                 air: Air | None = None) -> None:
        if not dt > 0.0:
            raise ValueError(f'dt must be positive, got {dt}')
        if air is not None and air.dt != float(dt):
            raise ValueError(f'the air stream is at dt {air.dt} s, the simulator at {dt} s')
        self.params = params
        self.dt = float(dt)
        self.air = air
        self._air = None if air is None or air.calm else air
        self._P = params_array(params)
        self._x = np.zeros(13)
        self._x[6] = 1.0
        self._c = np.zeros(4)
        self._x_next = np.zeros(13)
        self._c_next = np.zeros(4)
        self._step_index = 0
        self._clamped_count = 0

    def reset(self, state: np.ndarray, controls: np.ndarray) -> None:
        """Start from a 13-state and actual controls (4,) within limits; time and step go to 0."""
        x = np.array(state, dtype=np.float64).reshape(13)
        c = np.array(controls, dtype=np.float64).reshape(4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
            raise InvalidCommandError('reset state or controls not finite')
        p = self.params
        low = np.array([-p.elevator_limit, -p.aileron_limit, -p.rudder_limit, p.throttle_min])
        high = np.array([p.elevator_limit, p.aileron_limit, p.rudder_limit, p.throttle_max])
        if np.any(c < low) or np.any(c > high):
            raise InvalidCommandError(f'reset controls {c.tolist()} outside the actuator limits')
        x[6:10] /= np.linalg.norm(x[6:10])
        self._x[:] = x
        self._c[:] = c
        self._step_index = 0
        self._clamped_count = 0

    def restore(self, state: np.ndarray, controls: np.ndarray, step_index: int,
                clamped_count: int = 0) -> None:
        """Continue a run from a checkpoint (mi_fdm.checkpoint): the exact 13-state and actual
        controls (4,) at step `step_index`; unlike `reset`, nothing is renormalised, so the run
        goes on bit for bit as it would have without the interruption."""
        x = np.array(state, dtype=np.float64).reshape(13)
        c = np.array(controls, dtype=np.float64).reshape(4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
            raise InvalidCommandError('restored state or controls not finite')
        if step_index < 0:
            raise ValueError(f'step_index must be >= 0, got {step_index}')
        self._x[:] = x
        self._c[:] = c
        self._step_index = int(step_index)
        self._clamped_count = int(clamped_count)

    def step(self, command: np.ndarray) -> None:
        """Advance one dt under command (4,); raises InvalidCommand/Diverged/GroundContactError."""
        cmd = command if isinstance(command, np.ndarray) and command.dtype == np.float64 \
            else np.asarray(command, dtype=np.float64)
        if cmd.shape != (4,):
            raise InvalidCommandError(f'command must have shape (4,), got {cmd.shape}')
        if self._air is None:
            status, clamped = _step(self._x, self._c, cmd, self._P, self.dt, self._x_next,
                                    self._c_next)
        else:
            status, clamped = _step_air(self._x, self._c, cmd, self._P,
                                        self._air.sample(self._step_index), self.dt,
                                        self._x_next, self._c_next)
        if status:
            error, text = _ERRORS[StepStatus(status)]
            raise error(text.format(command=cmd.tolist(), time=self.time + self.dt))
        self._x, self._x_next = self._x_next, self._x
        self._c, self._c_next = self._c_next, self._c
        self._step_index += 1
        self._clamped_count += clamped

    def air_row(self) -> np.ndarray:
        """Air row (9,) the next step flies in (mi_fdm.air; zeros in still air), a copy."""
        if self._air is None:
            return np.zeros(ROW)
        return self._air.sample(self._step_index).copy()

    def air_data(self) -> tuple[float, float, float]:
        """Airspeed [m/s], alpha [rad] and beta [rad] of the current state in the air of the
        current step: the observation's, without the rest of it."""
        if self._air is None:
            return air_data(self._x)
        u, v, w, _, _, _ = relative_motion(self._x, self._air.sample(self._step_index))
        return air_data_of(u, v, w)

    def observe(self) -> Observation:
        """Observation of the current state (in the air of the current step)."""
        if self._air is None:
            return observe_state(self._x, self.time)
        return observe_state(self._x, self.time, self._air.sample(self._step_index))


@dataclass(frozen=True)
class Flight:
    """Result of `fly`: histories up to the last good step and how the run ended."""

    states: np.ndarray  # (n + 1, 13), row 0 the initial state
    controls: np.ndarray  # (n + 1, 4) actual actuator positions, row k applied over step k
    status: StepStatus  # OK if all commands were flown


def fly(state: np.ndarray, controls: np.ndarray, commands: np.ndarray,
        params: DriftParams = DRIFT, dt: float = 0.01, air: Air | None = None) -> Flight:
    """Fly an open-loop command sequence (N, 4) from (state, actual controls), all in numba.

    Stops early (status not OK, histories truncated) at a non-finite command, divergence or
    ground contact instead of raising, so library generation can keep going. `air`: step k
    flies in row k of the stream (None or calm: still air).
    """
    cmds = np.ascontiguousarray(commands, dtype=np.float64)
    if cmds.ndim != 2 or cmds.shape[1] != 4:
        raise InvalidCommandError(f'commands must have shape (N, 4), got {cmds.shape}')
    n = cmds.shape[0]
    states = np.empty((n + 1, 13))
    actual = np.empty((n + 1, 4))
    x0 = np.array(state, dtype=np.float64).reshape(13)
    x0[6:10] /= np.linalg.norm(x0[6:10])
    in_air = air is not None and not air.calm
    if in_air and air.dt != float(dt):
        raise ValueError(f'the air stream is at dt {air.dt} s, the flight at {dt} s')
    rows = air.rows(0, n) if in_air else np.zeros((1, ROW))
    done, status = _fly(x0, np.array(controls, dtype=np.float64).reshape(4), cmds,
                        params_array(params), rows, in_air, float(dt), states, actual)
    return Flight(states=states[:done + 1], controls=actual[:done + 1],
                  status=StepStatus(status))
