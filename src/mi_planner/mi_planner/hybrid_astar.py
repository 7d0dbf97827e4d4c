"""Hybrid A* over Maneuver Automaton primitives (paper Sec. III.C; Dolgov et al., Nav2 smac).

Search nodes are (x, y, z, psi, trim): a world pose NED [m] / heading clockwise from north [rad]
in a trim. Edges out of a node in trim q are (a) holding q for each of `coast_times` [s] and (b)
every maneuver of kind 'maneuver' starting in q (fighter maneuvers are not searched). A search
may also start inside a maneuver (a connection target, `ManeuverStart`): the rest of that
maneuver is then the forced first edge.

Nodes are merged on a grid: cells of `cell_xy` x `cell_xy` x `cell_z` metres and
`heading_bins` heading bins, times the trim; the first expansion of a cell closes it.

Cost of an edge [s]: its duration times (1 + `centreline_weight` |y_end - y_centre| / half
width), plus `maneuver_penalty` for a maneuver. Time is what the search minimises, so it
favours forward traversal (backward or sideways flight buys no progress toward the goal line);
the centreline term keeps room on both sides for what the sensor has not seen yet.
Heuristic: `heuristic_weight` (x_goal - x) / v_max with v_max the largest horizontal speed of any
primitive sample relative to the air, admissible for the time part of the cost at weight 1 in
still air, a headwind or a crosswind (a weight > 1 trades optimality for speed, as weighted A*).
In a tailwind w_x > 0 (NED x, towards the goal) the ground speed reaches v_max + w_x, so at
weight 1 it may overestimate by up to (v_max + w_x) / v_max (1.20 in a 6 m/s tailwind for the
gentle library's 29.4 m/s); the planner runs at weight 2, inadmissible by choice anyway.
Goal: any node with x >= x_goal.

Validity: every sample of an edge and every straight piece between consecutive samples is
checked against the known obstacles inflated by the bumper (unknown space is free), the corridor
y in [y_min, y_max], x >= x_min, and the altitude band (NED z in [z_min, z_max]). Each edge's
samples are precomputed once per trim (`PrimitiveTable`); expanding a node places all of its
edges with one vectorised rotation and translation and checks them in one call, after dropping
the obstacles farther than the edges can reach.

Wind (`Workspace.wind`, NED [m/s], mi_planner.plan's module docstring): primitives are flown in
the air mass, so an edge's sample at time tau after the node lies at node + Rz(psi) relative +
wind tau and the child node at node + Rz(psi) end + wind duration (headings unchanged); a
ManeuverStart's origin is its frame at the maneuver's time 0, so its sample `sample` lies at
origin + Rz(heading) relative + wind t_sample.

Failures are typed: StartInCollisionError, NoPathError, SearchTimeoutError (time budget, expansion
budget, or the cancel callable). The clock comes in as an argument.
"""

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from mi_planner.collision import PackedObstacles, edge_bounds, first_hit, mark_invalid
from mi_planner.errors import PlanningError
from mi_planner.library import Library
from mi_planner.plan import CALM, MANEUVER, TRIM, PlanSegment, maneuver_segment, trim_segment
from mi_sensor.geometry import ObstacleSet


class StartInCollisionError(PlanningError):
    """The start sample is within the bumper of an obstacle or outside the corridor / band."""


class NoPathError(PlanningError):
    """Every reachable node was expanded without reaching the goal line."""


class SearchTimeoutError(PlanningError):
    """The time budget, the expansion budget or the cancel callable stopped the search."""


