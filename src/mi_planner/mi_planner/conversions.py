"""Planner values <-> ROS messages: MotionPlan, InterruptionEvent, nav_msgs/Path, plan markers.

World positions go to `map` ENU through mi_common.frames; headings and the eq. 1 state keep the
aerospace meaning the .msg files state (heading clockwise from north, FRD rates).
"""

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mi_common.conversions import time_msg
from mi_common.frames import euler_to_quat, ned_to_enu, quat_ned_frd_to_enu_flu, wrap_angle
from mi_interfaces.msg import InterruptionEvent, MotionPlan, PrimitiveSegment, ReferenceSample
from mi_planner.interruption import Decision
from mi_planner.plan import Plan, Trajectory

NS_PER_S = 1_000_000_000


def _point(v: np.ndarray) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _stamp_ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


def plan_msg(plan: Plan, trajectory: Trajectory, frame_id: str) -> MotionPlan:
    """MotionPlan: the placed primitives and the sampled reference (stamp = plan time 0)."""
    msg = MotionPlan(plan_id=int(plan.plan_id), library_id=plan.library_id,
                     sample_period=float(plan.sample_period),
                     reaches_goal=bool(plan.reaches_goal))
    msg.header.stamp = time_msg(_stamp_ns(plan.start_time))
    msg.header.frame_id = frame_id
    msg.segments = [
        PrimitiveSegment(kind=int(s.kind), primitive_id=int(s.primitive_id), name=s.name,
                         first_sample=int(s.first_sample), last_sample=int(s.last_sample),
                         start_time=float(s.start_time), duration=float(s.duration),
                         origin=_point(ned_to_enu(s.origin)),
                         heading=float(wrap_angle(s.heading)), start_trim=int(s.start_trim),
                         end_trim=int(s.end_trim), connection_t_ab=float(s.t_ab))
        for s in plan.segments]
    position = ned_to_enu(trajectory.position)
    state = trajectory.state
    heading = wrap_angle(state[:, 4])
    msg.samples = [
        ReferenceSample(
            time=float(trajectory.time[k]), segment=int(trajectory.segment[k]),
            sample=int(trajectory.sample[k]), position=_point(position[k]),
            alpha=float(state[k, 0]), beta=float(state[k, 1]), roll=float(state[k, 2]),
            pitch=float(state[k, 3]), heading=float(heading[k]), u=float(state[k, 5]),
            roll_rate=float(state[k, 6]), pitch_rate=float(state[k, 7]),
            yaw_rate=float(state[k, 8]), elevator=float(trajectory.controls[k, 0]),
            aileron=float(trajectory.controls[k, 1]), rudder=float(trajectory.controls[k, 2]),
            throttle=float(trajectory.controls[k, 3]))
        for k in range(len(trajectory))]
    return msg


def interruption_msg(decision: Decision, frame_id: str) -> InterruptionEvent:
    """InterruptionEvent of an Algorithm 1 decision that tried connections."""
    msg = InterruptionEvent(
        success=bool(decision.success), plan_id_before=int(decision.plan_id_before),
        plan_id_after=int(decision.plan_id_after),
        from_primitive=int(decision.from_maneuver or 0),
        from_sample=int(decision.from_sample or 0),
        to_primitive=int(decision.to_maneuver or 0), to_sample=int(decision.to_sample or 0),
        t_ab=float(decision.t_ab), connections_tried=int(decision.connections_tried),
        planning_time=float(decision.planning_time),
        obstacle_ids=[int(i) for i in decision.obstacle_ids], reason=decision.reason)
    msg.header.stamp = time_msg(_stamp_ns(decision.time))
    msg.header.frame_id = frame_id
    return msg


def path_msg(plan: Plan, trajectory: Trajectory, frame_id: str) -> Path:
    """nav_msgs/Path of the reference positions, oriented along the reference attitude."""
    path = Path()
    path.header.stamp = time_msg(_stamp_ns(plan.start_time))
    path.header.frame_id = frame_id
    position = ned_to_enu(trajectory.position)
    for k in range(len(trajectory)):
        pose = PoseStamped()
        pose.header.stamp = time_msg(_stamp_ns(plan.start_time + trajectory.time[k]))
        pose.header.frame_id = frame_id
        pose.pose.position = _point(position[k])
        q = quat_ned_frd_to_enu_flu(euler_to_quat(*trajectory.state[k, 2:5]))
        pose.pose.orientation.w, pose.pose.orientation.x = float(q[0]), float(q[1])
        pose.pose.orientation.y, pose.pose.orientation.z = float(q[2]), float(q[3])
        path.poses.append(pose)
    return path


def plan_markers(plan: Plan, trajectory: Trajectory, frame_id: str) -> MarkerArray:
    """The plan as a line strip (orange) and its segment junctions as spheres."""
    stamp = time_msg(_stamp_ns(plan.start_time))
    line = Marker(ns='plan', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    line.header.stamp, line.header.frame_id = stamp, frame_id
    line.scale.x = 1.0
    line.color = ColorRGBA(r=1.0, g=0.55, b=0.0, a=1.0)
    line.pose.orientation.w = 1.0
    line.points = [_point(p) for p in ned_to_enu(trajectory.position)]
    junctions = Marker(ns='plan_junctions', id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
    junctions.header.stamp, junctions.header.frame_id = stamp, frame_id
    junctions.scale.x = junctions.scale.y = junctions.scale.z = 3.0
    junctions.color = ColorRGBA(r=0.1, g=0.3, b=0.9, a=1.0)
    junctions.pose.orientation.w = 1.0
    starts = np.flatnonzero(np.diff(trajectory.segment, prepend=-1))
    junctions.points = [_point(p) for p in ned_to_enu(trajectory.position[starts])]
    return MarkerArray(markers=[line, junctions])
