"""mi_common.conversions' CDR path (the controller's): AircraftState bytes read as the message
rclpy deserializes, ControlSurfaces bytes that rclpy reads back as the message, bad bytes refused
naming the field."""

import math
from operator import attrgetter

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from support.messages import filled

from mi_common.conversions import (
    STATE_FIELDS,
    aircraft_state_from_cdr,
    check_state_msg,
    controls_cdr,
    flight_state_from_msg,
)
from mi_common.errors import InvalidMessageError
from mi_interfaces.msg import AircraftState, ControlSurfaces

READ = ('header.stamp.sec', 'header.stamp.nanosec', 'header.frame_id', 'child_frame_id', 'step',
        'angular_velocity.x', *STATE_FIELDS)


@pytest.mark.parametrize('seed', range(4))
@pytest.mark.parametrize('frame_id', ['', 'm', 'map', 'world_frame'])  # moves the alignment
def test_a_serialized_state_reads_as_the_deserialized_message(seed, frame_id):
    msg = filled(AircraftState, seed=seed)
    msg.header.frame_id, msg.child_frame_id = frame_id, frame_id[::-1] + 'body'
    data = serialize_message(msg)
    view = aircraft_state_from_cdr(data)
    assert attrgetter(*READ)(view) == attrgetter(*READ)(deserialize_message(data, AircraftState))
    a, b = flight_state_from_msg(msg), flight_state_from_msg(view)
    for name in ('position', 'velocity', 'state'):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()


def test_a_non_finite_field_is_named_as_for_the_message():
    msg = filled(AircraftState)
    msg.orientation.w = math.nan
    view = aircraft_state_from_cdr(serialize_message(msg))
    with pytest.raises(InvalidMessageError) as error:
        check_state_msg(view, -1)
    assert error.value.field == 'orientation.w'


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00\x00', b'\x00\x00' + bytes(300)],
                         ids=['empty', 'header only', 'big endian'])
def test_bytes_that_are_not_a_state_are_refused_in_one_line(data):
    with pytest.raises(InvalidMessageError, match='header: not') as error:
        aircraft_state_from_cdr(data)
    assert error.value.field == 'header'
    truncated = serialize_message(filled(AircraftState))[:100]
    with pytest.raises(InvalidMessageError, match='not a serialized AircraftState'):
        aircraft_state_from_cdr(truncated)


@pytest.mark.parametrize('step, stamp_ns, controls', [
    (0, 0, [0.0, 0.0, 0.0, 0.0]),
    (7, 3_000_000_010, [0.1, -0.2, 0.3, 0.5]),
    (123_456, 12_345_678_901, [-0.4363, 0.4363, 1e-300, 1.0])])
def test_serialized_controls_read_back_as_the_command(step, stamp_ns, controls):
    msg = deserialize_message(controls_cdr(np.array(controls), step, stamp_ns), ControlSurfaces)
    assert (msg.step, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec) == (step, stamp_ns)
    assert msg.header.frame_id == ''
    assert [msg.elevator, msg.aileron, msg.rudder, msg.throttle] == controls
