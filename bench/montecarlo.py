"""Monte Carlo throughput: re-planning decisions per second with 1 and 2 Dask workers.

The same fixed workload (default 2,000 decisions from seed 999, a development seed) runs on a
LocalCluster of 1, then 2 worker processes; workers load the libraries and compile the kernels
before the clock starts. Prints decisions/s, the speed-up, the projected time of the paper's
400,000 decisions beside the target, and whether both tallies are identical (they must be).

    .venv/bin/python bench/montecarlo.py [--decisions 2000] [--seed 999] [--chunk-decisions 250]
"""

import argparse
import logging
import time

import numpy as np
from distributed import Client, LocalCluster

from mi_planner.library_commands import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY
from mi_planner.montecarlo import (
    LibraryFiles,
    MonteCarloSettings,
    run_montecarlo,
    worker_planner,
)

PAPER_DECISIONS = 400_000
TARGET_MINUTES = 30.0


def warm(files: LibraryFiles, settings: MonteCarloSettings) -> None:
    worker_planner(files, settings.planner.search)


def measure(workers: int, files: LibraryFiles, settings: MonteCarloSettings, seed: int):
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=':0', silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.run(warm, files, settings)
        start = time.perf_counter()
        tally = run_montecarlo(client, files, settings, seed)
        return tally, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--decisions', type=int, default=2000)
    parser.add_argument('--seed', type=int, default=999)
    parser.add_argument('--chunk-decisions', type=int,
                        default=MonteCarloSettings().chunk_decisions)
    args = parser.parse_args()
    files = LibraryFiles(str(DEFAULT_LIBRARY), str(DEFAULT_CONNECTIONS))
    settings = MonteCarloSettings(decisions=args.decisions, chunk_decisions=args.chunk_decisions)
    print(f'workload: {args.decisions} re-planning decisions from seed {args.seed}, '
          f'{settings.chunks} chunks; full connection library {DEFAULT_CONNECTIONS}')
    rates, tallies = {}, {}
    for workers in (1, 2):
        tally, elapsed = measure(workers, files, settings, args.seed)
        rates[workers], tallies[workers] = tally.decisions / elapsed, tally
        c = tally.counters
        print(f'{workers} worker{"s" if workers > 1 else " "}: {elapsed:6.1f} s, '
              f'{rates[workers]:6.1f} decisions/s ({c["interrupted"]} interrupted, '
              f'{c["from_trim"]} from trims, {c["failed"]} failed; {c["flights"]} fields)')
    same = (np.array_equal(tallies[1].utility, tallies[2].utility)
            and tallies[1].counters == tallies[2].counters)
    minutes = PAPER_DECISIONS / rates[2] / 60
    verdict = 'met' if minutes <= TARGET_MINUTES else 'MISSED'
    print(f'speed-up 1 -> 2 workers: {rates[2] / rates[1]:.2f}x')
    print(f'projected {PAPER_DECISIONS} decisions on 2 workers: {minutes:.1f} min '
          f'(target <= {TARGET_MINUTES:.0f} min: {verdict})')
    print(f'tallies of 1 and 2 workers identical: {same}')


if __name__ == '__main__':
    main()
