"""The command-line arguments the lab's commands share: which primitive library and which of its
connection libraries they fly."""

import argparse
from pathlib import Path

from mi_planner.library import (
    CONNECTION_NAMES,
    DEFAULT_LIBRARY,
    LIBRARY_NAMES,
    resolve_connections,
    resolve_library,
)


def add_library_arguments(parser: argparse.ArgumentParser) -> None:
    """`--library NAME|FILE` and `--connections NAME|FILE` (default: the connection library
    `make setup` builds for a named library: gentle's for gentle, agile's for agile)."""
    parser.add_argument('--library', type=resolve_library, default=DEFAULT_LIBRARY,
                        help=f'primitive library: gentle, agile or a file (default gentle, '
                             f'{DEFAULT_LIBRARY})')
    parser.add_argument('--connections', type=resolve_connections, default=None,
                        help='its connection library: gentle, agile or a file (default the '
                             'one `make setup` builds for --library)')


def connections_of(args: argparse.Namespace) -> Path:
    """The connection library file the arguments name, or the one of their library."""
    if args.connections is not None:
        return args.connections
    for name, path in LIBRARY_NAMES.items():
        if Path(args.library) == path:
            return CONNECTION_NAMES[name]
    return CONNECTION_NAMES['gentle']  # a library of the user's: refused in one line if foreign
