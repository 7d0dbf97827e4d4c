"""The reference trajectory the controller tracks: what a MotionPlan carries, as arrays.

Samples are taken at increasing plan times (a MotionPlan spaces them evenly). World frame NED [m],
the eq. 1 state `[alpha beta phi theta psi u p q r]` (rad, m/s, rad/s; FRD body, NED attitude) and
feed-forward controls `[elevator aileron rudder throttle]` (ControlSurfaces.msg conventions).
Between samples everything is interpolated linearly in time, angles along the shorter arc; before
the first and after the last sample the states and controls are held and the position continues
along the end velocity (plans start and end in trims). The path tangent L1 guidance needs
(inertial velocity, course and flight-path angle) is derived once from the sampled positions; the
path's curvature reaches the controller through the reference roll, pitch and body rates.

In a steady wind known to the planner the reference already drifts with it (mi_planner.plan):
positions, and the velocity, course and flight-path angle derived from them, are the ground
path's, while the eq. 1 states (attitude, air-relative alpha, beta, u) stay the library's. So the
controller crabs into the wind without a wind of its own; the turbulence stays unknown to it.
"""

import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from mi_common.frames import wrap_angle
from mi_controller.errors import ControllerError

# Columns of the eq. 1 state that are angles: alpha, beta, phi, theta, psi.
ANGLE_COLUMNS = slice(0, 5)


@dataclass(frozen=True)
class ReferencePoint:
    """The reference at one plan time, with the path's local geometry.

    `course` [rad] is the direction of the horizontal velocity, clockwise from north;
    `flight_path` [rad] the climb angle of the velocity (positive up).
    """

    time: float
    position: np.ndarray      # (3,) NED [m]
    velocity: np.ndarray      # (3,) NED [m/s], from the sampled positions
    state: np.ndarray         # (9,) eq. 1 state, angles wrapped to (-pi, pi]
    controls: np.ndarray      # (4,) feed-forward controls
    course: float
    flight_path: float

    @property
    def speed(self) -> float:
        """Inertial speed along the path [m/s]."""
        vn, ve, vd = self.velocity.tolist()
        return math.sqrt(vn * vn + ve * ve + vd * vd)  # np.linalg.norm's bits


