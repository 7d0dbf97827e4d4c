"""Sec. IV.D in moving air on a wrong model: the robustness matrix and the t_ab sweep (issue 14).

Each cell is library x air x planner and flies the paper's protocol (`mi_lab.experiments`, Sec.
IV.D: paper-like random fields, 100 m sensor, the library's reported flight profile,
`mi_planner.profile.profile_for`: `reported` for gentle, `agile` for agile) with the FDM and the
primitive tracker in the loop, one flight per field seed:

- library: 'gentle' (the committed library.npz) or 'agile' (library_agile.npz, issue 13), each
  with its full eq. 1 connection library (`mi_planner.library.resolve_connections`).
- air (`air_of`): 'calm' (still air, the nominal model); 'light' (light Dryden turbulence of
  MIL-F-8785C and a steady 3 m/s crosswind, blowing east across the northbound field); 'moderate'
  (moderate turbulence, a steady 6 m/s wind towards a direction drawn from the seed, and a model
  mismatch: the FDM flies `mi_fdm.params.perturbed_params` drawn from the seed, aero +-15 %, mass
  and inertia +-10 %, thrust +-10 %). The turbulence stream is `Air.from_seed` of the field seed;
  the wind direction and the mismatch come from `numpy.random.default_rng([seed, AIR_STREAM])`.
  The turbulence and the mismatch stay unknown to the planner and the controller; the steady
  wind is known to the planner (`MatrixSettings.wind_known`, default: its plans drift with it,
  and so the controller's reference; mi_planner.plan), or with wind_known False unknown: they
  plan and track the still-air library.
- re-plans start from the flown state by default (`MatrixSettings.replan_from` 'flown', chosen
  on the development seeds 0-19: docs/results/robustness/summary.md), or from the reference;
  a flown re-plan anchors where the profile's `ReplannerSettings.anchor` says (both profiles:
  'library', chosen on the development seeds 0-99: development/README.md).
- planner: 'no_mi' (the Maneuver Automaton, interruption off), 'mi_literal' (Algorithm 1 as the
  paper reads, `trigger='literal'`), 'mi_extended' (today's trigger, the default).

Per flight (`FlightRow`): success, distance reached, mean and largest FDM-to-plan distance, and the
FDM failure that ended it, if any: 'ground' (ground contact), 'divergence' (non-finite state) or
'stall' (the air-relative alpha above the flown model's `stall_alpha0`, the centre of the stall
blend, for `STALL_TIME` without a break: the Drift has departed; the flight ends there, as at a
ground contact). Per cell (`CellSummary`): success with its Wilson 95 % interval, mean distance,
mean of the flights' mean errors, the largest error, FDM failures by kind.

The flights run as Dask tasks (one per field and cell) on a LocalCluster of `workers` processes,
as the Monte Carlo does; each result is cached as one JSON file under `cache/` keyed by the cell,
the seed and a fingerprint of everything that changes a flight (library ids, settings), so an
interrupted run resumes with the flights still missing. The planners' budgets run on the
profile's counting clock, so a flight depends on its seed only. A change of any setting is a new
fingerprint and a new directory; `prune_cache` removes the directories no cell of a run uses
(`mi experiment matrix --prune-cache`).

The t_ab sweep (`sweep_cells`): one cell (by default agile / moderate / mi_extended) with the
connection library cut to t_ab < threshold for each threshold.

Seeds: evaluation 10000 on (as `mi experiment fields`); 0-99 are for development and tuning only.
"""

import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import re
import time as _time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_common.errors import MiError
from mi_common.fileio import atomic_write
from mi_controller.controller import CONTROLLER_TUNINGS, MOVING_AIR_SETTINGS, ControllerSettings
from mi_fdm.air import Air, AirSettings
from mi_fdm.params import DRIFT, DriftParams, params_hash, perturbed_params
from mi_fdm.simulator import Simulator
from mi_lab.montecarlo import LibraryFiles, worker_libraries
from mi_planner.connections import ConnectionLibrary
from mi_planner.interruption import (
    ANCHOR_LIBRARY,
    ANCHOR_SEGMENT,
    REPLAN_FROM_FLOWN,
    REPLAN_FROM_REFERENCE,
    TRIGGER_EXTENDED,
    TRIGGER_LITERAL,
    ReplannerSettings,
)
from mi_planner.library import Library, resolve_connections, resolve_library
from mi_planner.plan import CALM
from mi_planner.profile import FlightProfile, profile_for

LIBRARIES = ('gentle', 'agile')
AIRS = ('calm', 'light', 'moderate')
PLANNERS = ('no_mi', 'mi_literal', 'mi_extended')
EVALUATION_SEED_BASE = 10000  # as `mi experiment fields`
DEVELOPMENT_SEEDS = range(0, 100)  # tuning only
T_AB_SWEEP = (0.1, 0.25, 0.5, 1.0, 2.5)  # [s]
AIR_STREAM = 14  # second word of the wind-direction / mismatch generator's seed (issue 14)
LIGHT_WIND = 3.0  # [m/s] crosswind of 'light'
MODERATE_WIND = 6.0  # [m/s] wind of 'moderate'
STALL_TIME = 0.5  # [s] alpha above stall_alpha0 this long is a stall (a failure)
Z95 = 1.959963984540054  # two-sided 95 % normal quantile
CACHE_VERSION = 1


