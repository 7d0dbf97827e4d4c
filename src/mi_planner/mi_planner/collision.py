"""The planner's view of the known obstacles: packed arrays for swept checks of many path pieces.

A path piece is the straight segment between two consecutive primitive samples (NED, only x north
and y east matter: the obstacles are vertical columns and walls, mi_sensor.geometry). A piece
collides when it comes within the bumper distance [m] of an obstacle; checking every piece checks
every sample too (a sample is an end of a piece). The hot loops are numba kernels: `first_hit`
(is a path clear) and `edges_invalid` (place a search node's edges and check them, stopping at an
edge's first bad sample); which obstacles a colliding path meets is then found with mi_sensor's
vectorised distance functions. The search runs `mark_invalid`, the same check with a bounding
circle per edge first (`edge_bounds`): an edge whose circle lies inside the corridor and keeps
clear of every obstacle is valid without a look at its samples, and only the obstacles near its
circle are checked against its samples (the result is `edges_invalid`'s, bit for bit).

In a steady wind w (NED [m/s], mi_planner.plan's module docstring) an edge's sample placed at
time tau [s] after the edge's start lies at node + Rz(psi) relative + w tau: the kernels take
tau per sample and w, and an edge's bounding circle (over its tau in [0, T]) moves by w T / 2
and grows by |w_xy| T / 2. With w = 0 every added term is +0.0.
"""

import math

import numpy as np
from numba import njit

from mi_sensor.geometry import (
    Circle,
    ObstacleSet,
    point_segment_distance,
    segment_segment_distance,
)


class PackedObstacles:
    """Circles and walls of an ObstacleSet as arrays; ids (M,) circles first, then walls."""

    def __init__(self, obstacles: ObstacleSet) -> None:
        circles = [o for o in obstacles if isinstance(o, Circle)]
        walls = [o for o in obstacles if not isinstance(o, Circle)]
        self.centers = np.array([(c.cx, c.cy) for c in circles], float).reshape(-1, 2)
        self.radii = np.array([c.radius for c in circles], float)
        self.starts = np.array([(w.x0, w.y0) for w in walls], float).reshape(-1, 2)
        self.ends = np.array([(w.x1, w.y1) for w in walls], float).reshape(-1, 2)
        self.circle_ids = np.array([c.id for c in circles], np.int64)
        self.wall_ids = np.array([w.id for w in walls], np.int64)
        # the kernels' packing: circles (C, 3) [cx, cy, radius], walls (W, 4) [x0, y0, x1, y1]
        self.circle_table = np.column_stack([self.centers, self.radii])
        self.wall_table = np.column_stack([self.starts, self.ends])

    def __len__(self) -> int:
        return len(self.radii) + len(self.starts)

    def path_hits(self, path: np.ndarray, bumper: float) -> tuple[int | None, list[int]]:
        """First sample index of a polyline (N, 2 or 3) that collides (the end of the first
        colliding piece, 0 when the first sample does) and the ids of every obstacle the path
        comes within bumper [m] of; (None, []) when clear."""
        p = np.ascontiguousarray(np.asarray(path, float)[:, :2])
        if len(self) == 0 or len(p) == 0:
            return None, []
        first = first_hit(p, self.centers, self.radii, self.starts, self.ends, bumper)
        if first < 0:
            return None, []
        p0 = np.vstack([p[:1], p[:-1]])  # piece 0 is the first sample itself
        ids: list[int] = []
        if len(self.radii):
            d = point_segment_distance(self.centers, p0, p) - self.radii[:, np.newaxis] <= bumper
            ids += self.circle_ids[d.any(axis=1)].tolist()
        if len(self.starts):
            d = segment_segment_distance(p0, p, self.starts, self.ends) <= bumper
            ids += self.wall_ids[d.any(axis=0)].tolist()
        return int(first), sorted(ids)


