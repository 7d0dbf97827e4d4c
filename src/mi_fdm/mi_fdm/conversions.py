"""Flight-model values <-> the ROS messages only the FDM publishes (Odometry, TFMessage, the
aircraft Marker, Clock).

AircraftState and ControlSurfaces are mi_common.conversions'.
"""

import numpy as np
from geometry_msgs.msg import Point, TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from mi_common import frames
from mi_common.conversions import set_xyz, time_msg
from mi_fdm.params import DriftParams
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


def tf_msg(state_msg: AircraftState, out: TFMessage | None = None) -> TFMessage:
    """tf2_msgs/TFMessage of the one transform header.frame_id -> child_frame_id (map ->
    base_link: the aircraft's pose, as the odometry's); `out` as for aircraft_state_msg."""
    tf = TFMessage(transforms=[TransformStamped()]) if out is None else out
    transform = tf.transforms[0]
    transform.header = state_msg.header
    transform.child_frame_id = state_msg.child_frame_id
    p = state_msg.position
    set_xyz(transform.transform.translation, (p.x, p.y, p.z))
    transform.transform.rotation = state_msg.orientation
    return tf


def aircraft_marker(params: DriftParams, frame_id: str, scale: float = 1.0) -> Marker:
    """The Drift as a TRIANGLE_LIST in its body frame `frame_id` (FLU: x forward, y left, z up)
    [m], `scale` times its size: a wing of span x mean chord, a fuselage 3 chords long, a fin;
    frame_locked, so a viewer redraws it wherever /tf puts the frame."""
    b, c = params.wing_span * scale, params.wing_chord * scale
    nose, tail, fin = 1.0 * c, -2.0 * c, 0.6 * c
    triangles = (
        ((0.25 * c, b / 2, 0), (0.25 * c, -b / 2, 0), (-0.75 * c, -b / 2, 0)),   # wing
        ((0.25 * c, b / 2, 0), (-0.75 * c, -b / 2, 0), (-0.75 * c, b / 2, 0)),
        ((nose, 0, 0), (tail, 0.1 * c, 0), (tail, -0.1 * c, 0)),                 # fuselage
        ((tail + 0.5 * c, 0, 0), (tail, 0, 0), (tail, 0, fin)),                  # fin
    )
    marker = Marker(ns='aircraft', id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD,
                    frame_locked=True)
    marker.header.frame_id = frame_id
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = 1.0
    marker.color = ColorRGBA(r=0.95, g=0.95, b=0.2, a=1.0)
    marker.points = [Point(x=float(x), y=float(y), z=float(z))
                     for triangle in triangles for x, y, z in triangle]
    return marker
