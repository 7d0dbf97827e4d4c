"""The Fig. 6 (right) experiment: pass rate of pruned connection libraries (paper Sec. IV.C).

Every library variant flies the same evaluation fields (`field_from_seed(s)` for s in
first_seed .. first_seed + fields - 1, 750 m, paper-like) with perfect tracking and the
deterministic planner of a flight profile (mi_planner.profile, default `montecarlo`: the
Monte Carlo's own); a field passes when it is crossed
without a collision. Variants: the full library, no connections (the baseline Maneuver
Automaton), and at each of `sizes` library fractions (log-spaced from fraction_min to
fraction_max, the paper's 0.83 % to 14 %) the Monte-Carlo-pruned library (`prune_top` of the
tally) and a randomly pruned one of the same size (`prune_random`, generator seeded with
random_seed at every size).

Runs on a Dask client: a task is one variant on `fields_per_task` fields; workers build each
pruned variant once (a worker-side cache) from the full library and the tally file.
`pruning_experiment` runs it and writes its report (`REPORT_FILES`: the CSVs, both halves of
Fig. 6 and summary.md); matplotlib is imported inside the plotting functions only.
"""

import csv
import functools
import io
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
    tally_for,
    worker_libraries,
    worker_planner,
)
from mi_planner.connections import ConnectionLibrary
from mi_planner.profile import MONTECARLO, FlightProfile
from mi_sensor.field import field_from_seed

FULL = 'full'
NONE = 'none'
MONTE_CARLO = 'mc'
RANDOM = 'random'


@dataclass(frozen=True)
class PruningExperimentSettings:
    """Fields, evaluation seeds, library sizes and the planner of the experiment."""

    fields: int = 100
    first_seed: int = 200_000   # evaluation seeds: disjoint from development and Monte Carlo
    sizes: int = 30
    fraction_min: float = 0.0083
    fraction_max: float = 0.14
    random_seed: int = 1
    fields_per_task: int = 10
    profile: FlightProfile = MONTECARLO

    def __post_init__(self) -> None:
        if min(self.fields, self.sizes, self.fields_per_task) < 1:
            raise MonteCarloError('fields, sizes and fields_per_task must be >= 1')
        if not 0 < self.fraction_min <= self.fraction_max <= 1:
            raise MonteCarloError('need 0 < fraction_min <= fraction_max <= 1')

    def fractions(self) -> np.ndarray:
        """The library fractions, log-spaced (one value when sizes is 1: fraction_min)."""
        return np.geomspace(self.fraction_min, self.fraction_max, self.sizes)

    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.fields))


@dataclass(frozen=True)
class Variant:
    """A connection library to evaluate: kind FULL, NONE, MONTE_CARLO or RANDOM, its fraction
    of the full library and the random pruning seed."""

    kind: str
    fraction: float = 1.0
    seed: int = 0


@dataclass(frozen=True)
class FlightRecord:
    """One evaluation flight: field seed, passed, why it ended, x reached [m], interruptions."""

    seed: int
    passed: bool
    reason: str
    distance: float
    interruptions: int


def variants(settings: PruningExperimentSettings) -> list[Variant]:
    """Full, none, then Monte Carlo and random at every fraction."""
    out = [Variant(FULL), Variant(NONE)]
    for fraction in settings.fractions():
        out += [Variant(MONTE_CARLO, float(fraction)),
                Variant(RANDOM, float(fraction), settings.random_seed)]
    return out


@functools.lru_cache(maxsize=1)
def _worker_tally(path: str):
    return load_tally(Path(path))


@functools.lru_cache(maxsize=6)
def variant_connections(files: LibraryFiles, tally_path: str | None,
                        variant: Variant) -> ConnectionLibrary | None:
    """The connection library of `variant` (None: no connections), built once per process."""
    _, full = worker_libraries(files)
    if variant.kind == FULL:
        return full
    if variant.kind == NONE:
        return None
    if variant.kind == RANDOM:
        return prune_random(full, variant.fraction, np.random.default_rng(variant.seed))
    if variant.kind == MONTE_CARLO:
        if tally_path is None:
            raise MonteCarloError('Monte-Carlo-pruned variants need a tally file')
        return prune_top(full, tally_for(_worker_tally(tally_path), full), variant.fraction)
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
    # variant-major order: a worker mostly builds each pruned variant once
    jobs = [(v, b) for v in variants(settings) for b in blocks]
    futures = [client.submit(evaluate_task, files, tally, v, b, settings.profile, pure=False)
               for v, b in jobs]
    owner = {f.key: v for f, (v, _) in zip(futures, jobs, strict=True)}
    results: dict[Variant, list[FlightRecord]] = {v: [] for v in variants(settings)}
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


