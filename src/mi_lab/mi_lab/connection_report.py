"""What `mi connections ...` builds and prints: the eq. 1 connection file of a primitive library
(`build_file`), the count per threshold (`count_lines`) and a file's description
(`describe_connections`, with its weights table `weights_lines`).

Times [s]; angles and their weights are shown per degree, speeds per m/s.
"""

import math
import time
from pathlib import Path

import numpy as np

from mi_planner.connections import (
    MAX_CONNECTIONS,
    ROW_BYTES,
    ConnectionLibrary,
    ConnectionSettings,
    load_connections,
    save_connections,
)
from mi_planner.library import STATE_NAMES, load_library
from mi_planner.weights import ConnectionWeights, WeightsError

# Angles are shown in degrees, and their weights per degree.
_ANGLES = {'alpha', 'beta', 'phi', 'theta', 'psi', 'p', 'q', 'r'}


def weights_from(path: Path | None) -> ConnectionWeights:
    """Weights measured now (closed-loop settling, ~10 s), or those stored in the connection
    file `path`."""
    from mi_lab.weights import measure_weights

    if path is None:
        return measure_weights()
    weights = load_connections(path).weights
    if weights is None:
        raise WeightsError(f'{path} holds no weights')
    return weights


def build_file(library_path: Path, out: Path, settings: ConnectionSettings,
               weights_path: Path | None = None, max_connections: int = MAX_CONNECTIONS,
               overwrite: bool = False) -> str:
    """`mi connections build`: search every connection of the library (`find_connections`)
    with the weights of `weights_from(weights_path)`, save them to `out`; the summary line."""
    from mi_lab.connection_search import find_connections

    library = load_library(library_path)
    weights = weights_from(weights_path)
    start = time.perf_counter()
    connections = find_connections(library, weights, settings, max_connections=max_connections)
    elapsed = time.perf_counter() - start
    save_connections(out, connections, overwrite=overwrite)
    return (f'{len(connections)} connections among {len(library.maneuvers)} maneuvers '
            f'(t_ab < {settings.threshold:g} s, stride {settings.stride}, '
            f'{"literal psi" if settings.literal else "psi as symmetry"}) in {elapsed:.2f} s, '
            f'{connections.nbytes / 1e6:.1f} MB -> {out}')


def count_lines(library_path: Path, thresholds: list[float], stride: int, literal: bool,
                weights_path: Path | None = None) -> list[str]:
    """`mi connections count`: connections and stored size per threshold, without a search."""
    from mi_lab.connection_search import connection_counts, sample_points

    ConnectionSettings(stride=stride)  # validates the stride
    library = load_library(library_path)
    weights = weights_from(weights_path)
    points = sample_points(library, stride)
    counts = connection_counts(points, weights, np.array(thresholds), literal)
    lines = [f'{len(points)} candidate samples (stride {stride}) of {len(library.maneuvers)} '
             f'maneuvers; psi {"literal (eq. 1)" if literal else "as splice symmetry"}',
             f'  {"t_ab <":>8} {"connections":>12} {"stored":>10}']
    for threshold, n in zip(thresholds, counts, strict=True):
        lines.append(f'  {threshold:6.3f} s {n:12d} {n * ROW_BYTES / 1e6:7.1f} MB')
    return lines


def describe_connections(c: ConnectionLibrary, path: Path, matched: bool = False) -> list[str]:
    """`mi connections info`: counts, settings, spread per maneuver, t_ab, weights; `matched`
    says the file was checked against a primitive library."""
    s = c.settings
    lines = [f'{path}: {len(c)} connections ({c.nbytes / 1e6:.1f} MB in memory)',
             f'  primitive library {c.library_id}' + (' (matches --library)' if matched else '')]
    pruned = '' if c.full_count is None else f', pruned from {c.full_count}'
    lines.append(f'  t_ab < {s.threshold:g} s, stride {s.stride}, '
                 f'psi {"literal (eq. 1)" if s.literal else "as splice symmetry"}{pruned}')
    if len(c):
        per = np.bincount(c.from_maneuver)
        per = per[per > 0]
        lines.append(f'  from {len(per)} maneuvers: per maneuver min {per.min()}, '
                     f'median {int(np.median(per))}, max {per.max()}')
        q = np.percentile(c.t_ab, [0, 50, 100])
        lines.append(f'  t_ab [s]: min {q[0]:.3f}, median {q[1]:.3f}, max {q[2]:.3f}; '
                     f'utility total {float(c.utility.sum()):g}')
    if c.weights is not None:
        lines += weights_lines(c.weights)
    return lines


def weights_lines(weights: ConnectionWeights) -> list[str]:
    """The eq. 1 weights as a table: per state x0, settling time t_x0 [s] and w."""
    lines = [f'  weights from {weights.source}: {weights.criterion}',
             f'  {"state":>6} {"x0":>13} {"t_x0 [s]":>9} {"w":>16}']
    for name, x0, t, w in zip(STATE_NAMES, weights.x0, weights.settling_time, weights.w,
                              strict=True):
        if name in _ANGLES:
            unit = 'deg/s' if name in ('p', 'q', 'r') else 'deg'
            per_unit = '(deg/s)' if name in ('p', 'q', 'r') else 'deg'
            shown, per = math.degrees(x0), f'{w * math.pi / 180:.4f} s/{per_unit}'
        else:
            unit, shown, per = 'm/s', x0, f'{w:.4f} s/(m/s)'
        lines.append(f'  {name:>6} {shown:7.2f} {unit:<5} {t:9.2f} {per:>16}')
    return lines