@njit(cache=True)
def _point_segment_dist2(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    t = 0.0
    if len2 > 0.0:
        t = min(max(((px - ax) * dx + (py - ay) * dy) / len2, 0.0), 1.0)
    ex, ey = px - ax - t * dx, py - ay - t * dy
    return ex * ex + ey * ey


@njit(cache=True)
def _segments_within(ax, ay, bx, by, cx, cy, dx, dy, limit2):
    """Whether segments a-b and c-d come within sqrt(limit2) (crossing counts as 0)."""
    o1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    o2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    o3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    o4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if o1 * o2 < 0.0 and o3 * o4 < 0.0:
        return True
    return (_point_segment_dist2(ax, ay, cx, cy, dx, dy) <= limit2
            or _point_segment_dist2(bx, by, cx, cy, dx, dy) <= limit2
            or _point_segment_dist2(cx, cy, ax, ay, bx, by) <= limit2
            or _point_segment_dist2(dx, dy, ax, ay, bx, by) <= limit2)


@njit(cache=True)
def edges_invalid(rel, tau, sample_edge, n_edges, reach, x, y, z, psi, wind, centers, radii,
                  starts, ends, bumper, y_min, y_max, x_min, z_min, z_max):
    """Per edge (n_edges,): some sample leaves the corridor / band, or some piece between
    consecutive samples of the edge comes within bumper [m] of a circle or wall.

    rel (S, 3): the edges' samples in the node frame, edge by edge; tau (S,) [s] their times
    since the edge's start; sample_edge (S,) their edge; reach: largest horizontal distance of
    any sample from the node in still air [m] (obstacles farther than reach + |w_xy| max(tau) +
    bumper are skipped); (x, y, z, psi): the node's world pose [m, rad]; wind (3,) NED [m/s]
    (module docstring); centers (C, 2),
    radii (C,); starts, ends (W, 2) walls; corridor y in [y_min, y_max], x >= x_min; NED z in
    [z_min, z_max].
    """
    c, s = math.cos(psi), math.sin(psi)
    bad = np.zeros(n_edges, np.bool_)
    far = reach + math.hypot(wind[0], wind[1]) * (tau.max() if tau.shape[0] else 0.0) + bumper
    circles = np.empty(radii.shape[0], np.int64)
    n_circles = 0
    for i in range(radii.shape[0]):
        if _point_segment_dist2(x, y, centers[i, 0], centers[i, 1], centers[i, 0],
                                centers[i, 1]) <= (far + radii[i]) ** 2:
            circles[n_circles] = i
            n_circles += 1
    walls = np.empty(starts.shape[0], np.int64)
    n_walls = 0
    for i in range(starts.shape[0]):
        if _point_segment_dist2(x, y, starts[i, 0], starts[i, 1], ends[i, 0],
                                ends[i, 1]) <= far * far:
            walls[n_walls] = i
            n_walls += 1
    b2 = bumper * bumper
    qx, qy = x, y
    for k in range(rel.shape[0]):
        e = sample_edge[k]
        if bad[e]:
            continue
        wx = x + c * rel[k, 0] - s * rel[k, 1] + wind[0] * tau[k]
        wy = y + s * rel[k, 0] + c * rel[k, 1] + wind[1] * tau[k]
        wz = z + rel[k, 2] + wind[2] * tau[k]
        if wy < y_min or wy > y_max or wx < x_min or wz < z_min or wz > z_max:
            bad[e] = True
            continue
        if k == 0 or sample_edge[k - 1] != e:
            qx, qy = wx, wy
        for n in range(n_circles):
            i = circles[n]
            r = radii[i] + bumper
            if _point_segment_dist2(centers[i, 0], centers[i, 1], qx, qy, wx, wy) <= r * r:
                bad[e] = True
                break
        if not bad[e]:
            for n in range(n_walls):
                i = walls[n]
                if _segments_within(qx, qy, wx, wy, starts[i, 0], starts[i, 1], ends[i, 0],
                                    ends[i, 1], b2):
                    bad[e] = True
                    break
        qx, qy = wx, wy
    return bad


# [m] slack of the bounding-circle tests, far above the rounding of coordinates of a few km
BOUND_SLACK = 1e-6


def edge_bounds(rel: np.ndarray, tau: np.ndarray, sample_edge: np.ndarray,
                n_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """Per edge of samples rel (S, 3) [m] at times tau (S,) [s] (edge by edge, sample_edge
    (S,)): its first sample first (E + 1,) (first[E] = S) and bound (E, 6) [cx, cy, radius,
    z_lo, z_hi, T], a circle holding the edge's horizontal samples in still air (centre of
    their box, radius grown by BOUND_SLACK), their z range [m] and their largest tau T [s]."""
    first = np.searchsorted(sample_edge, np.arange(n_edges + 1)).astype(np.int64)
    bound = np.empty((n_edges, 6))
    for e in range(n_edges):
        part = rel[first[e]:first[e + 1]]
        centre = 0.5 * (part[:, :2].min(axis=0) + part[:, :2].max(axis=0))
        bound[e, :2] = centre
        bound[e, 2] = np.hypot(*(part[:, :2] - centre).T).max() + BOUND_SLACK
        bound[e, 3], bound[e, 4] = part[:, 2].min(), part[:, 2].max()
        bound[e, 5] = tau[first[e]:first[e + 1]].max()
    return first, bound


@njit(cache=True)
def mark_invalid(bad, rel, tau, first, bound, x, y, z, psi, wind, circles, walls, space):
    """`edges_invalid` into bad (E,), by the bounding circles of `edge_bounds`.

    rel, tau, first, bound: the edges (edge_bounds); (x, y, z, psi) the node's world pose [m,
    rad]; wind (3,) NED [m/s] (module docstring); circles (C, 3), walls (W, 4) as
    PackedObstacles' tables; space: [bumper, y_min, y_max, x_min, z_min, z_max] [m]. Without a
    vertical wind the z band is decided per edge exactly (z + z_lo is the lowest sample's z, as
    float addition is monotonic; with one, sample by sample); the circle tests are
    sufficient conditions, their slack above any rounding, so an edge skipped by them passes
    the sample check too.
    """
    bumper, y_min, y_max, x_min = space[0], space[1], space[2], space[3]
    z_min, z_max = space[4], space[5]
    c, s = math.cos(psi), math.sin(psi)
    b2 = bumper * bumper
    w_xy = math.hypot(wind[0], wind[1])
    near_circles = np.empty(circles.shape[0], np.int64)
    near_walls = np.empty(walls.shape[0], np.int64)
    for e in range(first.shape[0] - 1):
        bad[e] = False
        if wind[2] == 0.0:
            outside = z + bound[e, 3] < z_min or z + bound[e, 4] > z_max
        else:
            outside = False
            for k in range(first[e], first[e + 1]):
                wz = z + rel[k, 2] + wind[2] * tau[k]
                if wz < z_min or wz > z_max:
                    outside = True
                    break
        if outside:
            bad[e] = True
            continue
        half = 0.5 * bound[e, 5]
        cx = x + c * bound[e, 0] - s * bound[e, 1] + wind[0] * half
        cy = y + s * bound[e, 0] + c * bound[e, 1] + wind[1] * half
        radius = bound[e, 2] + w_xy * half
        inside = cy - radius >= y_min and cy + radius <= y_max and cx - radius >= x_min
        n_circles = 0
        for i in range(circles.shape[0]):
            reach = radius + circles[i, 2] + bumper
            dx, dy = circles[i, 0] - cx, circles[i, 1] - cy
            if dx * dx + dy * dy <= reach * reach:
                near_circles[n_circles] = i
                n_circles += 1
        n_walls = 0
        for i in range(walls.shape[0]):
            reach = radius + bumper
            if _point_segment_dist2(cx, cy, walls[i, 0], walls[i, 1], walls[i, 2],
                                    walls[i, 3]) <= reach * reach:
                near_walls[n_walls] = i
                n_walls += 1
        if inside and n_circles == 0 and n_walls == 0:
            continue
        qx, qy = 0.0, 0.0
        for k in range(first[e], first[e + 1]):
            wx = x + c * rel[k, 0] - s * rel[k, 1] + wind[0] * tau[k]
            wy = y + s * rel[k, 0] + c * rel[k, 1] + wind[1] * tau[k]
            if wy < y_min or wy > y_max or wx < x_min:
                bad[e] = True
                break
            if k == first[e]:
                qx, qy = wx, wy
            for n in range(n_circles):
                i = near_circles[n]
                r = circles[i, 2] + bumper
                if _point_segment_dist2(circles[i, 0], circles[i, 1], qx, qy, wx, wy) <= r * r:
                    bad[e] = True
                    break
            for n in range(n_walls):
                if bad[e]:
                    break
                i = near_walls[n]
                if _segments_within(qx, qy, wx, wy, walls[i, 0], walls[i, 1], walls[i, 2],
                                    walls[i, 3], b2):
                    bad[e] = True
            if bad[e]:
                break
            qx, qy = wx, wy


@njit(cache=True)
def first_hit(path, centers, radii, starts, ends, bumper):
    """Index of the first sample of a polyline (N, 2) [m] that is, or whose piece from the
    previous sample is, within bumper [m] of a circle or wall; -1 when the path is clear."""
    b2 = bumper * bumper
    for k in range(path.shape[0]):
        j = max(k - 1, 0)
        qx, qy, wx, wy = path[j, 0], path[j, 1], path[k, 0], path[k, 1]
        for i in range(radii.shape[0]):
            r = radii[i] + bumper
            if _point_segment_dist2(centers[i, 0], centers[i, 1], qx, qy, wx, wy) <= r * r:
                return k
        for i in range(starts.shape[0]):
            if _segments_within(qx, qy, wx, wy, starts[i, 0], starts[i, 1], ends[i, 0],
                                ends[i, 1], b2):
                return k
    return -1
