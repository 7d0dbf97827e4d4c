"""The naive search of eq. 1 (paper Sec. III.A, IV.C): every close pair of maneuver samples.

t_ab = ||w * (x_a - x_b)|| over the eq. 1 state x = [alpha beta phi theta psi u p q r] of two
samples of different maneuvers; a pair with t_ab < threshold is a connection in both directions,
a -> b and b -> a. Candidates are every `stride`-th sample (0, k, 2k, ...; default k = 1, every
sample) of every maneuver, fighter maneuvers included (Sec. IV.E connects them too).

Heading psi: by default it does not enter t_ab (the splice rotates b's frame so the headings
match, so psi is a symmetry variable, like position). With `literal=True` it enters as in eq. 1,
as the difference of the two samples' headings relative to their maneuver starts, wrapped to
(-pi, pi].

Two implementations with one result: `indexed_pairs` (scipy cKDTree on w-scaled states, a
periodic box along psi in the literal case) and `brute_force_pairs` (chunked pairwise NumPy, the
benchmark's baseline and the tests' reference). Both end in `pair_distance`, so the same pairs
get bit-identical t_ab.

Size: the count grows with the square of the candidate count. With the measured weights the
default library (16,942 samples) has about 183 million connections at t_ab < 2.5 s and stride 1,
1.7 million at 0.05 s; `connection_counts` tells the count per threshold without a search, and
`find_connections` refuses a search above `max_connections` before it allocates anything.
"""

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from mi_common.frames import wrap_angle
from mi_planner.connections import (
    INDEX_DTYPE,
    MAX_CONNECTIONS,
    ConnectionLibrary,
    ConnectionSettings,
    from_pair_blocks,
)
from mi_planner.errors import LibraryError
from mi_planner.library import PSI, STATE_NAMES, Library
from mi_planner.weights import ConnectionWeights

# Tree query radius margin, so a pair whose t_ab is just below the threshold is never lost to
# the tree's own rounding; `pair_distance` then decides exactly.
_RADIUS_MARGIN = 1e-9
_LINEAR = tuple(k for k in range(len(STATE_NAMES)) if k != PSI)
_PAIR_CHUNK = 1 << 22
# Candidate pairs (block sources x candidate samples) per block of `find_connections`.
BLOCK_PAIRS = 1 << 23


@dataclass(frozen=True)
class SamplePoints:
    """The candidate samples: maneuver id (n,), sample index (n,), eq. 1 state (n, 9)."""

    maneuver: np.ndarray
    sample: np.ndarray
    state: np.ndarray

    def __len__(self) -> int:
        return len(self.maneuver)


@dataclass(frozen=True)
class DirectedPairs:
    """Connections as point indices into SamplePoints: source (K,), target (K,), t_ab (K,) [s]."""

    source: np.ndarray
    target: np.ndarray
    t_ab: np.ndarray

    def __len__(self) -> int:
        return len(self.source)

    def keys(self, points: SamplePoints) -> np.ndarray:
        """One int64 per pair, (source, target) packed, for set comparisons."""
        return self.source.astype(np.int64) * len(points) + self.target


def sample_points(library: Library, stride: int = 1) -> SamplePoints:
    """Every `stride`-th sample (0, k, 2k, ...) of every maneuver of `library`."""
    picks = [np.arange(0, m.samples, stride) for m in library.maneuvers]
    if not picks:
        return SamplePoints(np.zeros(0, INDEX_DTYPE), np.zeros(0, INDEX_DTYPE), np.zeros((0, 9)))
    maneuver = np.concatenate([np.full(len(p), m.id) for p, m in zip(picks, library.maneuvers,
                                                                         strict=True)])
    state = np.concatenate([np.asarray(m.state, float)[p].reshape(-1, len(STATE_NAMES))
                            for p, m in zip(picks, library.maneuvers, strict=True)])
    return SamplePoints(maneuver.astype(INDEX_DTYPE), np.concatenate(picks).astype(INDEX_DTYPE),
                        state)


