"""Maneuver-to-maneuver connections of eq. 1 (paper Sec. III.A): data model and file format.

A connection (a, i) -> (b, j) says that sample i of maneuver a and sample j of maneuver b have
near-identical non-invariant states (t_ab below a threshold), so the aircraft flying a may switch
to b at that point. The splice places b's frame in a's frame so position and heading are
continuous: yaw = heading_a[i] - heading_b[j], translation = position_a[i] - Rz(yaw) position_b[j]
(NED, metres, radians).

File format (`.npz` through `mi_common.npz_format`): the arrays of `ConnectionLibrary` and a JSON
`meta` with the format version, the `library_id` of the primitive library the connections belong
to, the search settings (threshold, stride, literal), the eq. 1 weights, counts and digests. A
pruned subset is the same format (its `full_count` says how many connections it was cut from).

Storage per connection (40 bytes): maneuver ids and sample indices int32, t_ab, translation, yaw
and utility float32. float32 keeps positions within 0.1 mm below 1 km from the origin of a's frame,
yaw within 1e-7 rad (yaw is wrapped to (-pi, pi]), t_ab within 1e-7 relative, and integer
utility tallies exact below 2**24.
"""

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mi_common.frames import wrap_angle
from mi_common.npz_format import read_npz, write_npz
from mi_planner.errors import LibraryError
from mi_planner.library import Library, rotate_z
from mi_planner.weights import ConnectionWeights

FORMAT_NAME = 'mi-connection-library'
FORMAT_VERSION = 1

INDEX_DTYPE = np.int32
VALUE_DTYPE = np.float32
ROW_BYTES = 4 * 4 + 4 + 3 * 4 + 4 + 4
# Default cap on a search's result: 20 million connections are 0.8 GB stored, under 2 GB
# while built (mi_lab.connection_search.find_connections).
MAX_CONNECTIONS = 20_000_000

# field name -> (dtype, trailing shape)
_ARRAYS = {
    'from_maneuver': (INDEX_DTYPE, ()),
    'from_sample': (INDEX_DTYPE, ()),
    'to_maneuver': (INDEX_DTYPE, ()),
    'to_sample': (INDEX_DTYPE, ()),
    't_ab': (VALUE_DTYPE, ()),
    'translation': (VALUE_DTYPE, (3,)),
    'yaw': (VALUE_DTYPE, ()),
    'utility': (VALUE_DTYPE, ()),
}


@dataclass(frozen=True)
class ConnectionSettings:
    """Settings of the eq. 1 naive search (paper Sec. III.A, IV.C).

    threshold: a pair connects when t_ab < threshold [s] (the paper's 2.5 s).
    stride: every `stride`-th sample of each maneuver is a candidate (samples 0, k, 2k, ...;
    1 = every sample). literal: psi enters t_ab as in eq. 1 (wrapped difference of the
    maneuvers' relative headings); by default it does not, since the splice rotates b to match
    a's heading, which makes psi a symmetry variable.
    """

    threshold: float = 2.5
    stride: int = 1
    literal: bool = False

    def __post_init__(self) -> None:
        if not (np.isfinite(self.threshold) and self.threshold > 0):
            raise LibraryError(f'threshold {self.threshold} s must be finite and > 0')
        if int(self.stride) != self.stride or self.stride < 1:
            raise LibraryError(f'stride {self.stride} must be an integer >= 1')