def _write_text(path: Path, text: str) -> None:
    """Atomically (over)write a text file."""
    data = text.encode()
    atomic_write(path, lambda f: f.write(data), overwrite=True)


class MatrixError(MiError):
    """A matrix run cannot start or its inputs are inconsistent."""


class StallError(MiError):
    """The flown aircraft stalled (module docstring)."""


@dataclass(frozen=True)
class Cell:
    """One cell of the matrix; t_ab: the connection threshold [s] (None: the full library)."""

    library: str
    air: str
    planner: str
    t_ab: float | None = None

    def __post_init__(self) -> None:
        for name, value, known in (('library', self.library, LIBRARIES),
                                   ('air', self.air, AIRS), ('planner', self.planner, PLANNERS)):
            if value not in known:
                raise MatrixError(f'{name} must be one of {", ".join(known)}, got {value!r}')
        if self.t_ab is not None and not self.t_ab > 0:
            raise MatrixError(f't_ab must be > 0 s, got {self.t_ab}')

    @property
    def key(self) -> str:
        tail = '' if self.t_ab is None else f'-tab{self.t_ab:g}'
        return f'{self.library}-{self.air}-{self.planner}{tail}'


@dataclass(frozen=True)
class MatrixSettings:
    """The flights of every cell: field seeds seed_base .. seed_base + fields - 1, the flight
    profile (None: each library's, `profile_of`) and controller (default its moving-air
    tuning, mi_controller.controller.MOVING_AIR_SETTINGS), where re-plans start
    (ReplannerSettings.replan_from) and whether the planner knows the air's steady wind."""

    fields: int = 200
    seed_base: int = EVALUATION_SEED_BASE
    profile: FlightProfile | None = None
    controller: ControllerSettings = MOVING_AIR_SETTINGS
    replan_from: str = REPLAN_FROM_FLOWN
    wind_known: bool = True

    def __post_init__(self) -> None:
        if self.fields < 1 or self.seed_base < 0:
            raise MatrixError(f'fields must be >= 1 and seed_base >= 0, got {self.fields}, '
                              f'{self.seed_base}')

    def profile_of(self, library: str) -> FlightProfile:
        """The flight profile of `library`'s cells."""
        return self.profile or profile_for(library)

    @property
    def seeds(self) -> range:
        return range(self.seed_base, self.seed_base + self.fields)

    @property
    def development(self) -> bool:
        """Whether any seed is a development seed."""
        s = self.seeds
        return s[0] < DEVELOPMENT_SEEDS[-1] + 1 and s[-1] >= DEVELOPMENT_SEEDS[0]


@dataclass(frozen=True)
class FlightRow:
    """One flight of a cell: distance [m] reached, errors [m] FDM vs plan, failure: '' or
    ground / divergence / stall / other; wall [s] the flight's wall time."""

    seed: int
    success: bool
    reason: str
    distance: float
    mean_error: float
    max_error: float
    failure: str
    interruptions: int
    wall: float


@dataclass(frozen=True)
class CellSummary:
    """A cell's flights aggregated (module docstring); success as a fraction."""

    cell: Cell
    fields: int
    success: float
    success_low: float
    success_high: float
    mean_distance_m: float
    mean_error_m: float
    max_error_m: float
    fdm_failures: int
    failures: dict
    mean_interruptions: float
    mean_wall_s: float
    connections: int | None = None

    def row(self) -> dict:
        """The summary.json entry (the issue's names, plus breakdowns)."""
        return {'library': self.cell.library, 'air': self.cell.air,
                'planner': self.cell.planner, 'fields': self.fields, 'success': self.success,
                'success_low': self.success_low, 'success_high': self.success_high,
                'mean_distance_m': self.mean_distance_m, 'mean_error_m': self.mean_error_m,
                'max_error_m': self.max_error_m, 'fdm_failures': self.fdm_failures,
                'fdm_failures_by_kind': dict(self.failures),
                'mean_interruptions': self.mean_interruptions,
                'mean_wall_s': self.mean_wall_s,
                **({} if self.cell.t_ab is None else {'t_ab_s': self.cell.t_ab,
                                                      'connections': self.connections})}


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a binomial proportion successes / n."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # rounding can put an end a hair past p at p = 0 or 1
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


def matrix_cells(libraries: Iterable[str] = LIBRARIES, airs: Iterable[str] = AIRS,
                 planners: Iterable[str] = PLANNERS) -> list[Cell]:
    """The cells library-major, then air, then planner."""
    return [Cell(lib, air, planner) for lib in libraries for air in airs for planner in planners]


def sweep_cells(library: str = 'agile', air: str = 'moderate', planner: str = 'mi_extended',
                thresholds: Iterable[float] = T_AB_SWEEP) -> list[Cell]:
    """The t_ab sweep (module docstring)."""
    return [Cell(library, air, planner, float(t)) for t in thresholds]


