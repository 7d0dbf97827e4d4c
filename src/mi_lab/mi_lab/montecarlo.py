"""Monte Carlo utility of the eq. 1 connections and pruning by it (paper Sec. III.A, IV.C).

The aircraft flies random obstacle fields (paper-like by default: `mi_sensor.field`) with the
100 m range sensor; obstacles appear as they enter the sensing horizon and force re-planning
(Algorithm 1 around Hybrid A*). Tracking is perfect (`harness.KinematicTracker`: the aircraft is
on the primitives' positions) and the obstacles carry the Replanner's bumper
(`ReplannerSettings.bumper`, 10 m) for the tracking errors the real aircraft would have.

What counts: a *re-planning decision* is a step that ran the planner because known obstacles
cut the plan, whatever it did: INTERRUPTED (switched through a connection), REPLANNED_FROM_TRIM
(the aircraft was in a trim, or re-planned from the end of its maneuver) or FAILED. Horizon
extensions of a clear plan and the initial plan are not decisions (no obstacle forced them).
Trim re-plans count as decisions, as the paper counts re-planning decisions, but tally nothing:
only a successful INTERRUPTED decision tallies the connection row it switched through
(`Decision.connection`). The tally of a row is its utility.

Determinism: the planner's wall-time budgets (search and decision) run on a `CountingClock`
that advances `clock_tick` seconds per call, so a flight does the same work on any machine and
load; only counts bound the work. Work is split into chunks: chunk k flies fields drawn from
`numpy.random.default_rng(SeedSequence(seed).spawn(k + 1)[k])` until it has counted its quota of
decisions (`chunk_decisions`; the last chunk the rest), dropping any later decision of its last
flight. Tallies are integer sums of chunks, so they are identical whatever the order in which
workers finish them. `run_montecarlo` runs the chunks on a Dask client and checkpoints the
completed ones.

Pruning: `prune_top` keeps the rows of highest utility at a fraction of the full library (ties:
smaller t_ab first, then the row order); `prune_random` keeps as many rows uniformly at random.
"""

import contextlib
import dataclasses
import functools
import hashlib
import importlib.util
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_common.npz_format import read_npz, write_npz
from mi_lab.harness import HarnessSettings, Outcome, fly
from mi_planner.clock import CountingClock
from mi_planner.connections import ConnectionLibrary, load_connections
from mi_planner.errors import LibraryError, PlanningError
from mi_planner.hybrid_astar import HybridAStar, SearchSettings
from mi_planner.interruption import Decision, DecisionKind
from mi_planner.library import Library, load_library
from mi_planner.profile import MONTECARLO, FlightProfile
from mi_sensor.field import Field, generate_field

TALLY_FORMAT = 'mi-montecarlo-tally'
TALLY_VERSION = 3  # 3: settings hold the flight profile (mi_planner.profile)
# The code a tally depends on (`code_version`): the planner, what it senses and flies through,
# and the Monte Carlo loop itself. A package stands for every module in it but its ROS node
# (`*_node.py`), which the in-process Monte Carlo never imports.
CODE_MODULES = ('mi_planner', 'mi_sensor.geometry', 'mi_sensor.sensor', 'mi_sensor.field',
                'mi_lab.montecarlo', 'mi_lab.harness')


class MonteCarloError(PlanningError):
    """A Monte Carlo run, checkpoint, tally or pruning request is inconsistent."""