@dataclass(frozen=True)
class Reference:
    """A sampled reference: time (N,) [s], position (N, 3) NED [m], state (N, 9), controls (N, 4).

    The arrays are copied and made read-only; see the module docstring for the conventions.
    """

    time: np.ndarray
    position: np.ndarray
    state: np.ndarray
    controls: np.ndarray
    _velocity: np.ndarray = field(init=False, repr=False, compare=False)
    # per sample [position 3, velocity 3, unwrapped state 9, course, flight path, controls 4]:
    # one interpolation per `sample` instead of five
    _rows: np.ndarray = field(init=False, repr=False, compare=False)
    _times: list = field(init=False, repr=False, compare=False)  # `time` as floats, to bisect
    # the polyline's segments (N - 1, 3) [m] and their squared lengths (floored), for
    # `closest_time`
    _segments: np.ndarray = field(init=False, repr=False, compare=False)
    _length2: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = {}
        for name, width in (('time', None), ('position', 3), ('state', 9), ('controls', 4)):
            value = np.array(getattr(self, name), dtype=float)
            expected = (value.shape[0],) if width is None else (value.shape[0], width)
            if value.ndim != len(expected) or value.shape != expected:
                wanted = '(N,)' if width is None else f'(N, {width})'
                raise ControllerError(
                    f'reference {name} has shape {value.shape}, expected {wanted}')
            if not np.all(np.isfinite(value)):
                raise ControllerError(f'reference {name} holds non-finite values')
            value.setflags(write=False)
            arrays[name] = value
        n = arrays['time'].shape[0]
        if n < 2:
            raise ControllerError(f'a reference needs at least 2 samples, got {n}')
        if any(a.shape[0] != n for a in arrays.values()):
            raise ControllerError('reference arrays differ in length: '
                                  + ', '.join(f'{k} {v.shape[0]}' for k, v in arrays.items()))
        if np.any(np.diff(arrays['time']) <= 0):
            raise ControllerError('reference times must increase strictly')
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        unwrapped = arrays['state'].copy()
        unwrapped[:, ANGLE_COLUMNS] = np.unwrap(unwrapped[:, ANGLE_COLUMNS], axis=0)
        velocity = np.gradient(arrays['position'], arrays['time'], axis=0)
        horizontal = np.hypot(velocity[:, 0], velocity[:, 1])
        course = np.unwrap(np.arctan2(velocity[:, 1], velocity[:, 0]))
        flight_path = np.arctan2(-velocity[:, 2], horizontal)
        rows = np.column_stack([arrays['position'], velocity, unwrapped, course, flight_path,
                                arrays['controls']])
        segments = np.diff(arrays['position'], axis=0)
        length2 = _floored_length2(segments)
        for name, value in (('_velocity', velocity), ('_rows', rows), ('_segments', segments),
                            ('_length2', length2)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, '_times', arrays['time'].tolist())

    @property
    def duration(self) -> float:
        """Plan time spanned by the samples [s]."""
        return float(self.time[-1] - self.time[0])

    def _interval(self, t: float) -> tuple[int, float]:
        """The sample interval i holding plan time `t` [s] and the fraction f along it (the
        end intervals, f clamped to [0, 1], outside the samples)."""
        times = self._times
        i = min(max(bisect_right(times, t) - 1, 0), len(times) - 2)
        return i, min(max((t - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)

    def _extrapolated(self, t: float) -> np.ndarray | None:
        """The position (3,) NED [m] at a plan time `t` [s] outside the samples, else None."""
        times = self._times
        if t > times[-1]:
            return self.position[-1] + self._velocity[-1] * (t - times[-1])
        if t < times[0]:
            return self.position[0] + self._velocity[0] * (t - times[0])
        return None

    def sample(self, t: float) -> ReferencePoint:
        """The reference at plan time `t` [s] (interpolated; held or extrapolated outside)."""
        i, f = self._interval(t)
        row = (1.0 - f) * self._rows[i] + f * self._rows[i + 1]
        position = self._extrapolated(t)
        state = row[6:15]
        state[ANGLE_COLUMNS] = [wrap_angle(a) for a in state[ANGLE_COLUMNS].tolist()]
        return ReferencePoint(
            time=float(t), position=row[0:3] if position is None else position,
            velocity=row[3:6], state=state, controls=row[17:21],
            course=wrap_angle(float(row[15])), flight_path=float(row[16]))

    def position_at(self, t: float) -> np.ndarray:
        """`sample(t).position` (3,) NED [m], without the rest of the sample."""
        position = self._extrapolated(t)
        if position is not None:
            return position
        i, f = self._interval(t)
        return (1.0 - f) * self.position[i] + f * self.position[i + 1]

    def closest_time(self, position: np.ndarray, t: float, window: float) -> float:
        """Plan time of the path point closest to `position` (NED [m]) within `t +- window` [s].

        The path is the polyline through the samples, extended along the end velocities past
        either end; searching only near `t` keeps the match on the right pass of a path that
        crosses itself (loops, circles). Ties go to the earliest segment.
        """
        times = self._times
        lo = max(bisect_right(times, t - window) - 1, 0)
        hi = min(bisect_left(times, t + window) + 1, len(times))
        return _closest_time(np.asarray(position, dtype=float), self.time, self.position,
                             self._velocity, self._segments, self._length2, lo, hi, float(t),
                             float(window))


@njit(cache=True, inline='always')
def _dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """a . b of 3-vectors summed as np.einsum('ij,ij->i') sums a row, (a0 b0 + a2 b2) + a1 b1
    (the same bits as the vectorised form of the search)."""
    return (a0 * b0 + a2 * b2) + a1 * b1


def _floored_length2(segments: np.ndarray) -> np.ndarray:
    """Squared lengths (M,) of segments (M, 3), at least 1e-12 (no division by zero)."""
    return np.maximum(np.einsum('ij,ij->i', segments, segments), 1e-12)


@njit(cache=True, inline='always')
def _on_segment(p0, p1, p2, a0, a1, a2, g0, g1, g2, length2):
    """Squared distance [m^2] from p to segment a + s g, s in [0, 1], and that s."""
    r0, r1, r2 = p0 - a0, p1 - a1, p2 - a2
    s = min(max(_dot3(r0, r1, r2, g0, g1, g2) / length2, 0.0), 1.0)
    m0, m1, m2 = r0 - s * g0, r1 - s * g1, r2 - s * g2
    return _dot3(m0, m1, m2, m0, m1, m2), s


@njit(cache=True)
def _closest_time(position, times, points, velocity, segments, length2, lo, hi, t, window):
    """`Reference.closest_time` over the segments lo .. hi - 2 and the end extensions."""
    p0, p1, p2 = position[0], position[1], position[2]
    best_d2, best_t0, best_t1, best_s, found = np.inf, 0.0, 0.0, 0.0, False
    if t - window < times[0]:  # the extension before the first sample
        start = min(t - window, times[0] - 1e-3)
        h = start - times[0]
        a0 = points[0, 0] + velocity[0, 0] * h
        a1 = points[0, 1] + velocity[0, 1] * h
        a2 = points[0, 2] + velocity[0, 2] * h
        g0, g1, g2 = points[0, 0] - a0, points[0, 1] - a1, points[0, 2] - a2
        d2, s = _on_segment(p0, p1, p2, a0, a1, a2, g0, g1, g2,
                            max(_dot3(g0, g1, g2, g0, g1, g2), 1e-12))
        best_d2, best_t0, best_t1, best_s, found = d2, start, times[0], s, True
    for k in range(lo, hi - 1):
        d2, s = _on_segment(p0, p1, p2, points[k, 0], points[k, 1], points[k, 2],
                            segments[k, 0], segments[k, 1], segments[k, 2], length2[k])
        if d2 < best_d2 or not found:
            best_d2, best_t0, best_t1, best_s, found = d2, times[k], times[k + 1], s, True
    n = times.shape[0] - 1
    if t + window > times[n]:  # the extension past the last sample
        end = max(t + window, times[n] + 1e-3)
        h = end - times[n]
        g0, g1, g2 = velocity[n, 0] * h, velocity[n, 1] * h, velocity[n, 2] * h
        # the segment from the last sample to the extension's end point, as subtracted
        e0, e1, e2 = points[n, 0] + g0, points[n, 1] + g1, points[n, 2] + g2
        g0, g1, g2 = e0 - points[n, 0], e1 - points[n, 1], e2 - points[n, 2]
        d2, s = _on_segment(p0, p1, p2, points[n, 0], points[n, 1], points[n, 2], g0, g1, g2,
                            max(_dot3(g0, g1, g2, g0, g1, g2), 1e-12))
        if d2 < best_d2 or not found:
            best_d2, best_t0, best_t1, best_s, found = d2, times[n], end, s, True
    if not found:
        return min(max(t, times[0]), times[n])
    return best_t0 + best_s * (best_t1 - best_t0)
