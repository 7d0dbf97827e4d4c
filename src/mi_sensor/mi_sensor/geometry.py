"""2-D obstacles and vectorised collision queries in the core frame (x north, y east) [m].

The paper's obstacles (Sec. IV.C-D) are vertical cylinders and vertical walls, unbounded in height,
so only the horizontal position matters: a cylinder is a `Circle`, a wall a `Segment`.

Clearance of a point: for a circle the distance to its centre minus its radius (negative inside),
for a wall the distance to the segment. A point collides when its clearance is <= the bumper
distance >= 0 [m] (the paper's margin for tracking errors, Sec. IV.C).

Path checks are continuous: a path is the polyline through its samples, and every piece between two
consecutive samples is tested against every obstacle (segment-to-circle and segment-to-segment
distance), so no sample spacing can tunnel through a thin wall. Between the samples of a curved
primitive the chord leaves the arc by at most its sagitta c^2 / (8 R): 2.6 mm for 1 m spacing on
the 49 m radius of a 45 deg bank turn at 22 m/s, far below any bumper.

`ObstacleSet` packs the obstacles into arrays once (again only after `add`) and keeps a bounding
box per obstacle, so a query first drops the obstacles whose box, grown by the bumper, misses the
box of the query points. Collision tests compare squared distances (no square roots), and
`first_collisions` checks many paths (e.g. every primitive leaving a search node) in one call.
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


def _point_circle_dist2(points: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Squared distance (N, M) [m^2] of points (N, 2) to circle centres (M, 2)."""
    dx = points[:, 0:1] - centers[:, 0]
    dy = points[:, 1:2] - centers[:, 1]
    return dx * dx + dy * dy


