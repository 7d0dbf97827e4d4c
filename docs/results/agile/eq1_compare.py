"""Eq. 1 on the agile library beside the gentle one (issue 13 point 6): connection counts at
stride 1 and 10, the share of connected sample pairs, and the t_ab distribution (PNG).

    python docs/results/agile/eq1_compare.py docs/results/agile

Both libraries with the same weights (they come from the aircraft, not the library): those stored
in the gentle connection library (`make setup`). Threshold t_ab < 2.5 s (the paper's), psi as the
splice symmetry (the planner's setting). The share is connections / (samples^2), as
bench/connections.py counts it (64 % for the gentle library at stride 4). The t_ab distribution
is that of the stride-10 connections (indexed_pairs, the same search as `mi connections build`).
Prints markdown and writes t_ab.png into the given directory.
"""

import sys
import time
from pathlib import Path

import numpy as np

from mi_lab.connection_search import connection_counts, indexed_pairs, sample_points
from mi_planner.connections import ConnectionSettings, load_connections
from mi_planner.library import DEFAULT_CONNECTIONS, LIBRARY_NAMES, load_library

THRESHOLD = 2.5  # [s]


def main(out: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from mi_common.fileio import write_png

    weights = load_connections(DEFAULT_CONNECTIONS).weights
    print('| library | stride | samples | connections (t_ab < 2.5 s) | share of pairs | '
          'count time |')
    print('| --- | --- | --- | --- | --- | --- |')
    distributions = {}
    for name, path in LIBRARY_NAMES.items():
        library = load_library(path)
        for stride in (1, 10):
            points = sample_points(library, stride)
            started = time.perf_counter()
            (count,) = connection_counts(points, weights, np.array([THRESHOLD]))
            elapsed = time.perf_counter() - started
            print(f'| {name} | {stride} | {len(points)} | {count:,} | '
                  f'{100 * count / len(points) ** 2:.1f} % | {elapsed:.1f} s |')
        points = sample_points(library, 10)
        pairs = indexed_pairs(points, weights, ConnectionSettings(threshold=THRESHOLD,
                                                                   stride=10))
        distributions[name] = pairs.t_ab
    print()
    print('| library | t_ab median [s] | 10 % | 90 % | below 0.1 s |')
    print('| --- | --- | --- | --- | --- |')
    for name, t_ab in distributions.items():
        q = np.percentile(t_ab, [50, 10, 90])
        print(f'| {name} | {q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | '
              f'{100 * np.mean(t_ab < 0.1):.1f} % |')
    fig, axes = plt.subplots(figsize=(9, 5))
    bins = np.linspace(0.0, THRESHOLD, 51)
    for name, t_ab in distributions.items():
        axes.hist(t_ab, bins=bins, density=True, histtype='step', lw=1.6,
                  label=f'{name}: {len(t_ab):,} connections (stride 10)')
    axes.set_xlabel('t_ab [s] (eq. 1, same weights)')
    axes.set_ylabel('density')
    axes.set_title('eq. 1 connection distance of the gentle and agile libraries')
    axes.legend()
    write_png(fig, out / 't_ab.png', overwrite=True, dpi=110)
    print(f'\nwrote {out / "t_ab.png"}')


if __name__ == '__main__':
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent)
