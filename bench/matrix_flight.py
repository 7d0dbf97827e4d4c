"""Robustness-matrix flights: CPU seconds per flight beside a baseline commit's code, and the
projected wall time of the whole matrix (issue 14 point 9: all 18 cells at 200 fields in at
most 60 min on 2 cores).

One flight per matrix cell (library x air x planner, FDM in the loop, `mi_lab.matrix`), cell k on
development field seed `--first-seed` + k, flown in one process by this checkout and in another
by the code of BASELINE (a git worktree, `bench/worktree.py`), both on this checkout's library
files. CPU seconds are counted per flight after a warm-up flight (libraries loaded, numba caches
read). Prints each flight's CPU seconds by both codes, whether every flight's result (outcome,
distance, mean and largest FDM-plan error) is identical between the two, the ratio, and the
matrix projection from this code's mean: cells x 200 fields x CPU s per flight / 2 workers.

    .venv/bin/python bench/matrix_flight.py [--first-seed 0] [--baseline-tree /tmp/mi-3c3e498]
"""

import argparse
import os
from pathlib import Path

from worktree import ROOT, baseline_tree, run_in_tree

from mi_lab.matrix import matrix_cells
from mi_planner.library import resolve_connections, resolve_library

BASELINE = '3c3e498'  # the last commit before the controller ran on Python floats and numba
FIELDS = 200
WORKERS = 2
TARGET_MINUTES = 60.0

# argv: the first seed, then per cell: library name, library file, connections file, air, planner
_RUN_CODE = """
import sys, time
from mi_lab.matrix import Cell, CellInputs, MatrixSettings, cell_libraries, fly_cell_field
first, rest = int(sys.argv[1]), sys.argv[2:]
cells = [rest[k:k + 5] for k in range(0, len(rest), 5)]
def fly(k):
    name, library, connections, air, planner = cells[k]
    return fly_cell_field(CellInputs(library, connections, None), Cell(name, air, planner),
                          first + k, MatrixSettings(fields=1, seed_base=first + k))
for cell in cells:  # libraries loaded, numba caches read: before the clock
    cell_libraries(CellInputs(cell[1], cell[2], None))
fly(0)
flights = []
for k in range(len(cells)):
    start = time.process_time()
    row = fly(k)
    flights.append({'cpu': time.process_time() - start, 'reason': row.reason,
                    'distance': row.distance, 'row': [row.success, row.reason, row.distance,
                                                      row.mean_error, row.max_error, row.failure]})
result = {'flights': flights}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--first-seed', type=int, default=0,
                        help='field seed of the first cell (development seeds: 0-99)')
    parser.add_argument('--baseline-tree', type=Path, default=Path(f'/tmp/mi-{BASELINE}'),
                        help=f'git worktree of {BASELINE} (added when missing)')
    args = parser.parse_args()
    cells = matrix_cells()
    if not (0 <= args.first_seed and args.first_seed + len(cells) <= 100):
        raise SystemExit('--first-seed: the flights must stay on development seeds 0-99')
    argv = [str(args.first_seed)]
    for cell in cells:
        argv += [cell.library, str(resolve_library(cell.library)),
                 str(resolve_connections(cell.library)), cell.air, cell.planner]
    print(f'workload: {len(cells)} flights, one per matrix cell, field seeds '
          f'{args.first_seed}-{args.first_seed + len(cells) - 1}')
    print(f'load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    tree = baseline_tree(args.baseline_tree, BASELINE)
    runs = {name: run_in_tree(where, _RUN_CODE, argv)
            for name, where in (('this code', ROOT), (BASELINE, tree))}
    print(f'{"cell":<28} {"seed":>5} {"this code":>10} {BASELINE:>10}  outcome')
    for k, cell in enumerate(cells):
        this, base = runs['this code']['flights'][k], runs[BASELINE]['flights'][k]
        print(f'{cell.key:<28} {args.first_seed + k:>5} {this["cpu"]:>8.2f} s '
              f'{base["cpu"]:>8.2f} s  {this["reason"]}, {this["distance"]:.1f} m')
    identical = all(a['row'] == b['row'] for a, b in zip(
        runs['this code']['flights'], runs[BASELINE]['flights'], strict=True))
    cpu = {name: sum(f['cpu'] for f in run['flights']) for name, run in runs.items()}
    print(f'flights identical (outcome, distance, mean and largest error): {identical}')
    print(f'CPU s per flight: this code {cpu["this code"] / len(cells):.2f}, {BASELINE} '
          f'{cpu[BASELINE] / len(cells):.2f}: {cpu[BASELINE] / cpu["this code"]:.2f}x')
    minutes = len(cells) * FIELDS * cpu['this code'] / len(cells) / WORKERS / 60
    verdict = 'met' if minutes <= TARGET_MINUTES else 'NOT met'
    print(f'projected matrix ({len(cells)} cells x {FIELDS} fields on {WORKERS} workers, from '
          f'the CPU seconds): {minutes:.0f} min (target <= {TARGET_MINUTES:.0f} min: {verdict})')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
