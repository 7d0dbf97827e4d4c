"""The Fig. 6 (right) experiment: pass rate of pruned connection libraries (paper Sec. IV.C).

Every library variant flies the same evaluation fields (`field_from_seed(s)` for s in
first_seed .. first_seed + fields - 1, 750 m, paper-like) with perfect tracking and the
deterministic planner of a flight profile (mi_planner.profile, default `montecarlo`: the
Monte Carlo's own); a field passes when it is crossed without a collision. Variants: the full
library, no connections (the baseline Maneuver Automaton), and at each of `sizes` library sizes
(log-spaced from connections_min connections to fraction_max of the full library) the
Monte-Carlo-pruned library (`prune_top` of the tally) and randomly pruned ones of the same size
(`prune_random`, one per seed of random_seeds; the random curve is their mean). Pass rates come
with Wilson 95 % intervals (a random size's over the flights of all its seeds).

Runs on a Dask client: a task is one variant on `fields_per_task` fields; workers build each
pruned variant once (a worker-side cache) from the full library and the tally file.
`pruning_experiment` runs it and writes its report: `REPORT_FILES` (the CSVs, both halves of
Fig. 6 and summary.md) in a folder named after the library, and that library's entry of
summary.json beside the folder (`library_summary`); matplotlib is imported inside the plotting
functions only.
"""

import csv
import functools
import io
import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_lab.montecarlo import (
    LibraryFiles,
    MonteCarloError,
    fly_counted,
    load_tally,
    prune_random,
    prune_top,
    pruned_size,
    tally_for,
    worker_libraries,
    worker_planner,
)
from mi_planner.connections import ConnectionLibrary
from mi_planner.library import LIBRARY_NAMES
from mi_planner.profile import MONTECARLO, FlightProfile
from mi_sensor.field import field_from_seed

FULL = 'full'
NONE = 'none'
MONTE_CARLO = 'mc'
RANDOM = 'random'


@dataclass(frozen=True)
class PruningExperimentSettings:
    """Fields, evaluation seeds, library sizes and the planner of the experiment."""

    fields: int = 200
    first_seed: int = 200_000   # evaluation seeds: disjoint from development and Monte Carlo
    sizes: int = 30
    connections_min: int = 100  # smallest pruned library [connections]
    fraction_max: float = 0.14  # largest pruned library [fraction of the full library]
    random_seeds: tuple[int, ...] = (1, 2, 3)
    fields_per_task: int = 10
    profile: FlightProfile = MONTECARLO

    def __post_init__(self) -> None:
        if min(self.fields, self.sizes, self.fields_per_task, self.connections_min) < 1:
            raise MonteCarloError('fields, sizes, connections_min and fields_per_task must be '
                                  '>= 1')
        if not 0 < self.fraction_max <= 1:
            raise MonteCarloError(f'fraction_max {self.fraction_max} must be in (0, 1]')
        if not self.random_seeds or len(set(self.random_seeds)) != len(self.random_seeds):
            raise MonteCarloError(f'random_seeds {self.random_seeds}: need distinct seeds')

    def sizes_of(self, full_count: int) -> list[int]:
        """The pruned sizes [connections] of a full library of `full_count` rows: `sizes`
        log-spaced from connections_min to fraction_max of it, rounded (duplicates once)."""
        top = pruned_size(full_count, self.fraction_max)
        if self.connections_min > top:
            raise MonteCarloError(f'connections_min {self.connections_min} exceeds '
                                  f'fraction_max of the library ({top} of {full_count})')
        return sorted({int(round(v)) for v in
                       np.geomspace(self.connections_min, top, self.sizes)})

    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.fields))


@dataclass(frozen=True)
class Variant:
    """A connection library to evaluate: kind FULL, NONE, MONTE_CARLO or RANDOM, its size
    [connections] (pruned kinds) and the random pruning seed (RANDOM)."""

    kind: str
    size: int = 0
    seed: int = 0


@dataclass(frozen=True)
class FlightRecord:
    """One evaluation flight: field seed, passed, why it ended, x reached [m], interruptions."""

    seed: int
    passed: bool
    reason: str
    distance: float
    interruptions: int


