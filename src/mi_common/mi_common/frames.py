"""The one place that converts between the core frames (NED/FRD) and the ROS frames (ENU/FLU).

Core code (flight model, controller, planner, sensor) works in world NED and body FRD, as the paper
and the aerospace literature do. Topics use REP-103: world ENU (`map`) and body FLU (`base_link`).
Every conversion module calls these functions; nothing else swaps axes or flips signs.
"""

import math

import numpy as np

# Rotation from NED to ENU coordinates, as a unit quaternion [w, x, y, z] (a proper rotation:
# swap x and y, negate z). Its matrix is its own inverse.
_Q_ENU_FROM_NED = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])
# Rotation from FLU to FRD body coordinates: pi about the forward axis.
_Q_FRD_FROM_FLU = np.array([0.0, 1.0, 0.0, 0.0])


def ned_to_enu(vector: np.ndarray) -> np.ndarray:
    """World vector(s) NED -> ENU; shape (..., 3). Positions [m] or velocities [m/s]."""
    v = np.asarray(vector, dtype=float)
    if v.ndim == 1:  # one vector (every message): a third of np.stack's time
        return np.array((v[1], v[0], -v[2]))
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_to_ned(vector: np.ndarray) -> np.ndarray:
    """World vector(s) ENU -> NED; shape (..., 3)."""
    return ned_to_enu(vector)  # the axis swap is an involution


def frd_to_flu(vector: np.ndarray) -> np.ndarray:
    """Body vector(s) FRD -> FLU; shape (..., 3). Body rates [rad/s] or body velocities [m/s]."""
    v = np.asarray(vector, dtype=float)
    if v.ndim == 1:
        return np.array((v[0], -v[1], -v[2]))
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def flu_to_frd(vector: np.ndarray) -> np.ndarray:
    """Body vector(s) FLU -> FRD; shape (..., 3)."""
    return frd_to_flu(vector)


def heading_to_yaw(heading: np.ndarray | float) -> np.ndarray | float:
    """Aerospace heading psi [rad] (clockwise from north) -> REP-103 yaw [rad] (CCW from east)."""
    return wrap_angle(np.pi / 2 - np.asarray(heading, dtype=float))


def yaw_to_heading(yaw: np.ndarray | float) -> np.ndarray | float:
    """REP-103 yaw [rad] (CCW from east) -> aerospace heading psi [rad] (clockwise from north)."""
    return wrap_angle(np.pi / 2 - np.asarray(yaw, dtype=float))


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angle(s) [rad] to (-pi, pi]."""
    if isinstance(angle, float):  # a float (np.float64 too): Python's % is NumPy's mod, bit
        return math.pi - (math.pi - angle) % (2 * math.pi)  # for bit, at a tenth of the time
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def quat_multiply(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton product q1 * q2 of quaternions [w, x, y, z]."""
    w1, x1, y1, z1 = q1
    w2, x2, y2, z2 = q2
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def quat_ned_frd_to_enu_flu(q_ned_frd: np.ndarray) -> np.ndarray:
    """Attitude quaternion [w, x, y, z] of FRD in NED -> of FLU in ENU (REP-103 orientation)."""
    q = quat_multiply(quat_multiply(_Q_ENU_FROM_NED, np.asarray(q_ned_frd, float)),
                      _Q_FRD_FROM_FLU)
    return q if q[0] >= 0 else -q


def quat_enu_flu_to_ned_frd(q_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude quaternion [w, x, y, z] of FLU in ENU -> of FRD in NED."""
    q_inv = _Q_ENU_FROM_NED * np.array([1.0, -1.0, -1.0, -1.0])
    q = quat_multiply(quat_multiply(q_inv, np.asarray(q_enu_flu, float)), _Q_FRD_FROM_FLU)
    return q if q[0] >= 0 else -q


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """3-2-1 Euler angles (roll, pitch, heading) [rad] -> body-to-world quaternion [w x y z]."""
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """Body-to-world quaternion [w x y z] -> 3-2-1 Euler angles (roll, pitch, heading) [rad]."""
    w, x, y, z = np.asarray(q, dtype=float).tolist()  # Python floats: NumPy's bits, faster
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi
