"""Known obstacles <-> mi_interfaces/ObstacleArray, and the field as a visualization MarkerArray.

Messages are in the `map` frame, ENU; the core keeps obstacles as (x north, y east). Every position
goes through `mi_common.frames` (ned_to_enu / enu_to_ned); obstacles lie on the ground (z = 0).
"""

import math
from collections.abc import Iterable

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mi_common.frames import enu_to_ned, ned_to_enu
from mi_interfaces.msg import Obstacle as ObstacleMsg
from mi_interfaces.msg import ObstacleArray
from mi_sensor.errors import InvalidObstacleError
from mi_sensor.field import Field
from mi_sensor.geometry import Circle, Obstacle, Segment

# RGBA of the marker kinds.
_KNOWN = (0.85, 0.1, 0.1, 0.9)
_UNKNOWN = (0.5, 0.5, 0.5, 0.2)
_CORRIDOR = (0.2, 0.2, 0.8, 0.8)
_GOAL = (0.1, 0.7, 0.1, 0.9)
_SENSING = (1.0, 0.6, 0.0, 0.8)
_WALL_THICKNESS = 1.0  # [m] drawn thickness of a wall
_LINE_WIDTH = 1.0      # [m]
_CIRCLE_POINTS = 73


def _enu_point(x_north: float, y_east: float, z_up: float = 0.0) -> Point:
    e, n, u = ned_to_enu(np.array([x_north, y_east, -z_up]))
    return Point(x=float(e), y=float(n), z=float(u))


def _core_xy(point: Point) -> tuple[float, float]:
    x, y, _ = enu_to_ned(np.array([point.x, point.y, point.z]))
    return float(x), float(y)


def obstacle_to_msg(obstacle: Obstacle) -> ObstacleMsg:
    """One core obstacle as an mi_interfaces/Obstacle in ENU."""
    if isinstance(obstacle, Circle):
        return ObstacleMsg(id=obstacle.id, type=ObstacleMsg.CIRCLE,
                           center=_enu_point(obstacle.cx, obstacle.cy),
                           radius=float(obstacle.radius))
    return ObstacleMsg(id=obstacle.id, type=ObstacleMsg.SEGMENT,
                       start=_enu_point(obstacle.x0, obstacle.y0),
                       end=_enu_point(obstacle.x1, obstacle.y1))


def obstacles_to_msg(obstacles: Iterable[Obstacle], stamp: Time, frame_id: str,
                     sensing_range: float, revision: int) -> ObstacleArray:
    """Known obstacles as an ObstacleArray, ordered by id; sensing_range [m]."""
    msg = ObstacleArray(sensing_range=float(sensing_range), revision=int(revision))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.obstacles = [obstacle_to_msg(o) for o in sorted(obstacles, key=lambda o: o.id)]
    return msg


def _finite(where: str, value: float) -> None:
    if not math.isfinite(value):
        raise InvalidObstacleError(f'{where}: must be finite, got {value}')


def obstacle_from_msg(msg: ObstacleMsg, where: str = 'obstacle') -> Obstacle:
    """A validated core obstacle from an mi_interfaces/Obstacle; errors name the field."""
    if msg.type == ObstacleMsg.CIRCLE:
        points = ('center',)
    elif msg.type == ObstacleMsg.SEGMENT:
        points = ('start', 'end')
    else:
        raise InvalidObstacleError(
            f'{where}.type: expected CIRCLE (0) or SEGMENT (1), got {msg.type}')
    for name in points:
        _finite(f'{where}.{name}.x', getattr(msg, name).x)
        _finite(f'{where}.{name}.y', getattr(msg, name).y)
    if msg.type == ObstacleMsg.CIRCLE:
        _finite(f'{where}.radius', msg.radius)
        if not msg.radius > 0.0:
            raise InvalidObstacleError(f'{where}.radius: must be > 0 m, got {msg.radius}')
    try:
        if msg.type == ObstacleMsg.CIRCLE:
            return Circle(msg.id, *_core_xy(msg.center), msg.radius)
        return Segment(msg.id, *_core_xy(msg.start), *_core_xy(msg.end))
    except InvalidObstacleError as error:
        raise InvalidObstacleError(f'{where}: {error}') from None