@dataclass(frozen=True)
class MonteCarloSettings:
    """The Monte Carlo of the module docstring: `decisions` in total (the paper's 400,000),
    `chunk_decisions` per chunk, fields drawn and flights planned with the flight `profile`
    (mi_planner.profile, default `montecarlo`); a chunk flying `max_flights_per_chunk` fields
    without reaching its quota is an error.

    skip_unchanged_retries: a failed re-plan is retried only when something changed since the
    failure (the known obstacles, or the plan segment the aircraft is in: the Replanner's
    retry_interval = inf), instead of every retry_interval on the same obstacles; a step that
    skips its retry runs no search and is no decision. Off by default (today's tallies)."""

    decisions: int = 400_000
    chunk_decisions: int = 250
    profile: FlightProfile = MONTECARLO
    max_flights_per_chunk: int = 10_000
    skip_unchanged_retries: bool = False

    def __post_init__(self) -> None:
        for name in ('decisions', 'chunk_decisions', 'max_flights_per_chunk'):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise MonteCarloError(f'{name} must be an integer >= 1, got {value}')
        if not self.profile.replanner.interruption:
            raise MonteCarloError('the Monte Carlo tallies connections: interruption must be on')

    @property
    def chunks(self) -> int:
        return -(-self.decisions // self.chunk_decisions)

    @property
    def flight_profile(self) -> FlightProfile:
        """The profile the flights use: `profile`, with retry_interval = inf when
        skip_unchanged_retries."""
        if not self.skip_unchanged_retries:
            return self.profile
        return dataclasses.replace(self.profile, replanner=dataclasses.replace(
            self.profile.replanner, retry_interval=math.inf))

    def quota(self, chunk: int) -> int:
        """Decisions chunk `chunk` counts."""
        if not 0 <= chunk < self.chunks:
            raise MonteCarloError(f'chunk {chunk} outside 0..{self.chunks - 1}')
        return min(self.chunk_decisions, self.decisions - chunk * self.chunk_decisions)


@dataclass(frozen=True)
class LibraryFiles:
    """Paths of the primitive library and its connection library, as workers load them."""

    library: str
    connections: str


@dataclass(frozen=True)
class ChunkTally:
    """One chunk's result: connection rows (R,) with their tallies (R,), the decisions counted
    by kind, flights flown and how many crossed their field."""

    chunk: int
    rows: np.ndarray
    counts: np.ndarray
    interrupted: int
    from_trim: int
    failed: int
    flights: int
    crossed: int

    @property
    def decisions(self) -> int:
        return self.interrupted + self.from_trim + self.failed


_COUNTERS = ('interrupted', 'from_trim', 'failed', 'flights', 'crossed')


@dataclass
class Tally:
    """The Monte Carlo result (or a checkpoint of one): the done chunks' results by chunk
    index, for a run of `chunks_total` chunks on the connection library `connections_id`.
    `fingerprint` identifies seed, settings (all but the total decisions) and libraries, so a
    checkpoint of a longer run serves a shorter one: its first chunks are the same;
    `code_version` the code that flew the chunks (`code_version()`; None in files written
    before it was recorded)."""

    fingerprint: str
    seed: int
    settings: dict
    library_id: str
    connections_id: str
    connection_count: int
    chunks_total: int
    chunks: dict[int, ChunkTally]
    code_version: str | None = None

    @property
    def complete(self) -> bool:
        return all(k in self.chunks for k in range(self.chunks_total))

    @property
    def counters(self) -> dict[str, int]:
        """Decisions by kind, flights and crossed fields summed over the done chunks."""
        return {name: sum(getattr(c, name) for c in self.chunks.values()) for name in _COUNTERS}

    @property
    def decisions(self) -> int:
        return sum(c.decisions for c in self.chunks.values())

    @property
    def utility(self) -> np.ndarray:
        """Tally (K,) int64 of every connection row over the done chunks."""
        utility = np.zeros(self.connection_count, np.int64)
        for chunk in self.chunks.values():
            np.add.at(utility, chunk.rows, chunk.counts)
        return utility

    def add(self, chunk: ChunkTally) -> None:
        """Add a chunk not yet done."""
        if chunk.chunk in self.chunks:
            raise MonteCarloError(f'chunk {chunk.chunk} is already in the tally')
        self.chunks[chunk.chunk] = chunk


def connections_id(connections: ConnectionLibrary) -> str:
    """Content hash (16 hex digits) of a connection library's rows, in order."""
    h = hashlib.sha256(connections.library_id.encode())
    for name in ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab'):
        h.update(np.ascontiguousarray(getattr(connections, name)).tobytes())
    return h.hexdigest()[:16]


def code_files() -> list[tuple[str, Path]]:
    """(module name, source file) of CODE_MODULES: every .py file of a package but its node
    module, in a fixed order."""
    files = []
    for name in CODE_MODULES:
        spec = importlib.util.find_spec(name)
        origin = Path(spec.origin)
        paths = ([path for path in sorted(origin.parent.glob('*.py'))
                  if not path.name.endswith('_node.py')]
                 if spec.submodule_search_locations else [origin])
        files.extend((name, path) for path in paths)
    return files


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Hash (16 hex digits) of the source of `code_files()`, so a checkpoint flown by other
    code is told apart from this code's."""
    h = hashlib.sha256()
    for name, path in code_files():
        h.update(f'{name}:{path.name}:'.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def settings_dict(settings: MonteCarloSettings) -> dict:
    """The settings as plain JSON-able values."""
    return json.loads(json.dumps(dataclasses.asdict(settings)))


def new_tally(settings: MonteCarloSettings, seed: int, library_id: str,
              connections: ConnectionLibrary) -> Tally:
    """An empty tally of a run of `settings` from `seed` on `connections`."""
    cid = connections_id(connections)
    plain = settings_dict(settings)
    identity = {k: v for k, v in plain.items() if k != 'decisions'}
    key = json.dumps({'seed': seed, 'settings': identity, 'library_id': library_id,
                      'connections_id': cid}, sort_keys=True)
    return Tally(fingerprint=hashlib.sha256(key.encode()).hexdigest()[:16], seed=seed,
                 settings=plain, library_id=library_id, connections_id=cid,
                 connection_count=len(connections), chunks_total=settings.chunks, chunks={},
                 code_version=code_version())


def save_tally(path: Path, tally: Tally, overwrite: bool = True) -> None:
    """Write a tally or checkpoint atomically: every done chunk's rows, counts and counters."""
    done = [tally.chunks[k] for k in sorted(tally.chunks)]
    arrays = {
        'chunk': np.array([c.chunk for c in done], np.int64),
        'offsets': np.cumsum([0] + [len(c.rows) for c in done]).astype(np.int64),
        'rows': np.concatenate([c.rows for c in done] + [np.zeros(0, np.int64)]),
        'counts': np.concatenate([c.counts for c in done] + [np.zeros(0, np.int64)]),
        'counters': np.array([[getattr(c, n) for n in _COUNTERS] for c in done],
                             np.int64).reshape(-1, len(_COUNTERS)),
    }
    meta = {'fingerprint': tally.fingerprint, 'seed': tally.seed, 'settings': tally.settings,
            'library_id': tally.library_id, 'connections_id': tally.connections_id,
            'connections': tally.connection_count, 'chunks_total': tally.chunks_total,
            'counters_columns': list(_COUNTERS), 'totals': tally.counters,
            'code_version': tally.code_version}
    write_npz(path, TALLY_FORMAT, TALLY_VERSION, arrays, meta, overwrite)


def load_tally(path: Path) -> Tally:
    """Read a tally or checkpoint written by `save_tally`; raises LibraryError if unreadable."""
    data, meta = read_npz(path, TALLY_FORMAT, TALLY_VERSION, 'Monte Carlo tally',
                           LibraryError)
    try:
        if meta['counters_columns'] != list(_COUNTERS):
            raise ValueError(f'counter columns {meta["counters_columns"]}')
        offsets, count = data['offsets'], int(meta['connections'])
        if len(data['rows']) and (data['rows'].min() < 0 or data['rows'].max() >= count):
            raise ValueError('connection rows out of range')
        chunks = {}
        for i, k in enumerate(data['chunk'].tolist()):
            part = slice(int(offsets[i]), int(offsets[i + 1]))
            chunks[k] = ChunkTally(k, data['rows'][part], data['counts'][part],
                                   *(int(v) for v in data['counters'][i]))
        return Tally(fingerprint=str(meta['fingerprint']), seed=int(meta['seed']),
                     settings=meta['settings'], library_id=str(meta['library_id']),
                     connections_id=str(meta['connections_id']), connection_count=count,
                     chunks_total=int(meta['chunks_total']), chunks=chunks,
                     code_version=meta.get('code_version'))
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise LibraryError(f'{path}: inconsistent Monte Carlo tally ({error!r})') from None


def is_replanning_decision(decision: Decision) -> bool:
    """A step that ran the planner because known obstacles cut the plan (module docstring)."""
    return decision.kind is not DecisionKind.KEPT and bool(decision.obstacle_ids)


def fly_counted(field_: Field, library: Library, connections: ConnectionLibrary | None,
                profile: FlightProfile, planner: HybridAStar | None = None) -> Outcome:
    """`harness.fly` of the profile with perfect tracking and a fresh CountingClock
    (deterministic)."""
    replanner = dataclasses.replace(profile.replanner, interruption=connections is not None)
    return fly(field_, library, connections, replanner, profile.search,
               harness=HarnessSettings.of(profile), clock=CountingClock(profile.clock_tick),
               planner=planner)


def chunk_rng(seed: int, chunk: int) -> np.random.Generator:
    """The generator of chunk `chunk`: SeedSequence(seed).spawn(chunk + 1)[chunk]."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(chunk,)))


def run_chunk(library: Library, connections: ConnectionLibrary, settings: MonteCarloSettings,
              seed: int, chunk: int, planner: HybridAStar | None = None) -> ChunkTally:
    """Fly chunk `chunk` of the run from `seed` (module docstring)."""
    rng = chunk_rng(seed, chunk)
    quota = settings.quota(chunk)
    rows: list[int] = []
    kinds = {DecisionKind.INTERRUPTED: 0, DecisionKind.REPLANNED_FROM_TRIM: 0,
             DecisionKind.FAILED: 0}
    flights = crossed = counted = 0
    while counted < quota:
        if flights >= settings.max_flights_per_chunk:
            raise MonteCarloError(f'chunk {chunk}: {flights} fields gave only {counted} of '
                                  f'{quota} re-planning decisions (fields too sparse?)')
        outcome = fly_counted(generate_field(rng, settings.profile.field), library,
                              connections, settings.flight_profile, planner)
        flights += 1
        crossed += outcome.success
        for decision in outcome.decisions[1:]:
            if counted == quota:
                break
            if is_replanning_decision(decision):
                counted += 1
                kinds[decision.kind] += 1
                if decision.kind is DecisionKind.INTERRUPTED:
                    rows.append(decision.connection)
    unique, counts = np.unique(np.array(rows, np.int64), return_counts=True)
    return ChunkTally(chunk=chunk, rows=unique, counts=counts.astype(np.int64),
                      interrupted=kinds[DecisionKind.INTERRUPTED],
                      from_trim=kinds[DecisionKind.REPLANNED_FROM_TRIM],
                      failed=kinds[DecisionKind.FAILED], flights=flights, crossed=crossed)


def example_flight(library: Library, connections: ConnectionLibrary, seed: int,
                   profile: FlightProfile, max_flights: int = 50) -> tuple[Field, Outcome]:
    """The first flight of chunk 0 of a run from `seed` that interrupted a maneuver (the picture
    of paper Fig. 6, left); the last one tried if none of `max_flights` did."""
    rng = chunk_rng(seed, 0)
    for _ in range(max_flights):
        field_ = generate_field(rng, profile.field)
        outcome = fly_counted(field_, library, connections, profile)
        if outcome.interruptions:
            break
    return field_, outcome


@functools.lru_cache(maxsize=2)
def worker_libraries(files: LibraryFiles) -> tuple[Library, ConnectionLibrary]:
    """The libraries of `files`, loaded once per process (a worker-side cache keyed by path)."""
    library = load_library(Path(files.library))
    return library, load_connections(Path(files.connections), library.library_id)


@functools.lru_cache(maxsize=2)
def worker_planner(files: LibraryFiles, search: SearchSettings) -> HybridAStar:
    """A HybridAStar of the library of `files`, built once per process."""
    return HybridAStar(worker_libraries(files)[0], search)


def chunk_task(files: LibraryFiles, settings: MonteCarloSettings, seed: int,
               chunk: int) -> ChunkTally:
    """`run_chunk` as a Dask task: loads the libraries through the worker cache."""
    library, connections = worker_libraries(files)
    return run_chunk(library, connections, settings, seed, chunk,
                     worker_planner(files, settings.profile.search))


def open_tally(settings: MonteCarloSettings, seed: int, library: Library,
               connections: ConnectionLibrary, checkpoint: Path | None) -> Tally:
    """The tally of this run holding the chunks `checkpoint` has of it, if any.

    The checkpoint must be of the same code (`code_version`), seed, settings and libraries;
    the total number of decisions may differ: its chunks that this run has too (same index,
    same quota) are kept.
    """
    tally = new_tally(settings, seed, library.library_id, connections)
    if checkpoint is None or not Path(checkpoint).exists():
        return tally
    found = load_tally(checkpoint)
    if found.code_version != tally.code_version:
        raise MonteCarloError(f'{checkpoint}: checkpoint written by other code (code version '
                              f'{found.code_version or "not recorded"}, this code is '
                              f'{tally.code_version}: {", ".join(CODE_MODULES)}); delete it '
                              'or pass another --checkpoint')
    if found.fingerprint != tally.fingerprint:
        differ = [k for k in ('seed', 'library_id', 'connections_id')
                  if getattr(found, k) != getattr(tally, k)]
        differ += [f'settings.{k}' for k in tally.settings
                   if k != 'decisions' and found.settings.get(k) != tally.settings[k]]
        raise MonteCarloError(f'{checkpoint}: checkpoint of another run (differs in '
                              f'{", ".join(differ) or "fingerprint"}); delete it or pass '
                              'another --checkpoint')
    for k, chunk in found.chunks.items():
        if k < settings.chunks and chunk.decisions == settings.quota(k):
            tally.add(chunk)
    return tally


def run_montecarlo(client, files: LibraryFiles, settings: MonteCarloSettings, seed: int,
                   checkpoint: Path | None = None, checkpoint_interval: float = 10.0,
                   progress: Callable[[ChunkTally], None] | None = None) -> Tally:
    """Run the chunks not yet in `checkpoint` on the Dask `client` and return the full tally.

    The checkpoint (if given) is rewritten atomically at most every `checkpoint_interval` [s]
    of wall time and when the run ends or is interrupted, unless it holds chunks this run does
    not use (a longer run's): that one is only read. `progress` is called per chunk done.
    """
    from distributed import as_completed

    library, connections = worker_libraries(files)
    tally = open_tally(settings, seed, library, connections, checkpoint)
    if checkpoint is not None and Path(checkpoint).exists() \
            and len(load_tally(checkpoint).chunks) > len(tally.chunks):
        checkpoint = None
    pending = [k for k in range(settings.chunks) if k not in tally.chunks]
    futures = client.map(chunk_task, [files] * len(pending), [settings] * len(pending),
                         [seed] * len(pending), pending, pure=False)
    last_write = time.monotonic()
    try:
        for future in as_completed(futures):
            chunk = future.result()
            tally.add(chunk)
            if progress is not None:
                progress(chunk)
            if checkpoint is not None and time.monotonic() - last_write > checkpoint_interval:
                save_tally(checkpoint, tally)
                last_write = time.monotonic()
    finally:
        client.cancel(futures)
        if checkpoint is not None and pending:
            save_tally(checkpoint, tally)
    return tally


def pruned_size(full_count: int, fraction: float) -> int:
    """Rows kept at `fraction` (0, 1] of a library of `full_count` rows (rounded, >= 1)."""
    if not (0 < fraction <= 1):
        raise MonteCarloError(f'fraction {fraction} must be in (0, 1]')
    return max(1, int(round(fraction * full_count)))


def _check_full(connections: ConnectionLibrary) -> None:
    if connections.full_count is not None:
        raise MonteCarloError('prune the full connection library, not an already pruned one')


def prune_top(connections: ConnectionLibrary, utility: np.ndarray,
              fraction: float) -> ConnectionLibrary:
    """The rows of highest `utility` (K,) at `fraction` of the full library, with their utility.

    Ties (e.g. the many rows never used) go to the smaller t_ab, then the earlier row."""
    _check_full(connections)
    utility = np.asarray(utility)
    if utility.shape != (len(connections),):
        raise MonteCarloError(f'utility has shape {utility.shape}, expected '
                              f'({len(connections)},)')
    keep = pruned_size(len(connections), fraction)
    order = np.lexsort((np.arange(len(connections)), connections.t_ab, -utility))
    return connections.with_utility(utility).subset(order[:keep])


def prune_random(connections: ConnectionLibrary, fraction: float,
                 rng: np.random.Generator) -> ConnectionLibrary:
    """As many rows as `prune_top` keeps, drawn uniformly without replacement (the control)."""
    _check_full(connections)
    keep = pruned_size(len(connections), fraction)
    return connections.subset(rng.choice(len(connections), size=keep, replace=False))


def tally_for(tally: Tally, connections: ConnectionLibrary) -> np.ndarray:
    """The utility of a complete `tally`, checked to belong to `connections`."""
    if not tally.complete:
        raise MonteCarloError(f'the tally is a checkpoint: {len(tally.chunks)} of '
                              f'{tally.chunks_total} chunks done; finish the run first')
    if tally.connections_id != connections_id(connections):
        raise MonteCarloError(f'the tally is of connection library {tally.connections_id}, '
                              f'not {connections_id(connections)}')
    return tally.utility



# The `mi montecarlo` commands as functions: files, the Dask client, a whole run, the tally's
# description and pruning to a file.

def library_files(library: Path, connections: Path) -> LibraryFiles:
    """The absolute paths of both libraries, as workers load them; refuses a missing file."""
    for path, what, how in ((library, 'primitive library', '`mi library build`'),
                            (connections, 'connection library', '`make setup`')):
        if not Path(path).is_file():
            raise LibraryError(f'{path}: no {what}; build it with {how} or pass the file')
    return LibraryFiles(str(Path(library).resolve()), str(Path(connections).resolve()))


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None):
    """A Dask client: of `scheduler`, else of a LocalCluster of `workers` processes (default
    one per CPU)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    with LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                      processes=True, dashboard_address=':0',
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def default_checkpoint(out: Path) -> Path:
    """The checkpoint beside the tally file `out`: `<name>.checkpoint.npz`."""
    return out.with_name(out.name.removesuffix('.npz') + '.checkpoint.npz')


@dataclass(frozen=True)
class RunResult:
    """A finished run: its tally, the decisions this run flew (not from the checkpoint) and the
    wall time it took [s]."""

    tally: Tally
    new_decisions: int
    elapsed: float


def run_to_file(files: LibraryFiles, settings: MonteCarloSettings, seed: int, out: Path,
                checkpoint: Path, workers: int | None = None, scheduler: str | None = None,
                overwrite: bool = False,
                progress: Callable[[int], None] | None = None) -> RunResult:
    """`mi montecarlo run`: resume from `checkpoint`, run the missing chunks on Dask (a local
    cluster of `workers`, or `scheduler`) and save the complete tally to `out`.

    `progress(decisions)` gets the decisions done so far: first those of the checkpoint, then
    after every chunk; it is not called when the checkpoint already holds the whole run."""
    library, connections = worker_libraries(files)
    done = open_tally(settings, seed, library, connections, checkpoint)  # refuses others
    start = time.perf_counter()
    if done.complete:  # all chunks are in the checkpoint: no cluster needed
        tally = done
    else:
        counted = [done.decisions]
        if progress is not None:
            progress(counted[0])

        def chunk_done(chunk: ChunkTally) -> None:
            counted[0] += chunk.decisions
            if progress is not None:
                progress(counted[0])

        with dask_client(workers, scheduler) as client:
            tally = run_montecarlo(client, files, settings, seed, checkpoint,
                                   progress=chunk_done)
    elapsed = time.perf_counter() - start
    save_tally(out, tally, overwrite=overwrite)
    return RunResult(tally, tally.decisions - done.decisions, elapsed)


def describe_tally(tally: Tally, path: Path) -> list[str]:
    """`mi montecarlo info`: what the tally or checkpoint at `path` holds, as printed lines."""
    c = tally.counters
    prefix = next(k for k in range(tally.chunks_total + 1) if k not in tally.chunks)
    chunk_decisions = int(tally.settings['chunk_decisions'])
    lines = [f'{path}: seed {tally.seed}, {len(tally.chunks)} of {tally.chunks_total} chunks '
             f'({"complete" if tally.complete else "checkpoint"}), {tally.decisions} of '
             f'{tally.settings["decisions"]} decisions ({c["interrupted"]} interrupted, '
             f'{c["from_trim"]} from trims, {c["failed"]} failed) on {c["flights"]} fields',
             f'  connections {tally.connections_id} ({tally.connection_count} rows), '
             f'{int(np.count_nonzero(tally.utility))} used']
    if not tally.complete:
        lines.append(f'  chunks 0..{prefix - 1} are done: `mi montecarlo run --decisions '
                     f'{prefix * chunk_decisions} --seed {tally.seed} --checkpoint {path} ...` '
                     'makes the complete tally of that many decisions now')
    return lines


def prune_to_file(library_path: Path, connections_path: Path, tally_path: Path,
                  fraction: float, out: Path, random_seed: int | None = None,
                  overwrite: bool = False) -> tuple[ConnectionLibrary, int]:
    """`mi montecarlo prune`: the full connection library pruned to `fraction` by the tally's
    utility (`prune_top`), or at random with `random_seed` (`prune_random`), saved to `out`;
    (the pruned library, the full library's row count)."""
    from mi_planner.connections import save_connections

    library = load_library(library_path)
    full = load_connections(connections_path, library.library_id)
    utility = tally_for(load_tally(tally_path), full)
    if random_seed is not None:
        pruned = prune_random(full, fraction, np.random.default_rng(random_seed))
    else:
        pruned = prune_top(full, utility, fraction)
    save_connections(out, pruned, overwrite=overwrite)
    return pruned, len(full)