def _point_segment_dist2(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Squared distance (N, K) [m^2] of points (N, 2) to segments starts (K, 2) -> ends (K, 2).

    Zero-length segments are allowed (the distance to their point): path pieces between repeated
    samples are such segments.
    """
    ax, ay = starts[:, 0], starts[:, 1]
    dx, dy = ends[:, 0] - ax, ends[:, 1] - ay
    len2 = dx * dx + dy * dy
    rx = points[:, 0:1] - ax
    ry = points[:, 1:2] - ay
    dot = rx * dx + ry * dy
    # A division, not a product with 1 / len2: a point on the segment then gets exactly 0.
    t = np.divide(dot, len2, out=np.zeros_like(dot), where=len2 > 0.0)
    np.clip(t, 0.0, 1.0, out=t)
    ex = rx - t * dx
    ey = ry - t * dy
    return ex * ex + ey * ey


def _segment_segment_dist2(p0: np.ndarray, p1: np.ndarray, starts: np.ndarray,
                           ends: np.ndarray) -> np.ndarray:
    """Squared distance (N, K) [m^2] between segments p0 -> p1 (N, 2) and starts -> ends (K, 2).

    Zero where they cross; otherwise the least of the four end-point-to-segment distances
    (touching and collinear-overlap cases put an end point on the other segment).
    """
    d2 = np.minimum(_point_segment_dist2(p0, starts, ends), _point_segment_dist2(p1, starts, ends))
    np.minimum(d2, _point_segment_dist2(starts, p0, p1).T, out=d2)
    np.minimum(d2, _point_segment_dist2(ends, p0, p1).T, out=d2)
    wx, wy = ends[:, 0] - starts[:, 0], ends[:, 1] - starts[:, 1]
    px, py = p1[:, 0:1] - p0[:, 0:1], p1[:, 1:2] - p0[:, 1:2]
    # Each segment's end points strictly on opposite sides of the other's line: a crossing.
    o1 = wx * (p0[:, 1:2] - starts[:, 1]) - wy * (p0[:, 0:1] - starts[:, 0])
    o2 = wx * (p1[:, 1:2] - starts[:, 1]) - wy * (p1[:, 0:1] - starts[:, 0])
    o3 = px * (starts[:, 1] - p0[:, 1:2]) - py * (starts[:, 0] - p0[:, 0:1])
    o4 = px * (ends[:, 1] - p0[:, 1:2]) - py * (ends[:, 0] - p0[:, 0:1])
    d2[(o1 * o2 < 0.0) & (o3 * o4 < 0.0)] = 0.0
    return d2


def point_circle_clearance(points: np.ndarray, centers: np.ndarray,
                           radii: np.ndarray) -> np.ndarray:
    """Clearance (N, M) [m] of points (N, 2) to circles: centres (M, 2), radii (M,); < 0 inside."""
    return np.sqrt(_point_circle_dist2(points, centers)) - radii


def point_segment_distance(points: np.ndarray, starts: np.ndarray,
                           ends: np.ndarray) -> np.ndarray:
    """Distance (N, K) [m] of points (N, 2) to segments from starts (K, 2) to ends (K, 2)."""
    return np.sqrt(_point_segment_dist2(points, starts, ends))


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, starts: np.ndarray,
                             ends: np.ndarray) -> np.ndarray:
    """Distance (N, K) [m] between segments p0 -> p1 (N, 2 each) and starts -> ends (K, 2 each)."""
    return np.sqrt(_segment_segment_dist2(p0, p1, starts, ends))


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
        if not margin >= 0.0:
            raise ValueError(f'bumper must be >= 0 m, got {margin}')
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

    def _points_hit(self, p: np.ndarray, ci: np.ndarray, si: np.ndarray,
                    bumper: float) -> np.ndarray:
        hit = np.zeros(p.shape[0], dtype=bool)
        if ci.size:
            reach = self._radii[ci] + bumper
            hit |= (_point_circle_dist2(p, self._centers[ci]) <= reach * reach).any(axis=1)
        if si.size:
            hit |= (_point_segment_dist2(p, self._starts[si], self._ends[si])
                    <= bumper * bumper).any(axis=1)
        return hit

    def _pieces_hit(self, p0: np.ndarray, p1: np.ndarray, ci: np.ndarray, si: np.ndarray,
                    bumper: float) -> np.ndarray:
        hit = np.zeros(p0.shape[0], dtype=bool)
        if ci.size:
            reach = self._radii[ci] + bumper
            hit |= (_point_segment_dist2(self._centers[ci], p0, p1).T
                    <= reach * reach).any(axis=1)
        if si.size:
            hit |= (_segment_segment_dist2(p0, p1, self._starts[si], self._ends[si])
                    <= bumper * bumper).any(axis=1)
        return hit

    def collides(self, points: np.ndarray, bumper: float = 0.0) -> np.ndarray:
        """Whether each point (N,) is within bumper [m] of an obstacle (clearance <= bumper)."""
        p = as_points(points)
        if not self._by_id or p.shape[0] == 0:
            return np.zeros(p.shape[0], dtype=bool)
        return self._points_hit(p, *self._candidates(p, bumper), bumper)

    def swept_collides(self, path: np.ndarray, bumper: float = 0.0) -> np.ndarray:
        """Whether each piece between consecutive samples (N-1,) comes within bumper [m]."""
        p = as_points(path)
        if not self._by_id or p.shape[0] < 2:
            return np.zeros(max(p.shape[0] - 1, 0), dtype=bool)
        return self._pieces_hit(p[:-1], p[1:], *self._candidates(p, bumper), bumper)

    def first_collisions(self, paths: np.ndarray, bumper: float = 0.0) -> np.ndarray:
        """First colliding sample (P,) of each of P paths (P, S, 2 or 3); -1 where clear.

        Sample 0 counts when it collides itself; sample i > 0 when the piece from sample i-1 to
        i comes within bumper [m] (continuous check, see the module docstring). One call for all
        the primitives leaving a search node shares the prefilter and the NumPy overhead.
        """
        paths = np.asarray(paths, dtype=float)
        if paths.ndim != 3 or paths.shape[2] < 2:
            raise ValueError(f'paths must have shape (P, S, 2) or (P, S, 3), got {paths.shape}')
        n_paths, n_samples = paths.shape[:2]
        first = np.full(n_paths, -1, dtype=np.int64)
        if not self._by_id or n_paths == 0 or n_samples == 0:
            return first
        paths = paths[..., :2]
        ci, si = self._candidates(paths.reshape(-1, 2), bumper)
        if not (ci.size or si.size):
            return first
        hits = np.empty((n_paths, n_samples), dtype=bool)
        hits[:, 0] = self._points_hit(paths[:, 0], ci, si, bumper)
        if n_samples > 1:
            hits[:, 1:] = self._pieces_hit(paths[:, :-1].reshape(-1, 2),
                                           paths[:, 1:].reshape(-1, 2), ci, si,
                                           bumper).reshape(n_paths, n_samples - 1)
        any_hit = hits.any(axis=1)
        first[any_hit] = hits[any_hit].argmax(axis=1)
        return first

    def first_collision(self, path: np.ndarray, bumper: float = 0.0) -> int | None:
        """Index of the first sample that collides or whose piece from the previous sample does
        (a collision strictly between samples i-1 and i reports i); None when clear."""
        first = int(self.first_collisions(as_points(path)[np.newaxis], bumper)[0])
        return None if first < 0 else first