@dataclass(frozen=True)
class ConnectionLibrary:
    """Connections as parallel arrays, sorted by (from_maneuver, from_sample, t_ab).

    from_maneuver, from_sample, to_maneuver, to_sample: int arrays (K,); t_ab: (K,) [s];
    translation: (K, 3) [m] and yaw: (K,) [rad], the splice of b's frame in a's frame;
    utility: (K,) Monte Carlo tally (0 before pruning). settings and weights: how the
    connections were found; full_count: size of the full search result this library was pruned
    from (None: it is the full result).
    """

    library_id: str
    from_maneuver: np.ndarray
    from_sample: np.ndarray
    to_maneuver: np.ndarray
    to_sample: np.ndarray
    t_ab: np.ndarray
    translation: np.ndarray
    yaw: np.ndarray
    utility: np.ndarray
    settings: ConnectionSettings = field(default_factory=ConnectionSettings)
    weights: ConnectionWeights | None = None
    full_count: int | None = None

    def __post_init__(self) -> None:
        count = len(self.t_ab)
        for name, (_, tail) in _ARRAYS.items():
            shape = np.shape(getattr(self, name))
            if shape != (count, *tail):
                raise LibraryError(f'connection array {name!r} has shape {shape}, expected '
                                   f'{(count, *tail)}')

    def __len__(self) -> int:
        return len(self.t_ab)

    @property
    def nbytes(self) -> int:
        """Memory of the arrays [bytes]."""
        return sum(getattr(self, name).nbytes for name in _ARRAYS)

    def leaving(self, maneuver: int, from_sample: int = 0) -> np.ndarray:
        """Row indices of connections out of `maneuver` at samples >= `from_sample`, in order."""
        lo = np.searchsorted(self.from_maneuver, maneuver, side='left')
        hi = np.searchsorted(self.from_maneuver, maneuver, side='right')
        rows = np.arange(lo, hi)
        return rows[self.from_sample[lo:hi] >= from_sample]

    def subset(self, rows: np.ndarray) -> 'ConnectionLibrary':
        """The connections at `rows` (indices or a boolean mask), in the library's order."""
        rows = np.asarray(rows)
        if rows.dtype == bool:
            if rows.shape != (len(self),):
                raise LibraryError(f'mask has shape {rows.shape}, expected ({len(self)},)')
            rows = np.flatnonzero(rows)
        rows = np.unique(rows.astype(np.int64))
        if len(rows) and (rows[0] < 0 or rows[-1] >= len(self)):
            raise LibraryError(f'rows out of range 0..{len(self) - 1}')
        arrays = {name: getattr(self, name)[rows] for name in _ARRAYS}
        full = len(self) if self.full_count is None else self.full_count
        return ConnectionLibrary(library_id=self.library_id, settings=self.settings,
                                 weights=self.weights, full_count=full, **arrays)

    def with_utility(self, utility: np.ndarray) -> 'ConnectionLibrary':
        """The same connections with the Monte Carlo tally `utility` (K,)."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        arrays['utility'] = np.asarray(utility, dtype=VALUE_DTYPE)
        return ConnectionLibrary(library_id=self.library_id, settings=self.settings,
                                 weights=self.weights, full_count=self.full_count, **arrays)


def from_pairs(library_id: str, library: Library, from_maneuver: np.ndarray,
               from_sample: np.ndarray, to_maneuver: np.ndarray, to_sample: np.ndarray,
               t_ab: np.ndarray, settings: ConnectionSettings,
               weights: ConnectionWeights | None) -> ConnectionLibrary:
    """Build a sorted ConnectionLibrary from directed pairs, computing the splices vectorised."""
    return from_pair_blocks(library_id, library,
                            [(from_maneuver, from_sample, to_maneuver, to_sample, t_ab)],
                            len(t_ab), settings, weights)


def from_pair_blocks(library_id: str, library: Library, blocks: Iterable[tuple[np.ndarray, ...]],
                     capacity: int, settings: ConnectionSettings,
                     weights: ConnectionWeights | None) -> ConnectionLibrary:
    """`from_pairs` of the pairs of `blocks`, sorted and spliced one block at a time into the
    result, so the memory beyond the result is one block's.

    blocks: (from_maneuver, from_sample, to_maneuver, to_sample, t_ab) arrays each, every
    block's source samples after the previous block's in (maneuver, sample) order. capacity:
    at least the number of pairs; the arrays are reserved at it (untouched pages cost no
    memory) and cut to the count at the end.
    """
    offsets, position, heading = _flat_samples(library)
    owner = np.repeat(np.arange(len(library.maneuvers), dtype=INDEX_DTYPE), np.diff(offsets))
    local = (np.arange(offsets[-1]) - offsets[owner]).astype(INDEX_DTYPE)
    below = _below(settings.threshold)
    bits = max(1, int(offsets[-1] - 1).bit_length())
    if 2 * bits + 31 > 63:
        raise LibraryError(f'{offsets[-1]} samples: too many for the connection sort key')
    rows = {name: np.empty((capacity, *tail), dtype) for name, (dtype, tail) in _ARRAYS.items()}
    count, last_source = 0, -1
    for from_maneuver, from_sample, to_maneuver, to_sample, t_ab in blocks:
        # One int64 key sorts by (maneuver, sample, t_ab, target): the global sample index of
        # the source, the bits of the float32 t_ab (>= 0, they order like the values), then the
        # global sample index of the target. No two pairs share a key, so the order is the same
        # whatever the sort (NumPy's differs by CPU between equal keys) and the order of the
        # pairs; blocks of consecutive sources are consecutive runs of keys.
        t32 = np.minimum(np.asarray(t_ab, dtype=VALUE_DTYPE), below)
        key = (offsets[from_maneuver] + from_sample) << (31 + bits)
        key |= t32.view(np.uint32).astype(np.int64) << bits
        del t32
        key |= offsets[to_maneuver] + to_sample
        key.sort()
        end = count + len(key)
        if end > capacity:
            raise LibraryError(f'more than capacity {capacity} pairs')
        src = key >> (31 + bits)
        if len(key) and src[0] <= last_source:
            raise LibraryError('pair blocks are not in order of their source samples')
        last_source = src[-1] if len(key) else last_source
        dst = key & ((1 << bits) - 1)
        key >>= bits
        key &= 0x7FFFFFFF
        rows['t_ab'][count:end] = key.astype(np.uint32).view(VALUE_DTYPE)
        del key
        rows['from_maneuver'][count:end] = owner[src]
        rows['from_sample'][count:end] = local[src]
        rows['to_maneuver'][count:end] = owner[dst]
        rows['to_sample'][count:end] = local[dst]
        rows['translation'][count:end], rows['yaw'][count:end] = _splice_flat(position, heading,
                                                                              src, dst)
        rows['utility'][count:end] = 0
        count = end
    for array in rows.values():
        # shrinks in place: realloc keeps the first `count` rows, copies nothing
        array.resize((count, *array.shape[1:]), refcheck=False)
    return ConnectionLibrary(library_id=library_id, settings=settings, weights=weights, **rows)


def _below(threshold: float) -> np.float32:
    """The largest float32 below `threshold`: rounding to float32 keeps t_ab < threshold."""
    cap = np.float32(threshold)
    while cap >= threshold:
        cap = np.nextafter(cap, np.float32(0))
    return cap


def splice(library: Library, a: int, i: int, b: int, j: int) -> tuple[np.ndarray, float]:
    """Translation (3,) [m] and yaw [rad] placing maneuver b's frame so that b[j] meets a[i]."""
    ma, mb = library.maneuvers[a], library.maneuvers[b]
    yaw = float(ma.heading[i] - mb.heading[j])
    translation = np.empty(3)
    translation[:2] = ma.position[i, :2] - rotate_z(yaw, mb.position[j, :2])
    translation[2] = ma.position[i, 2] - mb.position[j, 2]
    return translation, yaw


