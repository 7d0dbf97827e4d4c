"""Re-planning latency of Algorithm 1 + Hybrid A* on the paper's field distribution.

    .venv/bin/python bench/replan.py [--decisions 400] [--library FILE] [--connections FILE]
        [--synthetic]

Flies kinematic closed loops (mi_lab.harness, perfect tracking) on random paper-like fields
(mi_sensor.field: 3 circles r 30-100 m, 4 walls 60-200 m, 750 m x 400 m, seeds 0, 1, ...) until
`--decisions` re-planning decisions were made, once with maneuver interruption on and once off.
A re-planning decision is a step that ran Hybrid A* at least once: the initial plan, a re-plan
from a trim (horizon extension or a cut plan), an interruption (every connection tried), or a
failure; its latency is the wall time of all the step's searches (Decision.planning_time).
Other steps only check the plan against the obstacles; their mean cost is printed as the
per-step overhead.

Primitives: by default the planner node's, the committed library and the full connection library
`make setup` builds (mi_lab.library_commands.DEFAULT_LIBRARY, DEFAULT_CONNECTIONS); with
--synthetic the small kinematic test library (tests/support/synthetic_library.py) and its
brute-force connections.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from mi_lab.harness import fly
from mi_planner.connections import load_connections
from mi_planner.interruption import ReplannerSettings
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library
from mi_sensor.field import field_from_seed

TARGET_MEDIAN_MS = 20.0
TARGET_P99_MS = 100.0


def load(args):
    if not args.synthetic:
        library = load_library(args.library)
        return library, load_connections(args.connections, library.library_id), \
            f'library {args.library}, connections {args.connections}'
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
    from support.synthetic_library import brute_force_connections, synthetic_library
    library = synthetic_library()
    return library, brute_force_connections(library), \
        'SYNTHETIC kinematic test library (tests/support), brute-force connections'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--decisions', type=int, default=400)
    parser.add_argument('--library', type=Path, default=DEFAULT_LIBRARY)
    parser.add_argument('--connections', type=Path, default=DEFAULT_CONNECTIONS)
    parser.add_argument('--synthetic', action='store_true',
                        help='the synthetic kinematic test library instead of --library')
    parser.add_argument('--max-fields', type=int, default=500)
    args = parser.parse_args()
    library, connections, source = load(args)
    print(f'primitives: {source}: {len(library.trims)} trims, {len(library.maneuvers)} '
          f'maneuvers, {len(connections)} connections, sample period {library.sample_period} s')
    for interruption in (True, False):
        latencies, successes, distances, interruptions = [], [], [], 0
        steps, wall = 0, 0.0
        seed = 0
        while len(latencies) < args.decisions and seed < args.max_fields:
            t0 = time.perf_counter()
            outcome = fly(field_from_seed(seed), library, connections if interruption else None,
                          ReplannerSettings(interruption=interruption))
            wall += time.perf_counter() - t0
            steps += int(round(outcome.flight_time / 0.1))
            latencies += list(outcome.planning_times)
            successes.append(outcome.success)
            distances.append(outcome.distance)
            interruptions += outcome.interruptions
            seed += 1
        ms = np.array(latencies) * 1e3
        kept_ms = (wall * 1e3 - ms.sum()) / max(steps, 1)
        print(f'\ninterruption {"ON " if interruption else "OFF"}: {len(ms)} decisions on '
              f'{seed} fields (seeds 0..{seed - 1})')
        print(f'  latency [ms]: median {np.median(ms):.2f} (target <= {TARGET_MEDIAN_MS:.0f}), '
              f'p90 {np.percentile(ms, 90):.2f}, p99 {np.percentile(ms, 99):.2f} (target <= '
              f'{TARGET_P99_MS:.0f}), max {ms.max():.2f}')
        print(f'  per-step overhead incl. sensor and loop: {kept_ms:.3f} ms')
        print(f'  flights: {np.mean(successes) * 100:.1f} % crossed, mean distance '
              f'{np.mean(distances):.0f} m, {interruptions} interruptions')
    print('\nanchors (../shared/ANCHORS.md): Nav2 smac Hybrid-A* (C++) 2-20 ms per plan on 147k '
          'cells; PythonRobotics Hybrid A* (pure Python) about 2.1 s per plan here.')


if __name__ == '__main__':
    main()
