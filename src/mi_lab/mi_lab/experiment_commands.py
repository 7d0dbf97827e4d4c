"""`mi experiment fields|fighter`: the paper's Sec. IV.D and IV.E experiments, FDM in the loop.

`fields` flies `--fields` paper-like random fields (seeds seed-base .. seed-base + fields - 1)
with and without maneuver interruption on the Drift FDM and the primitive tracker, over
`--workers` local processes (each flight runs on its own counting clock, so a field's result is
the same whatever the number of workers), and writes fields.csv (one row per field and mode),
summary.md (ours beside the paper's) and Fig. 8-style PNGs of the first `--plots` fields.
`fighter` flies basic fighter maneuvers interrupted into one another (Fig. 9) and writes 3-D
PNGs and fighter.md. Development seeds are 0-99 (`mi experiment fields --seed-base 0 --fields
100`); the reported runs use 10000 on, disjoint from them. matplotlib is imported in the handlers.
"""

import argparse
import csv
import dataclasses
import io
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from mi_planner.errors import LibraryError
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY

REPORT_SEED_BASE = 10000
DEVELOPMENT_SEEDS = (0, 99)
FIGHTER_PAIRS = (('loop', 'immelmann'), ('barrel_roll', 'loop'), ('immelmann', 'barrel_roll'))


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('experiment', help="the paper's FDM-in-the-loop experiments")
    commands = group.add_subparsers(dest='command', required=True)
    fields = commands.add_parser('fields', help='Sec. IV.D: random fields with and without '
                                 'interruption, FDM and controller in the loop')
    fields.add_argument('--fields', type=int, default=200, help='number of fields (200)')
    fields.add_argument('--seed-base', type=int, default=REPORT_SEED_BASE,
                        help=f'first field seed ({REPORT_SEED_BASE}; seeds '
                             f'{DEVELOPMENT_SEEDS[0]}-{DEVELOPMENT_SEEDS[1]} are for development)')
    fields.add_argument('--workers', type=int, default=min(2, os.cpu_count() or 1),
                        help='local worker processes (default min(2, cores))')
    fields.add_argument('--plots', type=int, default=4,
                        help='Fig. 8-style PNGs of the first N fields (4)')
    fields.add_argument('--out', type=Path, default=Path('results/fields'),
                        help='results folder (default results/fields)')
    fields.add_argument('--t-h', type=float, default=None,
                        help='Algorithm 1 t_h [s] (default: the reported settings, 1 s)')
    fields.add_argument('--max-connections', type=int, default=None,
                        help='connections tried per decision (default: reported, 400)')
    fields.add_argument('--bumper', type=float, default=None,
                        help='obstacle bumper [m] (default 10)')
    fields.add_argument('--kinematic', action='store_true',
                        help='perfect tracking instead of the FDM (for comparison)')
    fields.add_argument('--backend', choices=('mi_fdm', 'jsbsim'), default='mi_fdm',
                        help='engine flying the FDM: mi_fdm (RK4) or jsbsim (the Drift '
                             'exported to JSBSim); planner and controller stay on mi_fdm')
    _library_arguments(fields)
    fields.set_defaults(handler=_fields)
    fighter = commands.add_parser('fighter', help='Sec. IV.E: interruption between basic '
                                  'fighter maneuvers on the FDM (Fig. 9)')
    fighter.add_argument('--out', type=Path, default=Path('results/fighter'),
                         help='results folder (default results/fighter)')
    _library_arguments(fighter)
    fighter.set_defaults(handler=_fighter)
    matrix = commands.add_parser('matrix', help='issue 14: Sec. IV.D per library x air x '
                                 'planner (calm / light / moderate air, model mismatch), FDM '
                                 'in the loop, and the t_ab sweep')
    matrix.add_argument('--fields', type=int, default=200, help='fields per cell (200)')
    matrix.add_argument('--seed-base', type=int, default=10000,
                        help='first field seed (10000; 0-99 are for development only)')
    matrix.add_argument('--libraries', default='gentle,agile',
                        help='libraries, comma-separated (gentle,agile; a missing one is '
                             'skipped and said so)')
    matrix.add_argument('--airs', default='calm,light,moderate', help='airs (calm,light,moderate)')
    matrix.add_argument('--planners', default='no_mi,mi_literal,mi_extended',
                        help='planners (no_mi,mi_literal,mi_extended)')
    matrix.add_argument('--replan-from', choices=('reference', 'flown'), default='reference',
                        help='where re-plans start (ReplannerSettings.replan_from)')
    matrix.add_argument('--sweep-fields', type=int, default=None,
                        help='fields per t_ab of the sweep (default --fields; 0: no sweep)')
    matrix.add_argument('--sweep-library', default='agile',
                        help='library of the t_ab sweep (agile; gentle if agile is missing)')
    matrix.add_argument('--workers', type=int, default=2,
                        help='Dask LocalCluster worker processes (2; 0 = this process)')
    matrix.add_argument('--note', action='append', default=[],
                        help='a line for the top of summary.md (repeatable)')
    matrix.add_argument('--out', type=Path, default=Path('docs/results/robustness'),
                        help='results folder (docs/results/robustness; cache/ inside)')
    matrix.set_defaults(handler=_matrix)



