"""`mi library ...`: build, inspect and plot the primitive library (`mi_lab.library_report`:
the build's files and summary, the description, the plot)."""

import argparse
from pathlib import Path

from mi_common.fileio import FileExistsRefusedError
from mi_fdm.params import DRIFT, params_hash
from mi_planner.library import DEFAULT_LIBRARY, Library, load_library


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('library', help='build, inspect and plot the primitive library')
    commands = group.add_subparsers(dest='command', required=True)

    build = commands.add_parser('build', help='fly every trim and maneuver on the FDM')
    build.add_argument('--out', type=Path, default=DEFAULT_LIBRARY,
                       help=f'library file to write (default {DEFAULT_LIBRARY})')
    build.add_argument('--report', type=Path, default=None,
                       help='CSV of every maneuver design: kept, reason, re-fly errors '
                            '(default: beside --out, .csv)')
    build.add_argument('--overwrite', action='store_true', help='replace existing files')
    build.set_defaults(handler=_build)

    info = commands.add_parser('info', help='counts, durations and envelope of a library')
    info.add_argument('library', type=Path, nargs='?', default=DEFAULT_LIBRARY)
    info.set_defaults(handler=_info)

    plot = commands.add_parser('plot', help='PNG of all maneuver paths and the BFMs in 3D')
    plot.add_argument('library', type=Path, nargs='?', default=DEFAULT_LIBRARY)
    plot.add_argument('--out', type=Path, required=True, help='PNG file to write')
    plot.add_argument('--overwrite', action='store_true')
    plot.set_defaults(handler=_plot)


def _build(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.library_report import build_files

    report_path = args.report or args.out.with_suffix('.csv')
    for path in (args.out, report_path):
        if path.exists() and not args.overwrite:
            raise FileExistsRefusedError(f'{path} exists; pass --overwrite to replace it')
    bar = tqdm(total=1, unit='maneuver', desc='flying')

    def progress(done: int, total: int, name: str) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()

    try:
        lines = build_files(args.out, report_path, args.overwrite, progress)
    finally:
        bar.close()
    print('\n'.join(lines))
    return 0


def _load(path: Path) -> Library:
    return load_library(path, fdm_hash=params_hash(DRIFT))


def _info(args: argparse.Namespace) -> int:
    from mi_lab.library_report import describe_library

    print('\n'.join(describe_library(_load(args.library), args.library)))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from mi_lab.library_report import plot_library

    plot_library(_load(args.library), args.out, args.overwrite)
    print(f'wrote {args.out}')
    return 0
