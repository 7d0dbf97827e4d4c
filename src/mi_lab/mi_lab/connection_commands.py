"""`mi connections ...`: build the eq. 1 connection library of a primitive library, inspect one."""

import argparse
import math
import time
from pathlib import Path

import numpy as np

from mi_common.fileio import FileExistsRefusedError
from mi_planner.connections import (
    MAX_CONNECTIONS,
    ROW_BYTES,
    ConnectionSettings,
    load_connections,
    save_connections,
)
from mi_planner.library import STATE_NAMES, load_library
from mi_planner.weights import ConnectionWeights, WeightsError

DEFAULTS = ConnectionSettings()
# Angles are shown in degrees, and their weights per degree.
_ANGLES = {'alpha', 'beta', 'phi', 'theta', 'psi', 'p', 'q', 'r'}


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('connections',
                                  help='eq. 1 maneuver connections of a primitive library')
    commands = group.add_subparsers(dest='command', required=True)

    build = commands.add_parser('build', help='naive search of every connection (eq. 1)')
    build.add_argument('library', type=Path, help='primitive library file (mi library build)')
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
                            '40 B each stored, up to ~180 B each while searching)')
    build.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    build.set_defaults(handler=_build)

    count = commands.add_parser('count', help='connections per threshold, without a search')
    count.add_argument('library', type=Path, help='primitive library file')
    count.add_argument('--thresholds', type=float, nargs='+',
                       default=[0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5], help='[s]')
    count.add_argument('--stride', type=int, default=DEFAULTS.stride)
    count.add_argument('--literal', action='store_true')
    count.add_argument('--weights-from', type=Path, default=None, metavar='FILE',
                       help='weights of an existing connection file (default: measure them)')
    count.set_defaults(handler=_count)

    info = commands.add_parser('info', help='counts, settings, weights of a connection file')
    info.add_argument('file', type=Path)
    info.add_argument('--library', type=Path, default=None,
                      help='also check that the file belongs to this primitive library')
    info.set_defaults(handler=_info)


def _weights(path: Path | None) -> ConnectionWeights:
    """Weights measured now, or those stored in the connection file `path`."""
    from mi_lab.weights import measure_weights

    if path is None:
        return measure_weights()
    weights = load_connections(path).weights
    if weights is None:
        raise WeightsError(f'{path} holds no weights')
    return weights


def _build(args: argparse.Namespace) -> int:
    from mi_lab.connection_search import find_connections

    settings = ConnectionSettings(threshold=args.threshold, stride=args.stride,
                                  literal=args.literal)
    if args.out.exists() and not args.overwrite:
        raise FileExistsRefusedError(f'{args.out} exists; pass --overwrite to replace it')
    library = load_library(args.library)
    weights = _weights(args.weights_from)
    start = time.perf_counter()
    connections = find_connections(library, weights, settings,
                                   max_connections=args.max_connections)
    elapsed = time.perf_counter() - start
    save_connections(args.out, connections, overwrite=args.overwrite)
    print(f'{len(connections)} connections among {len(library.maneuvers)} maneuvers '
          f'(t_ab < {settings.threshold:g} s, stride {settings.stride}, '
          f'{"literal psi" if settings.literal else "psi as symmetry"}) in {elapsed:.2f} s, '
          f'{connections.nbytes / 1e6:.1f} MB -> {args.out}')
    return 0


def _count(args: argparse.Namespace) -> int:
    from mi_lab.connection_search import connection_counts, sample_points

    ConnectionSettings(stride=args.stride)  # validates the stride
    library = load_library(args.library)
    weights = _weights(args.weights_from)
    points = sample_points(library, args.stride)
    counts = connection_counts(points, weights, np.array(args.thresholds), args.literal)
    print(f'{len(points)} candidate samples (stride {args.stride}) of {len(library.maneuvers)} '
          f'maneuvers; psi {"literal (eq. 1)" if args.literal else "as splice symmetry"}')
    print(f'  {"t_ab <":>8} {"connections":>12} {"stored":>10}')
    for threshold, n in zip(args.thresholds, counts, strict=True):
        print(f'  {threshold:6.3f} s {n:12d} {n * ROW_BYTES / 1e6:7.1f} MB')
    return 0


def _info(args: argparse.Namespace) -> int:
    library_id = None if args.library is None else load_library(args.library).library_id
    c = load_connections(args.file, library_id=library_id)
    s = c.settings
    print(f'{args.file}: {len(c)} connections ({c.nbytes / 1e6:.1f} MB in memory)')
    print(f'  primitive library {c.library_id}'
          + ('' if library_id is None else ' (matches --library)'))
    pruned = '' if c.full_count is None else f', pruned from {c.full_count}'
    print(f'  t_ab < {s.threshold:g} s, stride {s.stride}, '
          f'psi {"literal (eq. 1)" if s.literal else "as splice symmetry"}{pruned}')
    if len(c):
        per = np.bincount(c.from_maneuver)
        per = per[per > 0]
        print(f'  from {len(per)} maneuvers: per maneuver min {per.min()}, '
              f'median {int(np.median(per))}, max {per.max()}')
        q = np.percentile(c.t_ab, [0, 50, 100])
        print(f'  t_ab [s]: min {q[0]:.3f}, median {q[1]:.3f}, max {q[2]:.3f}; '
              f'utility total {float(c.utility.sum()):g}')
    if c.weights is not None:
        _print_weights(c.weights)
    return 0


def _print_weights(weights: ConnectionWeights) -> None:
    print(f'  weights from {weights.source}: {weights.criterion}')
    print(f'  {"state":>6} {"x0":>13} {"t_x0 [s]":>9} {"w":>16}')
    for name, x0, t, w in zip(STATE_NAMES, weights.x0, weights.settling_time, weights.w,
                              strict=True):
        if name in _ANGLES:
            unit = 'deg/s' if name in ('p', 'q', 'r') else 'deg'
            per_unit = '(deg/s)' if name in ('p', 'q', 'r') else 'deg'
            shown, per = math.degrees(x0), f'{w * math.pi / 180:.4f} s/{per_unit}'
        else:
            unit, shown, per = 'm/s', x0, f'{w:.4f} s/(m/s)'
        print(f'  {name:>6} {shown:7.2f} {unit:<5} {t:9.2f} {per:>16}')
