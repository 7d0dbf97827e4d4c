"""`mi montecarlo ...`: Monte Carlo connection utility, pruning, and the Fig. 6 experiment.

`run` and `experiment` run on Dask: a LocalCluster of `--workers` processes (default: one per
CPU) unless `--scheduler tcp://host:port` names a running Dask scheduler, whose workers must
have this project installed and see the library files at the same paths. Dask, tqdm and
matplotlib are imported inside the handlers.
"""

import argparse
import contextlib
import csv
import io
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from mi_common.fileio import FileExistsRefusedError, atomic_write, write_png
from mi_lab.montecarlo import MonteCarloSettings
from mi_lab.pruning_experiment import PruningExperimentSettings
from mi_planner.errors import LibraryError
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY

MC = MonteCarloSettings()
EXP = PruningExperimentSettings()
TARGET_FRACTION = 0.015   # the paper: the MC-pruned library matches the full one at 1.5 %
TARGET_POINTS = 3.0       # [percentage points] allowed below the full library's pass rate


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('montecarlo',
                                  help='Monte Carlo utility of connections, pruning, Fig. 6')
    commands = group.add_subparsers(dest='command', required=True)

    run = commands.add_parser('run', help='tally the connections used by re-planning decisions')
    run.add_argument('--decisions', type=int, default=MC.decisions,
                     help='re-planning decisions in total (default %(default)s, the paper)')
    run.add_argument('--seed', type=int, required=True, help='seed of the random fields')
    run.add_argument('--chunk-decisions', type=int, default=MC.chunk_decisions,
                     help='decisions per chunk, the unit of work and of checkpoints '
                          '(default %(default)s; part of the run identity)')
    run.add_argument('--checkpoint', type=Path, default=None,
                     help='resume from / save progress to this file (default: OUT with '
                          '.checkpoint.npz)')
    run.add_argument('--out', type=Path, required=True, help='tally file to write')
    run.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    _library_arguments(run)
    _dask_arguments(run)
    run.set_defaults(handler=_run)

    info = commands.add_parser('info', help='what a tally or checkpoint holds')
    info.add_argument('tally', type=Path)
    info.set_defaults(handler=_info)

    prune = commands.add_parser('prune', help='connection library of the top-utility rows')
    prune.add_argument('--tally', type=Path, required=True, help='tally of `montecarlo run`')
    prune.add_argument('--fraction', type=float, required=True,
                       help='fraction of the full library to keep, e.g. 0.015 for 1.5 %%')
    prune.add_argument('--random', action='store_true',
                       help='keep as many rows drawn at random instead (the control)')
    prune.add_argument('--seed', type=int, default=EXP.random_seed,
                       help='seed of --random (default %(default)s)')
    prune.add_argument('--out', type=Path, required=True, help='connection file to write')
    prune.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    _library_arguments(prune)
    prune.set_defaults(handler=_prune)

    exp = commands.add_parser('experiment',
                              help='Fig. 6: pass rate of full, none, MC- and randomly pruned '
                                   'libraries over the evaluation fields')
    exp.add_argument('--tally', type=Path, required=True, help='tally of `montecarlo run`')
    exp.add_argument('--fields', type=int, default=EXP.fields,
                     help='evaluation fields per library (default %(default)s)')
    exp.add_argument('--first-seed', type=int, default=EXP.first_seed,
                     help='field seeds first-seed.. (default %(default)s; keep them apart '
                          'from development seeds)')
    exp.add_argument('--sizes', type=int, default=EXP.sizes,
                     help='library sizes, log-spaced (default %(default)s)')
    exp.add_argument('--fraction-min', type=float, default=EXP.fraction_min,
                     help='smallest fraction (default %(default)s)')
    exp.add_argument('--fraction-max', type=float, default=EXP.fraction_max,
                     help='largest fraction (default %(default)s)')
    exp.add_argument('--random-seed', type=int, default=EXP.random_seed,
                     help='seed of the random pruning (default %(default)s)')
    exp.add_argument('--out-dir', type=Path, default=Path('results/pruning'),
                     help='folder for CSV, PNG and summary.md (default %(default)s)')
    exp.add_argument('--overwrite', action='store_true', help='replace existing results')
    _library_arguments(exp)
    _dask_arguments(exp)
    exp.set_defaults(handler=_experiment)