def variants(settings: PruningExperimentSettings, full_count: int) -> list[Variant]:
    """Full, none, then Monte Carlo and random (every seed) at every size."""
    out = [Variant(FULL), Variant(NONE)]
    for size in settings.sizes_of(full_count):
        out += [Variant(MONTE_CARLO, size)]
        out += [Variant(RANDOM, size, seed) for seed in settings.random_seeds]
    return out


def library_name(files: LibraryFiles) -> str:
    """The name of the primitive library of `files` (gentle, agile; else its file stem)."""
    for name, path in LIBRARY_NAMES.items():
        if Path(files.library) == Path(path).resolve():
            return name
    return Path(files.library).stem


@functools.lru_cache(maxsize=1)
def _worker_tally(path: str):
    return load_tally(Path(path))


@functools.lru_cache(maxsize=8)
def variant_connections(files: LibraryFiles, tally_path: str | None,
                        variant: Variant) -> ConnectionLibrary | None:
    """The connection library of `variant` (None: no connections), built once per process."""
    _, full = worker_libraries(files)
    if variant.kind == FULL:
        return full
    if variant.kind == NONE:
        return None
    fraction = variant.size / len(full)
    if variant.kind == RANDOM:
        return prune_random(full, fraction, np.random.default_rng(variant.seed))
    if variant.kind == MONTE_CARLO:
        if tally_path is None:
            raise MonteCarloError('Monte-Carlo-pruned variants need a tally file')
        return prune_top(full, tally_for(_worker_tally(tally_path), full), fraction)
    raise MonteCarloError(f'unknown variant kind {variant.kind!r}')


def evaluate_task(files: LibraryFiles, tally_path: str | None, variant: Variant,
                  seeds: list[int], profile: FlightProfile) -> list[FlightRecord]:
    """Fly `variant` on the fields of `seeds` (a Dask task)."""
    library, _ = worker_libraries(files)
    connections = variant_connections(files, tally_path, variant)
    search = worker_planner(files, profile.search)
    records = []
    for seed in seeds:
        outcome = fly_counted(field_from_seed(seed, profile.field), library, connections,
                              profile, search)
        records.append(FlightRecord(seed, outcome.success, outcome.reason, outcome.distance,
                                    outcome.interruptions))
    return records


def run_experiment(client, files: LibraryFiles, tally_path: Path | None,
                   settings: PruningExperimentSettings,
                   progress: Callable[[int], None] | None = None
                   ) -> dict[Variant, list[FlightRecord]]:
    """Every variant on every evaluation field; records per variant in seed order.
    `progress(flights)` is called as tasks finish."""
    from distributed import as_completed

    tally = None if tally_path is None else str(tally_path)
    blocks = list(chunked(settings.seeds(), settings.fields_per_task))
    kinds = variants(settings, len(worker_libraries(files)[1]))
    # variant-major order: a worker mostly builds each pruned variant once
    jobs = [(v, b) for v in kinds for b in blocks]
    futures = [client.submit(evaluate_task, files, tally, v, b, settings.profile, pure=False)
               for v, b in jobs]
    owner = {f.key: v for f, (v, _) in zip(futures, jobs, strict=True)}
    results: dict[Variant, list[FlightRecord]] = {v: [] for v in kinds}
    try:
        for future in as_completed(futures):
            records = future.result()
            results[owner[future.key]] += records
            if progress is not None:
                progress(len(records))
    finally:
        client.cancel(futures)
    return {v: sorted(r, key=lambda rec: rec.seed) for v, r in results.items()}


def chunked(items: list, size: int) -> Iterable[list]:
    """`items` in consecutive lists of at most `size`."""
    for start in range(0, len(items), size):
        yield items[start:start + size]


def pass_rate(records: list[FlightRecord]) -> float:
    """Fraction of the flights that passed."""
    return float(np.mean([r.passed for r in records])) if records else float('nan')


# The report of the experiment (`mi montecarlo experiment`): in the library's folder
# pass_rates.csv, flights.csv, pass_rate.png (Fig. 6, right), montecarlo_flight.png (Fig. 6,
# left) and summary.md; beside the folder summary.json, one entry per library.

