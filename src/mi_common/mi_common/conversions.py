"""The one codec of the aircraft's state and commands: AircraftState and ControlSurfaces <->
core values, and builtin_interfaces/Time <-> integer nanoseconds.

Positions, velocities, the quaternion and `angular_velocity` go to ENU/FLU through
mi_common.frames; the named aerospace angles and rates keep their NED/FRD meaning (see msg/).
The FDM encodes states and decodes commands; the sensor, planner and controller decode states
(`flight_state_from_msg`) and the controller encodes commands.
"""

import math
import struct
from operator import attrgetter
from typing import Protocol

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3

from mi_common import frames
from mi_common.errors import InvalidMessageError
from mi_common.flight_state import FlightState
from mi_interfaces.msg import AircraftState, ControlSurfaces

NS_PER_S = 1_000_000_000
CONTROL_FIELDS = ('elevator', 'aileron', 'rudder', 'throttle')  # the order of a controls array
STATE_FIELDS = ('position.x', 'position.y', 'position.z', 'velocity.x', 'velocity.y',
                'velocity.z', 'orientation.w', 'orientation.x', 'orientation.y', 'orientation.z',
                'roll', 'pitch', 'heading', 'roll_rate', 'pitch_rate', 'yaw_rate', 'alpha',
                'beta', 'airspeed', 'u')  # the floats of an AircraftState its readers use
_STATE_VALUES = attrgetter(*STATE_FIELDS)  # their values at C speed (the check of every state)


class Observed(Protocol):
    """The measured quantities an AircraftState carries beside the 13-state (mi_fdm's
    Observation): NED inertial velocity [m/s], Euler angles and FRD rates [rad, rad/s],
    air data [rad, m/s]."""

    velocity_ned: np.ndarray
    phi: float
    theta: float
    psi: float
    p: float
    q: float
    r: float
    alpha: float
    beta: float
    airspeed: float
    u: float


def time_msg(nanoseconds: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=nanoseconds // NS_PER_S, nanosec=nanoseconds % NS_PER_S)


def nanoseconds(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp [ns] of a serialized message whose first field is a std_msgs/Header (an
    AircraftState): a reader that needs only the stamp (bench/graph.py's observer of every
    state) skips decoding the rest."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)  # after the 4-byte CDR encapsulation
    return sec * NS_PER_S + nanosec


def first_nonfinite(msg: object, names: tuple[str, ...]) -> str | None:
    """The first of the dotted field names (e.g. 'position.x') whose value is not finite."""
    for name in names:
        value = msg
        for part in name.split('.'):
            value = getattr(value, part)
        if not math.isfinite(value):
            return name
    return None


def check_state_msg(msg: AircraftState, last_stamp_ns: int) -> int:
    """Stamp [ns] of a usable AircraftState: every float finite, stamp not before
    `last_stamp_ns`; raises InvalidMessageError naming the field otherwise."""
    if not all(map(math.isfinite, _STATE_VALUES(msg))):
        name = first_nonfinite(msg, STATE_FIELDS)
        raise InvalidMessageError(name, f'not finite (step {msg.step})')
    stamp_ns = nanoseconds(msg.header.stamp)
    if stamp_ns < last_stamp_ns:
        raise InvalidMessageError('header.stamp', f'{stamp_ns} ns goes back from '
                                                  f'{last_stamp_ns} ns (step {msg.step})')
    return stamp_ns


def set_xyz(target: Point | Vector3, v: np.ndarray) -> None:
    target.x, target.y, target.z = float(v[0]), float(v[1]), float(v[2])


def controls_msg(controls: np.ndarray, step: int, stamp_ns: int,
                 out: ControlSurfaces | None = None) -> ControlSurfaces:
    """ControlSurfaces from [elevator aileron rudder throttle] (rad, rad, rad, 0..1); with
    `out`, that message is filled in place and returned (as aircraft_state_msg)."""
    msg = ControlSurfaces() if out is None else out
    msg.step = int(step)
    msg.elevator, msg.aileron, msg.rudder, msg.throttle = (
        float(controls[0]), float(controls[1]), float(controls[2]), float(controls[3]))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS_PER_S)
    return msg


def controls_from_msg(msg: ControlSurfaces) -> np.ndarray:
    """[elevator aileron rudder throttle] of a message; raises InvalidMessageError naming a
    non-finite field."""
    values = np.array([msg.elevator, msg.aileron, msg.rudder, msg.throttle], dtype=np.float64)
    for name, value in zip(CONTROL_FIELDS, values, strict=True):
        if not math.isfinite(value):
            raise InvalidMessageError(name, f'ControlSurfaces.{name} is {value}')
    return values


def aircraft_state_msg(state: np.ndarray, observation: Observed, controls: np.ndarray,
                       step: int, stamp_ns: int, frame_id: str, child_frame_id: str,
                       out: AircraftState | None = None) -> AircraftState:
    """AircraftState of a 13-state [pn pe pd u v w e0 e1 e2 e3 p q r] and its observation.

    With `out`, that message is filled in place and returned: a publisher that reuses one
    message per step skips building its ~13 nested messages (a publish copies the message).
    """
    o = observation
    msg = AircraftState() if out is None else out
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.step = int(step)
    set_xyz(msg.position, frames.ned_to_enu(state[0:3]))
    set_xyz(msg.velocity, frames.ned_to_enu(o.velocity_ned))
    q = frames.quat_ned_frd_to_enu_flu(state[6:10])
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = (
        float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    set_xyz(msg.angular_velocity, frames.frd_to_flu(state[10:13]))
    msg.roll, msg.pitch, msg.heading = o.phi, o.theta, o.psi
    msg.roll_rate, msg.pitch_rate, msg.yaw_rate = o.p, o.q, o.r
    msg.alpha, msg.beta, msg.airspeed, msg.u = o.alpha, o.beta, o.airspeed, o.u
    surfaces = msg.surfaces
    surfaces.header.stamp = msg.header.stamp
    surfaces.step = msg.step
    surfaces.elevator, surfaces.aileron, surfaces.rudder, surfaces.throttle = (
        float(controls[0]), float(controls[1]), float(controls[2]), float(controls[3]))
    return msg


def flight_state_from_msg(msg: AircraftState) -> FlightState:
    """What the nodes read of an AircraftState: NED position and velocity, the eq. 1 state
    (raises InvalidStateError if non-finite)."""
    return FlightState(
        position=frames.enu_to_ned(np.array([msg.position.x, msg.position.y, msg.position.z])),
        velocity=frames.enu_to_ned(np.array([msg.velocity.x, msg.velocity.y, msg.velocity.z])),
        state=np.array([msg.alpha, msg.beta, msg.roll, msg.pitch, msg.heading, msg.u,
                        msg.roll_rate, msg.pitch_rate, msg.yaw_rate]))
