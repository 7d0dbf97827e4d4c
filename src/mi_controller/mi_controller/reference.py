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

from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field

import numpy as np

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
        return float(np.linalg.norm(self.velocity))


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
        for name, value in (('_velocity', velocity), ('_rows', rows)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, '_times', arrays['time'].tolist())

    @property
    def duration(self) -> float:
        """Plan time spanned by the samples [s]."""
        return float(self.time[-1] - self.time[0])

    def sample(self, t: float) -> ReferencePoint:
        """The reference at plan time `t` [s] (interpolated; held or extrapolated outside)."""
        times = self._times
        i = min(max(bisect_right(times, t) - 1, 0), len(times) - 2)
        f = min(max((t - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)
        row = (1.0 - f) * self._rows[i] + f * self._rows[i + 1]
        if t > times[-1]:
            position = self.position[-1] + self._velocity[-1] * (t - times[-1])
        elif t < times[0]:
            position = self.position[0] + self._velocity[0] * (t - times[0])
        else:
            position = row[0:3]
        state = row[6:15]
        state[ANGLE_COLUMNS] = wrap_angle(state[ANGLE_COLUMNS])
        return ReferencePoint(
            time=float(t), position=position, velocity=row[3:6], state=state,
            controls=row[17:21], course=wrap_angle(float(row[15])),
            flight_path=float(row[16]))

    def closest_time(self, position: np.ndarray, t: float, window: float) -> float:
        """Plan time of the path point closest to `position` (NED [m]) within `t +- window` [s].

        The path is the polyline through the samples, extended along the end velocities past
        either end; searching only near `t` keeps the match on the right pass of a path that
        crosses itself (loops, circles).
        """
        times, points = self.time, self.position
        lo = max(bisect_right(self._times, t - window) - 1, 0)
        hi = min(bisect_left(self._times, t + window) + 1, len(times))
        seg_times, seg_points = times[lo:hi], points[lo:hi]
        head_times, head_points, tail_times, tail_points = [], [], [], []
        if t + window > times[-1]:
            end = max(t + window, times[-1] + 1e-3)
            tail_times, tail_points = [end], [points[-1] + self._velocity[-1] * (end - times[-1])]
        if t - window < times[0]:
            start = min(t - window, times[0] - 1e-3)
            head_times = [start]
            head_points = [points[0] + self._velocity[0] * (start - times[0])]
        if head_times or tail_times:  # one concatenation each (np.insert is 10x its cost)
            seg_times = np.concatenate([head_times, seg_times, tail_times])
            seg_points = np.concatenate([np.reshape(head_points, (-1, 3)), seg_points,
                                         np.reshape(tail_points, (-1, 3))])
        if len(seg_times) < 2:
            return min(max(float(t), float(times[0])), float(times[-1]))
        seg = np.diff(seg_points, axis=0)
        rel = np.asarray(position, dtype=float) - seg_points[:-1]
        length2 = np.maximum(np.einsum('ij,ij->i', seg, seg), 1e-12)
        s = np.clip(np.einsum('ij,ij->i', rel, seg) / length2, 0.0, 1.0)
        miss = rel - s[:, None] * seg
        k = int(np.argmin(np.einsum('ij,ij->i', miss, miss)))
        return float(seg_times[k] + s[k] * (seg_times[k + 1] - seg_times[k]))