def pair_distance(points: SamplePoints, weights: ConnectionWeights, literal: bool,
                  source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """t_ab (K,) [s] of eq. 1 between points `source` and `target` (psi only when `literal`).

    Symmetric bit for bit, t(a, b) == t(b, a) (each pair is evaluated as (lower, higher) index).
    Works through the pairs in chunks, so the memory beyond the result stays bounded.
    """
    w = weights.w
    axes = list(_LINEAR) + ([PSI] if literal else [])
    columns = np.ascontiguousarray(points.state.T)
    t = np.empty(len(source))
    for start in range(0, len(source), _PAIR_CHUNK):
        a, b = source[start:start + _PAIR_CHUNK], target[start:start + _PAIR_CHUNK]
        p, q = np.minimum(a, b), np.maximum(a, b)
        total = np.zeros(len(p))
        for k in axes:
            d = columns[k][p] - columns[k][q]
            if k == PSI:
                d = wrap_angle(d)
            d *= w[k]
            total += d * d
        t[start:start + _PAIR_CHUNK] = np.sqrt(total)
    return t


def _finish(points: SamplePoints, weights: ConnectionWeights, settings: ConnectionSettings,
            source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidate pairs with t_ab < threshold, and their t_ab."""
    t = pair_distance(points, weights, settings.literal, source, target)
    keep = t < settings.threshold
    return source[keep].astype(np.int64), target[keep].astype(np.int64), t[keep]


def _tree_coordinates(points: SamplePoints, weights: ConnectionWeights, literal: bool,
                      radius: float) -> tuple[np.ndarray, np.ndarray | None]:
    """w-scaled coordinates and, in the literal case, the periodic box that wraps psi."""
    w = weights.w
    lin = list(_LINEAR)
    coords = points.state[:, lin] * w[lin]
    if not literal or w[PSI] == 0 or len(points) == 0:
        return coords, None
    period = 2 * np.pi * w[PSI]
    psi = np.mod(points.state[:, PSI], 2 * np.pi) * w[PSI]
    psi[psi >= period] -= period
    # cKDTree's box is periodic in every axis: shift the linear axes into [0, span) and make the
    # box wider than span + radius there, so nothing wraps except psi.
    coords -= coords.min(axis=0)
    box = np.append(coords.max(axis=0) + 2 * radius + 1.0, period)
    return np.column_stack([coords, psi]), box


def _tree(points: SamplePoints, weights: ConnectionWeights,
          settings: ConnectionSettings) -> tuple[cKDTree, float]:
    radius = settings.threshold * (1 + _RADIUS_MARGIN)
    coords, box = _tree_coordinates(points, weights, settings.literal, radius)
    return cKDTree(coords, boxsize=box), radius


def count_bound(points: SamplePoints, weights: ConnectionWeights,
                settings: ConnectionSettings) -> int:
    """An upper bound on the number of connections, cheap (counts, allocates no pairs).

    Counts ordered pairs within the radius, same-maneuver pairs included.
    """
    tree, radius = _tree(points, weights, settings)
    return int(tree.count_neighbors(tree, radius)) - len(points)


def connection_counts(points: SamplePoints, weights: ConnectionWeights,
                      thresholds: np.ndarray, literal: bool = False) -> np.ndarray:
    """Number of connections (directed, different maneuvers) at each threshold [s], cheaply.

    Counts with cKDTree.count_neighbors (no pair is allocated), so a threshold can be chosen
    before a search; t_ab exactly at a threshold counts as below it.
    """
    thresholds = np.asarray(thresholds, dtype=float)
    coords, box = _tree_coordinates(points, weights, literal, float(thresholds.max()))
    tree = cKDTree(coords, boxsize=box)
    total = tree.count_neighbors(tree, thresholds) - len(points)
    for m in np.unique(points.maneuver):
        own = cKDTree(coords[points.maneuver == m], boxsize=box)
        total = total - (own.count_neighbors(own, thresholds) - own.n)
    return np.asarray(total, dtype=np.int64)


def indexed_pairs(points: SamplePoints, weights: ConnectionWeights,
                  settings: ConnectionSettings, sources: np.ndarray | None = None
                  ) -> DirectedPairs:
    """Every directed pair of points of different maneuvers with t_ab < threshold (cKDTree),
    out of the points `sources` (indices; default all)."""
    radius = settings.threshold * (1 + _RADIUS_MARGIN)
    coords, box = _tree_coordinates(points, weights, settings.literal, radius)
    sources = np.arange(len(points)) if sources is None else np.asarray(sources, dtype=np.int64)
    found = cKDTree(coords[sources], boxsize=box).sparse_distance_matrix(
        cKDTree(coords, boxsize=box), radius, output_type='ndarray')
    p, q = sources[found['i']], found['j'].astype(np.int64)
    del found
    other = points.maneuver[p] != points.maneuver[q]
    return DirectedPairs(*_finish(points, weights, settings, p[other], q[other]))


def brute_force_pairs(points: SamplePoints, weights: ConnectionWeights,
                      settings: ConnectionSettings, sources: np.ndarray | None = None,
                      chunk_elements: int = 4_000_000) -> DirectedPairs:
    """The pairs of `indexed_pairs` by chunked pairwise NumPy (sources: a subset of points).

    Memory: about 24 * chunk_elements bytes at a time.
    """
    n = len(points)
    sources = np.arange(n) if sources is None else np.asarray(sources, dtype=np.int64)
    w = weights.w
    radius2 = (settings.threshold * (1 + _RADIUS_MARGIN)) ** 2
    scaled = points.state * w
    rows = max(1, chunk_elements // max(n, 1))
    found_source, found_target = [], []
    for start in range(0, len(sources), rows):
        chunk = sources[start:start + rows]
        d2 = np.zeros((len(chunk), n))
        for k in _LINEAR:
            diff = scaled[chunk, k, None] - scaled[None, :, k]
            d2 += diff * diff
        if settings.literal:
            diff = wrap_angle(points.state[chunk, PSI, None] - points.state[None, :, PSI])
            diff *= w[PSI]
            d2 += diff * diff
        d2[points.maneuver[chunk, None] == points.maneuver[None, :]] = np.inf
        i, j = np.nonzero(d2 <= radius2)
        found_source.append(chunk[i])
        found_target.append(j)
    empty = np.zeros(0, np.int64)
    source = np.concatenate(found_source) if found_source else empty
    target = np.concatenate(found_target) if found_target else empty
    return DirectedPairs(*_finish(points, weights, settings, source, target))


@njit(cache=True)
def _forward_pass(columns, w, maneuver, threshold, source, target, t_ab):
    """Pairs p < q of points of different maneuvers with t_ab < threshold, t_ab as
    `pair_distance` computes it (same operations, same order per pair), written as p -> q in
    order of p, then q, from slot 0; returns their number K (the arrays need K slots). The
    sums of one p run over all q at once (the compiler vectorises them); only a sum below
    `squared`, a bound just above threshold^2 that every t < threshold passes (a correctly
    rounded sqrt below threshold has an exact square below it), takes the square root and the
    exact test, so a sparse library (agile: 23 % of pairs) skips most of them: 27 against 41 ms
    for agile, 0.55 against 0.68-0.82 s for gentle at stride 1 (warm pages, this machine)."""
    n = columns.shape[1]
    squared = threshold * threshold * (1.0 + 1e-12)
    total = np.empty(n)
    k = 0
    for p in range(n):
        m = n - p - 1
        total[:m] = 0.0
        for a in range(columns.shape[0]):
            x, wa, column = columns[a, p], w[a], columns[a]
            for j in range(m):
                d = x - column[p + 1 + j]
                d *= wa
                total[j] += d * d
        own = maneuver[p]
        for j in range(m):
            if total[j] < squared:
                t = math.sqrt(total[j])
                if t < threshold and maneuver[p + 1 + j] != own:
                    source[k], target[k], t_ab[k] = p, p + 1 + j, t
                    k += 1
    return k


def streamed_pairs(points: SamplePoints, weights: ConnectionWeights,
                   settings: ConnectionSettings) -> DirectedPairs:
    """The pairs of `indexed_pairs` (same set, same t_ab bit for bit) written
    straight into their output in one pass: p -> q for p < q, then the q -> p half copied
    from it. For dense thresholds (most pairs connect), where a tree search's cost is its
    output. Memory: the output (24 bytes per directed pair) is resident; the arrays are
    reserved for all n (n - 1) directed pairs of the n points (untouched pages cost no memory),
    so the count need not be known before. psi as a symmetry only (not `literal`)."""
    if settings.literal:
        raise LibraryError('streamed_pairs treats psi as a symmetry: not for literal=True')
    axes = list(_LINEAR)
    columns = np.ascontiguousarray(points.state.T[axes])
    w = np.ascontiguousarray(weights.w[axes], dtype=float)
    maneuver = np.ascontiguousarray(points.maneuver, dtype=np.int64)
    n = len(points)
    slots = n * (n - 1)
    source, target, t_ab = np.empty(slots, np.int64), np.empty(slots, np.int64), np.empty(slots)
    half = _forward_pass(columns, w, maneuver, settings.threshold, source, target, t_ab)
    source[half:2 * half] = target[:half]
    target[half:2 * half] = source[:half]
    t_ab[half:2 * half] = t_ab[:half]
    return DirectedPairs(source[:2 * half], target[:2 * half], t_ab[:2 * half])


def find_connections(library: Library, weights: ConnectionWeights,
                     settings: ConnectionSettings | None = None,
                     brute_force: bool = False,
                     max_connections: int = MAX_CONNECTIONS,
                     block_pairs: int = BLOCK_PAIRS) -> ConnectionLibrary:
    """The connection library of `library` by eq. 1 (cKDTree, or the brute-force baseline).

    Searches, sorts and splices the connections out of one block of source samples at a time
    (block sources x candidate samples about `block_pairs`) into the result; the result is the
    same for every block size. Memory: ROW_BYTES (40) bytes per connection in the result plus
    one block's work, under 1 GB at the default `block_pairs` (measured peak RSS: 8.2 GB for
    the stride-1 gentle library, 182.6 million connections, 7.3 GB; 1.1 GB for stride 5).
    Raises LibraryError before searching when `count_bound` exceeds `max_connections`.
    """
    settings = ConnectionSettings() if settings is None else settings
    if len(library.maneuvers) < 2:
        raise LibraryError('a connection search needs at least two maneuvers')
    points = sample_points(library, settings.stride)
    bound = count_bound(points, weights, settings)
    if bound > max_connections:
        # The count falls with the square of the stride.
        stride = settings.stride * math.ceil(math.sqrt(bound / max_connections))
        raise LibraryError(f'up to {bound} connections (t_ab < {settings.threshold:g} s, '
                           f'stride {settings.stride}) exceed the limit of {max_connections}: '
                           f'raise the stride (about {stride} fits), lower the threshold or '
                           'raise the limit')
    search = brute_force_pairs if brute_force else indexed_pairs
    return from_pair_blocks(library.library_id, library,
                            _pair_blocks(points, weights, settings, search, block_pairs), bound,
                            settings, weights)


def _pair_blocks(points: SamplePoints, weights: ConnectionWeights, settings: ConnectionSettings,
                 search, block_pairs: int) -> Iterator[tuple[np.ndarray, ...]]:
    """The pairs of `search` out of consecutive blocks of source points, as the
    (from_maneuver, from_sample, to_maneuver, to_sample, t_ab) arrays of `from_pair_blocks`."""
    rows = max(1, block_pairs // len(points))
    for start in range(0, len(points), rows):
        pairs = search(points, weights, settings,
                       sources=np.arange(start, min(start + rows, len(points))))
        yield (points.maneuver[pairs.source], points.sample[pairs.source],
               points.maneuver[pairs.target], points.sample[pairs.target], pairs.t_ab)
