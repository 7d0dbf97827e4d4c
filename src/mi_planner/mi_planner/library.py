"""The Maneuver Automaton primitive library: trims, maneuvers, and its file format.

Primitives are stored in their own frame: a primitive starts at the origin with heading 0, and is
placed in the world by the symmetry group of the Drift's dynamics (translation in x, y, z and a
rotation about the vertical), paper Sec. II. Positions are NED [m], headings clockwise from north
[rad], the eq. 1 state is [alpha beta phi theta psi u p q r] (rad, m/s, rad/s; psi relative to the
primitive frame).

File format (`.npz`, NumPy's zip of arrays, no pickles): the array `meta` holds UTF-8 JSON with the
format version, sample period, FDM parameter hash, generator version, counts and a SHA-256 of every
other array; maneuver samples are concatenated with an offsets array. Loading checks all of it.
"""

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# The file's identity (format, kinds, content id) is shared with the controller, which reads
# the table of contents of this file (mi_common.catalogue); the planner takes it from here.
from mi_common.catalogue import KIND_FIGHTER, KIND_MANEUVER, KINDS, library_id_of  # noqa: F401
from mi_common.catalogue import LIBRARY_FORMAT as FORMAT_NAME
from mi_common.catalogue import LIBRARY_FORMAT_VERSION as FORMAT_VERSION
from mi_common.npz_format import digest, read_npz, write_npz
from mi_planner.errors import LibraryError

STATE_NAMES = ('alpha', 'beta', 'phi', 'theta', 'psi', 'u', 'p', 'q', 'r')
PSI = STATE_NAMES.index('psi')
DATA = Path(__file__).resolve().parent / 'data'
DEFAULT_LIBRARY = DATA / 'library.npz'  # committed: "gentle", smoothstep blends (mi_lab)
DEFAULT_CONNECTIONS = DATA / 'connections.npz'  # full eq. 1 library, built by `make setup`
AGILE_LIBRARY = DATA / 'library_agile.npz'  # committed: minimum-time optimal control (issue 13)
AGILE_CONNECTIONS = DATA / 'connections_agile.npz'  # built by `make setup`
LIBRARY_NAMES = {'gentle': DEFAULT_LIBRARY, 'agile': AGILE_LIBRARY}
CONNECTION_NAMES = {'gentle': DEFAULT_CONNECTIONS, 'agile': AGILE_CONNECTIONS}


def resolve_library(name_or_path: str | Path) -> Path:
    """The file of a primitive library given by name (`gentle`, `agile`) or path.

    Every command that takes a library resolves it here; a name wins over a file of that name in
    the working directory (write ./gentle to mean that file).
    """
    return LIBRARY_NAMES.get(str(name_or_path), Path(name_or_path))


def resolve_connections(name_or_path: str | Path) -> Path:
    """The connection library file of a library name (`gentle`, `agile`) or a path as given."""
    return CONNECTION_NAMES.get(str(name_or_path), Path(name_or_path))