def _library_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--library', type=Path, default=DEFAULT_LIBRARY,
                        help=f'primitive library (default {DEFAULT_LIBRARY})')
    parser.add_argument('--connections', type=Path, default=DEFAULT_CONNECTIONS,
                        help=f'full connection library (default {DEFAULT_CONNECTIONS})')


def _dask_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes (default: os.cpu_count())')
    parser.add_argument('--scheduler', default=None, metavar='ADDR',
                        help='run on this Dask scheduler (tcp://host:port) instead')


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None):
    """A Dask client: of `scheduler`, else of a LocalCluster of `workers` processes."""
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


def _files(args: argparse.Namespace):
    from mi_lab.montecarlo import LibraryFiles

    for path, what, how in ((args.library, 'primitive library', '`mi library build`'),
                            (args.connections, 'connection library', '`make setup`')):
        if not path.is_file():
            raise LibraryError(f'{path}: no {what}; build it with {how} or pass the file')
    return LibraryFiles(str(args.library.resolve()), str(args.connections.resolve()))


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.montecarlo import open_tally, run_montecarlo, save_tally, worker_libraries

    if args.out.exists() and not args.overwrite:
        raise FileExistsRefusedError(f'{args.out} exists; pass --overwrite to replace it')
    settings = MonteCarloSettings(decisions=args.decisions, chunk_decisions=args.chunk_decisions)
    files = _files(args)
    checkpoint = args.checkpoint or args.out.with_name(args.out.name.removesuffix('.npz')
                                                       + '.checkpoint.npz')
    library, connections = worker_libraries(files)
    done = open_tally(settings, args.seed, library, connections, checkpoint)  # refuses others
    signal.signal(signal.SIGTERM, _interrupted)  # `kill` saves the checkpoint like Ctrl-C
    start = time.perf_counter()
    try:
        if done.complete:  # all chunks are in the checkpoint: no cluster needed
            tally = done
        else:
            with tqdm(total=settings.decisions, initial=done.decisions, unit='dec',
                      smoothing=0.05, desc='Monte Carlo', dynamic_ncols=True) as bar, \
                    dask_client(args.workers, args.scheduler) as client:
                tally = run_montecarlo(client, files, settings, args.seed, checkpoint,
                                       progress=lambda chunk: bar.update(chunk.decisions))
    except KeyboardInterrupt:
        print(f'interrupted: progress is in {checkpoint}; run the same command to resume',
              file=sys.stderr)
        raise
    elapsed = time.perf_counter() - start
    save_tally(args.out, tally, overwrite=args.overwrite)
    c = tally.counters
    new = tally.decisions - done.decisions
    print(f'{tally.decisions} re-planning decisions ({c["interrupted"]} interrupted, '
          f'{c["from_trim"]} from trims, {c["failed"]} failed) on {c["flights"]} fields '
          f'({c["crossed"]} crossed); {int(np.count_nonzero(tally.utility))} of '
          f'{len(tally.utility)} connections used; {new} decisions in {elapsed:.0f} s '
          f'({new / max(elapsed, 1e-9):.1f} /s) -> {args.out}')
    return 0


