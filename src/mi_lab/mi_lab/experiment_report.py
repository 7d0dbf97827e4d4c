"""The Sec. IV.D and IV.E experiments run whole, and their reports (`mi experiment ...`).

`fields_experiment` flies paper-like random fields (one seed each) with and without maneuver
interruption (`experiments.run_field`) over local worker processes (each flight runs on its own
counting clock, so a field's result is the same whatever the number of workers) and writes
fields.csv (one row per field and mode), summary.md (ours beside the paper's) and Fig. 8-style
PNGs `field_<seed>.png`. `fighter_experiment` flies the basic fighter maneuvers interrupted into
one another (Fig. 9) and writes `<first>_to_<second>.png` and fighter.md. Development seeds are
0-99; the reported runs use 10000 on, disjoint from them.

The experiments module (the FDM and the controller come with it) and matplotlib are imported
inside the functions that need them, so the command line starts quickly. Distances [m], times
[s]; plots in north, east, up.
"""

import csv
import io
import math
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from mi_common.fileio import atomic_write, write_png
from mi_planner.errors import LibraryError
from mi_planner.interruption import REPLAN_FROM_REFERENCE

REPORT_SEED_BASE = 10000
DEVELOPMENT_SEEDS = (0, 99)
FIGHTER_PAIRS = (('loop', 'immelmann'), ('barrel_roll', 'loop'), ('immelmann', 'barrel_roll'))


def overlaps_development(seeds: range) -> bool:
    """Whether `seeds` share a seed with the development seeds."""
    return seeds[0] <= DEVELOPMENT_SEEDS[1] and seeds[-1] >= DEVELOPMENT_SEEDS[0]


def write_text(path: Path, text: str) -> None:
    """`text` to `path`, atomically (replaced)."""
    atomic_write(path, lambda stream: stream.write(text.encode()), overwrite=True)


def load_libraries(library_path: Path, connections_path: Path):
    """The primitive library and its connection library; refuses a missing file."""
    from mi_planner.connections import load_connections
    from mi_planner.library import load_library

    if not library_path.is_file():
        raise LibraryError(f'{library_path}: no primitive library; build one with '
                           '`mi library build` or pass --library FILE')
    if not connections_path.is_file():
        raise LibraryError(f'{connections_path}: no connection library; build it with '
                           '`mi connections build` (or `make setup`)')
    library = load_library(library_path)
    return library, load_connections(connections_path, library.library_id)


# --- Sec. IV.D: random fields -----------------------------------------------------------------

# Worker processes load the libraries once (initializer) and fly fields by seed.
_WORKER: dict = {}


def _worker_init(library_path: Path, connections_path: Path) -> None:
    from mi_planner.connections import load_connections
    from mi_planner.library import load_library

    library = load_library(library_path)
    _WORKER['library'] = library
    _WORKER['connections'] = load_connections(connections_path, library.library_id)


def _worker_fly(job: tuple):
    from mi_lab.experiments import run_field

    seed, interruption, keep, settings = job
    result, flight = run_field(seed, interruption, _WORKER['library'], _WORKER['connections'],
                               settings)
    return result, (flight if keep else None)


def fly_fields(seeds: Iterable[int], settings, library_path: Path, connections_path: Path,
               workers: int = 1, keep: frozenset[int] = frozenset(),
               progress: Callable[[], None] | None = None) -> tuple[list, dict]:
    """Every field of `seeds` with and without interruption over `workers` processes:
    (FieldResults in seed order, with before without; {(seed, interruption): FdmFlight} of
    the seeds in `keep`). `progress()` is called per flight done."""
    jobs = [(seed, mode, seed in keep, settings) for seed in seeds for mode in (True, False)]
    results, flights = [], {}
    with ProcessPoolExecutor(workers, initializer=_worker_init,
                             initargs=(library_path, connections_path)) as pool:
        for result, flight in pool.map(_worker_fly, jobs, chunksize=1):
            results.append(result)
            if flight is not None:
                flights[(result.seed, result.interruption)] = flight
            if progress is not None:
                progress()
    return results, flights