def air_of(name: str, seed: int, dt: float, altitude: float,
           params: DriftParams = DRIFT) -> tuple[Air | None, DriftParams]:
    """The air stream (None: still air) and the flown parameters of air `name` for field
    `seed` at FDM step dt [s] and altitude [m] (module docstring)."""
    if name == 'calm':
        return None, params
    if name == 'light':
        settings = AirSettings(wind_ned=(0.0, LIGHT_WIND, 0.0), turbulence='light',
                               altitude=altitude)
        return Air.from_seed(settings, dt, seed), params
    if name == 'moderate':
        rng = np.random.default_rng([seed, AIR_STREAM])
        towards = float(rng.uniform(0.0, 2.0 * math.pi))
        settings = AirSettings(wind_ned=(MODERATE_WIND * math.cos(towards),
                                         MODERATE_WIND * math.sin(towards), 0.0),
                               turbulence='moderate', altitude=altitude)
        return Air.from_seed(settings, dt, seed), perturbed_params(params, rng)
    raise MatrixError(f'air must be one of {", ".join(AIRS)}, got {name!r}')


def replanner_settings(profile: FlightProfile, planner: str, replan_from: str
                       ) -> ReplannerSettings:
    """The profile's Algorithm 1 settings for planner `planner`."""
    trigger = TRIGGER_LITERAL if planner == 'mi_literal' else TRIGGER_EXTENDED
    return dataclasses.replace(profile.replanner, interruption=planner != 'no_mi',
                               trigger=trigger, replan_from=replan_from)


class StallWatchSimulator(Simulator):
    """mi_fdm's Simulator that raises StallError once the air-relative alpha has stayed above
    the flown model's stall_alpha0 for `stall_steps` steps (module docstring)."""

    def __init__(self, params: DriftParams = DRIFT, dt: float = 0.01, air: Air | None = None,
                 stall_time: float = STALL_TIME) -> None:
        super().__init__(params=params, dt=dt, air=air)
        self._stall_alpha = float(params.stall_alpha0)
        self._stall_steps = max(1, int(round(stall_time / dt)))
        self._above = 0

    def step(self, command: np.ndarray) -> None:
        super().step(command)
        if self.air_data()[1] > self._stall_alpha:
            self._above += 1
            if self._above >= self._stall_steps:
                raise StallError(f'stall: alpha above {math.degrees(self._stall_alpha):.1f} '
                                 f'deg for {self._stall_steps * self.dt:.2f} s at t = '
                                 f'{self.time:.2f} s')
        else:
            self._above = 0


def failure_kind(failure: str | None) -> str:
    """'' or ground / divergence / stall / other of an FdmTracker failure message."""
    if failure is None:
        return ''
    for kind, marker in (('ground', 'ground contact'), ('divergence', 'non-finite'),
                         ('stall', 'stall')):
        if marker in failure:
            return kind
    return 'other'


@dataclass(frozen=True)
class CellInputs:
    """What a worker loads for a cell: the library files and the connection threshold."""

    library: str
    connections: str
    t_ab: float | None


@functools.lru_cache(maxsize=8)
def cell_libraries(inputs: CellInputs) -> tuple[Library, ConnectionLibrary]:
    """The library and its connections cut to t_ab < inputs.t_ab, loaded once per process."""
    library, connections = worker_libraries(LibraryFiles(inputs.library, inputs.connections))
    if inputs.t_ab is not None:
        connections = connections.subset(np.flatnonzero(connections.t_ab < inputs.t_ab))
    return library, connections


def fly_cell_field(inputs: CellInputs, cell: Cell, seed: int,
                   settings: MatrixSettings) -> FlightRow:
    """Fly one field of one cell (module docstring)."""
    from mi_lab.fdm_tracker import fly_fdm
    from mi_lab.harness import HarnessSettings
    from mi_planner.clock import CountingClock
    from mi_sensor.field import field_from_seed

    start = _time.perf_counter()
    library, connections = cell_libraries(inputs)
    profile = settings.profile_of(cell.library)
    field = field_from_seed(seed, profile.field)
    air, params = air_of(cell.air, seed, settings.controller.sample_period,
                         field.start_altitude)
    replanner = replanner_settings(profile, cell.planner, settings.replan_from)
    wind = air.settings.wind_ned if settings.wind_known and air is not None else CALM
    flight = fly_fdm(field, library, connections, replanner, profile.search,
                     harness=HarnessSettings.of(profile), controller=settings.controller,
                     params=params, clock=CountingClock(profile.clock_tick),
                     make_simulator=functools.partial(StallWatchSimulator, air=air), wind=wind)
    o = flight.outcome
    return FlightRow(seed=seed, success=bool(o.success), reason=o.reason,
                     distance=float(o.distance), mean_error=float(flight.mean_position_error),
                     max_error=float(flight.position_error.max()),
                     failure=failure_kind(flight.failure), interruptions=int(o.interruptions),
                     wall=_time.perf_counter() - start)


def cell_inputs(cell: Cell) -> CellInputs:
    """The files of the cell's library (MatrixError when the library is not built)."""
    library, connections = resolve_library(cell.library), resolve_connections(cell.library)
    for path in (library, connections):
        if not Path(path).exists():
            raise MatrixError(f'{cell.library} library: {path} does not exist')
    return CellInputs(str(library), str(connections), cell.t_ab)