TARGET_FRACTION = 0.015   # the paper: the MC-pruned library matches the full one at 1.5 %
TARGET_POINTS = 3.0       # [percentage points] allowed below the full library's pass rate
DROPOFF_POINTS = 10.0     # [percentage points] below the full library: the curve has fallen
PAPER_CONNECTIONS = 339_969   # the paper's full connection library (Sec. IV.C)
REPORT_FILES = ('pass_rates.csv', 'flights.csv', 'pass_rate.png', 'montecarlo_flight.png',
                'summary.md')
SUMMARY_JSON = 'summary.json'


@dataclass(frozen=True)
class ExperimentResult:
    """A finished experiment: the pass_rates.csv rows (`rate_rows`), the flights flown, the
    wall time of the flights [s], the Dask workers that flew them and the report folder."""

    rows: list[dict]
    flights: int
    elapsed: float
    workers: int
    report_dir: Path


def pruning_experiment(files: LibraryFiles, tally_path: Path,
                       settings: PruningExperimentSettings, out_dir: Path, command: str,
                       workers: int | None = None, scheduler: str | None = None,
                       progress: Callable[[int], None] | None = None) -> ExperimentResult:
    """`mi montecarlo experiment`: every variant on every field on Dask (a local cluster of
    `workers`, or `scheduler`), then the report files `REPORT_FILES` in `out_dir`/<library
    name> (replaced) and the library's entry of `out_dir`/summary.json (the others kept);
    `command` is the command line summary.md names, `progress(flights)` as in run_experiment."""
    from mi_lab.montecarlo import dask_client

    tally = load_tally(tally_path)
    full_count = len(worker_libraries(files)[1])
    tally_for(tally, worker_libraries(files)[1])  # refuses a foreign tally before flying
    flown = tally.settings.get('profile', {}).get('name')
    if flown != settings.profile.name:
        raise MonteCarloError(f'{tally_path}: its decisions were flown with profile {flown!r}, '
                              f'this experiment flies {settings.profile.name!r}: pass '
                              f'--profile {flown}, or tally with --profile '
                              f'{settings.profile.name}')
    start = time.perf_counter()
    with dask_client(workers, scheduler) as client:
        workers = len(client.scheduler_info()['workers'])
        results = run_experiment(client, files, tally_path, settings, progress=progress)
    elapsed = time.perf_counter() - start
    rows = rate_rows(results, full_count)
    name = library_name(files)
    report_dir = Path(out_dir) / name
    report_dir.mkdir(parents=True, exist_ok=True)
    write_report(report_dir, files, settings, tally, rows, results, elapsed, workers, command)
    run = {'wall_time_s': round(elapsed, 1), 'workers': workers,
           'flights': sum(len(r) for r in results.values()), 'command': command}
    write_summary_json(Path(out_dir) / SUMMARY_JSON, name,
                       library_summary(rows, settings, tally, run))
    return ExperimentResult(rows, run['flights'], elapsed, workers, report_dir)


def rate_rows(results: dict[Variant, list[FlightRecord]], full_count: int) -> list[dict]:
    """One pass_rates.csv row per variant: kind, random seed (0: not random), percent and rows
    of the full library, passed, fields, pass rate with its Wilson 95 % interval, mean
    distance [m]."""
    from mi_lab.matrix import wilson  # (its imports are heavy: not at the CLI's start)

    rows = []
    for variant, records in results.items():
        size = {FULL: full_count, NONE: 0}.get(variant.kind, variant.size)
        passed = sum(r.passed for r in records)
        low, high = wilson(passed, len(records))
        rows.append({'library': variant.kind, 'random_seed': variant.seed,
                     'percent': 100 * size / full_count, 'connections': size,
                     'passed': passed, 'fields': len(records), 'pass_rate': pass_rate(records),
                     'pass_low': low, 'pass_high': high,
                     'mean_distance': float(np.mean([r.distance for r in records]))})
    return rows


