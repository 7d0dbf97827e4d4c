"""Flight-model values <-> the ROS messages only the FDM publishes (Odometry, Clock).

AircraftState and ControlSurfaces are mi_common.conversions'.
"""

import numpy as np
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from mi_common import frames
from mi_common.conversions import set_xyz, time_msg
from mi_interfaces.msg import AircraftState


def clock_msg(nanoseconds_: int) -> Clock:
    return Clock(clock=time_msg(nanoseconds_))


def odometry_msg(state_msg: AircraftState, body_velocity_frd: np.ndarray,
                 out: Odometry | None = None) -> Odometry:
    """nav_msgs/Odometry (REP-105: pose in header.frame_id, twist in child_frame_id); `out`
    as for aircraft_state_msg."""
    odom = Odometry() if out is None else out
    odom.header = state_msg.header
    odom.child_frame_id = state_msg.child_frame_id
    odom.pose.pose.position = state_msg.position
    odom.pose.pose.orientation = state_msg.orientation
    set_xyz(odom.twist.twist.linear, frames.frd_to_flu(body_velocity_frd))
    odom.twist.twist.angular = state_msg.angular_velocity
    return odom
