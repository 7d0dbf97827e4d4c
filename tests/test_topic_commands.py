"""`mi topic list/echo` and the message -> YAML conversion in the layout of `ros2 topic echo`."""

import math

import numpy as np
import pytest
import yaml
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt8MultiArray

from mi_bringup.topic_node import build_message
from mi_bringup.yaml_conversions import message_to_dict, message_to_yaml
from mi_common.errors import MiError
from mi_interfaces.msg import AircraftState, ControlSurfaces, Obstacle, ObstacleArray


def test_yaml_layout_of_nested_messages_sequences_and_arrays():
    msg = Float64MultiArray(data=[1.5, -2.0])
    msg.layout.dim = [MultiArrayDimension(label='rows', size=2, stride=6),
                      MultiArrayDimension(label='cols', size=3, stride=3)]
    # As rosidl_runtime_py's message_to_yaml (and so `ros2 topic echo`) prints it.
    assert message_to_yaml(msg) == (
        'layout:\n'
        '  dim:\n'
        '  - label: rows\n'
        '    size: 2\n'
        '    stride: 6\n'
        '  - label: cols\n'
        '    size: 3\n'
        '    stride: 3\n'
        '  data_offset: 0\n'
        'data:\n'
        '- 1.5\n'
        '- -2.0\n')
    assert message_to_yaml(UInt8MultiArray(data=[7, 255])).endswith('data:\n- 7\n- 255\n')
    assert message_to_yaml(Float64MultiArray()).endswith('data: []\n')


def test_fixed_arrays_strings_and_field_order():
    odom = Odometry(child_frame_id='base_link')
    odom.header.frame_id = 'map'
    odom.pose.covariance = np.arange(36, dtype=float)
    data = message_to_dict(odom)
    assert list(data) == ['header', 'child_frame_id', 'pose', 'twist']
    assert data['pose']['covariance'] == [float(k) for k in range(36)]
    assert type(data['pose']['covariance'][0]) is float
    text = message_to_yaml(odom)
    assert text.startswith("header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: map\n"
                           "child_frame_id: base_link\n")
    assert yaml.safe_load(text) == data
    empty = message_to_yaml(ObstacleArray())
    assert "frame_id: ''\n" in empty and 'obstacles: []\n' in empty


def test_yaml_back_to_messages_round_trips():
    msg = ObstacleArray(sensing_range=100.0, revision=7)
    msg.header.frame_id = 'map'
    msg.header.stamp.sec = 12
    msg.obstacles = [Obstacle(id=1, type=Obstacle.CIRCLE, radius=30.0),
                     Obstacle(id=2, type=Obstacle.SEGMENT)]
    msg.obstacles[1].end.x = 5.5
    text = message_to_yaml(msg)
    assert build_message('mi_interfaces/msg/ObstacleArray', text) == msg
    odom = Odometry()
    odom.pose.covariance = np.linspace(0.0, 3.5, 36)
    assert build_message('nav_msgs/Odometry', message_to_yaml(odom)) == odom
    # As `ros2 topic pub` takes it: only some fields, integers where floats are declared.
    controls = build_message('mi_interfaces/ControlSurfaces', '{elevator: 1, step: 4}')
    assert controls == ControlSurfaces(elevator=1.0, step=4)


@pytest.mark.parametrize(('values', 'message'), [
    ('{elevatr: 0.1}', 'elevatr: ControlSurfaces has no such field'),
    ('{elevator: fast}', "elevator: 'fast' is not a valid double"),
    ('{step: 1.5}', 'step: 1.5 is not a valid uint64'),
    ('{header: {frame_id: 3}}', 'header.frame_id: 3 is not a valid string'),
    ('{header: 3}', 'header: expected a mapping of fields'),
    ('{elevator: [}', 'values are not YAML'),
])
def test_bad_yaml_values_name_the_field(values, message):
    with pytest.raises(MiError, match=message):
        build_message('mi_interfaces/msg/ControlSurfaces', values)