# ReplannerSettings fields added after flights were cached, at the value those flights flew
LATER_REPLANNER_FIELDS = (('anchor', ANCHOR_LIBRARY), ('deviation_replan', 0.0),
                          ('widen_band_to_flown', False))


def _profile_key(profile: FlightProfile) -> str:
    """repr(profile) without the replanner fields of LATER_REPLANNER_FIELDS at the value the
    flights cached before them flew: those flights keep their key."""
    text = repr(profile)
    for name, value in LATER_REPLANNER_FIELDS:
        if getattr(profile.replanner, name) == value:
            text = text.replace(f', {name}={value!r}', '')
    return text


def fingerprint(inputs: CellInputs, cell: Cell, settings: MatrixSettings) -> str:
    """Identity of a cell's flights: library and connection ids, the cell, the settings (not
    the number of fields or the seed base: a flight depends on its own seed only)."""
    library, connections = cell_libraries(inputs)
    # The profile's own replan_from never reaches a flight (settings.replan_from replaces it:
    # replanner_settings); it is keyed at its former default, so the flights cached before the
    # reported profile's default became 'flown' keep their key.
    profile = settings.profile_of(cell.library)
    profile = dataclasses.replace(profile, replanner=dataclasses.replace(
        profile.replanner, replan_from=REPLAN_FROM_REFERENCE))
    text = json.dumps({'version': CACHE_VERSION, 'library': library.library_id,
                       'connections': connections.library_id, 'rows': len(connections),
                       'cell': dataclasses.asdict(cell), 'drift': params_hash(DRIFT),
                       'profile': _profile_key(profile), 'controller': repr(settings.controller),
                       'replan_from': settings.replan_from, 'stall_time': STALL_TIME,
                       # only when known: the unknown-wind flights cached before the option
                       # keep their key
                       **({'wind_known': True} if settings.wind_known else {})},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


# a cell's cache directory: its key (`Cell.key`) and fingerprint (`cell_cache_dir`)
CACHE_DIR_NAME = re.compile(rf'^({"|".join(LIBRARIES)})-({"|".join(AIRS)})-'
                            rf'({"|".join(PLANNERS)})(-tab[0-9.e+-]+)?-[0-9a-f]{{12}}$')


def cell_cache_dir(cache: Path, cell: Cell, fp: str) -> Path:
    """The directory of `cell`'s cached flights of fingerprint `fp` under `cache`."""
    return cache / f'{cell.key}-{fp}'


def cell_fingerprints(cells: Iterable[Cell], settings: MatrixSettings,
                      inputs: dict[Cell, CellInputs] | None = None) -> dict[Cell, str]:
    """{cell: fingerprint} of `cells` flown with `settings`."""
    return {cell: fingerprint(inputs[cell] if inputs else cell_inputs(cell), cell, settings)
            for cell in cells}


def _cache_path(cache: Path, cell: Cell, fp: str, seed: int) -> Path:
    return cell_cache_dir(cache, cell, fp) / f'{seed}.json'


def prune_cache(cache: Path, keep: Iterable[Path]) -> tuple[int, int, int]:
    """Delete the cell directories under `cache` (named as `cell_cache_dir` names them) that
    are not in `keep`, with their flights (`<seed>.json`); any other file stays, and so does
    the directory holding it. Returns (directories, flights, bytes) removed."""
    keep = {Path(path).resolve() for path in keep}
    directories = flights = size = 0
    if not cache.is_dir():
        return 0, 0, 0
    for path in sorted(cache.iterdir()):
        if not path.is_dir() or not CACHE_DIR_NAME.match(path.name) or path.resolve() in keep:
            continue
        for flight in path.glob('*.json'):
            if flight.stem.isdigit():
                size += flight.stat().st_size
                flight.unlink()
                flights += 1
        if not any(path.iterdir()):
            path.rmdir()
            directories += 1
    return directories, flights, size


def _read_row(path: Path) -> FlightRow | None:
    try:
        return FlightRow(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        return None


def _task(inputs: CellInputs, cell: Cell, seed: int, settings: MatrixSettings
          ) -> tuple[Cell, FlightRow]:
    return cell, fly_cell_field(inputs, cell, seed, settings)


def run_cells(client, cells: list[Cell], settings: MatrixSettings, cache: Path,
              progress: Callable[[int], None] | None = None
              ) -> tuple[dict[Cell, list[FlightRow]], list[FlightRow]]:
    """Every flight of `cells` (cached ones read, the others on `client`, a Dask client, or in
    this process when client is None): the rows by cell in seed order, and the rows flown by
    this call. `progress(n)` gets the number of flights done (cached ones first, at once)."""
    inputs = {cell: cell_inputs(cell) for cell in cells}
    fps = cell_fingerprints(cells, settings, inputs)
    rows: dict[Cell, dict[int, FlightRow]] = {cell: {} for cell in cells}
    todo, flown = [], []
    for cell in cells:
        for seed in settings.seeds:
            row = _read_row(_cache_path(cache, cell, fps[cell], seed))
            if row is None:
                todo.append((cell, seed))
            else:
                rows[cell][seed] = row
    # seed-major: a run stopped early leaves every cell with about as many fields
    todo.sort(key=lambda job: (job[1], cells.index(job[0])))
    if progress is not None:
        progress(sum(len(r) for r in rows.values()))

    def keep(cell: Cell, row: FlightRow) -> None:
        rows[cell][row.seed] = row
        flown.append(row)
        path = _cache_path(cache, cell, fps[cell], row.seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_text(path, json.dumps(dataclasses.asdict(row)))
        if progress is not None:
            progress(1)

    if client is None:
        for cell, seed in todo:
            keep(*_task(inputs[cell], cell, seed, settings))
    else:
        from distributed import as_completed

        futures = [client.submit(_task, inputs[cell], cell, seed, settings, pure=False)
                   for cell, seed in todo]
        for future in as_completed(futures):
            keep(*future.result())
            future.release()
    return {cell: [rows[cell][s] for s in settings.seeds] for cell in cells}, flown


def summarize_cell(cell: Cell, rows: list[FlightRow], connections: int | None = None
                   ) -> CellSummary:
    """The cell's aggregate (module docstring)."""
    n = len(rows)
    wins = sum(r.success for r in rows)
    low, high = wilson(wins, n)
    kinds = {k: sum(r.failure == k for r in rows) for k in ('ground', 'divergence', 'stall',
                                                           'other')}
    errors = [r.mean_error for r in rows if math.isfinite(r.mean_error)]
    return CellSummary(
        cell=cell, fields=n, success=wins / n, success_low=low, success_high=high,
        mean_distance_m=float(np.mean([r.distance for r in rows])),
        mean_error_m=float(np.mean(errors)) if errors else math.nan,
        max_error_m=float(max(r.max_error for r in rows)),
        fdm_failures=sum(kinds.values()), failures=kinds,
        mean_interruptions=float(np.mean([r.interruptions for r in rows])),
        mean_wall_s=float(np.mean([r.wall for r in rows])), connections=connections)


@contextlib.contextmanager
def local_client(workers: int):
    """A Dask client of a LocalCluster of `workers` single-threaded processes (as the Monte
    Carlo's); workers 0: None (flights in this process)."""
    if workers == 0:
        yield None
        return
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=':0', silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def _pct(low: float, value: float, high: float, digits: int = 0) -> str:
    return f'{100 * value:.{digits}f} % [{100 * low:.{digits}f}, {100 * high:.{digits}f}]'


def matrix_table(summaries: list[CellSummary]) -> list[str]:
    """Markdown table of the cells."""
    lines = ['| library | air | planner | fields | success [95 % CI] | mean distance [m] | '
             'mean error [m] | max error [m] | FDM failures (ground/div./stall) | '
             'interruptions / flight |',
             '| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    for s in summaries:
        f = s.failures
        lines.append(f'| {s.cell.library} | {s.cell.air} | {s.cell.planner} | {s.fields} | '
                     f'{_pct(s.success_low, s.success, s.success_high)} | '
                     f'{s.mean_distance_m:.0f} | {s.mean_error_m:.2f} | {s.max_error_m:.1f} | '
                     f'{s.fdm_failures} ({f["ground"]}/{f["divergence"]}/{f["stall"]}) | '
                     f'{s.mean_interruptions:.2f} |')
    return lines


def sweep_table(summaries: list[CellSummary]) -> list[str]:
    """Markdown table of the t_ab sweep."""
    lines = ['| t_ab [s] | connections | fields | success [95 % CI] | mean error [m] | '
             'max error [m] | FDM failures | interruptions / flight |',
             '| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    for s in summaries:
        lines.append(f'| {s.cell.t_ab:g} | {s.connections:,} | {s.fields} | '
                     f'{_pct(s.success_low, s.success, s.success_high)} | '
                     f'{s.mean_error_m:.2f} | {s.max_error_m:.1f} | {s.fdm_failures} | '
                     f'{s.mean_interruptions:.2f} |')
    return lines


def plot_cells(path: Path, summaries: list[CellSummary], labels: list[str], title: str) -> None:
    """PNG: success with its Wilson interval (top) and mean / largest error (bottom) per cell."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    x = np.arange(len(summaries))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(max(6.0, 0.55 * len(x) + 2), 6.5),
                                      sharex=True)
    success = np.array([s.success for s in summaries]) * 100
    low = np.array([s.success_low for s in summaries]) * 100
    high = np.array([s.success_high for s in summaries]) * 100
    top.bar(x, success, color='tab:blue', alpha=0.7)
    top.errorbar(x, success, yerr=np.clip([success - low, high - success], 0, None),
                 fmt='none', ecolor='k',
                 capsize=3)
    top.set_ylabel('success [%] (Wilson 95 %)')
    top.set_ylim(0, 105)
    top.set_title(title)
    bottom.bar(x - 0.2, [s.mean_error_m for s in summaries], 0.4, label='mean error')
    bottom.bar(x + 0.2, [s.max_error_m for s in summaries], 0.4, label='largest error')
    bottom.set_yscale('log')
    bottom.set_ylabel('FDM - plan [m]')
    bottom.legend(loc='upper left')
    bottom.set_xticks(x, labels, rotation=60, ha='right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_json(path: Path, summaries: list[CellSummary], extra: dict) -> None:
    """summary.json: {"cells": [...], ...extra}."""
    _write_text(path, json.dumps({'cells': [s.row() for s in summaries], **extra},
                                 indent=1) + '\n')


def connection_count(cell: Cell) -> int:
    """Rows of the cell's connection library (after its t_ab cut)."""
    return len(cell_libraries(cell_inputs(cell))[1])


def run_matrix(cells: list[Cell], sweep: list[Cell], settings: MatrixSettings, out: Path,
               workers: int = 2, progress: Callable[[int], None] | None = None,
               notes: Iterable[str] = (), sweep_settings: MatrixSettings | None = None,
               sweep_notes: Iterable[str] = (), prune: bool = False) -> dict:
    """Fly the matrix `cells` and the t_ab `sweep` (either may be empty; the sweep with
    `sweep_settings`, default `settings`) into out/cache, write out/summary.md, summary.json,
    matrix.png (and sweep.md, sweep.json, sweep.png); returns {'matrix': [CellSummary],
    'sweep': [CellSummary], 'wall': s, 'flown': flights flown (not read from the cache),
    'pruned': (directories, flights, bytes) `prune_cache` removed afterwards with `prune`
    (the cache directories of no cell of this run), else (0, 0, 0)}."""
    start = _time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    sweep_settings = sweep_settings or settings
    rows, flown = {}, []
    with local_client(workers) as client:
        for group, group_settings in ((cells, settings), (sweep, sweep_settings)):
            if group:
                group_rows, group_flown = run_cells(client, group, group_settings,
                                                    out / 'cache', progress)
                rows.update(group_rows)
                flown += group_flown
    wall = _time.perf_counter() - start
    matrix = [summarize_cell(c, rows[c]) for c in cells]
    swept = [summarize_cell(c, rows[c], connection_count(c)) for c in sweep]
    libraries = list(dict.fromkeys(c.library for c in cells))
    common = {'seeds': [settings.seeds[0], settings.seeds[-1]],
              'fields_per_cell': settings.fields, 'replan_from': settings.replan_from,
              'wind_known': settings.wind_known,
              'profiles': {lib: settings.profile_of(lib).name for lib in libraries},
              'wall_s': wall, 'development_seeds': settings.development}
    head = _protocol(settings, libraries)
    if matrix:
        write_json(out / 'summary.json', matrix, common)
        plot_cells(out / 'matrix.png', matrix, [c.cell.key for c in matrix],
                   f'robustness matrix, {settings.fields} fields per cell')
        text = ['# Robustness matrix: Sec. IV.D in moving air on a wrong model (issue 14)', '',
                *_paragraphs(notes), *head, '', *matrix_table(matrix), '',
                '![matrix](matrix.png)', '',
                '## Targets (issue 14 point 8), as measured on this run', '',
                *target_lines(matrix), '', '## Wall time', '',
                *wall_lines(flown, workers, wall), '']
        _write_text(out / 'summary.md', '\n'.join(text))
    if swept:
        library = sweep[0].library
        common = dict(common, seeds=[sweep_settings.seeds[0], sweep_settings.seeds[-1]],
                      fields_per_cell=sweep_settings.fields,
                      profiles={library: sweep_settings.profile_of(library).name})
        head = _protocol(sweep_settings, [library])
        write_json(out / 'sweep.json', swept, common)
        plot_cells(out / 'sweep.png', swept, [f't_ab {c.cell.t_ab:g} s' for c in swept],
                   f'{sweep[0].library} / {sweep[0].air} / {sweep[0].planner}: t_ab sweep')
        text = [f'# t_ab sweep: {sweep[0].library} / {sweep[0].air} / {sweep[0].planner}', '',
                *_paragraphs(sweep_notes), *head, '',
                'Connections: the full connection library cut to t_ab < threshold.', '',
                *sweep_table(swept), '', '![sweep](sweep.png)', '', '## Wall time', '',
                *wall_lines(flown, workers, wall), '']
        _write_text(out / 'sweep.md', '\n'.join(text))
    pruned = (0, 0, 0)
    if prune:
        used = [cell_cache_dir(out / 'cache', cell, fp)
                for group, group_settings in ((cells, settings), (sweep, sweep_settings))
                for cell, fp in cell_fingerprints(group, group_settings).items()]
        pruned = prune_cache(out / 'cache', used)
    return {'matrix': matrix, 'sweep': swept, 'wall': wall, 'flown': len(flown),
            'pruned': pruned}


def _paragraphs(lines: Iterable[str]) -> list[str]:
    return [part for line in lines for part in (line, '')]


PAPER_GENTLE_CALM = 0.935  # today's gentle / calm / mi_extended success (docs/results/fields)


def _find(summaries: list[CellSummary], library: str, air: str, planner: str
          ) -> CellSummary | None:
    return next((s for s in summaries if (s.cell.library, s.cell.air, s.cell.planner)
                 == (library, air, planner) and s.cell.t_ab is None), None)


def _verdict(met: bool) -> str:
    """How a report line says whether a target is met."""
    return 'met' if met else '**missed**'


def target_lines(summaries: list[CellSummary]) -> list[str]:
    """The point 8 targets against the cells (not measured when a cell is missing)."""
    lines = []
    ext, base = (_find(summaries, 'agile', 'moderate', p) for p in ('mi_extended', 'no_mi'))
    if ext is None:
        lines.append('- agile / moderate / mi_extended: success >= 70 % with mean error <= 5 m, '
                     'and >= 3x agile / moderate / no_mi: **not measured** (no agile cells in '
                     'this run).')
    else:
        ratio = math.inf if base is None or base.success == 0 else ext.success / base.success
        lines.append(f'- agile / moderate / mi_extended: success '
                     f'{_pct(ext.success_low, ext.success, ext.success_high, 1)} (>= 70 %: '
                     f'{_verdict(ext.success >= 0.7)}), mean error {ext.mean_error_m:.2f} m '
                     f'(<= 5 m: {_verdict(ext.mean_error_m <= 5.0)}), {ratio:.2f}x no_mi '
                     f'(>= 3x: {_verdict(ratio >= 3.0)}).')
    calm = _find(summaries, 'gentle', 'calm', 'mi_extended')
    if calm is None:
        lines.append('- gentle / calm / mi_extended within its 95 % interval of 93.5 %: '
                     '**not measured**.')
    else:
        inside = calm.success_low <= PAPER_GENTLE_CALM <= calm.success_high
        lines.append(f'- gentle / calm / mi_extended: success '
                     f'{_pct(calm.success_low, calm.success, calm.success_high)} '
                     + ('contains' if inside else '**does not contain**')
                     + f' 93.5 % (today\'s {PAPER_GENTLE_CALM:.1%} on 200 fields), on '
                     f'{calm.fields} fields'
                     + (': a weak check at this size.' if calm.fields < 200 else '.'))
    return lines


def wall_lines(flown: list[FlightRow], workers: int, wall: float) -> list[str]:
    """This invocation's wall time, and from it the full matrix's from nothing (18 cells x 200
    fields) and the sweep's (5 thresholds x 200); `flown`: the flights it flew (not cached)."""
    n = max(workers, 1)
    if not flown:
        return [f'Every flight was read from the cache: the last invocation took {wall:.0f} s '
                'and flew none, so it measured no flight time.']
    rate = wall / len(flown)
    cells, sweep = 18 * 200 * rate, 5 * 200 * rate
    return [f'The last invocation flew {len(flown)} flights in {wall:.0f} s on {n} workers '
            f'(on 2 cores; the others were read from the cache): '
            f'{rate:.2f} s per flight, {np.mean([r.wall for r in flown]):.2f} s in one worker '
            f'process. At this rate the full matrix, 18 cells x 200 fields = 3,600 flights, '
            f'takes about {cells / 60:.0f} min from nothing (target <= 60 min: '
            f'{_verdict(cells <= 3600)}), the sweep at 200 fields per threshold another '
            f'{sweep / 60:.0f} min.']


def _profile_text(library: str, profile: FlightProfile) -> str:
    r = profile.replanner
    return (f'{library}: profile `{profile.name}` (t_h {r.t_h:g} s, bumper {r.bumper:g} m, '
            f'{r.max_connections} connections per decision, Hybrid A* heuristic weight '
            f'{profile.search.heuristic_weight:g}, counting clock '
            f'{profile.clock_tick * 1e6:.0f} us per call, a flown re-plan anchored in the '
            + ('current segment' if r.anchor == ANCHOR_SEGMENT else 'whole library')
            + (f', also {r.deviation_replan:g} m off the plan' if r.deviation_replan > 0 else '')
            + (', from outside the altitude band' if r.widen_band_to_flown else '') + ')')


def _controller_text(controller: ControllerSettings) -> str:
    names = [name for name, tuning in CONTROLLER_TUNINGS.items() if tuning == controller]
    c = controller
    return (f'the primitive tracker\'s `{names[0] if names else "custom"}` tuning (along-track '
            f'gain {c.along_track_gain:g} 1/s up to {c.max_speed_correction:g} m/s, L1 in full '
            f'from {c.blend_high:g} m, energy-to-pitch fraction {c.energy_pitch_fraction:g})')


def _protocol(settings: MatrixSettings, libraries: Iterable[str]) -> list[str]:
    seeds = settings.seeds
    profiles = '; '.join(_profile_text(lib, settings.profile_of(lib)) for lib in libraries)
    return [
        f'Protocol: Sec. IV.D, {settings.fields} paper-like fields per cell (750 m, 3 circles, '
        f'4 walls, 100 m sensor), field seeds {seeds[0]}-{seeds[-1]}'
        + (' (DEVELOPMENT seeds)' if settings.development else ' (evaluation seeds)')
        + f'; Drift FDM (RK4, 100 Hz) under {_controller_text(settings.controller)}; '
        f'{profiles}; re-plans start from the '
        + ('flown state' if settings.replan_from == REPLAN_FROM_FLOWN else 'reference')
        + '; full connection library of each library.',
        '',
        'Air: calm = still air, nominal model; light = light Dryden turbulence (MIL-F-8785C, '
        f'W20 15 kt) + {LIGHT_WIND:g} m/s crosswind (towards east); moderate = moderate '
        f'turbulence (W20 30 kt) + {MODERATE_WIND:g} m/s wind towards a seeded direction + a '
        'seeded model mismatch (perturbed_params: aero +-15 %, mass and inertia +-10 %, thrust '
        '+-10 %). '
        + ('**The steady wind is known to the planner** (its plans, and so the controller\'s '
           'reference, drift with it); the turbulence and the mismatch are not.'
           if settings.wind_known else
           '**The planner and the controller do not know the wind** (nor the turbulence or '
           'the mismatch): they plan and track the nominal still-air library.'),
        '',
        'Planners: no_mi = Maneuver Automaton (no interruption); mi_literal = Algorithm 1 as the '
        'paper reads it (fires only on a cut of the current maneuver, switches at the current '
        'sample); mi_extended = the default trigger (any cut of the plan, future switch samples).'
        f' FDM failures: ground contact, divergence, stall (alpha above stall_alpha0 for '
        f'{STALL_TIME:g} s). Errors: FDM-to-plan distance at every FDM step; mean error = mean '
        'of the flights\' means, max error = the largest over the cell.',
    ]


def library_built(name: str) -> bool:
    """Whether the library `name` and its connection library exist."""
    return all(Path(p).exists() for p in (resolve_library(name), resolve_connections(name)))


def matrix_command(fields: int, seed_base: int, libraries: list[str], airs: list[str],
                   planners: list[str], replan_from: str, sweep_fields: int | None,
                   sweep_library: str, workers: int, out: Path, notes: list[str],
                   wind_known: bool = True, controller: str = 'moving-air',
                   prune: bool = False) -> int:
    """`mi experiment matrix` (mi_lab.experiment_commands parses): the cells of the built
    libraries and the t_ab sweep, a progress bar, the reports, the wall time printed; with
    `prune` the cached flights of no cell of this run deleted afterwards (prune_cache)."""
    import sys

    from tqdm import tqdm

    start = _time.perf_counter()
    if controller not in CONTROLLER_TUNINGS:
        raise MatrixError(f'controller tuning must be one of {", ".join(CONTROLLER_TUNINGS)}, '
                          f'got {controller!r}')
    settings = MatrixSettings(fields=fields, seed_base=seed_base, replan_from=replan_from,
                              wind_known=wind_known, controller=CONTROLLER_TUNINGS[controller])
    sweep_n = fields if sweep_fields is None else sweep_fields
    if sweep_n < 0 or workers < 0:
        raise MatrixError('--sweep-fields and --workers must be >= 0')
    notes = list(notes)
    missing = [name for name in libraries if not library_built(name)]
    built = [name for name in libraries if name not in missing]
    if missing:
        notes.append(f'**Not run: the {", ".join(missing)} library is not built yet** '
                     f'({", ".join(str(resolve_library(n)) for n in missing)} missing); its '
                     'cells are pending.')
    if fields < 200:
        notes.append(f'**Reduced run: {fields} fields per cell** (the protocol is 200 per '
                     'cell; the full run is pending).')
    if settings.development:
        notes.append('**Development seeds (0-99): for tuning only, not a result.**')
    cells = matrix_cells(built, airs, planners)
    sweep, sweep_notes = [], []
    if sweep_n:
        library = sweep_library
        if not library_built(library):
            sweep_notes.append(f'**The {library} library is not built yet: this sweep is on '
                               'the gentle library instead** (the issue asks for agile; '
                               'pending).')
            library = 'gentle'
        if sweep_n < 200:
            sweep_notes.append(f'**Reduced run: {sweep_n} fields per threshold** (the full '
                               'run is pending).')
        sweep = sweep_cells(library)
    sweep_settings = dataclasses.replace(settings, fields=max(sweep_n, 1))
    if not cells and not sweep:
        raise MatrixError('no cell to run (no library built?)')
    for note in notes + sweep_notes:
        print(f'note: {note}', file=sys.stderr)
    total = len(cells) * fields + len(sweep) * sweep_n
    with tqdm(total=total, unit='flight', desc='matrix', file=sys.stderr) as bar:
        result = run_matrix(cells, sweep, settings, out, workers, bar.update, notes,
                            sweep_settings, sweep_notes, prune)
    if result['matrix']:
        print('\n'.join(matrix_table(result['matrix'])))
    if result['sweep']:
        print('\n'.join(sweep_table(result['sweep'])))
    print(f'-> {out}/summary.md, summary.json, matrix.png'
          + (', sweep.md, sweep.json, sweep.png' if sweep else ''))
    print(f'wall time {_time.perf_counter() - start:.0f} s ({total} flights, '
          f'{result["flown"]} flown, the others cached; {workers} workers)')
    if prune:
        directories, flights, size = result['pruned']
        print(f'pruned {out}/cache: {directories} directories of other settings, {flights} '
              f'cached flights, {size / 1e6:.1f} MB')
    return 0
