"""`mi library ...`: build, inspect and plot the primitive libraries (`mi_lab.library_report`:
the build's files and summary, the description, the plot; `mi_lab.library_figures`: the
aggressiveness figures of `info`). A library is named (`gentle`, `agile`) or given by path
(`mi_planner.library.resolve_library`)."""

import argparse
import json
from pathlib import Path

from mi_common.fileio import FileExistsRefusedError
from mi_fdm.params import DRIFT, params_hash
from mi_planner.errors import LibraryError
from mi_planner.library import (
    AGILE_LIBRARY,
    DEFAULT_LIBRARY,
    LIBRARY_NAMES,
    Library,
    load_library,
    resolve_library,
)

AGILE_CACHE = Path('build/agile_cache')  # per-maneuver results of the agile build (resumable)


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('library', help='build, inspect and plot the primitive library')
    commands = group.add_subparsers(dest='command', required=True)

    build = commands.add_parser('build', help='fly every trim and maneuver on the FDM')
    build.add_argument('--kind', choices=('gentle', 'agile'), default='gentle',
                       help='gentle: smoothstep blends flown by the tracker (library.npz); '
                            'agile: minimum-time optimal control, then flown (library_agile.npz)')
    build.add_argument('--out', type=Path, default=None,
                       help=f'library file to write (default {DEFAULT_LIBRARY} or '
                            f'{AGILE_LIBRARY})')
    build.add_argument('--report', type=Path, default=None,
                       help='CSV of every maneuver design: kept, reason, re-fly errors '
                            '(default: beside --out, .csv; agile: <out>_build.csv)')
    build.add_argument('--workers', type=int, default=2,
                       help='agile: processes optimising maneuvers in parallel (default 2; 0: '
                            'assemble the library from the cache only, list what is missing)')
    build.add_argument('--cache', type=Path, default=AGILE_CACHE,
                       help=f'agile: per-maneuver results, reused by a rerun (default '
                            f'{AGILE_CACHE})')
    build.add_argument('--overwrite', action='store_true', help='replace existing files')
    build.set_defaults(handler=_build)

    names = ', '.join(LIBRARY_NAMES)
    info = commands.add_parser('info', help='counts, durations, envelope and aggressiveness')
    info.add_argument('library', nargs='*', default=None,
                      help=f'library names ({names}) or files; default: both named ones side '
                           'by side')
    info.add_argument('--json', action='store_true',
                      help='one JSON object of the figures of one library')
    info.set_defaults(handler=_info)

    plot = commands.add_parser('plot', help='PNG of all maneuver paths and the BFMs in 3D, '
                                            'and of load factor and bank over time')
    plot.add_argument('library', nargs='*', default=None,
                      help=f'library names ({names}) or files (default: both named ones)')
    plot.add_argument('--out', type=Path, required=True,
                      help='PNG file to write; with several libraries one per library, '
                           '<out>_<name>.png, and <out>_<name>_load_bank.png')
    plot.add_argument('--overwrite', action='store_true')
    plot.set_defaults(handler=_plot)


def _build(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.library_figures import build_report_path
    from mi_lab.library_report import build_files

    agile = args.kind == 'agile'
    out = args.out or (AGILE_LIBRARY if agile else DEFAULT_LIBRARY)
    report_path = args.report or (build_report_path(out) if agile else out.with_suffix('.csv'))
    if args.workers < 0:
        raise LibraryError(f'--workers must be 0 or more, got {args.workers}')
    for path in (out, report_path):
        if path.exists() and not args.overwrite:
            raise FileExistsRefusedError(f'{path} exists; pass --overwrite to replace it')
    bar = tqdm(total=1, unit='maneuver', desc='flying')

    def progress(done: int, total: int, name: str) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()

    try:
        if agile:
            from mi_lab.library_figures import build_agile_files
            bar.set_description('optimising and flying')
            lines = build_agile_files(out, report_path, args.cache, args.workers,
                                      args.overwrite, progress)
        else:
            lines = build_files(out, report_path, args.overwrite, progress)
    finally:
        bar.close()
    print('\n'.join(lines))
    return 0


def _load(path: Path) -> Library:
    return load_library(path, fdm_hash=params_hash(DRIFT))


def _named(libraries: list[str] | None) -> dict[str, Path]:
    """Library names or paths -> files; default: the named libraries whose files exist."""
    if not libraries:
        return {name: path for name, path in LIBRARY_NAMES.items()
                if name == 'gentle' or path.is_file()}
    return {str(name): resolve_library(name) for name in libraries}


def _info(args: argparse.Namespace) -> int:
    from mi_lab.library_figures import figures_table, library_figures
    from mi_lab.library_report import describe_library

    files = _named(args.library)
    if args.json:
        if len(files) != 1:
            raise LibraryError('--json describes one library: name one (gentle, agile) or a file')
        (path,) = files.values()
        print(json.dumps(library_figures(_load(path), path)))
        return 0
    libraries = {name: _load(path) for name, path in files.items()}
    if len(libraries) == 1:
        (name, lib), = libraries.items()
        print('\n'.join(describe_library(lib, files[name])))
    figures = {(name if name in LIBRARY_NAMES else Path(name).stem):
               library_figures(lib, files[name]) for name, lib in libraries.items()}
    print('\n'.join(figures_table(figures)))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from mi_lab.library_figures import plot_load_and_bank
    from mi_lab.library_report import plot_library

    files = _named(args.library)
    for name, path in files.items():
        lib = _load(path)
        out = args.out if len(files) == 1 else \
            args.out.with_name(f'{args.out.stem}_{Path(name).stem}.png')
        plot_library(lib, out, args.overwrite)
        print(f'wrote {out}')
        timeline = out.with_name(f'{out.stem}_load_bank.png')
        plot_load_and_bank(lib, timeline, args.overwrite)
        print(f'wrote {timeline}')
    return 0