@dataclass(frozen=True)
class SearchSettings:
    """Hybrid A* settings; lengths [m], times [s], angles [rad]."""

    cell_xy: float = 5.0            # [m] grid cell in x and y (about 0.23 s of flight)
    cell_z: float = 10.0            # [m] grid cell in z
    heading_bins: int = 24          # 15 deg bins
    coast_times: tuple[float, ...] = (1.0, 2.0, 4.0)  # [s] trim-hold edges
    heuristic_weight: float = 2.0   # > 1: weighted A*, cost at most 2x optimal (bounded)
    centreline_weight: float = 0.5  # extra cost per second at the corridor edge
    maneuver_penalty: float = 0.2   # [s] per maneuver edge: prefer fewer primitives
    max_expansions: int = 3000
    time_budget: float = 0.05       # [s] wall time of one search

    def __post_init__(self) -> None:
        if min(self.cell_xy, self.cell_z, self.time_budget) <= 0 or self.heading_bins < 1:
            raise PlanningError('search settings: cells, heading_bins and time_budget must '
                                'be > 0')
        if not self.coast_times or min(self.coast_times) <= 0:
            raise PlanningError('search settings: coast_times must be non-empty and > 0 s')
        if self.heuristic_weight < 0 or self.centreline_weight < 0 or self.maneuver_penalty < 0:
            raise PlanningError('search settings: weights and penalties must be >= 0')


@dataclass(frozen=True)
class Workspace:
    """What the search must avoid: known obstacles + bumper [m], corridor and altitude band.

    y_min, y_max, x_min: corridor in the world NED frame [m] (no x_max: the goal line lies on
    it); z_min, z_max: NED z band [m] (z = -altitude); wind: the steady wind NED [m/s] the
    primitives drift with (module docstring). A workspace is a snapshot: the obstacles are
    packed for the kernels once (`packed`), so they must not change while it is in use.
    """

    obstacles: ObstacleSet
    bumper: float
    y_min: float
    y_max: float
    x_min: float
    z_min: float
    z_max: float
    wind: tuple[float, float, float] = CALM

    @functools.cached_property
    def packed(self) -> PackedObstacles:
        """The obstacles as the collision kernels' arrays, built on first use."""
        return PackedObstacles(self.obstacles)


@dataclass(frozen=True)
class TrimStart:
    """Start in trim `trim` at world position (3,) NED [m] and heading [rad]."""

    trim: int
    position: np.ndarray
    heading: float


@dataclass(frozen=True)
class ManeuverStart:
    """Start inside maneuver `maneuver` at library sample `sample`; origin (3,) [m] and heading
    [rad] place the maneuver's frame in the world (a spliced connection target)."""

    maneuver: int
    sample: int
    origin: np.ndarray
    heading: float
    t_ab: float = 0.0


@dataclass(frozen=True)
class SearchResult:
    """A plan fragment from the start to the goal line, with search statistics."""

    segments: tuple[PlanSegment, ...]
    end_position: np.ndarray   # (3,) NED [m]
    end_heading: float         # [rad]
    cost: float                # [s]
    expansions: int
    planning_time: float       # [s] by the search's clock