@pytest.mark.graph
def test_list_and_echo_the_live_fdm_and_sensor(graph, tmp_path):
    graph.start(graph.mi('launch', '--nodes', 'fdm,sensor', '--log-dir', str(tmp_path / 'run')),
                'launcher')
    for topic in ('/aircraft/state', '/aircraft/odom', '/clock', '/fdm/status', '/obstacles'):
        graph.wait_for_publishers(topic, timeout=60)  # the nodes' start on a loaded machine
    graph.wait_for_subscribers('/controls')

    # a fresh participant discovers the graph in pieces; 5 s covers a loaded 2-core machine
    listing = graph.run(graph.mi('topic', 'list', '-t', '--spin-time', '5'), 'list')
    assert listing.returncode == 0
    lines = listing.stdout().splitlines()
    for expected in ('/aircraft/state [mi_interfaces/msg/AircraftState]',
                     '/aircraft/odom [nav_msgs/msg/Odometry]', '/clock [rosgraph_msgs/msg/Clock]',
                     '/fdm/status [mi_interfaces/msg/FdmStatus]',
                     '/controls [mi_interfaces/msg/ControlSurfaces]',
                     '/obstacles [mi_interfaces/msg/ObstacleArray]'):
        assert expected in lines
    assert lines == sorted(lines)

    echo = graph.run(graph.mi('topic', 'echo', '/aircraft/state', '--once'), 'echo_state')
    assert echo.returncode == 0
    text = echo.stdout()
    assert text.endswith('---\n') and text.count('---\n') == 1
    state = yaml.safe_load(text.removesuffix('---\n'))
    assert list(state) == list(AircraftState.get_fields_and_field_types())
    assert state['header']['frame_id'] == 'map' and state['child_frame_id'] == 'base_link'
    assert state['position']['z'] == pytest.approx(100.0, abs=5.0)  # level trim at 100 m
    assert state['airspeed'] == pytest.approx(22.0, abs=1.0)
    q = state['orientation']
    assert math.hypot(q['x'], q['y'], q['z'], q['w']) == pytest.approx(1.0)
    assert 0.0 < state['surfaces']['throttle'] < 1.0

    # Latched (reliable, transient-local): published once at start, still delivered now.
    echo = graph.run(graph.mi('topic', 'echo', 'obstacles', '--once'), 'echo_obstacles')
    obstacles = yaml.safe_load(echo.stdout().removesuffix('---\n'))
    assert obstacles['sensing_range'] == 100.0 and isinstance(obstacles['revision'], int)
    for obstacle in obstacles['obstacles']:
        assert list(obstacle) == list(Obstacle.get_fields_and_field_types())

    echo = graph.run(graph.mi('topic', 'echo', '/clock', '--count', '3', '--qos-reliability',
                              'best_effort'), 'echo_clock')
    clocks = [d for d in yaml.safe_load_all(echo.stdout())
              if d is not None]
    assert len(clocks) == 3
    stamps = [c['clock']['sec'] + 1e-9 * c['clock']['nanosec'] for c in clocks]
    assert stamps == sorted(stamps) and stamps[0] < stamps[-1]

    missing = graph.run(graph.mi('topic', 'echo', '/nothing', '--once', '--wait', '0.5'),
                        'echo_missing')
    assert missing.returncode == 2
    assert missing.stderr().strip() == (
        'mi: error: no publisher of /nothing appeared within 0.5 s')

    # mi topic pub --once: waits for our subscription, publishes, waits for the acknowledgement.
    received = graph.collect('/mi_test/controls', ControlSurfaces)
    pub = graph.run(graph.mi('topic', 'pub', '/mi_test/controls',
                             'mi_interfaces/msg/ControlSurfaces', '{elevator: 0.05, step: 9}',
                             '--once'), 'pub')
    assert pub.returncode == 0 and pub.stdout() == 'publishing #1\n'
    graph.spin_until(lambda: len(received) >= 1, 10, 'the published command')
    assert received[0][0] == ControlSurfaces(elevator=0.05, step=9)
