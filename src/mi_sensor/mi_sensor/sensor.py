"""The range sensor of the paper (Sec. IV.A.2): obstacles within 100 m are seen and remembered.

Semantics, in the core frame (x north, y east) [m], with distances measured horizontally (the
obstacles are unbounded in height):

- A circle (cylinder) is revealed whole as soon as any part of it is within `sensing_range`: its
  full extent is inferred from the visible arc.
- A wall is revealed only where it lies inside the sensing disc. Its known part is the hull of the
  parts seen so far, so a wall seen partly grows as the aircraft moves along it. The hull never
  exceeds the true wall, so what is known is always a subset of the truth.
- A known obstacle keeps the id of the true obstacle; a growing wall keeps its id.
- `update` returns True when it saw something new: a new obstacle, or a known wall that grew by
  at least `wall_growth_step` or reached one of its true end points. Smaller growth is neither
  reported nor stored (it is picked up once the total reaches the step), which keeps a node from
  republishing the map at the state rate while a wall comes into view.
"""

import math
from dataclasses import dataclass

import numpy as np

from mi_sensor.errors import InvalidPositionError, SensorError
from mi_sensor.field import Field
from mi_sensor.geometry import MIN_SEGMENT_LENGTH, Circle, ObstacleSet, Segment


@dataclass(frozen=True)
class SensorSettings:
    """Range sensor settings; lengths [m]."""

    sensing_range: float = 100.0   # [m] horizontal detection radius (paper Sec. IV.A.2)
    wall_growth_step: float = 1.0  # [m] least growth of a partly seen wall that counts as news

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sensing_range) and self.sensing_range > 0.0):
            raise SensorError(f'sensor settings: sensing_range must be finite and > 0 m, '
                              f'got {self.sensing_range}')
        if not (math.isfinite(self.wall_growth_step) and self.wall_growth_step >= 0.0):
            raise SensorError(f'sensor settings: wall_growth_step must be finite and >= 0 m, '
                              f'got {self.wall_growth_step}')


def visible_interval(wall: Segment, x: float, y: float, sensing_range: float
                     ) -> tuple[float, float] | None:
    """Parameters [t0, t1] in [0, 1] of the part of wall (start + t (end - start)) within
    sensing_range [m] of (x, y) [m]; None when no part of positive length is."""
    dx, dy = wall.x1 - wall.x0, wall.y1 - wall.y0
    rx, ry = wall.x0 - x, wall.y0 - y
    a = dx * dx + dy * dy
    b = 2.0 * (dx * rx + dy * ry)
    c = rx * rx + ry * ry - sensing_range * sensing_range
    disc = b * b - 4.0 * a * c
    if disc <= 0.0:
        return None
    root = math.sqrt(disc)
    t0 = max(0.0, (-b - root) / (2.0 * a))
    t1 = min(1.0, (-b + root) / (2.0 * a))
    if (t1 - t0) * math.sqrt(a) < MIN_SEGMENT_LENGTH:
        return None
    return t0, t1


def _wall_part(wall: Segment, t0: float, t1: float) -> Segment:
    """The part of wall between parameters t0 < t1, with the true end points at 0 and 1."""
    dx, dy = wall.x1 - wall.x0, wall.y1 - wall.y0
    start = (wall.x0, wall.y0) if t0 == 0.0 else (wall.x0 + t0 * dx, wall.y0 + t0 * dy)
    end = (wall.x1, wall.y1) if t1 == 1.0 else (wall.x0 + t1 * dx, wall.y0 + t1 * dy)
    return Segment(wall.id, *start, *end)


class RangeSensor:
    """Emulated range sensor over a known field; remembers what it has seen (module docstring)."""

    def __init__(self, field: Field, settings: SensorSettings = SensorSettings()) -> None:
        self.settings = settings
        self._truth = field.obstacle_set()
        self._known = ObstacleSet()
        self._wall_seen: dict[int, tuple[float, float]] = {}
        self._revision = 0
        # Clearance is 1-Lipschitz in the position: obstacles out of range at `_anchor` stay out
        # until the aircraft has moved `_slack` [m] from it, so until then only `_near` (the
        # ids within range at the anchor, in column order) need looking at.
        self._anchor: np.ndarray | None = None
        self._slack = 0.0
        self._near: list[int] = []

    @property
    def known(self) -> ObstacleSet:
        """The obstacles seen so far (live: it changes on `update`; the planner reads it)."""
        return self._known

    @property
    def revision(self) -> int:
        """Number of updates that saw something new."""
        return self._revision

    def update(self, position: np.ndarray) -> bool:
        """Sense from position (x north, y east [, z down]) [m]; True when something new was seen.

        Raises InvalidPositionError for a non-finite or malformed position.
        """
        p = np.asarray(position, dtype=float).ravel()
        if p.shape[0] not in (2, 3) or not np.isfinite(p).all():
            raise InvalidPositionError(f'sensor position must be 2 or 3 finite numbers [m], '
                                       f'got {p.tolist()}')
        x, y = float(p[0]), float(p[1])
        news = False
        if not len(self._truth):
            return news
        if self._anchor is None or math.hypot(x - self._anchor[0],
                                              y - self._anchor[1]) >= self._slack:
            self._look_around(p[:2])
        for obstacle_id in self._near:
            obstacle = self._truth.get(obstacle_id)
            if isinstance(obstacle, Circle):
                if obstacle.id not in self._known:
                    self._known.add(obstacle)
                    news = True
            else:
                news |= self._see_wall(obstacle, x, y)
        if news:
            self._revision += 1
        return news

    def _look_around(self, point: np.ndarray) -> None:
        """Re-anchor at point (2,) [m]: which obstacles are within range, how far to the next."""
        clearance = self._truth.clearance(point)[0]
        within = clearance <= self.settings.sensing_range
        self._near = [int(i) for i in self._truth.ids[within]]
        far = clearance[~within]
        # less 1 um: the clearances' own rounding must not let an obstacle slip in unseen
        self._slack = (float(far.min()) - self.settings.sensing_range - 1e-6 if far.size
                       else math.inf)
        self._anchor = point.copy()

    def _see_wall(self, wall: Segment, x: float, y: float) -> bool:
        interval = visible_interval(wall, x, y, self.settings.sensing_range)
        if interval is None:
            return False
        old = self._wall_seen.get(wall.id)
        if old is not None:
            t0, t1 = min(old[0], interval[0]), max(old[1], interval[1])
            growth = (old[0] - t0 + t1 - old[1]) * wall.length
            reached_end = (t0 == 0.0 < old[0]) or (t1 == 1.0 > old[1])
            if not (reached_end or (growth > 0.0 and growth >= self.settings.wall_growth_step)):
                return False
            interval = (t0, t1)
        self._wall_seen[wall.id] = interval
        self._known.add(_wall_part(wall, *interval))
        return True