@dataclass(frozen=True)
class EdgeSet:
    """Edges leaving one trim, in the frame of the node (position 0, heading 0).

    kind (E,) TRIM or MANEUVER; primitive (E,) trim or maneuver id; first/last (E,) samples;
    duration (E,) [s]; end (E, 4) [dx, dy, dz, dpsi]; end_trim (E,); samples (S, 3) [m];
    tau (S,) [s] their times since the edge's start; sample_edge (S,) the edge of each sample
    (edges are contiguous, in order); reach: largest horizontal distance of any sample [m].
    """

    kind: np.ndarray
    primitive: np.ndarray
    first: np.ndarray
    last: np.ndarray
    duration: np.ndarray
    end: np.ndarray
    end_trim: np.ndarray
    samples: np.ndarray
    tau: np.ndarray
    sample_edge: np.ndarray
    reach: float

    @functools.cached_property
    def rows(self) -> list[tuple[int, int, int, int, float]]:
        """Per edge: (kind, primitive, first, last, duration) as Python numbers."""
        return list(zip(self.kind.tolist(), self.primitive.tolist(), self.first.tolist(),
                        self.last.tolist(), self.duration.tolist(), strict=True))

    @functools.cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' view of the edges: first sample (E + 1,) and bounding circle, z range
        and duration (E, 6) of each (collision.edge_bounds)."""
        return edge_bounds(self.samples, self.tau, self.sample_edge, len(self.kind))

    @functools.cached_property
    def table(self) -> np.ndarray:
        """(E, 7) [dx, dy, dz, dpsi, duration, is maneuver, end trim] for the expansion."""
        return np.column_stack([self.end, self.duration, self.kind != TRIM, self.end_trim])

    @functools.cached_property
    def end_trim_list(self) -> list[int]:
        """end_trim as Python ints (the search's per-child lookup)."""
        return self.end_trim.tolist()


def _edge_set(edges: list[tuple[int, int, int, int, float, np.ndarray, np.ndarray, int,
                               np.ndarray]],
              reach: float | None = None) -> EdgeSet:
    """Pack (kind, primitive, first, last, duration, positions (n, 3), end (4,), end_trim,
    times (n,) [s] since the edge's start); reach [m] is computed from the samples unless
    given."""
    samples = [np.asarray(e[5], float) for e in edges]
    sample_edge = [np.full(len(p), e) for e, p in enumerate(samples)]
    column = list(zip(*edges, strict=True))
    stacked = np.concatenate(samples)
    return EdgeSet(
        kind=np.array(column[0]), primitive=np.array(column[1]), first=np.array(column[2]),
        last=np.array(column[3]), duration=np.array(column[4], float),
        end=np.array(column[6], float).reshape(-1, 4), end_trim=np.array(column[7]),
        samples=stacked, tau=np.concatenate([np.asarray(e[8], float) for e in edges]),
        sample_edge=np.concatenate(sample_edge),
        reach=float(np.hypot(stacked[:, 0], stacked[:, 1]).max()) if reach is None else reach)


class PrimitiveTable:
    """Every edge's footprint per trim, precomputed once for a library and a set of coast
    times (see EdgeSet); v_max [m/s] the largest horizontal speed of any primitive sample."""

    def __init__(self, library: Library, coast_times: tuple[float, ...]) -> None:
        self.library = library
        self.coast_times = tuple(coast_times)
        dt = library.sample_period
        speeds = []
        self.edges: list[EdgeSet] = []
        # per maneuver: end pose (4,) and, per sample k, the reach of samples k.. onward
        self._maneuver_end = [np.r_[m.position[-1], m.heading[-1]] for m in library.maneuvers]
        self._rest_reach = [np.maximum.accumulate(
            np.hypot(m.position[::-1, 0], m.position[::-1, 1]))[::-1] for m in library.maneuvers]
        for trim in library.trims:
            edges = []
            for coast in coast_times:
                n = int(round(coast / dt))
                position, heading = trim.motion(np.arange(n + 1) * dt)
                edges.append((TRIM, trim.id, 0, n, n * dt, position,
                              np.r_[position[-1], heading[-1]], trim.id, np.arange(n + 1) * dt))
            for m in library.maneuvers_from(trim.id):
                edges.append((MANEUVER, m.id, 0, m.samples - 1, m.duration, m.position,
                              self._maneuver_end[m.id], m.end_trim, m.time - m.time[0]))
            self.edges.append(_edge_set(edges))
            speeds.append(math.hypot(*trim.velocity[:2]))
        for m in library.maneuvers:
            step = np.diff(m.position[:, :2], axis=0)
            if len(step):
                speeds.append(float(np.hypot(step[:, 0], step[:, 1]).max() / dt))
        self.v_max = max(speeds)
        self.max_edges = max(len(e.kind) for e in self.edges)
        self._rest: dict[tuple[int, int], EdgeSet] = {}

    def rest_of_maneuver(self, maneuver: int, sample: int) -> EdgeSet:
        """The forced first edge of a ManeuverStart: samples `sample`..last, maneuver frame
        (built on first use, then kept: connection targets recur)."""
        rest = self._rest.get((maneuver, sample))
        if rest is None:
            rest = self._rest[maneuver, sample] = self._rest_of_maneuver(maneuver, sample)
        return rest

    def _rest_of_maneuver(self, maneuver: int, sample: int) -> EdgeSet:
        m = self.library.maneuvers[maneuver]
        return _edge_set([(MANEUVER, m.id, sample, m.samples - 1,
                           float(m.time[-1] - m.time[sample]), m.position[sample:],
                           self._maneuver_end[maneuver], m.end_trim,
                           m.time[sample:] - m.time[sample])],
                         float(self._rest_reach[maneuver][sample]))


_ROOT, _FORCED = -1, -2  # links[:, 2] of the root (no edge) and of the forced first edge


def _wrap(angle):
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi


@njit(cache=True)
def _cell_key(x, y, z, psi, trim, cell_xy, cell_z, heading_bins, n_trims):
    """The grid cell of pose (x, y, z [m], psi [rad]) in `trim` as one int64 (module
    docstring): x, y, z cells offset by 2**15, the heading bin, then the trim."""
    ix = np.int64(math.floor(x / cell_xy)) + (1 << 15)
    iy = np.int64(math.floor(y / cell_xy)) + (1 << 15)
    iz = np.int64(math.floor(z / cell_z)) + (1 << 15)
    ih = np.int64(np.mod(math.floor(psi / (2 * np.pi) * heading_bins + 0.5), heading_bins))
    return (((ix * (1 << 16) + iy) * (1 << 16) + iz) * heading_bins + ih) * n_trims + trim


@njit(cache=True)
def _less(heap, a, b):
    """Heap order of entries a, b: (f, -g, node) lexicographic, as heapq orders the tuples."""
    if heap[a, 0] != heap[b, 0]:
        return heap[a, 0] < heap[b, 0]
    if heap[a, 1] != heap[b, 1]:
        return heap[a, 1] < heap[b, 1]
    return heap[a, 2] < heap[b, 2]


@njit(cache=True)
def _heap_push(heap, size, f, neg_g, node):
    k = size
    heap[k, 0], heap[k, 1], heap[k, 2] = f, neg_g, node
    while k > 0:
        parent = (k - 1) >> 1
        if not _less(heap, k, parent):
            break
        for j in range(3):
            heap[k, j], heap[parent, j] = heap[parent, j], heap[k, j]
        k = parent


@njit(cache=True)
def _heap_pop(heap, size):
    """Remove the least entry of a heap of `size` entries; returns its node."""
    node = np.int64(heap[0, 2])
    size -= 1
    for j in range(3):
        heap[0, j] = heap[size, j]
    k = 0
    while True:
        least, left = k, 2 * k + 1
        if left < size and _less(heap, left, least):
            least = left
        if left + 1 < size and _less(heap, left + 1, least):
            least = left + 1
        if least == k:
            return node
        for j in range(3):
            heap[k, j], heap[least, j] = heap[least, j], heap[k, j]
        k = least


@njit(cache=True)
def _slot(keys, stamps, stamp, key):
    """Slot of `key` in the open-addressing table (keys, stamps; a slot is in use when its
    stamp is this search's), or of the free slot where it would go."""
    mask = keys.shape[0] - 1
    slot = (key * np.int64(-7046029254386353131)) & mask
    while stamps[slot] == stamp and keys[slot] != key:
        slot = (slot + 1) & mask
    return slot


@njit(cache=True)
def _advance(node, rel, tau, first, bound, table, c, s, wind, circles, walls, params, nodes,
             links, heap, count, keys, best, stamps, stamp):
    """Expand `node` (if >= 0) and pop the next node whose cell is not closed; returns it, or -1
    when the open list is empty. The search's lists live in arrays: nodes (N, 5) [x, y, z, psi,
    g], links (N, 4) [trim, parent, edge, cell], heap (N, 3) [f, -g, node], count [nodes, heap
    entries]; the cells' best g in the table (keys, best, stamps; -inf: closed).

    Expansion: the valid edges of the node (collision.mark_invalid; rel, tau, first, bound,
    table: the EdgeSet of its trim, c and s: cos psi and sin psi as the caller computes them,
    wind (3,) NED [m/s]) give end poses in the world, cost g, priority f = g + heuristic and
    grid cell by the module docstring's formulas; a child enters unless its cell is closed or
    holds a g as small.
    params: [bumper, y_min, y_max, x_min, z_min, z_max, centre, half_width, centreline_weight,
    maneuver_penalty, h_scale, x_goal, cell_xy, cell_z, heading_bins, n_trims]."""
    if node >= 0:
        x, y, z, psi, g_node = nodes[node, 0], nodes[node, 1], nodes[node, 2], nodes[node, 3], \
            nodes[node, 4]
        n_edges = table.shape[0]
        bad = np.empty(n_edges, np.bool_)
        mark_invalid(bad, rel, tau, first, bound, x, y, z, psi, wind, circles, walls, params)
        centre, half_width, centreline_weight = params[6], params[7], params[8]
        maneuver_penalty, h_scale, x_goal = params[9], params[10], params[11]
        heading_bins, n_trims = np.int64(params[14]), np.int64(params[15])
        for e in range(n_edges):
            if bad[e]:
                continue
            ex = x + c * table[e, 0] - s * table[e, 1] + wind[0] * table[e, 4]
            ey = y + s * table[e, 0] + c * table[e, 1] + wind[1] * table[e, 4]
            ez = z + table[e, 2] + wind[2] * table[e, 4]
            epsi = np.mod(psi + table[e, 3] + np.pi, 2 * np.pi) - np.pi
            cost = table[e, 4] * (1 + centreline_weight * abs(ey - centre) / half_width)
            if table[e, 5] != 0.0:
                cost += maneuver_penalty
            g = g_node + cost
            trim = np.int64(table[e, 6])
            key = _cell_key(ex, ey, ez, epsi, trim, params[12], params[13], heading_bins,
                            n_trims)
            slot = _slot(keys, stamps, stamp, key)
            if stamps[slot] == stamp and g >= best[slot]:
                continue  # closed (-inf) or reached as cheaply before
            keys[slot], best[slot], stamps[slot] = key, g, stamp
            child = count[0]
            count[0] += 1
            nodes[child, 0], nodes[child, 1], nodes[child, 2] = ex, ey, ez
            nodes[child, 3], nodes[child, 4] = epsi, g
            links[child, 0], links[child, 1], links[child, 2], links[child, 3] = \
                trim, node, e, key
            _heap_push(heap, count[1], g + h_scale * max(0.0, x_goal - ex), -g, child)
            count[1] += 1
    while count[1] > 0:
        popped = _heap_pop(heap, count[1])
        count[1] -= 1
        slot = _slot(keys, stamps, stamp, links[popped, 3])
        if stamps[slot] == stamp and best[slot] == -np.inf:
            continue
        keys[slot], best[slot], stamps[slot] = links[popped, 3], -np.inf, stamp
        return popped
    return -1


@njit(cache=True)
def _rehash(keys, best, stamps, stamp, new_keys, new_best, new_stamps):
    """Move this search's entries of a cell table into a larger one."""
    for i in range(keys.shape[0]):
        if stamps[i] == stamp:
            slot = _slot(new_keys, new_stamps, stamp, keys[i])
            new_keys[slot], new_best[slot], new_stamps[slot] = keys[i], best[i], stamp


class _SearchArrays:
    """The search's node list, open list and cell table as arrays (see _advance), kept by a
    HybridAStar between searches; `reserve` grows them, `begin` starts a search (a new stamp
    empties the cell table without touching it)."""

    def __init__(self, nodes: int = 4096) -> None:
        self.nodes = np.empty((nodes, 5))
        self.links = np.empty((nodes, 4), np.int64)
        self.heap = np.empty((nodes, 3))
        self.count = np.zeros(2, np.int64)
        self.keys = np.empty(4 * nodes, np.int64)
        self.best = np.empty(4 * nodes)
        self.stamps = np.zeros(4 * nodes, np.int64)
        self.stamp = 0
        self.busy = False

    def begin(self) -> None:
        self.stamp += 1
        self.count[:] = 0

    def reserve(self, more: int) -> None:
        """Room for `more` nodes beyond those in use (the cell table stays at most half full)."""
        need = int(self.count[0]) + more
        if need <= len(self.nodes):
            return
        size = max(2 * len(self.nodes), need)
        for name in ('nodes', 'links', 'heap'):
            old = getattr(self, name)
            new = np.empty((size, old.shape[1]), old.dtype)
            new[:len(old)] = old
            setattr(self, name, new)
        keys, best = np.empty(4 * size, np.int64), np.empty(4 * size)
        stamps = np.zeros(4 * size, np.int64)
        _rehash(self.keys, self.best, self.stamps, self.stamp, keys, best, stamps)
        self.keys, self.best, self.stamps = keys, best, stamps


class HybridAStar:
    """The search (module docstring). Reuse one instance: the primitive table is built once."""

    def __init__(self, library: Library, settings: SearchSettings = SearchSettings(),
                 table: PrimitiveTable | None = None) -> None:
        self.library = library
        self.settings = settings
        if table is None or table.coast_times != tuple(settings.coast_times):
            table = PrimitiveTable(library, settings.coast_times)
        self.table = table
        # Compile (or load from numba's cache) the kernels now, not inside the first search.
        empty = PackedObstacles(ObstacleSet())
        self._invalid(table.edges[0], empty, Workspace(ObstacleSet(), 0.0, -1.0, 1.0, 0.0, -1.0,
                                                       1.0), 0.0, 0.0, 0.0, 0.0)
        first_hit(np.zeros((1, 2)), empty.centers, empty.radii, empty.starts, empty.ends, 0.0)
        self._arrays = _SearchArrays()
        try:
            self.search(TrimStart(0, np.zeros(3), 0.0),
                        Workspace(ObstacleSet(), 0.0, -1.0, 1.0, 0.0, -1.0, 1.0), 1e-3)
        except PlanningError:
            pass  # the corridor is 2 m wide: only the kernels mattered

    @staticmethod
    def _point_valid(point: np.ndarray, obstacles: PackedObstacles, space: Workspace) -> bool:
        inside = (space.y_min <= point[1] <= space.y_max and point[0] >= space.x_min
                  and space.z_min <= point[2] <= space.z_max)
        return inside and (len(obstacles) == 0 or first_hit(
            np.ascontiguousarray(point[np.newaxis, :2]), obstacles.centers, obstacles.radii,
            obstacles.starts, obstacles.ends, space.bumper) < 0)

    def _invalid(self, edges: EdgeSet, obstacles: PackedObstacles, space: Workspace,
                 x: float, y: float, z: float, psi: float) -> np.ndarray:
        """Per edge (E,): leaves the corridor / band or collides (collision.mark_invalid)."""
        bad = np.empty(len(edges.kind), bool)
        mark_invalid(bad, edges.samples, edges.tau, *edges.bounds, x, y, z, psi,
                     np.array(space.wind, float), obstacles.circle_table, obstacles.wall_table,
                     np.array([space.bumper, space.y_min, space.y_max, space.x_min, space.z_min,
                               space.z_max]))
        return bad

    def _key(self, x: float, y: float, z: float, psi: float, trim: int) -> int:
        """The grid cell of a node (module docstring) as one integer."""
        st = self.settings
        return int(_cell_key(x, y, z, psi, trim, st.cell_xy, st.cell_z, st.heading_bins,
                             len(self.library.trims)))

    def search(self, start: TrimStart | ManeuverStart, workspace: Workspace, x_goal: float,
               start_time: float = 0.0, clock: Callable[[], float] = time.perf_counter,
               cancel: Callable[[], bool] | None = None) -> SearchResult:
        """Plan from `start` to the line x >= x_goal [m]; segments start at plan time
        `start_time` [s]. Raises StartInCollisionError, NoPathError or SearchTimeoutError."""
        st = self.settings
        t0 = clock()
        deadline = t0 + st.time_budget
        obstacles = workspace.packed
        centre = 0.5 * (workspace.y_min + workspace.y_max)
        half_width = max(0.5 * (workspace.y_max - workspace.y_min), 1e-9)
        h_scale = st.heuristic_weight / self.table.v_max
        n_trims = len(self.library.trims)
        wind = np.array(workspace.wind, float)
        if isinstance(start, TrimStart):
            pos = np.asarray(start.position, float)
            first_point = pos
            root = (float(pos[0]), float(pos[1]), float(pos[2]), float(start.heading), 0.0,
                    start.trim, -1)
            forced = None
        else:
            forced = self.table.rest_of_maneuver(start.maneuver, start.sample)
            # the frame at the start sample's time (module docstring: Wind)
            m = self.library.maneuvers[start.maneuver]
            o = np.asarray(start.origin, float) + wind * float(m.time[start.sample] - m.time[0])
            c, s = math.cos(start.heading), math.sin(start.heading)
            rel = forced.samples[0]
            first_point = np.array([o[0] + c * rel[0] - s * rel[1],
                                    o[1] + s * rel[0] + c * rel[1], o[2] + rel[2]])
        if not self._point_valid(first_point, obstacles, workspace):
            raise StartInCollisionError(
                f'start ({first_point[0]:.1f}, {first_point[1]:.1f}, {first_point[2]:.1f}) m '
                f'is within {workspace.bumper} m of an obstacle or outside the corridor / '
                'altitude band')
        if forced is not None:
            if self._invalid(forced, obstacles, workspace, o[0], o[1], o[2],
                             float(start.heading))[0]:
                raise NoPathError(f'the rest of maneuver {start.maneuver} from sample '
                                  f'{start.sample} collides or leaves the corridor')
            dx, dy, dz, dpsi = forced.end[0]
            duration = float(forced.duration[0])
            end_y = o[1] + s * dx + c * dy + wind[1] * duration
            g = duration * (1 + st.centreline_weight * abs(end_y - centre) / half_width)
            root = (float(o[0] + c * dx - s * dy + wind[0] * duration), float(end_y),
                    float(o[2] + dz + wind[2] * duration),
                    float(_wrap(start.heading + dpsi)), g, int(forced.end_trim[0]), _FORCED)
        params = np.array([workspace.bumper, workspace.y_min, workspace.y_max, workspace.x_min,
                           workspace.z_min, workspace.z_max, centre, half_width,
                           st.centreline_weight, st.maneuver_penalty, h_scale, x_goal,
                           st.cell_xy, st.cell_z, st.heading_bins, n_trims], float)
        arrays = self._arrays if not self._arrays.busy else _SearchArrays()
        arrays.busy = True
        try:
            arrays.begin()
            return self._run(arrays, root, None if forced is None else start, params, wind,
                             obstacles, x_goal, start_time, clock, cancel, t0, deadline)
        finally:
            arrays.busy = False

    def _run(self, arrays: '_SearchArrays', root: tuple, forced: ManeuverStart | None,
             params: np.ndarray, wind: np.ndarray, obstacles: PackedObstacles, x_goal: float,
             start_time: float, clock: Callable[[], float], cancel: Callable[[], bool] | None,
             t0: float, deadline: float) -> SearchResult:
        """The A* loop from the root node (x, y, z, psi, g, trim, edge): the kernel expands
        and pops (_advance), the budgets are checked here, on the caller's clock."""
        st = self.settings
        x, y, z, psi, g, trim, edge = root
        arrays.nodes[0] = x, y, z, psi, g
        arrays.links[0] = trim, -1, edge, self._key(x, y, z, psi, trim)
        arrays.heap[0] = g + params[10] * max(0.0, x_goal - x), -g, 0
        arrays.count[:] = 1
        edge_sets, max_edges = self.table.edges, self.table.max_edges
        circles, walls = obstacles.circle_table, obstacles.wall_table
        expansions = 0
        e0 = edge_sets[0]  # not expanded: only pops
        node = _advance(-1, e0.samples, e0.tau, *e0.bounds, e0.table, 1.0, 0.0, wind, circles,
                        walls, params, arrays.nodes, arrays.links, arrays.heap, arrays.count,
                        arrays.keys, arrays.best, arrays.stamps, arrays.stamp)
        while node >= 0:
            nodes, links = arrays.nodes, arrays.links
            if nodes[node, 0] >= x_goal and links[node, 2] != _ROOT:
                return self._result(node, arrays, forced, start_time, expansions,
                                    clock() - t0)
            if clock() > deadline or (cancel is not None and cancel()):
                raise SearchTimeoutError(f'search stopped after {expansions} expansions '
                                         f'({clock() - t0:.3f} s)')
            if expansions >= st.max_expansions:
                raise SearchTimeoutError(f'expansion budget of {st.max_expansions} exhausted')
            expansions += 1
            edges = edge_sets[links[node, 0]]
            psi = float(nodes[node, 3])
            arrays.reserve(max_edges)
            node = _advance(node, edges.samples, edges.tau, *edges.bounds, edges.table,
                            math.cos(psi), math.sin(psi), wind, circles, walls, params,
                            arrays.nodes, arrays.links, arrays.heap, arrays.count, arrays.keys,
                            arrays.best, arrays.stamps, arrays.stamp)
        raise NoPathError(f'no path to x = {x_goal:.1f} m: all {expansions} reachable nodes '
                          'expanded')

    def _result(self, node: int, arrays: '_SearchArrays', forced: ManeuverStart | None,
                start_time: float, expansions: int, elapsed: float) -> SearchResult:
        used = int(arrays.count[0])
        nodes, links = arrays.nodes[:used].tolist(), arrays.links[:used].tolist()
        chain = []
        while node >= 0 and links[node][2] != _ROOT:
            chain.append(node)
            node = links[node][1]
        chain.reverse()
        segments: list[PlanSegment] = []
        t = start_time
        for child in chain:
            par = links[child][1]
            if links[child][2] == _FORCED:
                e = ('forced', forced.maneuver, forced.sample,
                     int(self.table.rest_of_maneuver(forced.maneuver, forced.sample).last[0]),
                     forced)
            else:
                e = self.table.edges[links[par][0]].rows[links[child][2]]
            px, py, pz, ppsi = nodes[par][:4] if par >= 0 else (None,) * 4
            if e[0] == 'forced':
                s = e[4]
                seg = maneuver_segment(self.library, e[1], e[2], e[3], t, s.origin, s.heading,
                                       s.t_ab)
            elif e[0] == TRIM:
                origin = np.array([px, py, pz])
                prev = segments[-1] if segments else None
                if prev is not None and prev.is_trim and prev.primitive_id == e[1]:
                    # consecutive holds of one trim are one segment
                    seg = trim_segment(self.library, e[1], prev.start_time,
                                       prev.duration + e[4], prev.origin, prev.heading)
                    segments.pop()
                else:
                    seg = trim_segment(self.library, e[1], t, e[4], origin, ppsi)
            else:
                seg = maneuver_segment(self.library, e[1], e[2], e[3], t,
                                       np.array([px, py, pz]), ppsi)
            segments.append(seg)
            t = seg.end_time
        x, y, z, psi, g = nodes[chain[-1] if chain else node]
        return SearchResult(segments=tuple(segments), end_position=np.array([x, y, z]),
                            end_heading=psi, cost=g, expansions=expansions,
                            planning_time=elapsed)
