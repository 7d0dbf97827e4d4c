"""2-D obstacles and vectorised collision queries in the core frame (x north, y east) [m].

The paper's obstacles (Sec. IV.C-D) are vertical cylinders and vertical walls, unbounded in height,
so only the horizontal position matters: a cylinder is a `Circle`, a wall a `Segment`.

Clearance of a point: for a circle the distance to its centre minus its radius (negative inside),
for a wall the distance to the segment. A point collides when its clearance is <= the bumper
distance [m] (the paper's margin for tracking errors, Sec. IV.C).

Path checks are continuous: a path is the polyline through its samples, and every piece between two
consecutive samples is tested against every obstacle (segment-to-circle and segment-to-segment
distance), so no sample spacing can tunnel through a thin wall. Between the samples of a curved
primitive the chord leaves the arc by at most its sagitta c^2 / (8 R): 2.6 mm for 1 m spacing on
the 49 m radius of a 45 deg bank turn at 22 m/s, far below any bumper.

`ObstacleSet` packs the obstacles into arrays once (again only after `add`) and keeps a bounding
box per obstacle, so a query first drops the obstacles whose box, grown by the bumper, misses the
box of the query points.
"""

import math
import numbers
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from mi_sensor.errors import InvalidObstacleError

# Walls shorter than this are zero-length [m]: their direction is undefined.
MIN_SEGMENT_LENGTH = 1e-6
# Obstacle ids travel as uint32 in mi_interfaces/Obstacle.
MAX_ID = 2**32 - 1