def size_rows(rows: list[dict]) -> list[dict]:
    """Both curves per pruned size, pass rates in %: the MC-pruned library and the mean of the
    random seeds, each with its Wilson 95 % interval (random: over the flights of all seeds),
    and the random pass rate per seed."""
    from mi_lab.matrix import wilson

    out = []
    for size in sorted({r['connections'] for r in rows if r['library'] == MONTE_CARLO}):
        mc = next(r for r in rows if r['library'] == MONTE_CARLO and r['connections'] == size)
        rnd = [r for r in rows if r['library'] == RANDOM and r['connections'] == size]
        low, high = wilson(sum(r['passed'] for r in rnd), sum(r['fields'] for r in rnd))
        out.append({'connections': size, 'percent': mc['percent'],
                    'mc_pruned_pass': 100 * mc['pass_rate'],
                    'mc_pruned_low': 100 * mc['pass_low'],
                    'mc_pruned_high': 100 * mc['pass_high'],
                    'random_pass': float(np.mean([100 * r['pass_rate'] for r in rnd])),
                    'random_low': 100 * low, 'random_high': 100 * high,
                    'random_pass_by_seed': {str(r['random_seed']): 100 * r['pass_rate']
                                            for r in rnd}})
    return out


def knee(sizes: list[dict], key: str, full: float) -> dict | None:
    """The smallest size whose `key` pass rate [%] is within TARGET_POINTS of `full` [%]."""
    return next((s for s in sizes if full - s[key] <= TARGET_POINTS), None)


def library_summary(rows: list[dict], settings: PruningExperimentSettings, tally,
                    run: dict) -> dict:
    """The library's summary.json entry (the issue's names; pass rates in %): full and none
    pass rates, connection counts, the knees of both curves (`knee`), whether the MC-pruned
    curve falls DROPOFF_POINTS below the full library, the sizes with both curves, the setup
    and `run` (wall time, workers, flights, command)."""
    full = next(r for r in rows if r['library'] == FULL)
    none = next(r for r in rows if r['library'] == NONE)
    sizes = size_rows(rows)
    full_pass = 100 * full['pass_rate']
    mc, rnd = knee(sizes, 'mc_pruned_pass', full_pass), knee(sizes, 'random_pass', full_pass)
    return {
        'full_pass': full_pass, 'full_low': 100 * full['pass_low'],
        'full_high': 100 * full['pass_high'], 'none_pass': 100 * none['pass_rate'],
        'connections_total': full['connections'],
        'connections_used': int(np.count_nonzero(tally.utility)),
        'mc_pruned_knee_percent': None if mc is None else mc['percent'],
        'mc_pruned_knee_connections': None if mc is None else mc['connections'],
        'random_knee_percent': None if rnd is None else rnd['percent'],
        'random_knee_connections': None if rnd is None else rnd['connections'],
        'mc_pruned_dropoff_seen': any(full_pass - s['mc_pruned_pass'] >= DROPOFF_POINTS
                                      for s in sizes),
        'fields': settings.fields,
        'field_seeds': [settings.first_seed, settings.first_seed + settings.fields - 1],
        'random_seeds': list(settings.random_seeds),
        'tally': {'decisions': tally.decisions, 'seed': tally.seed,
                  'connections_id': tally.connections_id},
        **run,
        'sizes': sizes,
    }


def write_summary_json(path: Path, name: str, entry: dict) -> None:
    """summary.json {"libraries": {name: entry, ...}}: `entry` replaces `name`'s, the other
    libraries' entries are kept."""
    from mi_common.fileio import atomic_write

    libraries = {}
    if Path(path).exists():
        try:
            libraries = json.loads(Path(path).read_text())['libraries']
        except (json.JSONDecodeError, KeyError, TypeError) as error:
            raise MonteCarloError(f'{path}: not a pruning summary ({error!r})') from None
    libraries[name] = entry
    text = json.dumps({'libraries': _significant(dict(sorted(libraries.items())))},
                      indent=1) + '\n'
    atomic_write(path, lambda f: f.write(text.encode()), True)


def _significant(value, digits: int = 10):
    """`value` with every float to `digits` significant digits (100 * 0.14 is 14, not
    14.000000000000002), through dicts and lists."""
    if isinstance(value, float):
        return float(f'{value:.{digits}g}')
    if isinstance(value, dict):
        return {k: _significant(v, digits) for k, v in value.items()}
    if isinstance(value, list):
        return [_significant(v, digits) for v in value]
    return value