def _matrix(args: argparse.Namespace) -> int:
    """`mi experiment matrix`: parse, then mi_lab.matrix.matrix_command."""
    from mi_lab.matrix import matrix_command

    return matrix_command(
        fields=args.fields, seed_base=args.seed_base, libraries=args.libraries.split(','),
        airs=args.airs.split(','), planners=args.planners.split(','),
        replan_from=args.replan_from, sweep_fields=args.sweep_fields,
        sweep_library=args.sweep_library, workers=args.workers, out=args.out,
        notes=args.note)

def _library_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--library', type=Path, default=DEFAULT_LIBRARY,
                        help=f'primitive library (default {DEFAULT_LIBRARY})')
    parser.add_argument('--connections', type=Path, default=DEFAULT_CONNECTIONS,
                        help=f'its connection library (default {DEFAULT_CONNECTIONS}, built by '
                             '`make setup`)')


def _load(args: argparse.Namespace):
    from mi_planner.connections import load_connections
    from mi_planner.library import load_library

    if not args.library.is_file():
        raise LibraryError(f'{args.library}: no primitive library; build one with '
                           '`mi library build` or pass --library FILE')
    if not args.connections.is_file():
        raise LibraryError(f'{args.connections}: no connection library; build it with '
                           '`mi connections build` (or `make setup`)')
    library = load_library(args.library)
    return library, load_connections(args.connections, library.library_id)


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


def _field_settings(args: argparse.Namespace):
    from mi_lab.experiments import FieldFlightSettings
    from mi_planner.profile import REPORTED

    changes = {name: value for name, value in (('t_h', args.t_h),
                                               ('max_connections', args.max_connections),
                                               ('bumper', args.bumper)) if value is not None}
    profile = dataclasses.replace(REPORTED, replanner=dataclasses.replace(REPORTED.replanner,
                                                                          **changes))
    return FieldFlightSettings(profile=profile, fdm=not args.kinematic, backend=args.backend)


def _fields(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_common.errors import MiError
    from mi_lab.experiments import summarize

    if args.fields < 1 or args.workers < 1 or args.plots < 0:
        raise MiError('--fields and --workers must be >= 1, --plots >= 0')
    seeds = range(args.seed_base, args.seed_base + args.fields)
    if args.seed_base <= DEVELOPMENT_SEEDS[1] and seeds[-1] >= DEVELOPMENT_SEEDS[0]:
        print(f'note: seeds {seeds[0]}-{seeds[-1]} overlap the development seeds '
              f'{DEVELOPMENT_SEEDS[0]}-{DEVELOPMENT_SEEDS[1]}', file=sys.stderr)
    plotted = set(seeds[:args.plots])
    settings = _field_settings(args)
    jobs = [(seed, mode, seed in plotted, settings) for seed in seeds for mode in (True, False)]
    results, flights = [], {}
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers, initializer=_worker_init,
                             initargs=(args.library, args.connections)) as pool:
        bar = tqdm(total=len(jobs), unit='flight', desc='fields', file=sys.stderr)
        for result, flight in pool.map(_worker_fly, jobs, chunksize=1):
            results.append(result)
            if flight is not None:
                flights[(result.seed, result.interruption)] = flight
            bar.update()
        bar.close()
    wall = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    _write_csv(args.out / 'fields.csv', results)
    summaries = (summarize(results, True), summarize(results, False))
    text = _summary_markdown(summaries, seeds, wall, settings, _command_line(args))
    _write_text(args.out / 'summary.md', text)
    if plotted:
        library, _ = _load(args)
        for seed in sorted(plotted):
            _plot_field(args.out / f'field_{seed}.png', seed, flights[(seed, True)],
                        flights[(seed, False)], library)
    print(text)
    print(f'-> {args.out}/fields.csv, summary.md, {len(plotted)} PNGs')
    return 0