def _check_id(kind: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidObstacleError(f'{kind} id: must be an integer, got {value!r}')
    if not 0 <= value <= MAX_ID:
        raise InvalidObstacleError(f'{kind} id: must be in [0, {MAX_ID}], got {value}')


def _check_finite(kind: str, obstacle_id: int, names: tuple[str, ...], values: tuple) -> None:
    for name, value in zip(names, values, strict=True):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise InvalidObstacleError(
                f'{kind} {obstacle_id}: {name} must be a number, got {value!r}')
        if not math.isfinite(value):
            raise InvalidObstacleError(f'{kind} {obstacle_id}: {name} must be finite, got {value}')


@dataclass(frozen=True)
class Circle:
    """A vertical cylinder: centre (cx, cy) [m] in the core frame (north, east), radius [m] > 0."""

    id: int
    cx: float
    cy: float
    radius: float

    def __post_init__(self) -> None:
        _check_id('circle', self.id)
        _check_finite('circle', self.id, ('cx', 'cy', 'radius'),
                      (self.cx, self.cy, self.radius))
        if self.radius <= 0.0:
            raise InvalidObstacleError(
                f'circle {self.id}: radius must be > 0 m, got {self.radius}')

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned box (x_min, y_min, x_max, y_max) [m]."""
        r = self.radius
        return (self.cx - r, self.cy - r, self.cx + r, self.cy + r)


@dataclass(frozen=True)
class Segment:
    """A vertical wall from (x0, y0) to (x1, y1) [m] in the core frame (north, east); no width."""

    id: int
    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        _check_id('segment', self.id)
        _check_finite('segment', self.id, ('x0', 'y0', 'x1', 'y1'),
                      (self.x0, self.y0, self.x1, self.y1))
        if self.length < MIN_SEGMENT_LENGTH:
            raise InvalidObstacleError(
                f'segment {self.id}: zero length (end points ({self.x0}, {self.y0}) and '
                f'({self.x1}, {self.y1}) closer than {MIN_SEGMENT_LENGTH} m)')

    @property
    def length(self) -> float:
        """Wall length [m]."""
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned box (x_min, y_min, x_max, y_max) [m]."""
        return (min(self.x0, self.x1), min(self.y0, self.y1),
                max(self.x0, self.x1), max(self.y0, self.y1))


Obstacle = Circle | Segment


def as_points(points: np.ndarray) -> np.ndarray:
    """Points as a float array of shape (N, 2): (x, y) [m]; accepts (2,), (N, 2) or (N, 3)."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[np.newaxis, :]
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f'points must have shape (N, 2) or (N, 3), got {p.shape}')
    return p[:, :2]


def point_circle_clearance(points: np.ndarray, centers: np.ndarray,
                           radii: np.ndarray) -> np.ndarray:
    """Clearance (N, M) [m] of points (N, 2) to circles: centres (M, 2), radii (M,); < 0 inside."""
    diff = points[:, np.newaxis, :] - centers[np.newaxis, :, :]
    return np.hypot(diff[..., 0], diff[..., 1]) - radii[np.newaxis, :]


def point_segment_distance(points: np.ndarray, starts: np.ndarray,
                           ends: np.ndarray) -> np.ndarray:
    """Distance (N, K) [m] of points (N, 2) to segments from starts (K, 2) to ends (K, 2).

    Zero-length segments are allowed here (the distance to the point), since path pieces between
    repeated samples are such segments.
    """
    d = ends - starts
    len2 = np.einsum('kj,kj->k', d, d)
    rel = points[:, np.newaxis, :] - starts[np.newaxis, :, :]
    dot = rel[..., 0] * d[:, 0] + rel[..., 1] * d[:, 1]
    t = np.clip(np.divide(dot, len2, out=np.zeros_like(dot), where=len2 > 0.0), 0.0, 1.0)
    dx = rel[..., 0] - t * d[:, 0]
    dy = rel[..., 1] - t * d[:, 1]
    return np.hypot(dx, dy)


def _cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    return ax * by - ay * bx


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, starts: np.ndarray,
                             ends: np.ndarray) -> np.ndarray:
    """Distance (N, K) [m] between segments p0 -> p1 (N, 2 each) and starts -> ends (K, 2 each).

    Zero where they cross; otherwise the least of the four end-point-to-segment distances
    (touching and collinear-overlap cases put an end point on the other segment).
    """
    ends_to_walls = np.minimum(point_segment_distance(p0, starts, ends),
                               point_segment_distance(p1, starts, ends))
    walls_to_pieces = np.minimum(point_segment_distance(starts, p0, p1),
                                 point_segment_distance(ends, p0, p1)).T
    distance = np.minimum(ends_to_walls, walls_to_pieces)
    wx, wy = (ends - starts).T
    px, py = (p1 - p0).T
    # Signs of the cross products: each segment's end points on opposite sides of the other.
    o1 = _cross(wx, wy, p0[:, 0:1] - starts[:, 0], p0[:, 1:2] - starts[:, 1])
    o2 = _cross(wx, wy, p1[:, 0:1] - starts[:, 0], p1[:, 1:2] - starts[:, 1])
    o3 = _cross(px[:, np.newaxis], py[:, np.newaxis],
                starts[:, 0] - p0[:, 0:1], starts[:, 1] - p0[:, 1:2])
    o4 = _cross(px[:, np.newaxis], py[:, np.newaxis],
                ends[:, 0] - p0[:, 0:1], ends[:, 1] - p0[:, 1:2])
    crossing = (o1 * o2 < 0.0) & (o3 * o4 < 0.0)
    distance[crossing] = 0.0
    return distance


class ObstacleSet:
    """Obstacles packed into arrays for vectorised queries; ids are unique within a set.

    Query columns are ordered as `ids`: circles by id, then segments by id. Points are (x, y) [m]
    in the core frame; an (N, 3) NED array may be passed, its z is ignored.
    """

    def __init__(self, obstacles: Iterable[Obstacle] = ()) -> None:
        self._by_id: dict[int, Obstacle] = {}
        self._packed = False
        for obstacle in obstacles:
            self.add(obstacle)

    def add(self, obstacle: Obstacle) -> None:
        """Insert an obstacle, or replace the one with the same id (a wall that grew)."""
        if not isinstance(obstacle, Circle | Segment):
            raise InvalidObstacleError(
                f'expected a Circle or a Segment, got {type(obstacle).__name__}')
        self._by_id[obstacle.id] = obstacle
        self._packed = False

    def get(self, obstacle_id: int) -> Obstacle | None:
        """The obstacle with this id, or None."""
        return self._by_id.get(obstacle_id)

    def __len__(self) -> int:
        return len(self._by_id)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(self.obstacles)

    def __contains__(self, obstacle_id: object) -> bool:
        return obstacle_id in self._by_id

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """All obstacles ordered by id."""
        return tuple(self._by_id[k] for k in sorted(self._by_id))

    def _pack(self) -> None:
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        segments = [o for o in self.obstacles if isinstance(o, Segment)]
        self._ids = np.array([o.id for o in circles + segments], dtype=np.int64)
        self._n_circles = len(circles)
        self._centers = np.array([(c.cx, c.cy) for c in circles], dtype=float).reshape(-1, 2)
        self._radii = np.array([c.radius for c in circles], dtype=float)
        self._starts = np.array([(s.x0, s.y0) for s in segments], dtype=float).reshape(-1, 2)
        self._ends = np.array([(s.x1, s.y1) for s in segments], dtype=float).reshape(-1, 2)
        self._bounds = np.array([o.bounds for o in circles + segments],
                                dtype=float).reshape(-1, 4)
        self._packed = True

    @property
    def ids(self) -> np.ndarray:
        """Obstacle ids in query-column order (circles, then segments), shape (M,)."""
        if not self._packed:
            self._pack()
        return self._ids

    def _candidates(self, points: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the circles and segments whose box grown by margin meets the points' box."""
        if not self._packed:
            self._pack()
        lo = points.min(axis=0) - margin
        hi = points.max(axis=0) + margin
        b = self._bounds
        near = (b[:, 0] <= hi[0]) & (b[:, 2] >= lo[0]) & (b[:, 1] <= hi[1]) & (b[:, 3] >= lo[1])
        index = np.flatnonzero(near)
        split = np.searchsorted(index, self._n_circles)
        return index[:split], index[split:] - self._n_circles

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Clearance (N, M) [m] of each point to each obstacle, columns as `ids` (no prefilter)."""
        p = as_points(points)
        if not self._packed:
            self._pack()
        return np.hstack([point_circle_clearance(p, self._centers, self._radii),
                          point_segment_distance(p, self._starts, self._ends)])

    def min_clearance(self, points: np.ndarray) -> np.ndarray:
        """Least clearance (N,) [m] of each point to any obstacle; +inf for an empty set."""
        c = self.clearance(points)
        return c.min(axis=1) if c.shape[1] else np.full(c.shape[0], np.inf)

    def collides(self, points: np.ndarray, bumper: float = 0.0) -> np.ndarray:
        """Whether each point (N,) is within bumper [m] of an obstacle (clearance <= bumper)."""
        p = as_points(points)
        hit = np.zeros(p.shape[0], dtype=bool)
        if not self._by_id or p.shape[0] == 0:
            return hit
        ci, si = self._candidates(p, bumper)
        if ci.size:
            hit |= (point_circle_clearance(p, self._centers[ci], self._radii[ci])
                    <= bumper).any(axis=1)
        if si.size:
            hit |= (point_segment_distance(p, self._starts[si], self._ends[si])
                    <= bumper).any(axis=1)
        return hit

    def swept_collides(self, path: np.ndarray, bumper: float = 0.0) -> np.ndarray:
        """Whether each piece between consecutive samples (N-1,) comes within bumper [m]."""
        p = as_points(path)
        hit = np.zeros(max(p.shape[0] - 1, 0), dtype=bool)
        if not self._by_id or hit.size == 0:
            return hit
        ci, si = self._candidates(p, bumper)
        p0, p1 = p[:-1], p[1:]
        if ci.size:
            hit |= (point_segment_distance(self._centers[ci], p0, p1).T - self._radii[ci]
                    <= bumper).any(axis=1)
        if si.size:
            hit |= (segment_segment_distance(p0, p1, self._starts[si], self._ends[si])
                    <= bumper).any(axis=1)
        return hit

    def first_collision(self, path: np.ndarray, bumper: float = 0.0) -> int | None:
        """Index of the first sample that collides or whose piece from the previous sample does.

        The polyline through the samples is checked continuously (`swept_collides`); a collision
        strictly between samples i-1 and i reports i. None when the whole path is clear.
        """
        p = as_points(path)
        if p.shape[0] == 0:
            return None
        if self.collides(p[:1], bumper)[0]:
            return 0
        swept = self.swept_collides(p, bumper)
        return int(np.argmax(swept)) + 1 if swept.any() else None