def pass_rates_csv(rows: list[dict]) -> str:
    """pass_rates.csv: the rows of `rate_rows`, floats to 6 significant digits."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in row.items()})
    return text.getvalue()


def flights_csv(results: dict[Variant, list[FlightRecord]], rows: list[dict]) -> str:
    """flights.csv: one line per flight, the variant's kind, random seed and percent beside the
    record."""
    text = io.StringIO()
    text.write('library,random_seed,percent,field_seed,passed,reason,distance_m,'
               'interruptions\n')
    for (variant, records), row in zip(results.items(), rows, strict=True):
        for r in records:
            text.write(f'{variant.kind},{variant.seed},{row["percent"]:.6g},{r.seed},'
                       f'{int(r.passed)},{r.reason},{r.distance:.1f},{r.interruptions}\n')
    return text.getvalue()


def write_report(out_dir: Path, files: LibraryFiles, settings: PruningExperimentSettings,
                 tally, rows: list[dict], results: dict[Variant, list[FlightRecord]],
                 elapsed: float, workers: int, command: str) -> None:
    """The report files `REPORT_FILES` in `out_dir`, each written atomically (replaced)."""
    from mi_common.fileio import atomic_write

    def write(name: str, text: str) -> None:
        atomic_write(out_dir / name, lambda f: f.write(text.encode()), True)

    write('pass_rates.csv', pass_rates_csv(rows))
    write('flights.csv', flights_csv(results, rows))
    plot_pass_rate(rows, out_dir / 'pass_rate.png', tally, settings)
    plot_example_flight(out_dir / 'montecarlo_flight.png', files, tally, settings)
    write('summary.md', summary_markdown(rows, settings, tally, elapsed, workers, command))


def plot_pass_rate(rows: list[dict], path: Path, tally, settings: PruningExperimentSettings
                   ) -> None:
    """Fig. 6, right: pass rate [%] with Wilson 95 % bands over library size [% of the full
    library, log; connections on the top axis]; 1.5 % of the paper's library marked."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png

    full = next(r for r in rows if r['library'] == FULL)
    none = next(r for r in rows if r['library'] == NONE)
    total = full['connections']
    sizes = size_rows(rows)
    x = np.array([s['percent'] for s in sizes])
    figure, axes = plt.subplots(figsize=(8, 5))
    seeds = ', '.join(str(s) for s in settings.random_seeds)
    for key, label, style, colour in (
            ('mc_pruned', 'Monte-Carlo pruned', 'o-', 'tab:blue'),
            ('random', f'randomly pruned (mean of seeds {seeds})', 's--', 'tab:orange')):
        y = [s[f'{key}_pass'] for s in sizes]
        axes.fill_between(x, [s[f'{key}_low'] for s in sizes],
                          [s[f'{key}_high'] for s in sizes], color=colour, alpha=0.15, lw=0)
        axes.plot(x, y, style, ms=3.5, color=colour, label=label)
    axes.axhline(100 * full['pass_rate'], color='k', lw=1,
                 label=f'full library ({total:,} connections)')
    axes.axhspan(100 * full['pass_low'], 100 * full['pass_high'], color='k', alpha=0.07, lw=0)
    axes.axhline(100 * none['pass_rate'], color='tab:red', lw=1, ls=':',
                 label='no connections (Maneuver Automaton)')
    paper = TARGET_FRACTION * PAPER_CONNECTIONS
    axes.axvline(100 * paper / total, color='tab:green', lw=1, ls='-.',
                 label=f'1.5 % of the paper\'s {PAPER_CONNECTIONS:,} ({paper:,.0f} connections)')
    axes.axvline(100 * TARGET_FRACTION, color='grey', lw=0.8, ls='-.',
                 label='1.5 % of this library')
    axes.set_xscale('log')
    ticks = [t for t in (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10)
             if x.min() / 1.2 <= t <= x.max() * 1.2]
    axes.set_xticks(ticks, [f'{t:g}' for t in ticks])
    axes.minorticks_off()
    top = axes.secondary_xaxis('top', functions=(lambda p: p * total / 100,
                                                 lambda c: c * 100 / total))
    top.set_xlabel('library size [connections]')
    axes.set_xlabel('library size [% of the full library]')
    axes.set_ylabel(f'pass rate over {settings.fields} fields [%] (95 % Wilson bands)')
    axes.set_ylim(0, 100)
    axes.set_title(f'Pruned connection libraries (Monte Carlo: {tally.decisions:,} decisions)',
                   fontsize='medium')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend(fontsize='small', loc='lower right')
    write_png(figure, path, overwrite=True, dpi=110)


