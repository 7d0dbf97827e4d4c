"""mi_sensor.conversions: core (north, east) <-> ObstacleArray (ENU), validation, markers."""

import math

import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from mi_interfaces.msg import Obstacle as ObstacleMsg
from mi_sensor.conversions import field_markers, obstacles_from_msg, obstacles_to_msg
from mi_sensor.errors import InvalidObstacleError
from mi_sensor.field import Field, field_from_seed
from mi_sensor.geometry import Circle, Segment

COLUMN = Circle(2, 300.0, -40.0, 25.0)        # 300 m north, 40 m west
WALL = Segment(5, 100.0, 10.0, 100.0, 70.0)   # 100 m north, 10..70 m east


def test_positions_are_enu_in_the_message_and_round_trip():
    msg = obstacles_to_msg([WALL, COLUMN], Time(sec=3), 'map', 100.0, 4)
    assert msg.header.frame_id == 'map' and msg.header.stamp.sec == 3
    assert msg.revision == 4 and msg.sensing_range == 100.0
    circle, wall = msg.obstacles  # ordered by id
    assert circle.type == ObstacleMsg.CIRCLE and circle.id == 2 and circle.radius == 25.0
    assert (circle.center.x, circle.center.y, circle.center.z) == (-40.0, 300.0, 0.0)
    assert wall.type == ObstacleMsg.SEGMENT and wall.id == 5
    assert (wall.start.x, wall.start.y, wall.end.x, wall.end.y) == (10.0, 100.0, 70.0, 100.0)
    assert obstacles_from_msg(msg) == [COLUMN, WALL]


def _bad(change):
    msg = obstacles_to_msg([COLUMN, WALL], Time(), 'map', 100.0, 1)
    change(msg)
    return msg


@pytest.mark.parametrize(('change', 'words'), [
    (lambda m: setattr(m.obstacles[0], 'radius', -1.0),
     r'obstacles\[0\]\.radius: must be > 0'),
    (lambda m: setattr(m.obstacles[0], 'radius', math.nan),
     r'obstacles\[0\]\.radius: must be finite'),
    (lambda m: setattr(m.obstacles[0].center, 'y', math.inf), r'obstacles\[0\].center.y'),
    (lambda m: setattr(m.obstacles[1].end, 'x', math.nan), r'obstacles\[1\].end.x'),
    (lambda m: setattr(m.obstacles[1], 'end', m.obstacles[1].start),
     r'obstacles\[1\]: segment 5: zero length'),
    (lambda m: setattr(m.obstacles[1], 'type', 7), r'obstacles\[1\].type: expected CIRCLE'),
    (lambda m: setattr(m.obstacles[1], 'id', 2), r'obstacles\[1\].id: 2 already used'),
])
def test_invalid_messages_name_the_field(change, words):
    with pytest.raises(InvalidObstacleError, match=words):
        obstacles_from_msg(_bad(change))


def test_markers_draw_known_solid_field_faint_and_the_sensing_circle():
    field = Field(750.0, 400.0, 50.0, (COLUMN, WALL))
    markers = field_markers(field, [WALL], Time(), 'map', position=[100.0, 0.0, -50.0]).markers
    by_ns = {}
    for m in markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert [m.id for m in by_ns['known']] == [5]
    assert sorted(m.id for m in by_ns['field']) == [2, 5]
    assert all(m.color.a < by_ns['known'][0].color.a for m in by_ns['field'])
    wall = by_ns['known'][0]
    assert wall.type == Marker.CUBE and wall.scale.x == pytest.approx(60.0)
    assert (wall.pose.position.x, wall.pose.position.y) == (40.0, 100.0)
    assert wall.pose.orientation.w == pytest.approx(1.0)  # runs east: yaw 0 in ENU
    column = [m for m in by_ns['field'] if m.id == 2][0]
    assert column.type == Marker.CYLINDER and column.scale.x == 50.0
    ring = by_ns['sensing'][0]
    assert all(math.hypot(p.x - 0.0, p.y - 100.0) == pytest.approx(100.0) for p in ring.points)
    assert ring.points[0].z == 50.0  # at the aircraft's altitude (NED z = -50 m)
    assert len(by_ns['corridor']) == 2
    hidden = field_markers(field_from_seed(1), [], Time(), 'map', show_unknown=False).markers
    assert {m.ns for m in hidden} == {'corridor'}