# The report of the experiment (`mi montecarlo experiment`): pass_rates.csv, flights.csv,
# pass_rate.png (Fig. 6, right), montecarlo_flight.png (Fig. 6, left) and summary.md.

TARGET_FRACTION = 0.015   # the paper: the MC-pruned library matches the full one at 1.5 %
TARGET_POINTS = 3.0       # [percentage points] allowed below the full library's pass rate
REPORT_FILES = ('pass_rates.csv', 'flights.csv', 'pass_rate.png', 'montecarlo_flight.png',
                'summary.md')


@dataclass(frozen=True)
class ExperimentResult:
    """A finished experiment: the pass_rates.csv rows (`rate_rows`), the flights flown, the
    wall time of the flights [s] and the Dask workers that flew them."""

    rows: list[dict]
    flights: int
    elapsed: float
    workers: int


def pruning_experiment(files: LibraryFiles, tally_path: Path,
                       settings: PruningExperimentSettings, out_dir: Path, command: str,
                       workers: int | None = None, scheduler: str | None = None,
                       progress: Callable[[int], None] | None = None) -> ExperimentResult:
    """`mi montecarlo experiment`: every variant on every field on Dask (a local cluster of
    `workers`, or `scheduler`), then the report files `REPORT_FILES` in `out_dir` (replaced);
    `command` is the command line summary.md names, `progress(flights)` as in run_experiment."""
    from mi_lab.montecarlo import dask_client
    from mi_planner.connections import load_connections

    tally = load_tally(tally_path)
    start = time.perf_counter()
    with dask_client(workers, scheduler) as client:
        workers = len(client.scheduler_info()['workers'])
        results = run_experiment(client, files, tally_path, settings, progress=progress)
    elapsed = time.perf_counter() - start
    rows = rate_rows(results, len(load_connections(Path(files.connections))))
    write_report(out_dir, files, settings, tally, rows, results, elapsed, workers, command)
    return ExperimentResult(rows, len(variants(settings)) * settings.fields, elapsed, workers)


def rate_rows(results: dict[Variant, list[FlightRecord]], full_count: int) -> list[dict]:
    """One pass_rates.csv row per variant: kind, percent and rows of the full library, passed,
    fields, pass rate, mean distance [m]."""
    from mi_lab.montecarlo import pruned_size

    rows = []
    for variant, records in results.items():
        if variant.kind == FULL:
            size = full_count
        elif variant.kind == NONE:
            size = 0
        else:
            size = pruned_size(full_count, variant.fraction)
        rows.append({'library': variant.kind, 'percent': 100 * size / full_count,
                     'connections': size, 'passed': sum(r.passed for r in records),
                     'fields': len(records), 'pass_rate': pass_rate(records),
                     'mean_distance': float(np.mean([r.distance for r in records]))})
    return rows


def pass_rates_csv(rows: list[dict]) -> str:
    """pass_rates.csv: the rows of `rate_rows`, floats to 6 significant digits."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in row.items()})
    return text.getvalue()


def flights_csv(results: dict[Variant, list[FlightRecord]], rows: list[dict]) -> str:
    """flights.csv: one line per flight, the variant's kind and percent beside the record."""
    text = io.StringIO()
    text.write('library,percent,field_seed,passed,reason,distance_m,interruptions\n')
    for (variant, records), row in zip(results.items(), rows, strict=True):
        for r in records:
            text.write(f'{variant.kind},{row["percent"]:.6g},{r.seed},{int(r.passed)},'
                       f'{r.reason},{r.distance:.1f},{r.interruptions}\n')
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


def _curve(rows: list[dict], kind: str) -> tuple[np.ndarray, np.ndarray]:
    picked = sorted((r['percent'], 100 * r['pass_rate']) for r in rows if r['library'] == kind)
    return np.array([p for p, _ in picked]), np.array([q for _, q in picked])


