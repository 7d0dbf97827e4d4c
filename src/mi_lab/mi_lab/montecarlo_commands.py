"""`mi montecarlo ...`: Monte Carlo connection utility, pruning, and the Fig. 6 experiment.

`run` and `experiment` run on Dask: a LocalCluster of `--workers` processes (default: one per
CPU) unless `--scheduler tcp://host:port` names a running Dask scheduler, whose workers must
have this project installed and see the library files at the same paths. The work and the
reports are `mi_lab.montecarlo` (`run_to_file`, `describe_tally`, `prune_to_file`) and
`mi_lab.pruning_experiment` (`pruning_experiment`); Dask, tqdm and matplotlib are imported
inside them or the handlers.
"""

import argparse
import signal
import sys
from pathlib import Path

import numpy as np

from mi_common.fileio import FileExistsRefusedError
from mi_lab.arguments import add_library_arguments, connections_of
from mi_lab.montecarlo import MonteCarloSettings
from mi_lab.pruning_experiment import PruningExperimentSettings
from mi_planner.profile import PROFILES

MC = MonteCarloSettings()
EXP = PruningExperimentSettings()


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('montecarlo',
                                  help='Monte Carlo utility of connections, pruning, Fig. 6')
    commands = group.add_subparsers(dest='command', required=True)

    run = commands.add_parser('run', help='tally the connections used by re-planning decisions')
    run.add_argument('--decisions', type=int, default=MC.decisions,
                     help='re-planning decisions in total (default %(default)s, the paper)')
    run.add_argument('--seed', type=int, required=True, help='seed of the random fields')
    run.add_argument('--skip-unchanged-retries', action='store_true',
                     help='retry a failed re-plan only when the known obstacles or the plan '
                          'segment changed (no search on a retry that cannot succeed; its own '
                          'tally; default: retry every retry_interval, as the reported runs)')
    run.add_argument('--chunk-decisions', type=int, default=MC.chunk_decisions,
                     help='decisions per chunk, the unit of work and of checkpoints '
                          '(default %(default)s; part of the run identity)')
    run.add_argument('--checkpoint', type=Path, default=None,
                     help='resume from / save progress to this file (default: OUT with '
                          '.checkpoint.npz)')
    run.add_argument('--out', type=Path, required=True, help='tally file to write')
    run.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    _profile_argument(run, 'the flights of the tally are planned with')
    add_library_arguments(run)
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
    prune.add_argument('--seed', type=int, default=EXP.random_seeds[0],
                       help='seed of --random (default %(default)s)')
    prune.add_argument('--out', type=Path, required=True, help='connection file to write')
    prune.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    add_library_arguments(prune)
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
                     help='pruned library sizes, log-spaced (default %(default)s)')
    exp.add_argument('--connections-min', type=int, default=EXP.connections_min,
                     help='smallest pruned size [connections] (default %(default)s)')
    exp.add_argument('--fraction-max', type=float, default=EXP.fraction_max,
                     help='largest pruned size [fraction of the full library] '
                          '(default %(default)s)')
    exp.add_argument('--random-seeds', type=int, nargs='+', default=list(EXP.random_seeds),
                     help='seeds of the random pruning, the random curve is their mean '
                          '(default %(default)s)')
    exp.add_argument('--out-dir', type=Path, default=Path('results/pruning'),
                     help='folder of summary.json; the CSV, PNG and summary.md go in its '
                          'subfolder named after --library (default %(default)s)')
    exp.add_argument('--overwrite', action='store_true', help='replace existing results')
    _profile_argument(exp, 'the evaluation flights are planned with (give the tally\'s)')
    add_library_arguments(exp)
    _dask_arguments(exp)
    exp.set_defaults(handler=_experiment)


def _profile_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument('--profile', choices=sorted(PROFILES), default=MC.profile.name,
                        help=f'flight profile {what} (mi_planner.profile; default '
                             '%(default)s, the reported Fig. 6 runs; part of the run identity)')


def _dask_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes (default: os.cpu_count())')
    parser.add_argument('--scheduler', default=None, metavar='ADDR',
                        help='run on this Dask scheduler (tcp://host:port) instead')


def _files(args: argparse.Namespace):
    from mi_lab.montecarlo import library_files

    return library_files(args.library, connections_of(args))