def fields_experiment(seeds: range, settings, library_path: Path, connections_path: Path,
                      out: Path, workers: int = 1, plots: int = 0, command: str = '',
                      progress: Callable[[], None] | None = None) -> str:
    """`mi experiment fields`: fly the fields of `seeds` (FieldFlightSettings `settings`) and
    write fields.csv, summary.md and the PNGs of the first `plots` seeds to `out`; the summary
    text. `command` is the command line the summary names."""
    from mi_lab.experiments import summarize
    from mi_planner.library import load_library

    plotted = sorted(seeds[:plots])
    start = time.perf_counter()
    results, flights = fly_fields(seeds, settings, library_path, connections_path, workers,
                                  frozenset(plotted), progress)
    wall = time.perf_counter() - start
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / 'fields.csv', fields_csv(results))
    text = fields_summary((summarize(results, True), summarize(results, False)), seeds, wall,
                          settings, command)
    write_text(out / 'summary.md', text)
    if plotted:
        library = load_library(library_path)
        for seed in plotted:
            plot_field(out / f'field_{seed}.png', seed, flights[(seed, True)],
                       flights[(seed, False)], library)
    return text


def fields_csv(results) -> str:
    """fields.csv: one row per FieldResult (its fields), floats to 3 decimals."""
    buffer = io.StringIO()
    rows = [r.row() for r in results]
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f'{v:.3f}' if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def fields_summary(summaries, seeds: range, wall: float, settings, command: str) -> str:
    """summary.md of the fields: setup, (with, without) Summaries beside the paper's numbers,
    the issue 6 target's verdict; `wall` the flights' wall time [s]."""
    from mi_lab.experiments import PAPER_WITH, PAPER_WITHOUT, TARGET_ERROR, TARGET_SUCCESS

    with_mi, without = summaries
    r, s = settings.profile.replanner, settings.profile.search
    overlap = 'overlapping' if overlaps_development(seeds) else 'disjoint from'
    lines = [
        '# Sec. IV.D: random fields, '
        + ('the FDM and the controller in the loop' if settings.fdm else 'kinematic loop'),
        '',
        f'{with_mi.fields} paper-like fields (750 m, 3 circles r 30-100 m, 4 walls 60-200 m, '
        f'400 m corridor, 100 m sensor), seeds {seeds[0]}-{seeds[-1]} ({overlap} the '
        f'development seeds {DEVELOPMENT_SEEDS[0]}-{DEVELOPMENT_SEEDS[1]}). '
        + (('Drift FDM (RK4, 100 Hz)' if settings.backend == 'mi_fdm' else
            'The Drift exported to JSBSim (10 steps of 1 ms per 10 ms step; planner library and '
            'controller built on mi_fdm)')
           + ' under the primitive tracker (default controller settings)' if settings.fdm
           else 'Kinematic loop (perfect tracking), no FDM')
        + f'; Algorithm 1 with t_h {r.t_h:g} s, bumper {r.bumper:g} m, '
        f'{r.max_connections} connections per decision, priority {r.priority!r}, '
        f'{r.decision_budget * 1e3:.0f} ms per decision, re-plans from the '
        + ('reference' if r.replan_from == REPLAN_FROM_REFERENCE else 'flown state'
           + (f' (also {r.deviation_replan:g} m off the plan)' if r.deviation_replan > 0 else ''))
        + '; Hybrid A* defaults '
        f'({s.max_expansions} expansions, {s.time_budget * 1e3:.0f} ms); the budgets run on a '
        f'counting clock of {settings.profile.clock_tick * 1e6:.0f} us per call, so the numbers '
        f'reproduce exactly. Command: `{command}` ({wall / 60:.1f} min wall).',
        '',
        '| | ours, with interruption | paper, with | ours, without | paper, without |',
        '| --- | --- | --- | --- | --- |',
        f'| success rate | {with_mi.success_rate:.1f} % | {PAPER_WITH[0]} % | '
        f'{without.success_rate:.1f} % | {PAPER_WITHOUT[0]} % |',
        f'| mean distance flown (all flights) | {with_mi.mean_distance:.0f} m | '
        f'{PAPER_WITH[1]:.0f} m | {without.mean_distance:.0f} m | {PAPER_WITHOUT[1]:.0f} m |',
        f'| mean distance before a collision (failed flights) | '
        f'{_metres(with_mi.mean_distance_failed)} | | {_metres(without.mean_distance_failed)} | |',
        f'| mean position error FDM vs plan | {with_mi.mean_position_error:.2f} m | '
        f'{PAPER_WITH[2]} m | {without.mean_position_error:.2f} m | {PAPER_WITHOUT[2]} m |',
        f'| largest position error | {with_mi.max_position_error:.1f} m | | '
        f'{without.max_position_error:.1f} m | |',
        f'| interruptions per flight | {with_mi.interruptions:.2f} | | '
        f'{without.interruptions:.2f} | |',
        f'| FDM failures (ground contact, divergence) | {with_mi.fdm_failures} | | '
        f'{without.fdm_failures} | |',
        '',
        'The paper does not say whether its mean distance is over all flights or only the '
        'failed ones; both are given. Distance: the x reached along the field (750 m for a '
        'crossing). Position error: per flight the mean distance between the FDM and the plan '
        'at the same plan time, every 10 ms, then the mean over the flights.',
        '',
    ]
    met_success = with_mi.success_rate >= TARGET_SUCCESS
    met_error = with_mi.mean_position_error <= TARGET_ERROR
    if met_success and met_error:
        lines.append(f'Target (issue 6: success >= {TARGET_SUCCESS:.0f} % with mean position '
                     f'error <= {TARGET_ERROR:.0f} m, with interruption): **met**.')
    else:
        misses = []
        if not met_success:
            misses.append(f'success {with_mi.success_rate:.1f} % is '
                          f'{TARGET_SUCCESS - with_mi.success_rate:.1f} points short')
        if not met_error:
            misses.append(f'mean position error {with_mi.mean_position_error:.2f} m is '
                          f'{with_mi.mean_position_error - TARGET_ERROR:.2f} m over')
        lines.append(f'Target (success >= {TARGET_SUCCESS:.0f} %, mean position error <= '
                     f'{TARGET_ERROR:.0f} m): **missed**: {"; ".join(misses)}.')
    return '\n'.join(lines) + '\n'