def _info(args: argparse.Namespace) -> int:
    from mi_lab.montecarlo import load_tally

    tally = load_tally(args.tally)
    c = tally.counters
    prefix = next(k for k in range(tally.chunks_total + 1) if k not in tally.chunks)
    chunk_decisions = int(tally.settings['chunk_decisions'])
    print(f'{args.tally}: seed {tally.seed}, {len(tally.chunks)} of {tally.chunks_total} chunks '
          f'({"complete" if tally.complete else "checkpoint"}), {tally.decisions} of '
          f'{tally.settings["decisions"]} decisions ({c["interrupted"]} interrupted, '
          f'{c["from_trim"]} from trims, {c["failed"]} failed) on {c["flights"]} fields')
    print(f'  connections {tally.connections_id} ({tally.connection_count} rows), '
          f'{int(np.count_nonzero(tally.utility))} used')
    if not tally.complete:
        print(f'  chunks 0..{prefix - 1} are done: `mi montecarlo run --decisions '
              f'{prefix * chunk_decisions} --seed {tally.seed} --checkpoint {args.tally} ...` '
              'makes the complete tally of that many decisions now')
    return 0


def _interrupted(signum, frame) -> None:
    raise KeyboardInterrupt


def _prune(args: argparse.Namespace) -> int:
    from mi_lab.montecarlo import load_tally, prune_random, prune_top, tally_for
    from mi_planner.connections import load_connections, save_connections
    from mi_planner.library import load_library

    if args.out.exists() and not args.overwrite:
        raise FileExistsRefusedError(f'{args.out} exists; pass --overwrite to replace it')
    library = load_library(args.library)
    full = load_connections(args.connections, library.library_id)
    utility = tally_for(load_tally(args.tally), full)
    if args.random:
        pruned = prune_random(full, args.fraction, np.random.default_rng(args.seed))
        how = f'random (seed {args.seed})'
    else:
        pruned = prune_top(full, utility, args.fraction)
        how = 'top Monte Carlo utility'
    save_connections(args.out, pruned, overwrite=args.overwrite)
    extra = '' if args.random else \
        f', {int(np.count_nonzero(pruned.utility))} of them with utility > 0'
    print(f'{len(pruned)} of {len(full)} connections ({100 * len(pruned) / len(full):.2f} %), '
          f'{how}{extra} -> {args.out}')
    return 0


