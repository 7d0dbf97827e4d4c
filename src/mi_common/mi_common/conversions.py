"""The one codec of the aircraft's state and commands: AircraftState and ControlSurfaces <->
core values, and builtin_interfaces/Time <-> integer nanoseconds.

Positions, velocities, the quaternion and `angular_velocity` go to ENU/FLU through
mi_common.frames; the named aerospace angles and rates keep their NED/FRD meaning (see msg/).
The FDM encodes states and decodes commands; the sensor, planner and controller decode states
(`flight_state_from_msg`; the controller, which takes every state, from the serialized bytes
through `aircraft_state_from_cdr`) and the controller encodes commands (`controls_cdr`).
"""

import math
import struct
from collections import namedtuple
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

# A serialized AircraftState decoded without building the message (aircraft_state_from_cdr):
# namedtuples with the message's field names, so the readers of a message read it alike.
_Stamp = namedtuple('_Stamp', 'sec nanosec')
_Header = namedtuple('_Header', 'stamp frame_id')
_Vector = namedtuple('_Vector', 'x y z')
_Quaternion = namedtuple('_Quaternion', 'x y z w')
AircraftStateView = namedtuple('AircraftStateView', (
    'header child_frame_id step position velocity orientation angular_velocity roll pitch '
    'heading roll_rate pitch_rate yaw_rate alpha beta airspeed u'))
CDR_LE = b'\x00\x01'  # encapsulation of little-endian plain CDR (XCDR1), what rmw sends here
# After the two strings: step (uint64), then position, velocity, orientation (x y z w),
# angular_velocity and the 10 named floats (float64), all 8-aligned and contiguous.
_STATE_BODY = struct.Struct('<Q23d')
# ControlSurfaces: CDR_LE + 2 option bytes, stamp (int32, uint32), frame_id '' (length 1, NUL,
# 3 bytes of padding), step (uint64), elevator aileron rudder throttle (float64).
_CONTROLS = struct.Struct('<2s2xiII4xQ4d')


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


def _cdr_string(data: bytes, offset: int) -> tuple[str, int]:
    """A CDR string at `offset` (its uint32 length, NUL included, 4-aligned): the text and
    the offset past it."""
    offset += -(offset - 4) % 4  # alignment counts from after the 4-byte encapsulation
    (length,) = struct.unpack_from('<I', data, offset)
    end = offset + 4 + length
    if length < 1 or end > len(data):
        raise struct.error(f'string of {length} bytes at {offset} past the end')
    return data[offset + 4:end - 1].decode(), end


def aircraft_state_from_cdr(data: bytes) -> AircraftStateView:
    """The fields of a serialized AircraftState the readers use (all but `surfaces`), with the
    message's names and values, at a tenth of deserialize_message's cost (a reader of every
    state, the controller); raises InvalidMessageError for bytes that are not one."""
    if data[:2] != CDR_LE:
        raise InvalidMessageError('header', f'not little-endian CDR (encapsulation '
                                            f'{bytes(data[:2]).hex()})')
    try:
        sec, nanosec = struct.unpack_from('<iI', data, 4)
        frame_id, offset = _cdr_string(data, 12)
        child_frame_id, offset = _cdr_string(data, offset)
        offset += -(offset - 4) % 8
        step, *v = _STATE_BODY.unpack_from(data, offset)
    except (struct.error, UnicodeDecodeError) as error:
        raise InvalidMessageError('header', f'not a serialized AircraftState: {error}') from None
    return AircraftStateView(
        _Header(_Stamp(sec, nanosec), frame_id), child_frame_id, step, _Vector(*v[0:3]),
        _Vector(*v[3:6]), _Quaternion(*v[6:10]), _Vector(*v[10:13]), *v[13:23])


def controls_cdr(controls: np.ndarray, step: int, stamp_ns: int) -> bytes:
    """A serialized ControlSurfaces of [elevator aileron rudder throttle] (rad, rad, rad, 0..1)
    answering state `step` stamped `stamp_ns` [ns], frame_id empty, to publish as is: no
    message is built, converted and serialized (deserialize_message reads it back)."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _CONTROLS.pack(CDR_LE, sec, nanosec, 1, int(step), float(controls[0]),
                          float(controls[1]), float(controls[2]), float(controls[3]))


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