def plot_pass_rate(rows: list[dict], path: Path, tally, settings: PruningExperimentSettings
                   ) -> None:
    """Fig. 6, right: pass rate [%] over library size [% of the full library], log x."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png

    full = next(r for r in rows if r['library'] == FULL)
    none = next(r for r in rows if r['library'] == NONE)
    figure, axes = plt.subplots(figsize=(7, 4.5))
    for kind, label, style in ((MONTE_CARLO, 'Monte-Carlo pruned', 'o-'),
                               (RANDOM, 'randomly pruned', 's--')):
        x, y = _curve(rows, kind)
        axes.plot(x, y, style, ms=4, label=label)
    axes.axhline(100 * full['pass_rate'], color='k', lw=1,
                 label=f'full library ({full["connections"]} connections)')
    axes.axhline(100 * none['pass_rate'], color='tab:red', lw=1, ls=':',
                 label='no connections (Maneuver Automaton)')
    axes.axvline(100 * TARGET_FRACTION, color='grey', lw=0.8, ls='-.', label='1.5 %')
    axes.set_xscale('log')
    ticks = [0.83, 1, 1.5, 2, 3, 5, 7, 10, 14]
    axes.set_xticks(ticks, [f'{t:g}' for t in ticks])
    axes.minorticks_off()
    axes.set_xlabel('library size [% of the full library]')
    axes.set_ylabel(f'pass rate over {settings.fields} fields [%]')
    axes.set_title(f'Pruned connection libraries (Monte Carlo: {tally.decisions} decisions)',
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


def summary_markdown(rows: list[dict], settings: PruningExperimentSettings, tally,
                     elapsed: float, workers: int, command: str) -> str:
    """summary.md: the command, the setup, the 1.5 % target's verdict and the pass rates."""
    full = next(r for r in rows if r['library'] == FULL)
    none = next(r for r in rows if r['library'] == NONE)
    best, gap, verdict = target_status(rows)
    c = tally.counters
    lines = [
        '# Fig. 6: pass rate of pruned connection libraries',
        '',
        f'Command: `{command}`',
        '',
        f'- Evaluation: {settings.fields} paper-like 750 m fields, `field_from_seed(s)` for s in '
        f'{settings.first_seed}..{settings.first_seed + settings.fields - 1}; perfect tracking, '
        f'100 m sensor, bumper {settings.profile.replanner.bumper:g} m; a field passes when '
        'crossed without collision.',
        f'- Library sizes: {settings.sizes} fractions log-spaced from '
        f'{100 * settings.fraction_min:.2f} % to {100 * settings.fraction_max:.2f} % of the full '
        f'library ({full["connections"]} connections); random pruning seeded with '
        f'{settings.random_seed}.',
        f'- Monte Carlo tally: {tally.decisions} re-planning decisions from seed {tally.seed} '
        f'({c["interrupted"]} interrupted, {c["from_trim"]} from trims, {c["failed"]} failed; '
        f'{c["flights"]} fields), {int(np.count_nonzero(tally.utility))} connections with '
        'utility > 0. Ties in utility go to the smaller t_ab.',
        f'- Planner: deterministic counting clock ({settings.profile.clock_tick * 1e6:g} us '
        'per call) in place of the wall-time budgets, so every number here is reproducible.',
        f'- {len(rows) * settings.fields} flights in {elapsed:.0f} s on {workers} Dask workers.',
        '',
        f'Full library: {100 * full["pass_rate"]:.1f} %; no connections: '
        f'{100 * none["pass_rate"]:.1f} %.',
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
    lines += ['', '## Pass rates', '', '| size [%] | connections | MC-pruned [%] | random [%] |',
              '| ---: | ---: | ---: | ---: |']
    mc = {r['connections']: r for r in rows if r['library'] == MONTE_CARLO}
    rnd = {r['connections']: r for r in rows if r['library'] == RANDOM}
    for size in sorted(mc):
        lines.append(f'| {mc[size]["percent"]:.3f} | {size} | {100 * mc[size]["pass_rate"]:.0f} '
                     f'| {100 * rnd[size]["pass_rate"]:.0f} |')
    lines += ['', '![pass rate](pass_rate.png)', '',
              'Fig. 6, left: a Monte Carlo flight (the first of the tally\'s chunk 0 that '
              'interrupted a maneuver): obstacles enter the 100 m horizon and force the '
              're-planning decisions the tally counts.', '',
              '![a Monte Carlo flight](montecarlo_flight.png)', '']
    return '\n'.join(lines)