def _experiment(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.montecarlo import load_tally
    from mi_lab.pruning_experiment import run_experiment, variants

    settings = PruningExperimentSettings(
        fields=args.fields, first_seed=args.first_seed, sizes=args.sizes,
        fraction_min=args.fraction_min, fraction_max=args.fraction_max,
        random_seed=args.random_seed)
    names = ('pass_rates.csv', 'flights.csv', 'pass_rate.png', 'montecarlo_flight.png',
             'summary.md')
    for name in names:
        if (args.out_dir / name).exists() and not args.overwrite:
            raise FileExistsRefusedError(f'{args.out_dir / name} exists; pass --overwrite')
    files = _files(args)
    tally = load_tally(args.tally)
    total = len(variants(settings)) * settings.fields
    start = time.perf_counter()
    with tqdm(total=total, unit='flight', desc='Fig. 6', dynamic_ncols=True) as bar, \
            dask_client(args.workers, args.scheduler) as client:
        workers = len(client.scheduler_info()['workers'])
        results = run_experiment(client, files, args.tally, settings, progress=bar.update)
    elapsed = time.perf_counter() - start
    from mi_planner.connections import load_connections

    full_count = len(load_connections(Path(files.connections)))
    rows = _rate_rows(results, full_count)
    _write_results(args, settings, tally, rows, results, elapsed, workers)
    for row in rows:
        print(f'{row["library"]:>7} {row["percent"]:7.3f} % {row["connections"]:>8} conn.: '
              f'{row["passed"]:>3}/{row["fields"]} = {100 * row["pass_rate"]:5.1f} %')
    print(f'{total} flights in {elapsed:.0f} s on {workers} workers -> {args.out_dir}')
    return 0


def _rate_rows(results: dict, full_count: int) -> list[dict]:
    from mi_lab.montecarlo import pruned_size
    from mi_lab.pruning_experiment import FULL, NONE, pass_rate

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


def _write_results(args, settings, tally, rows, results, elapsed, workers) -> None:
    out = args.out_dir
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write(out / 'pass_rates.csv', lambda f: f.write(text.getvalue().encode()), True)
    text = io.StringIO()
    text.write('library,percent,field_seed,passed,reason,distance_m,interruptions\n')
    for (variant, records), row in zip(results.items(), rows, strict=True):
        for r in records:
            text.write(f'{variant.kind},{row["percent"]:.6g},{r.seed},{int(r.passed)},'
                       f'{r.reason},{r.distance:.1f},{r.interruptions}\n')
    atomic_write(out / 'flights.csv', lambda f: f.write(text.getvalue().encode()), True)
    _plot(rows, out / 'pass_rate.png', tally, settings)
    _plot_example_flight(out / 'montecarlo_flight.png', tally, settings, args)
    atomic_write(out / 'summary.md',
                 lambda f: f.write(_summary(rows, settings, tally, elapsed, workers).encode()),
                 True)


def _curve(rows: list[dict], kind: str) -> tuple[np.ndarray, np.ndarray]:
    picked = sorted((r['percent'], 100 * r['pass_rate']) for r in rows if r['library'] == kind)
    return np.array([p for p, _ in picked]), np.array([q for _, q in picked])


def _plot(rows: list[dict], path: Path, tally, settings) -> None:
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    full = next(r for r in rows if r['library'] == 'full')
    none = next(r for r in rows if r['library'] == 'none')
    figure, axes = plt.subplots(figsize=(7, 4.5))
    for kind, label, style in (('mc', 'Monte-Carlo pruned', 'o-'),
                               ('random', 'randomly pruned', 's--')):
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


def _plot_example_flight(path: Path, tally, settings, args: argparse.Namespace) -> None:
    """Fig. 6, left: one Monte Carlo flight, its re-planning decisions and sensing horizons."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from matplotlib.patches import Circle as CirclePatch

    from mi_lab.experiments import plan_paths, switch_points
    from mi_lab.montecarlo import example_flight, is_replanning_decision, worker_libraries
    from mi_planner.interruption import DecisionKind
    from mi_sensor.plotting import draw_flight
    from mi_sensor.sensor import SensorSettings

    library, connections = worker_libraries(_files(args))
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
    full = 100 * next(r for r in rows if r['library'] == 'full')['pass_rate']
    small = [r for r in rows if r['library'] == 'mc' and r['percent'] <= 100 * TARGET_FRACTION
             + 1e-9]
    if not small:
        return None, math.nan, 'no Monte-Carlo-pruned size at or below 1.5 % was evaluated'
    best = max(small, key=lambda r: (r['pass_rate'], -r['percent']))
    gap = full - 100 * best['pass_rate']
    verdict = 'MET' if gap <= TARGET_POINTS else f'MISSED by {gap - TARGET_POINTS:.1f} points'
    return best, gap, verdict


def _summary(rows, settings, tally, elapsed, workers) -> str:
    full = next(r for r in rows if r['library'] == 'full')
    none = next(r for r in rows if r['library'] == 'none')
    best, gap, verdict = target_status(rows)
    c = tally.counters
    lines = [
        '# Fig. 6: pass rate of pruned connection libraries',
        '',
        f'Command: `mi {" ".join(sys.argv[1:])}`' if sys.argv[0].endswith('mi')
        else f'Command: `{" ".join(sys.argv)}`',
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
    mc = {r['connections']: r for r in rows if r['library'] == 'mc'}
    rnd = {r['connections']: r for r in rows if r['library'] == 'random'}
    for size in sorted(mc):
        lines.append(f'| {mc[size]["percent"]:.3f} | {size} | {100 * mc[size]["pass_rate"]:.0f} '
                     f'| {100 * rnd[size]["pass_rate"]:.0f} |')
    lines += ['', '![pass rate](pass_rate.png)', '',
              'Fig. 6, left: a Monte Carlo flight (the first of the tally\'s chunk 0 that '
              'interrupted a maneuver): obstacles enter the 100 m horizon and force the '
              're-planning decisions the tally counts.', '',
              '![a Monte Carlo flight](montecarlo_flight.png)', '']
    return '\n'.join(lines)