def _command_line(args: argparse.Namespace) -> str:
    words = ['mi experiment fields', f'--fields {args.fields}', f'--seed-base {args.seed_base}',
             f'--workers {args.workers}', f'--plots {args.plots}', f'--out {args.out}']
    for option, value in (('--t-h', args.t_h), ('--max-connections', args.max_connections),
                          ('--bumper', args.bumper)):
        if value is not None:
            words.append(f'{option} {value}')
    if args.kinematic:
        words.append('--kinematic')
    if args.backend != 'mi_fdm':
        words.append(f'--backend {args.backend}')
    return ' '.join(words)


def _write_text(path: Path, text: str) -> None:
    from mi_common.fileio import atomic_write

    atomic_write(path, lambda stream: stream.write(text.encode()), overwrite=True)


def _write_csv(path: Path, results) -> None:
    buffer = io.StringIO()
    rows = [r.row() for r in results]
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f'{v:.3f}' if isinstance(v, float) else v) for k, v in row.items()})
    _write_text(path, buffer.getvalue())


def _summary_markdown(summaries, seeds: range, wall: float, settings, command: str) -> str:
    from mi_lab.experiments import (
        PAPER_WITH,
        PAPER_WITHOUT,
        TARGET_ERROR,
        TARGET_SUCCESS,
    )

    with_mi, without = summaries
    r, s = settings.profile.replanner, settings.profile.search
    overlap = ('overlapping' if seeds[0] <= DEVELOPMENT_SEEDS[1]
               and seeds[-1] >= DEVELOPMENT_SEEDS[0] else 'disjoint from')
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
        f'{r.decision_budget * 1e3:.0f} ms per decision; Hybrid A* defaults '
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


def _plot_field(path: Path, seed: int, with_mi, without, library) -> None:
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png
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


def _fighter(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png
    from mi_lab.experiments import (
        fighter_connection,
        fighter_connections,
        fighter_plan,
        fly_reference,
        window_error,
    )

    library, full = _load(args)
    connections = fighter_connections(library, full.weights)
    ids = {m.name: m.id for m in library.maneuvers}
    fighters = len(set(connections.from_maneuver.tolist()))
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [
        '# Sec. IV.E: maneuver interruption between basic fighter maneuvers on the FDM',
        '',
        f'Eq. 1 connections among the {fighters} fighter maneuvers (stride 1, t_ab < 2.5 s, '
        'the weights of the product connection '
        f'library): {len(connections)}. Connection rule (`mi_lab.experiments`): the '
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
        lines.append(
            f'| {first} -> {second} | {connection.i} -> {connection.j} | '
            f'{connection.t_ab:.2f} s | {whole.mean():.2f} / {whole.max():.2f} m | '
            f'{after[0]:.2f} / {after[1]:.2f} m | {alone[0][0]:.2f} / {alone[0][1]:.2f} m | '
            f'{alone[1][0]:.2f} / {alone[1][1]:.2f} m |')
        figure = _fighter_figure(plt, first, second, plans, flights, connection)
        write_png(figure, args.out / f'{first}_to_{second}.png', overwrite=True, dpi=90)
    lines += ['', 'Plots (Fig. 9 style): `<first>_to_<second>.png`, (1) the first maneuver '
              '(red), (2) the second (blue), (3) the interrupted reference (first part red, '
              'second blue) and the FDM path (black).', '']
    text = '\n'.join(lines)
    _write_text(args.out / 'fighter.md', text)
    print(text)
    return 0


def _fighter_figure(plt, first: str, second: str, plans, flights, connection):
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