def _refuse_existing(path: Path, overwrite: bool) -> None:
    if path.exists() and not overwrite:
        raise FileExistsRefusedError(f'{path} exists; pass --overwrite to replace it')


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.montecarlo import default_checkpoint, run_to_file

    _refuse_existing(args.out, args.overwrite)
    settings = MonteCarloSettings(decisions=args.decisions, chunk_decisions=args.chunk_decisions,
                                  skip_unchanged_retries=args.skip_unchanged_retries,
                                  profile=PROFILES[args.profile])
    checkpoint = args.checkpoint or default_checkpoint(args.out)
    bars = []

    def progress(decisions: int) -> None:
        if not bars:
            bars.append(tqdm(total=settings.decisions, initial=decisions, unit='dec',
                             smoothing=0.05, desc='Monte Carlo', dynamic_ncols=True))
        bars[0].update(decisions - bars[0].n)

    signal.signal(signal.SIGTERM, _interrupted)  # `kill` saves the checkpoint like Ctrl-C
    try:
        run = run_to_file(_files(args), settings, args.seed, args.out, checkpoint,
                          args.workers, args.scheduler, args.overwrite, progress)
    except KeyboardInterrupt:
        print(f'interrupted: progress is in {checkpoint}; run the same command to resume',
              file=sys.stderr)
        raise
    finally:
        for bar in bars:
            bar.close()
    tally, c = run.tally, run.tally.counters
    print(f'{tally.decisions} re-planning decisions ({c["interrupted"]} interrupted, '
          f'{c["from_trim"]} from trims, {c["failed"]} failed) on {c["flights"]} fields '
          f'({c["crossed"]} crossed); {int(np.count_nonzero(tally.utility))} of '
          f'{len(tally.utility)} connections used; {run.new_decisions} decisions in '
          f'{run.elapsed:.0f} s ({run.new_decisions / max(run.elapsed, 1e-9):.1f} /s) '
          f'-> {args.out}')
    return 0


def _interrupted(signum, frame) -> None:
    raise KeyboardInterrupt


def _info(args: argparse.Namespace) -> int:
    from mi_lab.montecarlo import describe_tally, load_tally

    for line in describe_tally(load_tally(args.tally), args.tally):
        print(line)
    return 0


def _prune(args: argparse.Namespace) -> int:
    from mi_lab.montecarlo import prune_to_file

    _refuse_existing(args.out, args.overwrite)
    pruned, full = prune_to_file(args.library, connections_of(args), args.tally, args.fraction,
                                 args.out, args.seed if args.random else None, args.overwrite)
    how = f'random (seed {args.seed})' if args.random else 'top Monte Carlo utility'
    extra = '' if args.random else \
        f', {int(np.count_nonzero(pruned.utility))} of them with utility > 0'
    print(f'{len(pruned)} of {full} connections ({100 * len(pruned) / full:.2f} %), '
          f'{how}{extra} -> {args.out}')
    return 0


def _experiment(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.montecarlo import worker_libraries
    from mi_lab.pruning_experiment import (
        REPORT_FILES,
        library_name,
        pruning_experiment,
        variants,
    )

    settings = PruningExperimentSettings(
        fields=args.fields, first_seed=args.first_seed, sizes=args.sizes,
        connections_min=args.connections_min, fraction_max=args.fraction_max,
        random_seeds=tuple(args.random_seeds), profile=PROFILES[args.profile])
    files = _files(args)
    for name in REPORT_FILES:
        path = args.out_dir / library_name(files) / name
        if path.exists() and not args.overwrite:
            raise FileExistsRefusedError(f'{path} exists; pass --overwrite')
    flights = len(variants(settings, len(worker_libraries(files)[1]))) * settings.fields
    command = (f'mi {" ".join(sys.argv[1:])}' if sys.argv[0].endswith('mi')
               else ' '.join(sys.argv))
    with tqdm(total=flights, unit='flight', desc='Fig. 6', dynamic_ncols=True) as bar:
        result = pruning_experiment(files, args.tally, settings, args.out_dir, command,
                                    args.workers, args.scheduler, progress=bar.update)
    for row in result.rows:
        seed = f' s{row["random_seed"]}' if row['library'] == 'random' else ''
        print(f'{row["library"] + seed:>10} {row["percent"]:8.4f} % {row["connections"]:>8} '
              f'conn.: {row["passed"]:>3}/{row["fields"]} = {100 * row["pass_rate"]:5.1f} %')
    print(f'{result.flights} flights in {result.elapsed:.0f} s on {result.workers} workers '
          f'-> {result.report_dir}, {args.out_dir / "summary.json"}')
    return 0
