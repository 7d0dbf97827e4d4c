"""`mi plan ...`: fly the kinematic closed loop (Algorithm 1 + Hybrid A*) on one obstacle field.

Needs the real primitive library (`mi library build`) and, with interruption, its connection
library (`mi connections build`); there is no fallback to a test library. matplotlib is imported
inside the handler only.
"""

import argparse
from pathlib import Path

import numpy as np

from mi_lab.arguments import add_library_arguments, connections_of
from mi_planner.errors import LibraryError


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('plan', help='fly the re-planning loop on an obstacle field')
    commands = group.add_subparsers(dest='command', required=True)
    fly = commands.add_parser('fly', help='kinematic closed loop on one field, plotted to PNG')
    source = fly.add_mutually_exclusive_group(required=True)
    source.add_argument('--field-seed', type=int, help='paper-like random field of this seed')
    source.add_argument('--field', type=Path, help='field YAML file (mi field ...)')
    fly.add_argument('--no-interruption', action='store_true',
                     help='baseline Maneuver Automaton: re-plan only from trims')
    add_library_arguments(fly)
    fly.add_argument('--out', type=Path, required=True, help='PNG to write')
    fly.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    fly.set_defaults(handler=_fly)


def _fly(args: argparse.Namespace) -> int:
    from mi_lab.harness import fly
    from mi_planner.connections import load_connections
    from mi_planner.interruption import ReplannerSettings
    from mi_planner.library import load_library
    from mi_sensor.field import field_from_seed, load_field

    if not args.library.is_file():
        raise LibraryError(f'{args.library}: no primitive library; build one with '
                           '`mi library build` or pass --library FILE')
    interruption = not args.no_interruption
    connections_file = connections_of(args)
    if interruption and not connections_file.is_file():
        raise LibraryError(f'{connections_file}: no connection library; build it with '
                           '`mi connections build` (or `make setup`), or pass --no-interruption')
    library = load_library(args.library)
    connections = (load_connections(connections_file, library.library_id)
                   if interruption else None)
    field = field_from_seed(args.field_seed) if args.field is None else load_field(args.field)
    outcome = fly(field, library, connections, ReplannerSettings(interruption=interruption))
    _plot(field, outcome, interruption, args.out, args.overwrite, library)
    times = outcome.planning_times * 1e3
    print(f'{"crossed" if outcome.success else outcome.reason}: {outcome.distance:.0f} m of '
          f'{field.length:.0f} m in {outcome.flight_time:.1f} s; {outcome.interruptions} '
          f'interruptions, {outcome.replans} re-plans, {outcome.failures} failed decisions; '
          f'planning median {np.median(times):.1f} ms, max {times.max():.1f} ms '
          f'-> {args.out}')
    return 0


def _plot(field, outcome, interruption: bool, out: Path, overwrite: bool, library) -> None:
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png
    from mi_lab.experiments import plan_paths, switch_points
    from mi_sensor.plotting import draw_flight

    figure, axes = plt.subplots(figsize=(6, 9))
    draw_flight(axes, field, plan_paths(outcome, library), outcome.path,
                switch_points(outcome, library))
    name = f'seed {field.seed}' if field.seed is not None else 'field'
    axes.set_title(f'{name}, interruption {"on" if interruption else "off"}: '
                   f'{"crossed" if outcome.success else outcome.reason} at '
                   f'{outcome.distance:.0f} m, {outcome.interruptions} interruptions',
                   fontsize='small')
    axes.legend(loc='lower right', fontsize='small')
    write_png(figure, out, overwrite)
