"""mi_common.frames: the NED/FRD <-> ENU/FLU conversion against hand-computed values."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from mi_common import frames

angles = st.floats(-3.0, 3.0)


def _rotation(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def test_world_vectors_swap_axes_and_flip_down():
    assert_allclose(frames.ned_to_enu([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert_allclose(frames.enu_to_ned([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])


def test_body_vectors_flip_right_and_down():
    assert_allclose(frames.frd_to_flu([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])


def test_level_north_heading_is_yaw_ninety_degrees():
    q_ned = frames.euler_to_quat(0.0, 0.0, 0.0)
    q_enu = frames.quat_ned_frd_to_enu_flu(q_ned)
    # FLU body of an aircraft heading north, level: yaw +90 deg about ENU z.
    assert_allclose(q_enu, [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)], atol=1e-12)
    assert frames.heading_to_yaw(0.0) == np.pi / 2


@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_conversion_maps_body_axes_consistently(phi, theta, psi):
    q_ned = frames.euler_to_quat(phi, theta, psi)
    q_enu = frames.quat_ned_frd_to_enu_flu(q_ned)
    body = np.array([0.3, -1.2, 0.7])  # any FRD body vector
    world_via_ned = frames.ned_to_enu(_rotation(q_ned) @ body)
    world_via_enu = _rotation(q_enu) @ frames.frd_to_flu(body)
    assert_allclose(world_via_enu, world_via_ned, atol=1e-9)
    assert_allclose(frames.quat_enu_flu_to_ned_frd(q_enu), q_ned * np.sign(q_ned[0]), atol=1e-9)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_euler_round_trip(phi, theta, psi):
    assert_allclose(frames.quat_to_euler(frames.euler_to_quat(phi, theta, psi)),
                    [phi, theta, psi], atol=1e-9)


@given(st.floats(-50.0, 50.0))
def test_wrap_angle_range_and_equivalence(a):
    w = frames.wrap_angle(a)
    assert -np.pi < w <= np.pi
    assert np.isclose(np.cos(w), np.cos(a)) and np.isclose(np.sin(w), np.sin(a))
