"""`mi experiment fields|fighter`: the paper's Sec. IV.D and IV.E experiments, FDM in the loop.

`fields` flies `--fields` paper-like random fields (seeds seed-base .. seed-base + fields - 1)
with and without maneuver interruption on the Drift FDM and the primitive tracker, over
`--workers` local processes, and writes fields.csv, summary.md and Fig. 8-style PNGs of the
first `--plots` fields. `fighter` flies basic fighter maneuvers interrupted into one another
(Fig. 9) and writes 3-D PNGs and fighter.md. Both are `mi_lab.experiment_report`
(`fields_experiment`, `fighter_experiment`), which also writes the reports. Development seeds are
0-99 (`mi experiment fields --seed-base 0 --fields 100`); the reported runs use 10000 on,
disjoint from them.
"""

import argparse
import dataclasses
import os
import sys
from pathlib import Path

from mi_lab.arguments import add_library_arguments, connections_of
from mi_lab.experiment_report import DEVELOPMENT_SEEDS, REPORT_SEED_BASE, overlaps_development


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
    fields.add_argument('--replan-from', choices=('reference', 'flown'), default=None,
                        help="where re-plans start (default: reported, 'flown')")
    fields.add_argument('--kinematic', action='store_true',
                        help='perfect tracking instead of the FDM (for comparison)')
    fields.add_argument('--backend', choices=('mi_fdm', 'jsbsim'), default='mi_fdm',
                        help='engine flying the FDM: mi_fdm (RK4) or jsbsim (the Drift '
                             'exported to JSBSim); planner and controller stay on mi_fdm')
    add_library_arguments(fields)
    fields.set_defaults(handler=_fields)
    fighter = commands.add_parser('fighter', help='Sec. IV.E: interruption between basic '
                                  'fighter maneuvers on the FDM (Fig. 9)')
    fighter.add_argument('--out', type=Path, default=Path('results/fighter'),
                         help='results folder (default results/fighter)')
    add_library_arguments(fighter)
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
    matrix.add_argument('--replan-from', choices=('reference', 'flown'), default='flown',
                        help='where re-plans start (ReplannerSettings.replan_from; default '
                             'flown, chosen on the development seeds)')
    matrix.add_argument('--wind-unknown', action='store_true',
                        help='the planner does not know the steady wind of light / moderate '
                             'air (default: known, its plans and the reference drift with it)')
    matrix.add_argument('--controller', choices=('moving-air', 'default'), default='moving-air',
                        help='primitive tracker tuning (mi_controller.controller.'
                             'CONTROLLER_TUNINGS; default moving-air, chosen on the '
                             'development seeds)')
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
    matrix.add_argument('--prune-cache', action='store_true',
                        help='after the run, delete the cached flights of other settings '
                             '(the cache directories no cell of this run uses)')
    matrix.set_defaults(handler=_matrix)


def _matrix(args: argparse.Namespace) -> int:
    """`mi experiment matrix`: parse, then mi_lab.matrix.matrix_command."""
    from mi_lab.matrix import matrix_command

    return matrix_command(
        fields=args.fields, seed_base=args.seed_base, libraries=args.libraries.split(','),
        airs=args.airs.split(','), planners=args.planners.split(','),
        replan_from=args.replan_from, sweep_fields=args.sweep_fields,
        sweep_library=args.sweep_library, workers=args.workers, out=args.out,
        notes=args.note, wind_known=not args.wind_unknown, controller=args.controller,
        prune=args.prune_cache)


def _field_settings(args: argparse.Namespace):
    from mi_lab.experiments import FieldFlightSettings
    from mi_planner.profile import REPORTED

    changes = {name: value for name, value in (('t_h', args.t_h),
                                               ('max_connections', args.max_connections),
                                               ('bumper', args.bumper),
                                               ('replan_from', args.replan_from))
               if value is not None}
    profile = dataclasses.replace(REPORTED, replanner=dataclasses.replace(REPORTED.replanner,
                                                                          **changes))
    return FieldFlightSettings(profile=profile, fdm=not args.kinematic, backend=args.backend)


def _fields(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_common.errors import MiError
    from mi_lab.experiment_report import fields_experiment

    if args.fields < 1 or args.workers < 1 or args.plots < 0:
        raise MiError('--fields and --workers must be >= 1, --plots >= 0')
    seeds = range(args.seed_base, args.seed_base + args.fields)
    if overlaps_development(seeds):
        print(f'note: seeds {seeds[0]}-{seeds[-1]} overlap the development seeds '
              f'{DEVELOPMENT_SEEDS[0]}-{DEVELOPMENT_SEEDS[1]}', file=sys.stderr)
    with tqdm(total=2 * len(seeds), unit='flight', desc='fields', file=sys.stderr) as bar:
        text = fields_experiment(seeds, _field_settings(args), args.library, connections_of(args),
                                 args.out, args.workers, args.plots, _command_line(args),
                                 progress=bar.update)
    print(text)
    print(f'-> {args.out}/fields.csv, summary.md, {len(seeds[:args.plots])} PNGs')
    return 0


def _command_line(args: argparse.Namespace) -> str:
    words = ['mi experiment fields', f'--fields {args.fields}', f'--seed-base {args.seed_base}',
             f'--workers {args.workers}', f'--plots {args.plots}', f'--out {args.out}']
    for option, value in (('--t-h', args.t_h), ('--max-connections', args.max_connections),
                          ('--bumper', args.bumper), ('--replan-from', args.replan_from)):
        if value is not None:
            words.append(f'{option} {value}')
    if args.kinematic:
        words.append('--kinematic')
    if args.backend != 'mi_fdm':
        words.append(f'--backend {args.backend}')
    return ' '.join(words)


def _fighter(args: argparse.Namespace) -> int:
    from mi_lab.experiment_report import fighter_experiment

    print(fighter_experiment(args.library, connections_of(args), args.out))
    return 0
