"""Monte Carlo throughput: re-planning decisions per second with 1 and 2 Dask workers.

The same fixed workload (default 2,000 decisions from seed 999, a development seed) runs on a
LocalCluster of 1, then 2 worker processes; workers load the libraries and compile the kernels
before the clock starts. Prints decisions/s, the speed-up, the projected time of the paper's
400,000 decisions beside the target, and whether both tallies are identical (they must be).
Wall time depends on what else the machine runs, so it also prints the machine load and the
workers' CPU seconds: decisions per CPU second is the load-independent figure, and the CPU-based
projection is what an otherwise idle machine would take.

    .venv/bin/python bench/montecarlo.py [--decisions 2000] [--seed 999] [--chunk-decisions 250]
"""

import argparse
import logging
import os
import time

import numpy as np
from distributed import Client, LocalCluster

from mi_lab.montecarlo import (
    LibraryFiles,
    MonteCarloSettings,
    run_montecarlo,
    worker_planner,
)
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY

PAPER_DECISIONS = 400_000
TARGET_MINUTES = 30.0


def warm(files: LibraryFiles, settings: MonteCarloSettings) -> None:
    worker_planner(files, settings.profile.search)


def cpu_seconds(client) -> float:
    """CPU seconds the workers' processes have used so far, summed."""
    return sum(client.run(time.process_time).values())


def measure(workers: int, files: LibraryFiles, settings: MonteCarloSettings, seed: int):
    """(tally, wall seconds, worker CPU seconds) of the run on `workers` local workers."""
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=':0', silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.run(warm, files, settings)
        cpu = cpu_seconds(client)
        start = time.perf_counter()
        tally = run_montecarlo(client, files, settings, seed)
        return tally, time.perf_counter() - start, cpu_seconds(client) - cpu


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
    print(f'load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    rates, tallies, cpu_rates = {}, {}, {}
    for workers in (1, 2):
        tally, elapsed, cpu = measure(workers, files, settings, args.seed)
        rates[workers], tallies[workers] = tally.decisions / elapsed, tally
        cpu_rates[workers] = tally.decisions / cpu
        c = tally.counters
        print(f'{workers} worker{"s" if workers > 1 else " "}: {elapsed:6.1f} s, '
              f'{rates[workers]:6.1f} decisions/s, {cpu_rates[workers]:6.1f} per CPU s '
              f'({c["interrupted"]} interrupted, {c["from_trim"]} from trims, '
              f'{c["failed"]} failed; {c["flights"]} fields)')
    same = (np.array_equal(tallies[1].utility, tallies[2].utility)
            and tallies[1].counters == tallies[2].counters)
    minutes = PAPER_DECISIONS / rates[2] / 60
    verdict = 'met' if minutes <= TARGET_MINUTES else 'MISSED'
    idle = PAPER_DECISIONS / (2 * cpu_rates[2]) / 60
    print(f'speed-up 1 -> 2 workers: {rates[2] / rates[1]:.2f}x')
    print(f'projected {PAPER_DECISIONS} decisions on 2 workers: {minutes:.1f} min '
          f'(target <= {TARGET_MINUTES:.0f} min: {verdict}); from the CPU seconds, on an '
          f'idle machine: {idle:.1f} min')
    print(f'load average after: {os.getloadavg()[0]:.2f}')
    print(f'tallies of 1 and 2 workers identical: {same}')


if __name__ == '__main__':
    main()
