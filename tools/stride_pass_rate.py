"""The rows of docs/results/pruning/stride.md (issue 15 point 5): the full eq. 1 connection
library built at each --stride and flown on the evaluation fields of the Fig. 6 experiment.

Per stride: `find_connections` (t_ab < 2.5 s, psi a symmetry, the weights stored in the
library's shipped connection file), then `mi_lab.montecarlo.fly_counted` with the `montecarlo`
profile (perfect tracking, counting clock) on `field_from_seed(s)`, s = first_seed ..
first_seed + fields - 1. Prints one markdown row per stride: connections, passed, pass rate
[%], Wilson 95 % interval [%], passed of the first 100 fields, interruptions, build CPU s,
flights CPU s, and the process' peak RSS [GB] after the build and after the flights (the peak
so far: run one stride per process to see each stride's own).

    .venv/bin/python tools/stride_pass_rate.py --stride 2 3 5 10 20 [--library gentle]
        [--fields 200] [--first-seed 200000] [--max-connections N]
"""

import argparse
import resource
import time

from tqdm import tqdm

from mi_lab.arguments import add_library_arguments, connections_of
from mi_lab.connection_search import find_connections
from mi_lab.matrix import wilson
from mi_lab.montecarlo import fly_counted
from mi_lab.pruning_experiment import PruningExperimentSettings
from mi_planner.connections import ConnectionSettings, load_connections
from mi_planner.hybrid_astar import HybridAStar
from mi_planner.library import Library, load_library
from mi_planner.weights import ConnectionWeights
from mi_sensor.field import field_from_seed

EXPERIMENT = PruningExperimentSettings()
PROFILE = EXPERIMENT.profile   # montecarlo
FIRST_FIELDS = 100


def peak_rss_gb() -> float:
    """Peak resident memory of this process so far [GB]."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def stride_row(library: Library, weights: ConnectionWeights, stride: int, seeds: list[int],
               planner: HybridAStar, max_connections: int) -> str:
    """Build the full library at `stride`, fly it on the fields of `seeds`: the table row."""
    start = time.process_time()
    connections = find_connections(library, weights, ConnectionSettings(stride=stride),
                                   max_connections=max_connections)
    build_cpu, build_rss = time.process_time() - start, peak_rss_gb()
    start = time.process_time()
    passed, interruptions = [], 0
    for seed in tqdm(seeds, desc=f'stride {stride}', unit='field'):
        outcome = fly_counted(field_from_seed(seed, PROFILE.field), library, connections,
                              PROFILE, planner)
        passed.append(outcome.success)
        interruptions += outcome.interruptions
    flights_cpu = time.process_time() - start
    low, high = wilson(sum(passed), len(passed))
    return (f'| {stride} | {len(connections):,} | {sum(passed)}/{len(passed)} | '
            f'{100 * sum(passed) / len(passed):.1f} | {100 * low:.1f}-{100 * high:.1f} | '
            f'{sum(passed[:FIRST_FIELDS])} | {interruptions} | {build_cpu:.0f} | '
            f'{flights_cpu:.0f} | {build_rss:.1f} | {peak_rss_gb():.1f} |')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--stride', type=int, nargs='+', required=True,
                        help='candidate samples: every K-th of each maneuver, one row per K')
    parser.add_argument('--fields', type=int, default=EXPERIMENT.fields,
                        help='evaluation fields (default %(default)s)')
    parser.add_argument('--first-seed', type=int, default=EXPERIMENT.first_seed,
                        help='field seeds first-seed.. (default %(default)s)')
    parser.add_argument('--max-connections', type=int, default=300_000_000,
                        help='refuse a stride that may find more (default %(default)s, '
                             '40 B each in memory)')
    add_library_arguments(parser)
    args = parser.parse_args()
    library = load_library(args.library)
    weights = load_connections(connections_of(args), library.library_id).weights
    planner = HybridAStar(library, PROFILE.search)
    seeds = list(range(args.first_seed, args.first_seed + args.fields))
    print('| stride | connections | passed | pass rate [%] | 95 % interval [%] | '
          f'first {FIRST_FIELDS} fields | interruptions | build CPU s | flights CPU s | '
          'peak RSS after build [GB] | peak RSS after flights [GB] |')
    print('| ---: ' * 11 + '|')
    for stride in args.stride:
        print(stride_row(library, weights, stride, seeds, planner, args.max_connections),
              flush=True)


if __name__ == '__main__':
    main()