def _metres(value: float) -> str:
    return 'none failed' if math.isnan(value) else f'{value:.0f} m'


def plot_field(path: Path, seed: int, with_mi, without, library) -> None:
    """Fig. 8 style: the field of `seed` flown with and without interruption, side by side."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_lab.experiments import plan_paths, switch_points
    from mi_sensor.field import field_from_seed
    from mi_sensor.plotting import draw_flight

    field = field_from_seed(seed)
    figure, panels = plt.subplots(1, 2, figsize=(10, 8), sharey=True)
    for axes, flight, label in ((panels[0], with_mi, 'with interruption'),
                                (panels[1], without, 'without interruption')):
        draw_flight(axes, field, plan_paths(flight.outcome, library), flight.path,
                    switch_points(flight.outcome, library), flown_label='FDM', margin=30.0)
        o = flight.outcome
        axes.set_title(f'{label}: {"crossed" if o.success else o.reason} at '
                       f'{o.distance:.0f} m\nmean FDM-plan error '
                       f'{flight.mean_position_error:.2f} m', fontsize='small')
        axes.legend(loc='lower right', fontsize='small')
    panels[1].set_ylabel('')
    figure.suptitle(f'field seed {seed}')
    write_png(figure, path, overwrite=True, dpi=90)


# --- Sec. IV.E: basic fighter maneuvers -------------------------------------------------------

def fighter_experiment(library_path: Path, connections_path: Path, out: Path) -> str:
    """`mi experiment fighter`: every pair of FIGHTER_PAIRS interrupted into one another on the
    FDM; writes `<first>_to_<second>.png` and fighter.md to `out`, returns fighter.md's text."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_lab.experiments import (
        fighter_connection,
        fighter_connections,
        fighter_plan,
        fly_reference,
        window_error,
    )

    library, full = load_libraries(library_path, connections_path)
    connections = fighter_connections(library, full.weights)
    ids = {m.name: m.id for m in library.maneuvers}
    fighters = len(set(connections.from_maneuver.tolist()))
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for first, second in FIGHTER_PAIRS:
        a, b = ids[first], ids[second]
        connection = fighter_connection(library, connections, a, b)
        plans = (fighter_plan(library, a), fighter_plan(library, b),
                 fighter_plan(library, a, connection=connection))
        flights = [fly_reference(plan, library) for plan in plans]
        for flight, plan in zip(flights, plans, strict=True):
            if flight.failure is not None:
                raise LibraryError(f'{plan.segments[1].name}: FDM failure ({flight.failure})')
        switch = plans[2].segments[2].start_time
        whole = flights[2].position_error[1:]
        after = window_error(flights[2], switch, switch + 2.0)
        alone = [(f.position_error[1:].mean(), f.position_error.max()) for f in flights[:2]]
        rows.append((first, second, connection.i, connection.j, connection.t_ab,
                     (whole.mean(), whole.max()), after, alone[0], alone[1]))
        figure = fighter_figure(plt, first, second, plans, flights, connection)
        write_png(figure, out / f'{first}_to_{second}.png', overwrite=True, dpi=90)
    text = fighter_markdown(fighters, len(connections), rows)
    write_text(out / 'fighter.md', text)
    return text