def obstacles_from_msg(msg: ObstacleArray) -> list[Obstacle]:
    """Validated core obstacles of an ObstacleArray; InvalidObstacleError names the bad field."""
    obstacles = [obstacle_from_msg(o, f'obstacles[{i}]') for i, o in enumerate(msg.obstacles)]
    first: dict[int, int] = {}
    for i, obstacle in enumerate(obstacles):
        if obstacle.id in first:
            raise InvalidObstacleError(f'obstacles[{i}].id: {obstacle.id} already used by '
                                       f'obstacles[{first[obstacle.id]}]')
        first[obstacle.id] = i
    return obstacles


def _marker(ns: str, marker_id: int, kind: int, rgba: tuple, stamp: Time,
            frame_id: str) -> Marker:
    marker = Marker(ns=ns, id=marker_id % 2**31, type=kind, action=Marker.ADD)
    marker.header.stamp = stamp
    marker.header.frame_id = frame_id
    marker.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    marker.pose.orientation.w = 1.0
    return marker


def _obstacle_marker(obstacle: Obstacle, ns: str, rgba: tuple, height: float, stamp: Time,
                     frame_id: str) -> Marker:
    if isinstance(obstacle, Circle):
        marker = _marker(ns, obstacle.id, Marker.CYLINDER, rgba, stamp, frame_id)
        marker.pose.position = _enu_point(obstacle.cx, obstacle.cy, height / 2)
        marker.scale.x = marker.scale.y = 2.0 * obstacle.radius
        marker.scale.z = height
        return marker
    marker = _marker(ns, obstacle.id, Marker.CUBE, rgba, stamp, frame_id)
    start = _enu_point(obstacle.x0, obstacle.y0, height / 2)
    end = _enu_point(obstacle.x1, obstacle.y1, height / 2)
    marker.pose.position = Point(x=(start.x + end.x) / 2, y=(start.y + end.y) / 2, z=height / 2)
    # A box whose x axis runs along the wall: a rotation about the ENU up axis by the wall's yaw.
    yaw = math.atan2(end.y - start.y, end.x - start.x)
    marker.pose.orientation.z = math.sin(yaw / 2)
    marker.pose.orientation.w = math.cos(yaw / 2)
    marker.scale.x = obstacle.length
    marker.scale.y = _WALL_THICKNESS
    marker.scale.z = height
    return marker


def _polyline(ns: str, marker_id: int, rgba: tuple, xy: np.ndarray, z_up: float, stamp: Time,
              frame_id: str) -> Marker:
    marker = _marker(ns, marker_id, Marker.LINE_STRIP, rgba, stamp, frame_id)
    marker.scale.x = _LINE_WIDTH
    marker.points = [_enu_point(x, y, z_up) for x, y in xy]
    return marker


def field_markers(field: Field, known: Iterable[Obstacle], stamp: Time, frame_id: str,
                  position: np.ndarray | None = None, sensing_range: float = 100.0,
                  show_unknown: bool = True, height: float = 100.0) -> MarkerArray:
    """The field for RViz: known obstacles solid, the whole field faint (show_unknown), the
    corridor and goal line, and the sensing circle around position (x north, y east, z down) [m].

    Obstacles are drawn `height` [m] tall; marker namespaces: known, field, corridor, sensing.
    """
    markers = [_obstacle_marker(o, 'known', _KNOWN, height, stamp, frame_id) for o in known]
    if show_unknown:
        markers += [_obstacle_marker(o, 'field', _UNKNOWN, height, stamp, frame_id)
                    for o in field.obstacles]
    x_min, y_min, x_max, y_max = field.corridor
    box = np.array([(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max),
                    (x_min, y_min)])
    markers.append(_polyline('corridor', 0, _CORRIDOR, box, 0.0, stamp, frame_id))
    goal = np.array([(x_max, y_min), (x_max, y_max)])
    markers.append(_polyline('corridor', 1, _GOAL, goal, 0.0, stamp, frame_id))
    if position is not None:
        p = np.asarray(position, dtype=float).ravel()
        angle = np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS)
        ring = p[:2] + sensing_range * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        altitude = -p[2] if p.shape[0] > 2 else 0.0
        markers.append(_polyline('sensing', 0, _SENSING, ring, altitude, stamp, frame_id))
    return MarkerArray(markers=markers)
