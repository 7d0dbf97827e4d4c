"""Every mi_interfaces message crosses an OS-process boundary unchanged.

A publisher process sends each type (found from the installed .msg files, so a new message is
covered automatically) filled with non-default values on a latched topic; the test process
receives them and compares them field by field with the same values built locally.
"""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from support.messages import default_fields, filled, project_message_types

from mi_bringup.conversions import message_class

TYPES = project_message_types()
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _topic(type_name: str) -> str:
    return '/roundtrip/' + type_name.rsplit('/', 1)[1].lower()


def test_every_message_file_is_covered():
    names = {t.rsplit('/', 1)[1] for t in TYPES}
    assert {'AircraftState', 'ControlSurfaces', 'MotionPlan', 'ObstacleArray',
            'InterruptionEvent'} <= names


def test_filler_sets_every_field_to_a_non_default_value():
    for type_name in TYPES:
        cls = message_class(type_name)
        assert default_fields(cls()), type_name  # the check sees defaults
        assert default_fields(filled(cls)) == [], type_name
        assert filled(cls, seed=1) != filled(cls, seed=2), type_name


def test_every_message_type_round_trips_between_processes(graph, tmp_path):
    args = []
    for type_name in TYPES:
        args += ['--latched', _topic(type_name), type_name]
    graph.start(graph.module('support.publisher', *args, '--out', str(tmp_path / 'sent.jsonl')),
                'publisher')
    received = {t: graph.collect(_topic(t), message_class(t), LATCHED) for t in TYPES}
    for type_name in TYPES:
        graph.wait_for_publishers(_topic(type_name))
    graph.spin_until(lambda: all(received.values()), 20, 'one message of every type')

    for type_name in TYPES:
        (message, _), = received[type_name]
        assert message == filled(message_class(type_name), seed=0), type_name