def plot_example_flight(path: Path, files: LibraryFiles, tally,
                        settings: PruningExperimentSettings) -> None:
    """Fig. 6, left: one Monte Carlo flight, its re-planning decisions and sensing horizons."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from matplotlib.patches import Circle as CirclePatch

    from mi_common.fileio import write_png
    from mi_lab.experiments import plan_paths, switch_points
    from mi_lab.montecarlo import example_flight, is_replanning_decision
    from mi_planner.interruption import DecisionKind
    from mi_sensor.plotting import draw_flight
    from mi_sensor.sensor import SensorSettings

    library, connections = worker_libraries(files)
    field, outcome = example_flight(library, connections, tally.seed, settings.profile)
    figure, axes = plt.subplots(figsize=(6, 8))
    draw_flight(axes, field, plan_paths(outcome, library), outcome.path,
                switch_points(outcome, library), flown_label='flown (perfect tracking)',
                margin=30.0)
    sensing = SensorSettings().sensing_range
    dt = settings.profile.decision_period
    forced = [d for d in outcome.decisions[1:] if is_replanning_decision(d)]
    for k, decision in enumerate(forced):
        x, y = outcome.path[min(round(decision.time / dt), len(outcome.path) - 1), :2]
        axes.add_patch(CirclePatch((y, x), sensing, fill=False, ls='--', lw=0.6,
                                   color='tab:green' if decision.kind is
                                   DecisionKind.INTERRUPTED else '0.6',
                                   label=f'{sensing:g} m horizon at a re-planning decision'
                                   if k == 0 else None))
    axes.set_title(f'A Monte Carlo flight (seed {tally.seed}, chunk 0): {len(forced)} '
                   f're-planning decisions, {outcome.interruptions} interrupted',
                   fontsize='small')
    axes.legend(loc='lower right', fontsize='x-small')
    write_png(figure, path, overwrite=True)


def target_status(rows: list[dict]) -> tuple[dict | None, float, str]:
    """The best MC-pruned row at <= 1.5 %, its gap to the full library [points], a verdict."""
    full = 100 * next(r for r in rows if r['library'] == FULL)['pass_rate']
    small = [r for r in rows if r['library'] == MONTE_CARLO
             and r['percent'] <= 100 * TARGET_FRACTION + 1e-9]
    if not small:
        return None, math.nan, 'no Monte-Carlo-pruned size at or below 1.5 % was evaluated'
    best = max(small, key=lambda r: (r['pass_rate'], -r['percent']))
    gap = full - 100 * best['pass_rate']
    verdict = 'MET' if gap <= TARGET_POINTS else f'MISSED by {gap - TARGET_POINTS:.1f} points'
    return best, gap, verdict


def _knee_text(entry: dict, kind: str) -> str:
    percent, count = entry[f'{kind}_knee_percent'], entry[f'{kind}_knee_connections']
    if percent is None:
        return 'no tested size'
    return f'{percent:.3g} % ({count} connections)'


def summary_markdown(rows: list[dict], settings: PruningExperimentSettings, tally,
                     elapsed: float, workers: int, command: str) -> str:
    """summary.md: the command, the setup, the knees, the 1.5 % target's verdict and both
    curves with their intervals."""
    full = next(r for r in rows if r['library'] == FULL)
    none = next(r for r in rows if r['library'] == NONE)
    entry = library_summary(rows, settings, tally, {})
    best, gap, verdict = target_status(rows)
    c = tally.counters
    seeds = ', '.join(str(s) for s in settings.random_seeds)
    sizes = entry['sizes']
    lines = [
        '# Fig. 6: pass rate of pruned connection libraries',
        '',
        f'Command: `{command}`',
        '',
        f'- Evaluation: {settings.fields} paper-like 750 m fields, `field_from_seed(s)` for s in '
        f'{settings.first_seed}..{settings.first_seed + settings.fields - 1}; perfect tracking, '
        f'100 m sensor, bumper {settings.profile.replanner.bumper:g} m; a field passes when '
        'crossed without collision. Intervals: Wilson 95 %.',
        f'- Library sizes: {len(sizes)} sizes log-spaced from {sizes[0]["connections"]} '
        f'connections ({sizes[0]["percent"]:.3g} %) to {sizes[-1]["connections"]} '
        f'({sizes[-1]["percent"]:.3g} %) of the full library ({full["connections"]} '
        f'connections); random pruning: the mean of seeds {seeds} (its interval over their '
        'flights together).',
        f'- Monte Carlo tally: {tally.decisions} re-planning decisions from seed {tally.seed} '
        f'({c["interrupted"]} interrupted, {c["from_trim"]} from trims, {c["failed"]} failed; '
        f'{c["flights"]} fields), {entry["connections_used"]} connections with '
        'utility > 0. Ties in utility go to the smaller t_ab.',
        f'- Planner: profile `{settings.profile.name}` (Hybrid A* heuristic weight '
        f'{settings.profile.search.heuristic_weight:g}), deterministic counting clock '
        f'({settings.profile.clock_tick * 1e6:g} us per call) in place of the wall-time '
        'budgets, so every number here is reproducible.',
        f'- {sum(r["fields"] for r in rows)} flights in {elapsed:.0f} s on {workers} Dask '
        'workers.',
        '',
        f'Full library: {100 * full["pass_rate"]:.1f} % [{100 * full["pass_low"]:.1f}, '
        f'{100 * full["pass_high"]:.1f}]; no connections: {100 * none["pass_rate"]:.1f} %.',
        '',
        f'Smallest size within {TARGET_POINTS:g} points of the full library: MC-pruned '
        f'{_knee_text(entry, "mc_pruned")}, random {_knee_text(entry, "random")}. '
        f'MC-pruned drop-off (a size >= {DROPOFF_POINTS:g} points below the full library): '
        f'{"seen" if entry["mc_pruned_dropoff_seen"] else "not seen"}.',
        '',
        '## Target: MC-pruned library at <= 1.5 % within 3 points of the full library',
        '',
    ]
    if best is None:
        lines.append(verdict)
    else:
        lines.append(f'**{verdict}**: best MC-pruned size at or below 1.5 % is '
                     f'{best["percent"]:.2f} % ({best["connections"]} connections) at '
                     f'{100 * best["pass_rate"]:.1f} %, {gap:+.1f} points below the full '
                     'library (negative: above it).')
    if 100 * (full['pass_rate'] - none['pass_rate']) <= TARGET_POINTS:
        lines += ['', f'**The library without connections is itself within {TARGET_POINTS:g} '
                  'points of the full library**: on these fields the connections add '
                  'nothing measurable, so no pruned size can fall below it, and the target is '
                  'met trivially (no drop-off can be shown).']
    lines += ['', '## Pass rates', '',
              '| size [%] | connections | MC-pruned [%] | 95 % | random, mean [%] | 95 % |',
              '| ---: | ---: | ---: | ---: | ---: | ---: |']
    for s in sizes:
        lines.append(f'| {s["percent"]:.4g} | {s["connections"]} | {s["mc_pruned_pass"]:.1f} '
                     f'| {s["mc_pruned_low"]:.0f}-{s["mc_pruned_high"]:.0f} '
                     f'| {s["random_pass"]:.1f} | {s["random_low"]:.0f}-{s["random_high"]:.0f} |')
    lines += ['', '![pass rate](pass_rate.png)', '',
              'Fig. 6, left: a Monte Carlo flight (the first of the tally\'s chunk 0 that '
              'interrupted a maneuver): obstacles enter the 100 m horizon and force the '
              're-planning decisions the tally counts.', '',
              '![a Monte Carlo flight](montecarlo_flight.png)', '']
    return '\n'.join(lines)
