"""`mi connections ...`: build the eq. 1 connection library of a primitive library, inspect one
(`mi_lab.connection_report`: the build, the counts, the description)."""

import argparse
from pathlib import Path

from mi_common.fileio import FileExistsRefusedError
from mi_planner.connections import MAX_CONNECTIONS, ConnectionSettings, load_connections
from mi_planner.library import load_library, resolve_library

DEFAULTS = ConnectionSettings()


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('connections',
                                  help='eq. 1 maneuver connections of a primitive library')
    commands = group.add_subparsers(dest='command', required=True)

    build = commands.add_parser('build', help='naive search of every connection (eq. 1)')
    build.add_argument('library', type=resolve_library,
                       help='primitive library: gentle, agile or a file (mi library build)')
    build.add_argument('--out', type=Path, required=True, help='connection file to write')
    build.add_argument('--threshold', type=float, default=DEFAULTS.threshold,
                       help=f'[s] connect when t_ab < threshold (default {DEFAULTS.threshold})')
    build.add_argument('--stride', type=int, default=DEFAULTS.stride,
                       help='candidate samples: every K-th of each maneuver (default 1: all)')
    build.add_argument('--literal', action='store_true',
                       help='psi enters t_ab as in eq. 1 (default: psi is a splice symmetry)')
    build.add_argument('--weights-from', type=Path, default=None, metavar='FILE',
                       help='reuse the measured weights of an existing connection file '
                            '(default: measure them by closed-loop settling, ~10 s)')
    build.add_argument('--max-connections', type=int, default=MAX_CONNECTIONS,
                       help='refuse a search that may find more (default %(default)s, '
                            '40 B each stored, plus under 1 GB while searching)')
    build.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    build.set_defaults(handler=_build)

    count = commands.add_parser('count', help='connections per threshold, without a search')
    count.add_argument('library', type=resolve_library,
                       help='primitive library: gentle, agile or a file')
    count.add_argument('--thresholds', type=float, nargs='+',
                       default=[0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5], help='[s]')
    count.add_argument('--stride', type=int, default=DEFAULTS.stride)
    count.add_argument('--literal', action='store_true')
    count.add_argument('--weights-from', type=Path, default=None, metavar='FILE',
                       help='weights of an existing connection file (default: measure them)')
    count.set_defaults(handler=_count)

    info = commands.add_parser('info', help='counts, settings, weights of a connection file')
    info.add_argument('file', type=Path)
    info.add_argument('--library', type=resolve_library, default=None,
                      help='also check that the file belongs to this primitive library')
    info.set_defaults(handler=_info)


def _build(args: argparse.Namespace) -> int:
    from mi_lab.connection_report import build_file

    settings = ConnectionSettings(threshold=args.threshold, stride=args.stride,
                                  literal=args.literal)
    if args.out.exists() and not args.overwrite:
        raise FileExistsRefusedError(f'{args.out} exists; pass --overwrite to replace it')
    print(build_file(args.library, args.out, settings, args.weights_from, args.max_connections,
                     args.overwrite))
    return 0


def _count(args: argparse.Namespace) -> int:
    from mi_lab.connection_report import count_lines

    print('\n'.join(count_lines(args.library, args.thresholds, args.stride, args.literal,
                                args.weights_from)))
    return 0


def _info(args: argparse.Namespace) -> int:
    from mi_lab.connection_report import describe_connections

    library_id = None if args.library is None else load_library(args.library).library_id
    connections = load_connections(args.file, library_id=library_id)
    print('\n'.join(describe_connections(connections, args.file, library_id is not None)))
    return 0
