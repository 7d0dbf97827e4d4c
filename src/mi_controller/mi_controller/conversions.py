"""Controller values <-> ROS messages (MotionPlan, AircraftState in; TrackingError out).

Positions and velocities go between ENU and NED through mi_fdm.frames; the named aerospace
angles and rates of the messages (roll, pitch, heading, alpha, beta, *_rate) already have the
NED/FRD meaning the core uses. ControlSurfaces and time stamps come from mi_fdm.conversions.
"""

import numpy as np
from geometry_msgs.msg import Vector3

from mi_controller.controller import FlightState, TrackingError
from mi_controller.errors import ControllerError
from mi_controller.reference import Reference
from mi_fdm.conversions import time_msg
from mi_fdm.frames import enu_to_ned, ned_to_enu
from mi_interfaces.msg import AircraftState, MotionPlan
from mi_interfaces.msg import TrackingError as TrackingErrorMsg


def reference_from_msg(msg: MotionPlan) -> Reference:
    """The reference trajectory a MotionPlan carries (plan time, NED positions)."""
    samples = msg.samples
    if len(samples) < 2:
        raise ControllerError(f'MotionPlan {msg.plan_id} has {len(samples)} samples, need >= 2')
    time = np.array([s.time for s in samples])
    position = enu_to_ned(np.array([[s.position.x, s.position.y, s.position.z]
                                    for s in samples]))
    state = np.array([[s.alpha, s.beta, s.roll, s.pitch, s.heading, s.u, s.roll_rate,
                       s.pitch_rate, s.yaw_rate] for s in samples])
    controls = np.array([[s.elevator, s.aileron, s.rudder, s.throttle] for s in samples])
    return Reference(time=time, position=position, state=state, controls=controls)


def flight_state_from_msg(msg: AircraftState) -> FlightState:
    """The controller's input from an AircraftState (raises ControllerError if non-finite)."""
    return FlightState(
        position=enu_to_ned(np.array([msg.position.x, msg.position.y, msg.position.z])),
        velocity=enu_to_ned(np.array([msg.velocity.x, msg.velocity.y, msg.velocity.z])),
        state=np.array([msg.alpha, msg.beta, msg.roll, msg.pitch, msg.heading, msg.u,
                        msg.roll_rate, msg.pitch_rate, msg.yaw_rate]))


def tracking_error_msg(tracking: TrackingError, plan_id: int, stamp_ns: int,
                       frame_id: str) -> TrackingErrorMsg:
    """TrackingError message; the position error in ENU, the cross-track error as a distance."""
    error = ned_to_enu(tracking.position_error)
    msg = TrackingErrorMsg(
        plan_id=int(plan_id), reference_time=float(tracking.reference_time),
        position_error=Vector3(x=float(error[0]), y=float(error[1]), z=float(error[2])),
        position_error_norm=float(tracking.position_error_norm),
        cross_track_error=abs(float(tracking.cross_track_error)), blend=float(tracking.blend),
        state_error=[float(v) for v in tracking.state_error])
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    return msg
