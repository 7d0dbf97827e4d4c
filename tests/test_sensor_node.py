"""mi_sensor_node as a separate process: latched obstacle map, late joiners, bad input, bad start.

The field file holds one column 150 m north of the start (surface at 100-200 m north) and one
wall 700 m north; a state 60 m north (ENU y = 60) brings the column into the 100 m range.
"""

import math

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from mi_interfaces.msg import AircraftState, Obstacle, ObstacleArray
from mi_sensor.field import Field, save_field
from mi_sensor.geometry import Circle, Segment

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

pytestmark = pytest.mark.graph


def _node_argv(graph, *parameters: str) -> list[str]:
    args = [a for p in parameters for a in ('-p', p)]
    return graph.module('mi_sensor.sensor_node', '--ros-args', *args)


def _state(east: float, north: float, up: float = 50.0, step: int = 0) -> AircraftState:
    msg = AircraftState(child_frame_id='base_link', step=step)
    msg.header.frame_id = 'map'
    msg.position.x, msg.position.y, msg.position.z = east, north, up
    msg.orientation.w = 1.0
    return msg


@pytest.fixture
def field_file(tmp_path):
    path = tmp_path / 'field.yaml'
    field = Field(750.0, 400.0, 50.0, (Circle(0, 200.0, 0.0, 50.0),
                                       Segment(1, 700.0, -50.0, 700.0, 50.0)))
    save_field(field, path)
    return path


def test_latched_map_news_late_joiner_and_bad_input(graph, field_file):
    node = graph.start(_node_argv(graph, f'field_file:={field_file}', 'marker_period:=0.1'),
                       'sensor')
    states = graph.node.create_publisher(AircraftState, '/aircraft/decision_state', 10)
    graph.wait_for_subscribers('/aircraft/decision_state', 1)
    first = graph.collect('/obstacles', ObstacleArray, LATCHED)
    markers = graph.collect('/obstacles/markers', MarkerArray, LATCHED)
    graph.spin_until(lambda: len(first) >= 1, 15, 'the empty map published at start')
    empty = first[0][0]
    assert empty.revision == 0 and empty.obstacles == [] and empty.sensing_range == 100.0
    assert empty.header.frame_id == 'map'
    graph.wait_for_publishers('/aircraft/decision_state', 1)  # ours is matched too

    # A non-finite position: warned about and ignored; the node keeps running.
    states.publish(_state(math.nan, 0.0, step=7))
    graph.spin_until(lambda: 'aircraft/decision_state.position.x' in node.stderr()
                     + node.stdout(), 10,
                     'the warning about the non-finite state')
    assert node.returncode is None

    # 60 m north: the column's surface is 90 m away. A state may go before a match: resend.
    def map_with_column() -> bool:
        states.publish(_state(0.0, 60.0, step=8))
        graph.spin_for(0.05)
        return any(m.revision == 1 for m, _ in first)

    graph.spin_until(map_with_column, 10, 'the map with the column')
    news = [m for m, _ in first if m.revision == 1][0]
    assert len(news.obstacles) == 1
    column = news.obstacles[0]
    assert column.id == 0 and column.type == Obstacle.CIRCLE and column.radius == 50.0
    assert (column.center.x, column.center.y) == (0.0, 200.0)  # ENU: 0 m east, 200 m north
    # Nothing new afterwards: more states at the same place publish no further map.
    for k in range(5):
        states.publish(_state(0.0, 61.0, step=9 + k))
    graph.spin_for(0.3)
    assert [m.revision for m, _ in first] == [0, 1]

    # A late joiner gets the latest map (depth 1, transient-local), not the start's empty one.
    late = graph.collect('/obstacles', ObstacleArray, LATCHED)
    graph.spin_until(lambda: len(late) >= 1, 10, 'the latched map for a late joiner')
    assert [m.revision for m, _ in late] == [1]
    assert len(late[0][0].obstacles) == 1

    graph.spin_until(lambda: any(mk.ns == 'known' for m, _ in markers for mk in m.markers), 10,
                     'markers of the known column')
    assert any(mk.ns == 'sensing' for m, _ in markers for mk in m.markers)
    assert node.returncode is None
    assert node.stop() == 0


@pytest.mark.parametrize(('parameters', 'words'), [
    (('field_file:=/nonexistent/field.yaml',), 'cannot read'),
    (('sensing_range:=-5.0',), 'sensing_range must be finite and > 0'),
])
def test_bad_start_exits_non_zero_with_a_clear_error(graph, parameters, words):
    process = graph.run(_node_argv(graph, *parameters), 'sensor', timeout=30)
    assert process.returncode == 1
    assert words in process.stderr() + process.stdout()
    assert 'Traceback' not in process.stderr()


def test_corrupt_field_file_names_the_key(graph, tmp_path, field_file):
    text = field_file.read_text().replace('radius: 50.0', 'radius: -50.0')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(text)
    process = graph.run(_node_argv(graph, f'field_file:={bad}'), 'sensor', timeout=30)
    assert process.returncode == 1
    assert 'obstacles[0]: circle 0: radius must be > 0' in process.stderr()