def splice_many(library: Library, a: np.ndarray, i: np.ndarray, b: np.ndarray,
                j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`splice` for arrays of connections: translations (K, 3) [m], yaws (K,) wrapped [rad]."""
    offsets, position, heading = _flat_samples(library)
    return _splice_flat(position, heading, offsets[a] + i, offsets[b] + j)


def _flat_samples(library: Library) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (M + 1,) int64 of each maneuver's first sample, positions (N, 3), headings (N,)."""
    offsets = np.cumsum([0] + [m.samples for m in library.maneuvers]).astype(np.int64)
    position = np.concatenate([m.position for m in library.maneuvers]).reshape(-1, 3)
    heading = np.concatenate([m.heading for m in library.maneuvers])
    return offsets, position, heading


def _splice_flat(position: np.ndarray, heading: np.ndarray, src: np.ndarray,
                 dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Splices between flat sample indices src -> dst: translations (K, 3), yaws (K,)."""
    yaw = heading[src] - heading[dst]
    translation = np.empty((len(src), 3))
    translation[:, :2] = position[src, :2] - rotate_z(yaw, position[dst, :2])
    translation[:, 2] = position[src, 2] - position[dst, 2]
    return translation, np.asarray(wrap_angle(yaw)).reshape(-1)


def save_connections(path: Path, connections: ConnectionLibrary, overwrite: bool = False) -> None:
    """Save `connections` to `path` (.npz) atomically."""
    c = connections
    arrays = {name: np.ascontiguousarray(getattr(c, name)) for name in _ARRAYS}
    meta = {
        'library_id': c.library_id,
        'settings': {'threshold': c.settings.threshold, 'stride': c.settings.stride,
                     'literal': c.settings.literal},
        'weights': None if c.weights is None else c.weights.to_meta(),
        'counts': {'connections': len(c), 'full_count': c.full_count,
                   'source_maneuvers': int(len(np.unique(c.from_maneuver)))},
    }
    write_npz(path, FORMAT_NAME, FORMAT_VERSION, arrays, meta, overwrite)


def load_connections(path: Path, library_id: str | None = None) -> ConnectionLibrary:
    """Load a connection library; `library_id`, when given, must be the one it was built for.

    Raises LibraryError naming the problem: missing, not a connection library, truncated or
    corrupt, other format version, built for another primitive library, inconsistent arrays.
    """
    what = 'connection library'
    data, meta = read_npz(path, FORMAT_NAME, FORMAT_VERSION, what, LibraryError)
    try:
        if library_id is not None and meta['library_id'] != library_id:
            raise LibraryError(f'{path}: built for primitive library {meta["library_id"]}, not '
                               f'{library_id}: rebuild the connections')
        for name, (dtype, _) in _ARRAYS.items():
            if name not in data:
                raise LibraryError(f'{path}: array {name!r} is missing')
            if data[name].dtype != dtype:
                raise LibraryError(f'{path}: array {name!r} has dtype {data[name].dtype}, '
                                   f'expected {np.dtype(dtype)}')
        s = meta['settings']
        settings = ConnectionSettings(threshold=float(s['threshold']), stride=int(s['stride']),
                                      literal=bool(s['literal']))
        weights = None if meta['weights'] is None else ConnectionWeights.from_meta(
            meta['weights'])
        full = meta['counts']['full_count']
        connections = ConnectionLibrary(library_id=str(meta['library_id']), settings=settings,
                                        weights=weights,
                                        full_count=None if full is None else int(full),
                                        **{name: data[name] for name in _ARRAYS})
    except (KeyError, TypeError, ValueError) as error:
        raise LibraryError(f'{path}: inconsistent {what} metadata ({error!r})') from None
    except LibraryError as error:
        if str(error).startswith(str(path)):
            raise
        raise LibraryError(f'{path}: {error}') from None
    if len(connections) != meta['counts']['connections']:
        raise LibraryError(f'{path}: holds {len(connections)} connections, metadata says '
                           f'{meta["counts"]["connections"]}')
    key = (connections.from_maneuver.astype(np.int64) << 32) | connections.from_sample
    if np.any(np.diff(key) < 0):
        raise LibraryError(f'{path}: connections are not sorted by (from_maneuver, from_sample)')
    return connections