def fighter_markdown(fighters: int, connections: int, rows) -> str:
    """fighter.md: the setup and one table row per pair, each row (first, second, i, j, t_ab
    [s], then (mean, max) position errors [m]: whole, 2 s after the switch, first alone,
    second alone)."""
    lines = [
        '# Sec. IV.E: maneuver interruption between basic fighter maneuvers on the FDM',
        '',
        f'Eq. 1 connections among the {fighters} fighter maneuvers (stride 1, t_ab < 2.5 s, '
        'the weights of the product connection '
        f'library): {connections}. Connection rule (`mi_lab.experiments`): the '
        'smallest t_ab from the middle third of the first maneuver, skipping switches on a '
        'shared prefix. Each reference: 1 s of the start trim, the first maneuver to the '
        'switch, the second from its connection sample, 2 s of its end trim; flown by the '
        'Drift FDM (100 Hz) under the primitive tracker from the start trim. Errors: distance '
        'FDM to reference at the same time. Command: `mi experiment fighter`.',
        '',
        '| first -> second | switch (sample i -> j) | t_ab | error mean / max, whole | '
        'error mean / max, 2 s after the switch | first alone: mean / max | '
        'second alone: mean / max |',
        '| --- | --- | --- | --- | --- | --- | --- |',
    ]
    for first, second, i, j, t_ab, whole, after, alone_a, alone_b in rows:
        lines.append(
            f'| {first} -> {second} | {i} -> {j} | {t_ab:.2f} s | '
            f'{whole[0]:.2f} / {whole[1]:.2f} m | {after[0]:.2f} / {after[1]:.2f} m | '
            f'{alone_a[0]:.2f} / {alone_a[1]:.2f} m | {alone_b[0]:.2f} / {alone_b[1]:.2f} m |')
    lines += ['', 'Plots (Fig. 9 style): `<first>_to_<second>.png`, (1) the first maneuver '
              '(red), (2) the second (blue), (3) the interrupted reference (first part red, '
              'second blue) and the FDM path (black).', '']
    return '\n'.join(lines)


def fighter_figure(plt, first: str, second: str, plans, flights, connection):
    """Fig. 9: (1) first maneuver, (2) second, (3) the interruption and the FDM path; ENU-ish
    axes (north, east, up) for reading."""
    figure = plt.figure(figsize=(13, 4.5))
    titles = (f'(1) {first}', f'(2) {second}',
              f'(3) {first} -> {second} at sample {connection.i} (t_ab {connection.t_ab:.2f} s)')
    for k, (plan, flight, title) in enumerate(zip(plans, flights, titles, strict=True)):
        axes = figure.add_subplot(1, 3, k + 1, projection='3d')
        trajectory = flight.trajectory
        p = trajectory.position
        if k == 2:
            split = int(np.searchsorted(trajectory.time, plan.segments[2].start_time))
            axes.plot(p[:split + 1, 0], p[:split + 1, 1], -p[:split + 1, 2], color='tab:red',
                      lw=2, label=first)
            axes.plot(p[split:, 0], p[split:, 1], -p[split:, 2], color='tab:blue', lw=2,
                      label=second)
            axes.scatter(*p[split, :2], -p[split, 2], marker='s', color='k', s=30)
        else:
            axes.plot(p[:, 0], p[:, 1], -p[:, 2], color='tab:red' if k == 0 else 'tab:blue',
                      lw=2, label='reference')
        f = flight.path
        axes.plot(f[:, 0], f[:, 1], -f[:, 2], color='k', lw=0.8, ls='--', label='FDM')
        axes.set_xlabel('north [m]')
        axes.set_ylabel('east [m]')
        axes.set_zlabel('altitude [m]')
        axes.set_title(title, fontsize='small')
        axes.legend(fontsize='x-small', loc='upper left')
        _equal_3d(axes, np.vstack([p, f]))
    figure.tight_layout()
    return figure


def _equal_3d(axes, points: np.ndarray) -> None:
    """Equal scales on the three axes (north, east, up) around `points` (NED)."""
    enu = points * np.array([1.0, 1.0, -1.0])
    centre = (enu.max(axis=0) + enu.min(axis=0)) / 2
    half = max(float((enu.max(axis=0) - enu.min(axis=0)).max()) / 2, 10.0)
    axes.set_xlim(centre[0] - half, centre[0] + half)
    axes.set_ylim(centre[1] - half, centre[1] + half)
    axes.set_zlim(centre[2] - half, centre[2] + half)