def rotate_z(heading: float | np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Rotate horizontal NED vectors (..., 2) by heading(s) [rad] (clockwise seen from above)."""
    c, s = np.cos(heading), np.sin(heading)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def place(origin: np.ndarray, heading: float, position: np.ndarray,
          rel_heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply the symmetry group: primitive-frame samples -> world NED positions and headings.

    origin: (3,) world position of the primitive frame [m]; heading: its world heading [rad];
    position: (N, 3) samples in the primitive frame; rel_heading: (N,) [rad].
    """
    world = np.empty_like(position, dtype=float)
    world[:, :2] = origin[:2] + rotate_z(heading, position[:, :2])
    world[:, 2] = origin[2] + position[:, 2]
    return world, heading + rel_heading


@dataclass(frozen=True)
class Trim:
    """A steady flight condition held with constant controls (paper Sec. II).

    velocity: invariant motion per second in the trim's own frame [dx forward, dy right, dz down
    (m/s), dpsi (rad/s)]; state: FDM rigid-body state (13,) at heading 0; controls: (4,);
    x9: the eq. 1 state with psi = 0.
    """

    id: int
    name: str
    airspeed: float
    flight_path_angle: float
    turn_rate: float
    state: np.ndarray
    controls: np.ndarray
    x9: np.ndarray
    velocity: np.ndarray

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (N, 3) [m] and heading (N,) [rad] after holding the trim for times t [s]."""
        t = np.asarray(t, dtype=float)
        dx, dy, dz, dpsi = self.velocity
        heading = dpsi * t
        if abs(dpsi) < 1e-9:
            xy = np.stack([dx * t, dy * t], axis=-1)
        else:
            # integral of Rz(dpsi t) [dx, dy] dt, closed form
            s, c = np.sin(heading), np.cos(heading)
            xy = np.stack([(dx * s + dy * (c - 1)) / dpsi,
                           (dx * (1 - c) + dy * s) / dpsi], axis=-1)
        return np.column_stack([xy, dz * t]), heading


@dataclass(frozen=True)
class Maneuver:
    """A finite-time primitive flown on the FDM, from trim `start_trim` to trim `end_trim`.

    time (N,) [s] from 0; position (N, 3) NED [m] and heading (N,) [rad] relative to the start;
    state (N, 9) the eq. 1 state; controls (N, 4) the controls that flew each sample.
    """

    id: int
    name: str
    kind: str
    start_trim: int
    end_trim: int
    time: np.ndarray
    position: np.ndarray
    heading: np.ndarray
    state: np.ndarray
    controls: np.ndarray

    @property
    def duration(self) -> float:
        """[s]"""
        return float(self.time[-1])

    @property
    def samples(self) -> int:
        return len(self.time)


@dataclass(frozen=True)
class Library:
    """Trims and maneuvers of one Drift model, sampled at `sample_period` [s]."""

    trims: tuple[Trim, ...]
    maneuvers: tuple[Maneuver, ...]
    sample_period: float
    fdm_hash: str
    generator_version: str
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for i, t in enumerate(self.trims):
            if t.id != i:
                raise LibraryError(f'trim {t.name!r} has id {t.id}, expected {i}')
        for i, m in enumerate(self.maneuvers):
            if m.id != i:
                raise LibraryError(f'maneuver {m.name!r} has id {m.id}, expected {i}')
            if m.kind not in KINDS:
                raise LibraryError(f'maneuver {m.name!r} has unknown kind {m.kind!r}')
            for end in (m.start_trim, m.end_trim):
                if not 0 <= end < len(self.trims):
                    raise LibraryError(f'maneuver {m.name!r} names trim {end}, '
                                       'which does not exist')

    def maneuvers_from(self, trim_id: int) -> tuple[Maneuver, ...]:
        """Maneuvers of kind `maneuver` starting in trim `trim_id` (fighter maneuvers excluded)."""
        return tuple(m for m in self.maneuvers
                     if m.start_trim == trim_id and m.kind == KIND_MANEUVER)

    @functools.cached_property
    def library_id(self) -> str:
        """Content hash of the library (first 16 hex digits of a SHA-256), computed once."""
        arrays, _ = _to_arrays(self)
        return library_id_of({name: digest(array) for name, array in arrays.items()})


def _to_arrays(lib: Library) -> tuple[dict[str, np.ndarray], dict]:
    man = lib.maneuvers
    offsets = np.cumsum([0] + [m.samples for m in man]).astype(np.int64)

    def cat(name: str, width: int) -> np.ndarray:
        if not man:
            return np.zeros((0, width))
        return np.concatenate([np.asarray(getattr(m, name), float).reshape(-1, width)
                               for m in man])

    arrays = {
        'trim_scalars': np.array([[t.airspeed, t.flight_path_angle, t.turn_rate]
                                  for t in lib.trims], float).reshape(-1, 3),
        'trim_state': np.array([t.state for t in lib.trims], float).reshape(-1, 13),
        'trim_controls': np.array([t.controls for t in lib.trims], float).reshape(-1, 4),
        'trim_x9': np.array([t.x9 for t in lib.trims], float).reshape(-1, 9),
        'trim_velocity': np.array([t.velocity for t in lib.trims], float).reshape(-1, 4),
        'maneuver_trims': np.array([[m.start_trim, m.end_trim] for m in man],
                                   np.int64).reshape(-1, 2),
        'maneuver_offsets': offsets,
        'sample_time': cat('time', 1)[:, 0],
        'sample_position': cat('position', 3),
        'sample_heading': cat('heading', 1)[:, 0],
        'sample_state': cat('state', 9),
        'sample_controls': cat('controls', 4),
    }
    meta = {
        'sample_period': lib.sample_period,
        'fdm_hash': lib.fdm_hash,
        'generator_version': lib.generator_version,
        'trim_names': [t.name for t in lib.trims],
        'maneuver_names': [m.name for m in man],
        'maneuver_kinds': [m.kind for m in man],
        'info': lib.info,
    }
    return arrays, meta


def save_library(path: Path, lib: Library, overwrite: bool = False) -> None:
    """Save `lib` to `path` (.npz) atomically."""
    arrays, meta = _to_arrays(lib)
    write_npz(path, FORMAT_NAME, FORMAT_VERSION, arrays, meta, overwrite)


def load_library(path: Path, fdm_hash: str | None = None) -> Library:
    """Load a library file; `fdm_hash`, when given, must match the one it was built with.

    Raises LibraryError naming the problem: missing, not a library, truncated or corrupt, other
    format version, other FDM parameters.
    """
    data, meta = read_npz(path, FORMAT_NAME, FORMAT_VERSION, 'primitive library',
                          LibraryError)
    if fdm_hash is not None and meta.get('fdm_hash') != fdm_hash:
        raise LibraryError(f'{path}: built for other FDM parameters (hash {meta.get("fdm_hash")},'
                           f' current {fdm_hash}): rebuild the library')
    try:
        return _from_arrays(data, meta)
    except (ValueError, IndexError, KeyError) as error:
        raise LibraryError(f'{path}: inconsistent library contents ({error})') from None


def _from_arrays(a: dict[str, np.ndarray], meta: dict) -> Library:
    trims = tuple(
        Trim(id=i, name=name, airspeed=float(s[0]), flight_path_angle=float(s[1]),
             turn_rate=float(s[2]), state=a['trim_state'][i], controls=a['trim_controls'][i],
             x9=a['trim_x9'][i], velocity=a['trim_velocity'][i])
        for i, (name, s) in enumerate(zip(meta['trim_names'], a['trim_scalars'], strict=True)))
    off = a['maneuver_offsets']
    maneuvers = tuple(
        Maneuver(id=i, name=name, kind=kind, start_trim=int(a['maneuver_trims'][i, 0]),
                 end_trim=int(a['maneuver_trims'][i, 1]),
                 time=a['sample_time'][off[i]:off[i + 1]],
                 position=a['sample_position'][off[i]:off[i + 1]],
                 heading=a['sample_heading'][off[i]:off[i + 1]],
                 state=a['sample_state'][off[i]:off[i + 1]],
                 controls=a['sample_controls'][off[i]:off[i + 1]])
        for i, (name, kind) in enumerate(zip(meta['maneuver_names'], meta['maneuver_kinds'],
                                             strict=True)))
    return Library(trims=trims, maneuvers=maneuvers, sample_period=float(meta['sample_period']),
                   fdm_hash=meta['fdm_hash'], generator_version=meta['generator_version'],
                   info=meta.get('info', {}))
